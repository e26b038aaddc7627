"""SAC: its losses on tiny hand-computed cases, the target update, the replay memory's
termination/truncation split, the squashed policy, a group's update against its members' own,
and the Pendulum learning threshold."""

import math

import numpy as np
import pytest
import torch

from harl_aim.rl.buffers import Batch, ReplayBuffer
from harl_aim.rl.config import SACConfig
from harl_aim.rl.sac import (
    SAC,
    alpha_loss,
    imitation_loss,
    policy_loss,
    q_loss,
    soft_update,
    value_loss,
)


def t(*x):
    return torch.tensor(x, dtype=torch.float32)


def test_losses_by_hand():
    # J_V = mean 1/2 (V - (Q - alpha log pi))^2: V = (1, 2), Q = (3, 1), log pi = (-1, 0.5)
    # targets 3 + 0.2 = 3.2 and 1 - 0.1 = 0.9 -> errors -2.2 and 1.1 -> (4.84 + 1.21) / 4
    assert value_loss(t(1, 2), t(3, 1), t(-1, 0.5), torch.tensor(0.2)).item() == \
        pytest.approx((4.84 + 1.21) / 4)
    # J_Q: targets r + 0.9 (1 - done) V' = 1 + 0.9 x 2 = 2.8 and 0 (done) -> errors 0.2, -1
    assert q_loss(t(3, -1), t(1, 0), t(0, 1), t(2, 5), 0.9).item() == \
        pytest.approx((0.04 + 1.0) / 4)
    # J_pi = mean(alpha log pi - Q) = mean(0.5 x (-1) - 2, 0.5 x 1 - 0) = (-2.5 + 0.5) / 2
    assert policy_loss(t(-1, 1), t(2, 0), torch.tensor(0.5)).item() == pytest.approx(-1.0)
    # J_alpha = mean(-log alpha (log pi + H)) with log alpha = 0.1, H = -1: -(0.1 x (0, 1)) / 2
    assert alpha_loss(torch.tensor(0.1), t(1, 2), -1.0).item() == pytest.approx(-0.05)


def test_imitation_loss_by_hand_leaves_out_rows_without_a_guide():
    # mean actions 1 and 3, half range 2: row 0's gap to its guide 0 is 0.5 half ranges;
    # row 1 has none (NaN) and counts for nothing, in the sum and in the rows
    mean = t(1.0, 3.0).reshape(1, 2, 1).requires_grad_()
    loss = imitation_loss(mean, t(0.0, float("nan")).reshape(1, 2, 1), t(2.0).reshape(1, 1, 1))
    assert loss.item() == pytest.approx(0.25)
    loss.sum().backward()
    assert torch.isfinite(mean.grad).all() and mean.grad[0, 1, 0] == 0.0


def test_imitation_loss_by_hand_weights_the_rows_where_the_guide_holds_the_cav_back():
    # half range 2, top 4: row 0's guide 4 is the top (weight 1), row 1's guide 0 is below it
    # (weight 1 + 3); gaps 0.5 and 0.5 half ranges: (0.25 + 4 x 0.25) / 2 rows
    mean = t(3.0, 1.0).reshape(1, 2, 1)
    guides, half, top = t(4.0, 0.0).reshape(1, 2, 1), t(2.0).reshape(1, 1, 1), t(4.0)
    assert imitation_loss(mean, guides, half, top, 3.0).item() == pytest.approx(0.625)
    assert imitation_loss(mean, guides, half, top, 0.0).item() == pytest.approx(0.25)


def test_imitation_pulls_the_mean_action_to_the_guides_and_is_off_by_default():
    rng = np.random.default_rng(3)
    batch = _batch(rng, 64, 5)._replace(guides=np.full((64, 1), 2.5, dtype=np.float32))
    obs = rng.uniform(-1, 1, (16, 5)).astype(np.float32)
    gaps = {}
    for imitate in (0.0, 5.0):
        agent = SAC(5, np.array([-1.0]), np.array([3.0]),
                    SACConfig(hidden=16, precision="float32", imitate=imitate), seed=0)
        for _ in range(500):
            logs = agent.update(batch)
        assert ("train/imitation_loss" in logs) == (imitate > 0)
        gaps[imitate] = float(np.abs(agent.act(obs, deterministic=True) - 2.5).mean())
    assert gaps[5.0] < 0.15 and gaps[0.0] > 0.3


def test_losses_do_not_push_gradients_into_their_targets():
    v, q_new, v_next = t(1.0).requires_grad_(), t(3.0).requires_grad_(), t(2.0).requires_grad_()
    value_loss(v, q_new, t(0.0), torch.tensor(0.2)).backward()
    q = t(1.0).requires_grad_()
    q_loss(q, t(0.0), t(0.0), v_next, 0.9).backward()
    assert v.grad is not None and q.grad is not None
    assert q_new.grad is None and v_next.grad is None


def test_soft_update():
    a, b = torch.nn.Linear(2, 1), torch.nn.Linear(2, 1)
    with torch.no_grad():
        for p in a.parameters():
            p.fill_(1.0)
        for p in b.parameters():
            p.fill_(3.0)
    soft_update(a, b, tau=0.25)
    for p in a.parameters():
        assert torch.allclose(p, torch.full_like(p, 1.5))  # 0.25 x 3 + 0.75 x 1


def test_buffer_dones_are_the_terminations_row_for_row():
    buf = ReplayBuffer(4, 1, 1)
    # rows 0..2: terminated; not terminated (bootstrapped); terminated
    buf.add(np.arange(3.0)[:, None], np.zeros((3, 1)), np.zeros(3), np.zeros((3, 1)),
            terminations=np.array([1.0, 0.0, 1.0]))
    assert len(buf) == 3
    b = buf.sample(64)
    expected = {0: 1.0, 1: 0.0, 2: 1.0}
    assert all(d == expected[int(o)] for o, d in zip(b.obs[:, 0], b.dones))
    assert {int(o) for o in b.obs[:, 0]} == {0, 1, 2}
    buf.add(np.ones((2, 1)), np.ones((2, 1)), np.ones(2), np.ones((2, 1)), np.zeros(2),
            guides=np.full((2, 1), 0.5))
    assert len(buf) == 4 and buf.pos == 1  # wrapped around
    # guides where given, NaN (none kept) where not; a checkpoint from before them loads so
    assert np.isnan(buf.guides[[1, 2], 0]).all() and (buf.guides[[0, 3], 0] == 0.5).all()
    state = buf.state()
    del state["arrays"]["guides"]
    old = ReplayBuffer(4, 1, 1)
    old.load_state(state)
    assert np.isnan(old.guides).all() and np.array_equal(old.obs, buf.obs)


def test_squashed_policy_stays_in_bounds_and_log_prob_is_finite():
    agent = SAC(3, np.array([-2.0]), np.array([2.0]), seed=1)
    with torch.no_grad():
        a, log_pi, mean = agent.actor(torch.randn(1, 1000, 3) * 10)
    assert float(a.abs().max()) <= 2.0 and float(mean.abs().max()) <= 2.0
    assert torch.isfinite(log_pi).all()
    assert math.isclose(agent.alpha.item(), 0.2, rel_tol=1e-6)


def test_an_exported_actors_mean_action_is_its_forward_passs_and_draws_no_random_number():
    actor = SAC(3, np.array([-2.0, 0.0]), np.array([2.0, 1.0]), seed=1).export_actor()
    obs = torch.randn(50, 3) * 5
    with torch.no_grad():
        _, _, mean = actor(obs)
        state = torch.random.get_rng_state()
        alone = actor.mean_action(obs)
    assert torch.equal(alone, mean)
    assert torch.equal(torch.random.get_rng_state(), state)


def _batch(rng, n, dim):
    return Batch(rng.uniform(-1, 1, (n, dim)).astype(np.float32),
                 rng.uniform(-1, 1, (n, 1)).astype(np.float32),
                 rng.normal(size=n).astype(np.float32),
                 rng.uniform(-1, 1, (n, dim)).astype(np.float32),
                 (rng.random(n) < 0.2).astype(np.float32),
                 rng.uniform(-1, 3, (n, 1)).astype(np.float32))


def test_a_group_updates_each_member_as_it_would_update_alone():
    dims, cfg = [5, 7, 4], SACConfig(hidden=16, precision="float32")
    group = SAC(dims, np.array([-1.0]), np.array([3.0]), cfg, seed=0)
    alone = [SAC(d, np.array([-1.0]), np.array([3.0]), cfg, seed=9) for d in dims]
    with torch.no_grad():  # the members' weights, without the padding of the narrower inputs
        for g, agent in enumerate(alone):
            for mine, theirs in zip(agent.actor.parameters(), group.actor.parameters()):
                mine.copy_(theirs[g:g + 1, :mine.shape[1]])
            for name in ("vf", "vf_target", "qfs"):
                for mine, theirs in zip(getattr(agent, name).parameters(),
                                        getattr(group, name).parameters()):
                    mine.copy_(theirs[g:g + 1, :mine.shape[1]])
    rng = np.random.default_rng(1)
    for _ in range(3):
        batches = [_batch(rng, 32, d) for d in dims]
        noise = torch.randn(len(dims), 32, 1)
        together = group.update_group(batches, noise)
        for g, agent in enumerate(alone):
            own = agent.update_group([batches[g]], noise[g:g + 1])
            for name, value in own.items():
                assert together[name][g] == pytest.approx(value[0], rel=1e-4, abs=1e-6), name
    obs = rng.uniform(-1, 1, (6, 7)).astype(np.float32)
    np.testing.assert_allclose(group.act(obs, deterministic=True, member=1),
                               alone[1].act(obs, deterministic=True), rtol=1e-4, atol=1e-6)
    # the exported plain actor (what policy files hold) acts as its member does
    with torch.no_grad():
        _, _, mean = group.export_actor(2)(torch.as_tensor(obs[:, :4]))
    np.testing.assert_allclose(mean.numpy(), group.act(obs[:, :4], True, member=2), rtol=1e-5)
    # exporting (every saved policy does) and the mean action alone draw no random number
    before = torch.get_rng_state()
    group.export_actor(0)
    _, mean_only = group.actor.act(1, torch.as_tensor(obs), sample=False)
    assert torch.equal(torch.get_rng_state(), before)
    np.testing.assert_allclose(mean_only.numpy(), group.act(obs, True, member=1), rtol=1e-6)


@pytest.mark.slow
def test_pendulum_within_20k_steps():
    from harl_aim.rl.gym_check import train_and_evaluate

    mean_return = train_and_evaluate("Pendulum-v1", steps=20_000, seed=0)
    print(f"Pendulum-v1 mean return over 10 episodes after 20k steps: {mean_return:.1f}")
    assert mean_return >= -250.0
