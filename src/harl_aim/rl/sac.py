"""Soft Actor-Critic as the HARL paper writes it (Haarnoja et al. 2018, the first version):
a state-value network V with an exponentially averaged target V_bar, a Q network (twin Q as
an option), a tanh-squashed Gaussian policy, and automatic temperature tuning from alpha = 0.2.

Objectives (the paper's J_V, J_Q, J_pi), with a~ sampled fresh from the policy:
    J_V  = E[ 1/2 (V(s) - (Q(s, a~) - alpha log pi(a~|s)))^2 ]
    J_Q  = E[ 1/2 (Q(s, a) - (r + gamma (1 - done) V_bar(s')))^2 ]
    J_pi = E[ alpha log pi(a~|s) - Q(s, a~) ]
    J_alpha = E[ -log alpha (log pi(a~|s) + target_entropy) ]   (Haarnoja et al. 2018b)
Names follow CleanRL (qf1, qf2, log_pi, target_entropy).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from harl_aim.rl.buffers import Batch
from harl_aim.rl.config import SACConfig

# log-std bounds of the Gaussian before tanh, as in the reference implementation of
# Haarnoja et al. (softlearning) and SB3's LOG_STD_MIN/MAX
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0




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


def value_loss(v: torch.Tensor, q_new: torch.Tensor, log_pi: torch.Tensor,
               alpha: torch.Tensor) -> torch.Tensor:
    return 0.5 * ((v - (q_new - alpha * log_pi).detach()) ** 2).mean()


def q_loss(q: torch.Tensor, rewards: torch.Tensor, dones: torch.Tensor, v_next: torch.Tensor,
           gamma: float) -> torch.Tensor:
    target = (rewards + gamma * (1.0 - dones) * v_next).detach()
    return 0.5 * ((q - target) ** 2).mean()


def policy_loss(log_pi: torch.Tensor, q_new: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    return (alpha * log_pi - q_new).mean()


def alpha_loss(log_alpha: torch.Tensor, log_pi: torch.Tensor,
               target_entropy: float) -> torch.Tensor:
    return (-log_alpha * (log_pi + target_entropy).detach()).mean()


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target <- tau source + (1 - tau) target, parameter by parameter."""
    for t, s in zip(target.parameters(), source.parameters()):
        t.mul_(1.0 - tau).add_(s, alpha=tau)


class SAC:
    def __init__(self, obs_dim: int, action_low: np.ndarray, action_high: np.ndarray,
                 cfg: SACConfig | None = None, seed: int = 0) -> None:
        self.cfg = cfg = cfg or SACConfig()
        torch.manual_seed(seed)
        n_a = len(action_low)
        self.actor = Actor(obs_dim, np.asarray(action_low), np.asarray(action_high), cfg.hidden)
        self.vf = mlp(obs_dim, 1, cfg.hidden)
        self.vf_target = mlp(obs_dim, 1, cfg.hidden)
        self.vf_target.load_state_dict(self.vf.state_dict())
        self.qfs = nn.ModuleList(mlp(obs_dim + n_a, 1, cfg.hidden)
                                 for _ in range(2 if cfg.twin_q else 1))
        self.target_entropy = -float(n_a)  # Haarnoja et al. 2018b: -dim(A)
        self.log_alpha = torch.tensor(np.log(cfg.alpha), dtype=torch.float32,
                                      requires_grad=bool(cfg.autotune))
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr)
        self.vf_opt = torch.optim.Adam(self.vf.parameters(), lr=cfg.lr)
        self.qf_opt = torch.optim.Adam(self.qfs.parameters(), lr=cfg.lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.lr)
        self.updates = 0

    @property
    def alpha(self) -> torch.Tensor:
        return self.log_alpha.exp().detach()

    def _q(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        x = torch.cat([obs, actions], dim=-1)
        return torch.stack([qf(x).squeeze(-1) for qf in self.qfs]).min(dim=0).values

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """Actions for a batch of observations: one forward pass for all."""
        a, _, mean = self.actor(torch.as_tensor(obs, dtype=torch.float32))
        return (mean if deterministic else a).numpy()

    def update(self, batch: Batch) -> dict[str, float]:
        cfg = self.cfg
        obs, actions = torch.as_tensor(batch.obs), torch.as_tensor(batch.actions)
        rewards, dones = torch.as_tensor(batch.rewards), torch.as_tensor(batch.dones)
        next_obs = torch.as_tensor(batch.next_obs)
        alpha = self.alpha

        with torch.no_grad():
            v_next = self.vf_target(next_obs).squeeze(-1)
        x = torch.cat([obs, actions], dim=-1)
        qf_loss = sum(q_loss(qf(x).squeeze(-1), rewards, dones, v_next, cfg.gamma)
                      for qf in self.qfs)
        self.qf_opt.zero_grad()
        qf_loss.backward()
        self.qf_opt.step()

        new_actions, log_pi, _ = self.actor(obs)
        q_new = self._q(obs, new_actions)
        vf_loss = value_loss(self.vf(obs).squeeze(-1), q_new, log_pi, alpha)
        self.vf_opt.zero_grad()
        vf_loss.backward()
        self.vf_opt.step()

        actor_loss = policy_loss(log_pi, q_new, alpha)
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()

        logs = {"train/qf_loss": qf_loss.item(), "train/vf_loss": vf_loss.item(),
                "train/actor_loss": actor_loss.item(), "train/alpha": alpha.item()}
        if cfg.autotune:
            a_loss = alpha_loss(self.log_alpha, log_pi, self.target_entropy)
            self.alpha_opt.zero_grad()
            a_loss.backward()
            self.alpha_opt.step()
            logs["train/alpha_loss"] = a_loss.item()
        soft_update(self.vf_target, self.vf, cfg.tau)
        self.updates += 1
        return logs

    # -- checkpoints: tensors and plain data only (loaded with weights_only=True) ------------
    def state(self) -> dict:
        return {"actor": self.actor.state_dict(), "vf": self.vf.state_dict(),
                "vf_target": self.vf_target.state_dict(), "qfs": self.qfs.state_dict(),
                "log_alpha": self.log_alpha.detach().clone(),
                "actor_opt": self.actor_opt.state_dict(), "vf_opt": self.vf_opt.state_dict(),
                "qf_opt": self.qf_opt.state_dict(), "alpha_opt": self.alpha_opt.state_dict(),
                "updates": self.updates}

    def load_state(self, state: dict) -> None:
        for name in ("actor", "vf", "vf_target", "qfs"):
            getattr(self, name).load_state_dict(state[name])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        for name in ("actor_opt", "vf_opt", "qf_opt", "alpha_opt"):
            getattr(self, name).load_state_dict(state[name])
        self.updates = int(state["updates"])
