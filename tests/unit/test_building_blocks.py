"""The pieces several recipes share, one copy each: G_t (modules/returns.py), running mean/variance
(envs/running_stats.py), whole episodes from collector batches (modules/episodes.py), the ε schedule
(modules/exploration.py), reward scaling's checkpointed state (modules/pg_losses.py) and the tile-coded Q
(modules/tile_coding.py). Plain Python loops are the oracles."""

import io
import random

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import OneHot
from torchrl.modules import EGreedyModule

from envs.errors import ConfigError
from envs.running_stats import RunningMeanStd
from modules.episodes import EpisodeBatcher, split_episodes
from modules.exploration import decay_epsilon
from modules.pg_losses import ReturnScaler
from modules.returns import discounted_returns
from modules.tile_coding import LinearQ, tile_coded_q


# --- G_t -------------------------------------------------------------------------------------------
def loop_returns(rewards: list[float], gamma: float, done: list[bool] | None = None) -> list[float]:
    """The oracle: one sequence, G_t = r_t + γ (1 − done_t) G_{t+1}, backwards, in Python floats."""
    out, g = [0.0] * len(rewards), 0.0
    for t in reversed(range(len(rewards))):
        if done is not None and done[t]:
            g = 0.0
        g = rewards[t] + gamma * g
        out[t] = g
    return out


@pytest.mark.parametrize("shape, time_dim", [((7,), -1), ((3, 40), -1), ((2, 3, 25), -1), ((30, 1), -2),
                                             ((4, 30, 1), -2), ((25, 2, 3), 0)])
@pytest.mark.parametrize("with_done", [False, True])
def test_discounted_returns_match_a_plain_loop(shape, time_dim, with_done):
    g = torch.Generator().manual_seed(sum(shape) + with_done)
    rewards = torch.randn(shape, generator=g, dtype=torch.float64)
    done = torch.rand(shape, generator=g) < 0.2 if with_done else None
    G = discounted_returns(rewards, 0.9, done=done, time_dim=time_dim)
    assert G.shape == rewards.shape and G.dtype == torch.float64
    r_seq = rewards.movedim(time_dim, -1).reshape(-1, shape[time_dim])
    d_seq = done.movedim(time_dim, -1).reshape(-1, shape[time_dim]) if with_done else None
    G_seq = G.movedim(time_dim, -1).reshape(-1, shape[time_dim])
    for i in range(r_seq.shape[0]):  # float64: the same operations in the same order, so equal to the bit
        want = loop_returns(r_seq[i].tolist(), 0.9, d_seq[i].tolist() if with_done else None)
        assert G_seq[i].tolist() == want


def test_discounted_returns_keep_float32_and_mask_padding():
    r = torch.tensor([[1.0, 2.0, 3.0], [1.0, 1.0, 5.0]])
    G = discounted_returns(r, 0.5, torch.tensor([[True, True, True], [True, True, False]]))
    assert G.dtype == torch.float32 and G.tolist() == [[2.75, 3.5, 3.0], [1.5, 1.0, 0.0]]
    assert discounted_returns([1, 2], 0.5).dtype == torch.float64  # lists and integers: float64
    assert discounted_returns(torch.zeros(2, 0), 0.9).shape == (2, 0)


# --- running mean / variance -----------------------------------------------------------------------
@pytest.mark.parametrize("shape", [(), (3,)])
def test_running_mean_std_over_chunks_equals_numpy_over_the_concatenation(shape):
    rng = np.random.default_rng(0)
    chunks = [rng.normal(2.0, 3.0, size=(n, *shape)) for n in (1, 7, 50, 3, 200)]
    chunks.append(rng.normal(-1.0, 0.5, size=(4, 5, *shape)))  # several leading dims: all are samples
    stats = RunningMeanStd(shape)
    for c in chunks:
        stats.update(torch.as_tensor(c, dtype=torch.float32 if len(c) == 7 else torch.float64))
    stats.update(torch.zeros(0, *shape))  # an empty batch changes nothing
    every = np.concatenate([c.reshape(-1, *shape) for c in chunks]).astype(np.float64)
    every[1:8] = every[1:8].astype(np.float32)  # the float32 chunk, as the module saw it
    assert stats.mean.dtype == stats.var.dtype == stats.count.dtype == torch.float64 and stats.mean.shape == shape
    assert float(stats.count) == pytest.approx(len(every) + 1e-4, abs=1e-12)
    # the initial count of 1e-4 (mean 0, var 1) is a prior worth 1e-4 samples
    np.testing.assert_allclose(stats.mean.numpy(), every.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats.var.numpy(), every.var(0), rtol=1e-5, atol=1e-6)
    fresh = RunningMeanStd(shape)
    fresh.load_state_dict(stats.state_dict())
    assert set(stats.state_dict()) == {"mean", "var", "count"} and torch.equal(fresh.var, stats.var)


# --- whole episodes ---------------------------------------------------------------------------------
def collector_batch(dones, start: int = 0):
    """[N, T] with an index ``i`` to follow each step, a reward of 1 and a one-hot action."""
    d = torch.tensor(dones).unsqueeze(-1)
    n = d.numel()
    return TensorDict({"i": torch.arange(start, start + n).reshape(d.shape[:2]), "action": torch.zeros(*d.shape[:2], 2),
                       "next": {"done": d, "reward": torch.ones(d.shape)}}, batch_size=d.shape[:2])


def test_episodes_join_across_batches_split_per_episode_and_restart_drops_the_unfinished():
    b = EpisodeBatcher()
    assert b.add(collector_batch([[False, False, False]])) is None
    (ep,) = split_episodes(b.add(collector_batch([[False, True, False]], start=3)))  # spans two batches: 5 steps
    assert ep["i"].tolist() == [0, 1, 2, 3, 4] and ep["next", "reward"].sum() == 5
    b.clear()  # the envs restarted: step 5's episode was cut, its return is unknown
    (ep,) = split_episodes(b.add(collector_batch([[False, False, True]], start=6)))
    assert ep["i"].tolist() == [6, 7, 8]
    out = EpisodeBatcher().add(collector_batch([[True, False, True], [False, True, True]], start=9))  # 2 envs
    assert [e["i"].tolist() for e in split_episodes(out)] == [[9], [10, 11], [12, 13], [14]]


def test_episode_batcher_state_round_trip_mid_episode_gives_identical_output():
    batches = [collector_batch(d, start=6 * k) for k, d in enumerate([
        [[False, False, False], [False, True, False]], [[False, True, False], [False, False, False]],
        [[True, False, True], [False, False, True]]])]
    whole = EpisodeBatcher()
    outs = [whole.add(x) for x in batches]
    first = EpisodeBatcher()
    first.add(batches[0])
    state = first.state_dict()
    buf = io.BytesIO()
    torch.save(state, buf)  # as a checkpoint holds it
    first.add(batches[1])  # what happens after the save does not leak into the saved state
    resumed = EpisodeBatcher()
    resumed.load_state_dict(torch.load(io.BytesIO(buf.getvalue()), weights_only=False))
    for x, want in zip(batches[1:], outs[1:]):
        got = resumed.add(x)
        assert (got is None) == (want is None)
        if got is not None:
            assert torch.equal(got["i"], want["i"]) and torch.equal(got["next", "done"], want["next", "done"])


def test_return_scaler_state_round_trips_the_running_returns():
    torch.manual_seed(5)
    reward, done = torch.rand(3, 40, 1), torch.rand(3, 40, 1) < 0.05
    whole = ReturnScaler(0.9)
    want = [whole(reward[:, :20], done[:, :20]), whole(reward[:, 20:], done[:, 20:])]
    part = ReturnScaler(0.9)
    part(reward[:, :20], done[:, :20])
    resumed = ReturnScaler(0.9)
    resumed.load_state_dict(part.state_dict())
    assert torch.equal(resumed.g, part.g) and resumed.g.abs().sum() > 0  # mid-episode: the returns are not 0
    assert torch.equal(resumed(reward[:, 20:], done[:, 20:]), want[1])


# --- ε schedule ------------------------------------------------------------------------------------
@pytest.mark.parametrize("start, end, decay", [(1.0, 0.05, 20_000), (1.0, 0.01, 1_000), (0.5, 0.1, 777)])
def test_decay_epsilon_gives_the_eps_of_egreedy_step(start, end, decay):
    step, fast = (EGreedyModule(OneHot(2), eps_init=start, eps_end=end, annealing_num_steps=decay) for _ in range(2))
    rnd, frames = random.Random(0), 0
    while frames < 1.2 * decay:
        k = rnd.choice([1, 8, 32, 64, 256])
        step.step(k)
        decay_epsilon(fast, k)
        frames += k
        exact = max(end, start - (start - end) * frames / decay)
        # step's own float32 drift (k subtractions, each rounded) is what bounds the agreement
        assert fast.eps.item() == pytest.approx(step.eps.item(), abs=1e-4)
        assert fast.eps.item() == pytest.approx(exact, abs=1e-6)
    assert fast.eps.item() == step.eps.item() == pytest.approx(end)  # both exactly at ε_end after the decay
    constant = EGreedyModule(OneHot(2), eps_init=0.1, eps_end=0.1)
    decay_epsilon(constant, 100)
    assert constant.eps.item() == pytest.approx(0.1)


# --- tile-coded Q ----------------------------------------------------------------------------------
def test_tile_coded_q_builds_the_linear_q_and_names_bad_options():
    q = tile_coded_q("CartPole-v1", 8, 16, 2)
    assert isinstance(q, LinearQ) and q.w.shape == (8 * 17 ** 4, 2) and not q.w.any()
    assert tile_coded_q("MountainCar-v0", 4, 8, 3).coder.num_features == 4 * 9 ** 2
    with pytest.raises(ConfigError, match="--num-tiles"):
        tile_coded_q("Acrobot-v1", 8, 16, 3)  # 8 · 17⁶ tiles: too many for a dense index
    for env_id in ("FrozenLake-v1", "NoSuchEnv-v0"):  # a discrete observation; not an env
        with pytest.raises(ConfigError, match="--env"):
            tile_coded_q(env_id, 8, 16, 2)
