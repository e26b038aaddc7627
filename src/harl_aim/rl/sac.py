"""Soft Actor-Critic as the HARL paper writes it (Haarnoja et al. 2018, the first version):
a state-value network V with an exponentially averaged target V_bar, a Q network (twin Q as
an option), a tanh-squashed Gaussian policy, and automatic temperature tuning from alpha = 0.2.

Objectives (the paper's J_V, J_Q, J_pi), with a~ sampled fresh from the policy:
    J_V  = E[ 1/2 (V(s) - (Q(s, a~) - alpha log pi(a~|s)))^2 ]
    J_Q  = E[ 1/2 (Q(s, a) - (r + gamma (1 - done) V_bar(s')))^2 ]
    J_pi = E[ alpha log pi(a~|s) - Q(s, a~) ]
    J_alpha = E[ -log alpha (log pi(a~|s) + target_entropy) ]   (Haarnoja et al. 2018b)
With `SACConfig.imitate` w > 0 (beyond the paper), J_pi gains w E|Q| E[((mu(s) - a_g)/h)^2]:
the mean action mu pulled towards a demonstrator's a_g, h half the action range, on the scale
of the critics' values as TD3+BC has it (Fujimoto and Gu 2021).
Names follow CleanRL (qf1, qf2, log_pi, target_entropy).

`SAC` trains a group of such agents at once (HARL's four; one for the single-level baseline and
for gymnasium tasks): each network of the group is one set of stacked weights, applied with
batched matrix products, so the four agents' updates cost one update's Python and dispatch
overhead, not four. The members stay independent: each has its own inputs (padded with zeros to
the widest member's; a zero input has no effect on the outputs or the gradients), its own
temperature and its own optimizer moments (Adam is elementwise), and the group's loss is the sum
of the members' losses, so each member gets its own gradient. Updating the group is, member by
member, the same arithmetic as updating each agent alone (tests/test_sac.py checks it); the
members update together, so they also share Adam's step count.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from harl_aim.rl.buffers import Batch
from harl_aim.rl.config import SACConfig

# log-std bounds of the Gaussian before tanh, as in the reference implementation of
# Haarnoja et al. (softlearning) and SB3's LOG_STD_MIN/MAX
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
BRAKE_TOLERANCE = 1e-3
"""A guide this far (in half action ranges) below the highest action holds the CAV back."""


def mlp(n_in: int, n_out: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden),
                         nn.ReLU(), nn.Linear(hidden, n_out))


class Actor(nn.Module):
    def __init__(self, obs_dim: int, action_low: np.ndarray, action_high: np.ndarray,
                 hidden: int) -> None:
        super().__init__()
        n_a = len(action_low)
        self.body = mlp(obs_dim, 2 * n_a, hidden)
        low, high = torch.as_tensor(action_low, dtype=torch.float32), \
            torch.as_tensor(action_high, dtype=torch.float32)
        self.register_buffer("scale", (high - low) / 2)
        self.register_buffer("bias", (high + low) / 2)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sampled action, its log-probability, and the deterministic (mean) action."""
        mean, log_std = self.body(obs).chunk(2, dim=-1)
        log_std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
        normal = torch.distributions.Normal(mean, log_std.exp())
        u = normal.rsample()
        y = torch.tanh(u)
        # change of variables through tanh and the affine rescale (Haarnoja 2018, appendix C)
        log_pi = (normal.log_prob(u) - torch.log(self.scale * (1 - y.pow(2)) + 1e-6)).sum(-1)
        return y * self.scale + self.bias, log_pi, torch.tanh(mean) * self.scale + self.bias

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic (mean) action alone: no sample drawn, no probability computed."""
        mean, _ = self.body(obs).chunk(2, dim=-1)
        return torch.tanh(mean) * self.scale + self.bias


# Each loss is a mean over the batch (the last dimension): one value per member for a group's
# (G, B) inputs. Their sum over members has each member's own gradient.


def value_loss(v: torch.Tensor, q_new: torch.Tensor, log_pi: torch.Tensor,
               alpha: torch.Tensor) -> torch.Tensor:
    return 0.5 * ((v - (q_new - alpha * log_pi).detach()) ** 2).mean(-1)


def q_loss(q: torch.Tensor, rewards: torch.Tensor, dones: torch.Tensor, v_next: torch.Tensor,
           gamma: float) -> torch.Tensor:
    target = (rewards + gamma * (1.0 - dones) * v_next).detach()
    return 0.5 * ((q - target) ** 2).mean(-1)


def policy_loss(log_pi: torch.Tensor, q_new: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    return (alpha * log_pi - q_new).mean(-1)


def imitation_loss(mean_actions: torch.Tensor, guides: torch.Tensor, scale: torch.Tensor,
                   top: torch.Tensor | None = None, brake_weight: float = 0.0) -> torch.Tensor:
    """(G,) mean squared gap between the policy's mean actions and a demonstrator's, in units of
    half the action range (TD3+BC's (pi(s) - a)^2 on actions in [-1, 1]); rows without a
    demonstrator's action (NaN) count for nothing. With `brake_weight` b, a row whose guide is
    below `top` (the highest action) counts 1 + b times, over the same count of rows."""
    known = ~torch.isnan(guides)
    guide = torch.nan_to_num(guides)
    gap = torch.where(known, (mean_actions - guide) / scale, 0.0)
    rows = known.all(-1).sum(-1).clamp(min=1)
    squares = gap.pow(2)
    if brake_weight > 0:
        below = known & (guide < top - BRAKE_TOLERANCE * scale)
        squares = squares * (1.0 + brake_weight * below)
    return squares.sum((-2, -1)) / rows


def alpha_loss(log_alpha: torch.Tensor, log_pi: torch.Tensor,
               target_entropy: float) -> torch.Tensor:
    return (-log_alpha * (log_pi + target_entropy).detach()).mean(-1)


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target <- tau source + (1 - tau) target, parameter by parameter."""
    for t, s in zip(target.parameters(), source.parameters()):
        t.mul_(1.0 - tau).add_(s, alpha=tau)


def resolved_precision(precision: str, device: str | torch.device = "cpu") -> str:
    """`SACConfig.precision` with auto decided for this CPU (or the GPU `device`)."""
    if precision != "auto":
        return precision
    if torch.device(device).type == "cuda":
        return "bfloat16" if torch.cuda.is_bf16_supported() else "float32"
    cpu = torch.cpu
    fast = any(getattr(cpu, name, lambda: False)()  # private probes: absent is "no"
               for name in ("_is_amx_tile_supported", "_is_avx512_bf16_supported"))
    return "bfloat16" if fast else "float32"


class GroupLinear(nn.Module):
    """G independent linear layers applied as one batched product: (G, B, n_in) ->
    (G, B, n_out). Member g is initialized as `nn.Linear(fan_ins[g], n_out)` would be (uniform
    in +-1/sqrt(fan_in)), and its weights for the padded inputs beyond fan_ins[g] are zero."""

    def __init__(self, fan_ins: Sequence[int], n_in: int, n_out: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(len(fan_ins), n_in, n_out))
        self.bias = nn.Parameter(torch.empty(len(fan_ins), 1, n_out))
        with torch.no_grad():
            self.weight.zero_()
            for g, fan_in in enumerate(fan_ins):
                bound = 1.0 / math.sqrt(fan_in)
                self.weight[g, :fan_in].uniform_(-bound, bound)
                self.bias[g].uniform_(-bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dtype != self.weight.dtype:  # bfloat16 observations: the product in bfloat16,
            low = x.dtype                   # the output back in the weights' float32
            return torch.baddbmm(self.bias.to(low), x, self.weight.to(low)).to(self.weight.dtype)
        return torch.baddbmm(self.bias, x, self.weight)


def group_mlp(fan_ins: Sequence[int], n_in: int, n_out: int, hidden: int) -> nn.Sequential:
    """`mlp` for each member of a group, as stacked weights."""
    g = len(fan_ins)
    return nn.Sequential(GroupLinear(fan_ins, n_in, hidden), nn.ReLU(),
                         GroupLinear([hidden] * g, hidden, hidden), nn.ReLU(),
                         GroupLinear([hidden] * g, hidden, n_out))


class GroupQ(nn.Module):
    """Q(s, a) for each member: `mlp` over the concatenated (s, a), with the first layer split
    into its observation and action parts, so that the policy's gradient through Q (which needs
    dQ/da only) does not compute a product over the wide observation."""

    def __init__(self, obs_dims: Sequence[int], n_obs: int, n_a: int, hidden: int) -> None:
        super().__init__()
        fan_ins = [d + n_a for d in obs_dims]
        self.obs_in = GroupLinear(fan_ins, n_obs, hidden)
        self.action_in = nn.Parameter(torch.empty(len(obs_dims), n_a, hidden))
        with torch.no_grad():
            for g, fan_in in enumerate(fan_ins):
                bound = 1.0 / math.sqrt(fan_in)
                self.action_in[g].uniform_(-bound, bound)
        self.rest = nn.Sequential(nn.ReLU(), *group_mlp([hidden] * len(obs_dims), hidden, 1,
                                                        hidden)[2:])

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """(G, B) values."""
        return self.rest(self.obs_in(obs) + torch.bmm(actions, self.action_in)).squeeze(-1)


class GroupActor(nn.Module):
    """`Actor` for each member, as stacked weights."""

    def __init__(self, obs_dims: Sequence[int], n_obs: int, action_low: np.ndarray,
                 action_high: np.ndarray, hidden: int) -> None:
        super().__init__()
        n_a = action_low.shape[-1]
        self.body = group_mlp(obs_dims, n_obs, 2 * n_a, hidden)
        low = torch.tensor(action_low, dtype=torch.float32)[:, None, :]
        high = torch.tensor(action_high, dtype=torch.float32)[:, None, :]
        self.register_buffer("scale", (high - low) / 2)
        self.register_buffer("bias", (high + low) / 2)

    def forward(self, obs: torch.Tensor, noise: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """As `Actor.forward`, for (G, B, n_obs) observations; `noise` (G, B, n_a) are the
        standard normal draws of the sampled actions (fresh ones when None)."""
        mean, log_std = self.body(obs).chunk(2, dim=-1)
        std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()
        if noise is None:
            noise = torch.randn_like(mean)
        u = mean + std * noise
        y = torch.tanh(u)
        log_prob = -0.5 * noise.pow(2) - torch.log(std) - 0.5 * math.log(2 * math.pi)
        log_pi = (log_prob - torch.log(self.scale * (1 - y.pow(2)) + 1e-6)).sum(-1)
        return y * self.scale + self.bias, log_pi, torch.tanh(mean) * self.scale + self.bias

    def member(self, g: int, obs_dim: int) -> Actor:
        """Member g as a plain `Actor` (what policy files hold)."""
        low, high = (self.bias[g, 0] - self.scale[g, 0]), (self.bias[g, 0] + self.scale[g, 0])
        hidden = self.body[0].weight.shape[-1]
        # its layers' random initial weights are overwritten below: drawing them must not move
        # the training's random stream, or when a policy is saved would change the training
        with torch.random.fork_rng(devices=[]):
            actor = Actor(obs_dim, low.numpy(), high.numpy(), hidden)
        with torch.no_grad():
            for layer, plain in zip(self.body[::2], actor.body[::2]):
                plain.weight.copy_(layer.weight[g, :plain.in_features].T)
                plain.bias.copy_(layer.bias[g, 0])
        return actor

    @torch.no_grad()
    def act(self, g: int, obs: torch.Tensor, sample: bool = True
            ) -> tuple[torch.Tensor | None, torch.Tensor]:
        """Member g's sampled and mean actions for (B, obs_dim) observations, without padding
        (on the CPU, wherever the weights are); with `sample` off the mean alone (None for the
        sampled), and no random number drawn."""
        x = obs.to(self.scale.device)
        for i, layer in enumerate(self.body[::2]):
            x = torch.addmm(layer.bias[g, 0], x, layer.weight[g, :x.shape[-1]])
            if i < 2:
                x = torch.relu(x)
        mean, log_std = x.chunk(2, dim=-1)
        scale, bias = self.scale[g], self.bias[g]
        action = (torch.tanh(mean) * scale + bias).cpu()
        if not sample:
            return None, action
        u = mean + log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp() * torch.randn_like(mean)
        return (torch.tanh(u) * scale + bias).cpu(), action


class SAC:
    """A group of SAC agents trained together; `obs_dims` gives each member's input width (an
    int: one agent). `action_low`/`action_high` are (n_a,) for every member or (G, n_a).

    `cfg.precision` bfloat16 runs the updates' products over the observations (the networks'
    first layers, nearly all the arithmetic) in bfloat16, which CPUs with AMX or AVX-512 BF16 do
    several times faster; weights, the other layers, losses and optimizer stay float32, and `act`
    runs in float32. `device` "cuda" trains on a GPU."""

    def __init__(self, obs_dims: int | Sequence[int], action_low: np.ndarray,
                 action_high: np.ndarray, cfg: SACConfig | None = None, seed: int = 0,
                 device: str = "cpu") -> None:
        self.cfg = cfg = cfg or SACConfig()
        self.device = torch.device(device)
        self.bfloat16 = resolved_precision(cfg.precision, self.device) == "bfloat16"
        torch.manual_seed(seed)
        self.obs_dims = [obs_dims] if isinstance(obs_dims, int) else [int(d) for d in obs_dims]
        members, n_obs = len(self.obs_dims), max(self.obs_dims)
        low = np.broadcast_to(np.asarray(action_low, dtype=np.float32), (members, np.shape(
            action_low)[-1]))
        high = np.broadcast_to(np.asarray(action_high, dtype=np.float32), low.shape)
        n_a = low.shape[-1]
        self.n_obs, self.n_a = n_obs, n_a
        self.actor = GroupActor(self.obs_dims, n_obs, low, high, cfg.hidden)
        self.vf = group_mlp(self.obs_dims, n_obs, 1, cfg.hidden)
        self.vf_target = group_mlp(self.obs_dims, n_obs, 1, cfg.hidden)
        self.vf_target.load_state_dict(self.vf.state_dict())
        self.qfs = nn.ModuleList(GroupQ(self.obs_dims, n_obs, n_a, cfg.hidden)
                                 for _ in range(2 if cfg.twin_q else 1))
        for net in (self.actor, self.vf, self.vf_target, self.qfs):
            net.to(self.device)
        self.target_entropy = -float(n_a)  # Haarnoja et al. 2018b: -dim(A)
        self.log_alpha = torch.full((members,), float(np.log(cfg.alpha)), dtype=torch.float32,
                                    device=self.device, requires_grad=bool(cfg.autotune))
        # fused: one pass over each parameter per step; the elementwise Adam of the unfused
        # kinds cost more than the updates' matrix products (measured with torch.profiler)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr, fused=True)
        self.vf_opt = torch.optim.Adam(self.vf.parameters(), lr=cfg.lr, fused=True)
        self.qf_opt = torch.optim.Adam(self.qfs.parameters(), lr=cfg.lr, fused=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.lr)
        self.updates = 0
        self._stacked: torch.Tensor | None = None
        """The padded observations of the last batches (see `stack`)."""

    @property
    def alpha(self) -> torch.Tensor:
        """(G,) temperatures."""
        return self.log_alpha.exp().detach()

    def _q(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return torch.stack([qf(obs, actions) for qf in self.qfs]).min(dim=0).values

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = False, member: int = 0) -> np.ndarray:
        """One member's actions for a batch of (unpadded) observations: one forward pass."""
        a, mean = self.actor.act(member, torch.as_tensor(obs, dtype=torch.float32))
        return (mean if deterministic else a).numpy()

    def export_actor(self, member: int = 0) -> Actor:
        return self.actor.member(member, self.obs_dims[member])

    def stack(self, batches: Sequence[Batch]) -> tuple[torch.Tensor, ...]:
        """(G, B, ...) tensors of one batch per member on the learner's device, observations
        padded with zeros and in the dtype of the products (bfloat16 or float32), converted
        once from whatever float dtype the batches hold."""
        if len(batches) != len(self.obs_dims):
            raise ValueError(f"{len(batches)} batches for a group of {len(self.obs_dims)}")
        g, b = len(batches), batches[0].rewards.shape[0]
        dtype = torch.bfloat16 if self.bfloat16 else torch.float32
        if self._stacked is None or self._stacked.shape != (2, g, b, self.n_obs):
            # one buffer, reused: fresh megabytes every update cost their page faults
            self._stacked = torch.zeros((2, g, b, self.n_obs), dtype=dtype)
        obs, next_obs = self._stacked
        for i, (batch, d) in enumerate(zip(batches, self.obs_dims)):
            # through float32: torch converts float16 to bfloat16 directly at half the speed
            obs[i, :, :d].copy_(torch.from_numpy(batch.obs).float())
            next_obs[i, :, :d].copy_(torch.from_numpy(batch.next_obs).float())
        actions, rewards, dones, guides = (
            torch.from_numpy(np.stack([getattr(x, name) for x in batches]))
            for name in ("actions", "rewards", "dones", "guides"))
        return tuple(x.to(self.device) for x in (obs, actions, rewards, dones, next_obs, guides))

    def update(self, batch: Batch) -> dict[str, float]:
        """One update of a one-member group."""
        return {k: float(v[0]) for k, v in self.update_group([batch]).items()}

    def update_group(self, batches: Sequence[Batch],
                     noise: torch.Tensor | None = None) -> dict[str, np.ndarray]:
        """One gradient update of every member, from one batch each; the (G,) losses.
        `noise`: the policy's standard normal draws (G, B, n_a), fresh when None."""
        cfg = self.cfg
        # the observations come in the first layers' dtype: cast once, not in every product
        obs, actions, rewards, dones, next_obs, guides = self.stack(batches)
        alpha = self.alpha[:, None]
        if noise is not None:
            noise = noise.to(self.device)
        with torch.no_grad():
            v_next = self.vf_target(next_obs).squeeze(-1)
        qf_loss = sum(q_loss(qf(obs, actions), rewards, dones, v_next, cfg.gamma)
                      for qf in self.qfs)
        self.qf_opt.zero_grad()
        qf_loss.sum().backward()  # a sum over members: each member's own gradient
        self.qf_opt.step()

        new_actions, log_pi, mean_actions = self.actor(obs, noise)
        for p in self.qfs.parameters():  # J_V and J_pi do not train Q
            p.requires_grad_(False)
        q_new = self._q(obs, new_actions)
        for p in self.qfs.parameters():
            p.requires_grad_(True)
        vf_loss = value_loss(self.vf(obs).squeeze(-1), q_new, log_pi, alpha)
        self.vf_opt.zero_grad()
        vf_loss.sum().backward()
        self.vf_opt.step()

        actor_loss = policy_loss(log_pi, q_new, alpha)
        logs = {}
        if cfg.imitate > 0:
            imitation = imitation_loss(mean_actions, guides, self.actor.scale,
                                       self.actor.bias + self.actor.scale, cfg.imitate_brake)
            actor_loss = actor_loss + cfg.imitate * q_new.detach().abs().mean(-1) * imitation
            logs["train/imitation_loss"] = imitation
        self.actor_opt.zero_grad()
        actor_loss.sum().backward()
        self.actor_opt.step()

        logs.update({"train/qf_loss": qf_loss, "train/vf_loss": vf_loss,
                     "train/actor_loss": actor_loss, "train/alpha": alpha[:, 0]})
        if cfg.autotune:
            a_loss = alpha_loss(self.log_alpha[:, None], log_pi, self.target_entropy)
            self.alpha_opt.zero_grad()
            a_loss.sum().backward()
            self.alpha_opt.step()
            logs["train/alpha_loss"] = a_loss
        soft_update(self.vf_target, self.vf, cfg.tau)
        self.updates += 1
        return {k: v.detach().cpu().numpy() for k, v in logs.items()}

    # -- checkpoints: tensors and plain data only (loaded with weights_only=True) ------------
    def state(self) -> dict:
        return {"obs_dims": list(self.obs_dims), "actor": self.actor.state_dict(),
                "vf": self.vf.state_dict(), "vf_target": self.vf_target.state_dict(),
                "qfs": self.qfs.state_dict(), "log_alpha": self.log_alpha.detach().clone(),
                "actor_opt": self.actor_opt.state_dict(), "vf_opt": self.vf_opt.state_dict(),
                "qf_opt": self.qf_opt.state_dict(), "alpha_opt": self.alpha_opt.state_dict(),
                "updates": self.updates}

    def load_state(self, state: dict) -> None:
        if list(state["obs_dims"]) != self.obs_dims:
            raise ValueError(f"networks for inputs {list(state['obs_dims'])}, expected "
                             f"{self.obs_dims}")
        for name in ("actor", "vf", "vf_target", "qfs"):
            getattr(self, name).load_state_dict(state[name])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        for name in ("actor_opt", "vf_opt", "qf_opt", "alpha_opt"):
            getattr(self, name).load_state_dict(state[name])
        self.updates = int(state["updates"])
