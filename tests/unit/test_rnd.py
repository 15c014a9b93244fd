"""RND and the two-stream PPO of chapter 13: novelty falls where the predictor trains and stays on novel states;
the normalisers against numpy; two-stream GAE against a plain loop (the intrinsic stream through episode ends);
one update trains the predictor and leaves the target as it was."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from modules.rnd import RNDReward, rnd_cnn, rnd_mlp
from modules.rnd_ppo import estimate_two_streams, two_head_critic
from recipes import ppo_rnd
from recipes.common.on_policy import make_env, make_optimizer, update_on_batch


def one_hot(cells, dim=64):
    return torch.eye(dim)[torch.as_tensor(cells)]


def test_novelty_falls_on_seen_states_and_stays_on_novel_ones():
    torch.manual_seed(0)
    rnd = RNDReward(*rnd_mlp(64), obs_shape=(64,))
    seen, novel = one_hot(range(0, 32)), one_hot(range(32, 64))  # a fixed novel batch, never trained on
    rnd.update_obs_stats(torch.cat([seen, novel]))
    before_seen, before_novel = rnd.error(seen).mean().item(), rnd.error(novel).mean().item()
    optim = torch.optim.Adam(rnd.predictor.parameters(), lr=1e-3)
    for _ in range(300):
        loss = rnd.loss(TensorDict({("next", "observation"): seen}, [32]))
        optim.zero_grad()
        loss.backward()
        optim.step()
    after_seen, after_novel = rnd.error(seen).mean().item(), rnd.error(novel).mean().item()
    assert after_seen < 0.05 * before_seen  # learned: predicted well
    assert after_novel > 0.5 * before_novel  # not learned: still surprising
    assert after_novel > 20 * after_seen


def test_observation_and_return_normalisers_against_numpy():
    torch.manual_seed(1)
    n, t, d, gamma = 3, 5, 4, 0.9
    rnd = RNDReward(*rnd_mlp(d), obs_shape=(d,), gamma=gamma)
    batches = [torch.randn(n, t, d) * 3 + 1 for _ in range(2)]
    errors, returns, running = [], [], np.zeros(n)
    for obs in batches:
        x = obs.numpy().reshape(-1, d)
        rnd_in = rnd.normalize(obs).numpy().reshape(-1, d)
        if rnd.obs_stats.count > 1:  # the statistics of everything seen before this batch, clipped to ±5
            seen = np.concatenate([b.numpy().reshape(-1, d) for b in batches[:len(errors)]])
            expect = np.clip((x - seen.mean(0)) / np.sqrt(seen.var(0) + 1e-8), -5, 5)
            np.testing.assert_allclose(rnd_in, expect, rtol=1e-4, atol=1e-4)
        e = rnd.error(obs).detach().numpy()
        td = rnd(TensorDict({("next", "observation"): obs}, [n, t]))
        for i in range(t):  # R_t = γ R_{t−1} + e_t, carried from batch to batch
            running = gamma * running + e[:, i]
            returns.append(running.copy())
        errors.append(e)
        r_int = td["next", "intrinsic_reward"].squeeze(-1).numpy()
        np.testing.assert_allclose(r_int, e / np.sqrt(np.var(np.stack(returns)) + 1e-8), rtol=1e-5)


def test_batch_normalisation_uses_the_current_batch_only():
    torch.manual_seed(2)
    rnd = RNDReward(*rnd_mlp(4), obs_shape=(4,), gamma=0.0, reward_norm="batch")
    rnd(TensorDict({("next", "observation"): torch.randn(2, 3, 4) * 100}, [2, 3]))  # huge errors first
    obs = torch.randn(2, 3, 4)
    e = rnd.error(obs).detach()
    r = rnd(TensorDict({("next", "observation"): obs}, [2, 3]))["next", "intrinsic_reward"].squeeze(-1)
    torch.testing.assert_close(r, e / torch.sqrt(e.double().var(unbiased=False) + 1e-8).float())


def test_atari_rnd_sees_the_last_frame_only():
    rnd = RNDReward(*rnd_cnn(), obs_shape=(1, 84, 84), in_key=("next", "pixels"), last_frame=True)
    frames = torch.randint(0, 255, (2, 3, 4, 84, 84), dtype=torch.uint8)
    changed = frames.clone()
    changed[..., :3, :, :] = 0  # earlier frames differ, the last one does not
    assert torch.equal(rnd.error(frames), rnd.error(changed))
    out = rnd(TensorDict({("next", "pixels"): frames}, [2, 3]))
    assert out["next", "intrinsic_reward"].shape == (2, 3, 1)


def plain_gae(r, v, v_next, done, terminated, gamma, lmbda):
    """GAE for one env's trajectory [T] as a loop: δ_t = r_t + γ V(s'_t)(1 − term_t) − V(s_t)."""
    adv, last = np.zeros_like(r), 0.0
    for i in reversed(range(len(r))):
        delta = r[i] + gamma * v_next[i] * (1 - terminated[i]) - v[i]
        last = delta + gamma * lmbda * (1 - done[i]) * last
        adv[i] = last
    return adv


def test_two_stream_gae_against_a_plain_loop():
    torch.manual_seed(3)
    n, t, d = 2, 6, 5
    critic = two_head_critic(torch.nn.Linear(d, 8), 8)
    done = torch.zeros(n, t, 1, dtype=torch.bool)
    done[0, 2] = done[1, 4] = True
    terminated = done.clone()
    terminated[1, 4] = False  # a truncation: done, but it bootstraps
    data = TensorDict({"observation": torch.randn(n, t, d), ("next", "observation"): torch.randn(n, t, d),
                       ("next", "reward"): torch.randn(n, t, 1), ("next", "intrinsic_reward"): torch.rand(n, t, 1),
                       ("next", "done"): done, ("next", "terminated"): terminated}, [n, t])
    estimate_two_streams(data, critic, gamma_ext=0.99, gamma_int=0.9, lmbda=0.95, c_ext=2.0, c_int=1.0)
    for i in range(n):
        f = {k: data[i].get(k).squeeze(-1).numpy() for k in data[i].keys(True, True)}
        a_ext = plain_gae(f["next", "reward"], f["state_value_ext"], f["next", "state_value_ext"], f["next", "done"],
                          f["next", "terminated"], 0.99, 0.95)
        never = np.zeros(t)
        a_int = plain_gae(f["next", "intrinsic_reward"], f["state_value_int"], f["next", "state_value_int"], never,
                          never, 0.9, 0.95)
        np.testing.assert_allclose(f["advantage_ext"], a_ext, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(f["advantage_int"], a_int, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(f["advantage"], 2 * a_ext + a_int, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(f["value_target_int"], a_int + f["state_value_int"], rtol=1e-5, atol=1e-6)
    # the intrinsic stream runs through the episode end at t = 2; the extrinsic one stops there
    with_end = plain_gae(f["next", "intrinsic_reward"], f["state_value_int"], f["next", "state_value_int"],
                         f["next", "done"], f["next", "terminated"], 0.9, 0.95)
    assert not np.allclose(with_end, f["advantage_int"])


def test_one_update_trains_the_predictor_not_the_target(quiet):
    cfg = ppo_rnd.Config(size=5, num_envs=4, rollout_len=5, minibatch_size=10, epochs=2, **quiet)
    env = make_env(cfg)
    actor, critic = ppo_rnd.make_networks(cfg, env)
    loss = ppo_rnd.make_loss(cfg, actor, critic)
    optim = make_optimizer(cfg, loss, actor, critic)
    assert not any(p.requires_grad for p in loss.rnd.target.parameters())
    target = [p.clone() for p in loss.rnd.target.parameters()]
    predictor = [p.clone() for p in loss.rnd.predictor.parameters()]
    with torch.no_grad():
        data = env.rollout(5, actor, break_when_any_done=False)
    ppo_rnd.add_intrinsic_reward(cfg, data, loss)
    assert data["next", "intrinsic_reward"].shape == (4, 5, 1) and (data["next", "intrinsic_reward"] > 0).all()
    out = update_on_batch(cfg, data, loss, optim, estimate=ppo_rnd.estimate)
    assert out["steps"] == 2 * 2 and {"loss_objective", "loss_value_ext", "loss_value_int", "loss_rnd"} <= set(
        out["losses"])
    assert all(torch.equal(a, b) for a, b in zip(target, loss.rnd.target.parameters()))
    assert all(not torch.equal(a, b) for a, b in zip(predictor, loss.rnd.predictor.parameters()))


@pytest.mark.parametrize("norm", ["running", "batch"])
def test_rnd_state_round_trips(norm):
    rnd = RNDReward(*rnd_mlp(3), obs_shape=(3,), reward_norm=norm)
    rnd(TensorDict({("next", "observation"): torch.randn(2, 4, 3)}, [2, 4]))
    copy = RNDReward(*rnd_mlp(3), obs_shape=(3,), reward_norm=norm)
    copy.load_state_dict(rnd.state_dict())
    obs = TensorDict({("next", "observation"): torch.randn(2, 4, 3)}, [2, 4])
    torch.testing.assert_close(rnd(obs.clone())["next", "intrinsic_reward"],
                               copy(obs.clone())["next", "intrinsic_reward"])


def test_rnd_composes_with_a_collector_as_its_postproc():
    from torchrl.collectors import Collector

    from envs.gym_envs import make_gym_env

    env = make_gym_env("deep-sea", num_envs=2, seed=0, env_kwargs={"size": 5})
    rnd = RNDReward(*rnd_mlp(25), obs_shape=(25,))
    collector = Collector(env, None, frames_per_batch=20, total_frames=40, postproc=rnd)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2 and all(b["next", "intrinsic_reward"].shape == (2, 10, 1) for b in batches)
    assert rnd.obs_stats.count > 40  # it saw both batches' next observations
