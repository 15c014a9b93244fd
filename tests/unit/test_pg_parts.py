"""Unit tests of the Part III pieces: GAE with terminated vs truncated steps, Monte Carlo returns and γ^t, the
REINFORCE loss on a hand-computed episode, the entropy bonus's sign, PPO's clipping, the clip-ε schedule,
whole-episode batches and frozen observation statistics for evaluation."""

import math

import pytest
import torch
from tensordict import TensorDict

from envs.gym_envs import find_transform, make_gym_env, sync_obs_norm
from modules.episodes import EpisodeBatcher
from modules.pg_losses import PolicyGradientLoss, gamma_t
from modules.policies import make_actor_critic
from modules.returns import discounted_returns
from recipes import actor_critic, ppo, reinforce

GAMMA, LAM = 0.9, 0.8


@pytest.fixture(scope="module")
def cartpole():
    return make_gym_env("CartPole-v1", num_envs=1, seed=0)


def episode_td(obs, next_obs, actions, rewards, terminated, truncated):
    """A [T] batch of CartPole transitions with one-hot actions."""
    T = len(rewards)
    done = [a or b for a, b in zip(terminated, truncated)]
    col = lambda x, dt=torch.bool: torch.tensor(x, dtype=dt).reshape(T, 1)  # noqa: E731
    return TensorDict({
        "observation": obs, "action": torch.nn.functional.one_hot(torch.tensor(actions), 2),
        "next": {"observation": next_obs, "reward": col(rewards, torch.float32), "done": col(done),
                 "terminated": col(terminated), "truncated": col(truncated)},
    }, batch_size=[T])


def test_gae_matches_a_plain_loop_with_terminated_and_truncated_steps(cartpole):
    torch.manual_seed(0)
    T = 7
    obs, next_obs = torch.randn(T, 4), torch.randn(T, 4)
    terminated = [False, False, True, False, False, False, False]  # step 2 ends an episode: no bootstrap
    truncated = [False, False, False, False, True, False, False]   # step 4 is cut by a time limit: bootstrap
    td = episode_td(obs, next_obs, [0, 1, 0, 1, 1, 0, 1], [1.0, 0.5, -1.0, 2.0, 1.0, 0.0, 3.0], terminated, truncated)
    actor, critic = make_actor_critic(cartpole)
    cfg = actor_critic.Config(gamma=GAMMA, gae_lambda=LAM)
    loss = actor_critic.make_loss(cfg, actor, critic)
    with torch.no_grad():
        out = td.unsqueeze(0).clone()  # [1, T]: one env, time last, as the collector gives it
        actor_critic.estimate(cfg, out, loss)
        v = critic(TensorDict(observation=obs, batch_size=[T]))["state_value"].squeeze(-1)
        v_next = critic(TensorDict(observation=next_obs, batch_size=[T]))["state_value"].squeeze(-1)
    r = td["next", "reward"].squeeze(-1)
    expected, a = torch.zeros(T), 0.0
    for t in reversed(range(T)):
        delta = r[t] + GAMMA * (1 - terminated[t]) * v_next[t] - v[t]  # δ_t: bootstraps unless terminated
        a = delta + GAMMA * LAM * (1 - (terminated[t] or truncated[t])) * a  # an episode end cuts the sum
        expected[t] = a
    torch.testing.assert_close(out["advantage"].reshape(T), expected, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(out["value_target"].reshape(T), expected + v, rtol=1e-5, atol=1e-5)


def test_mc_returns_and_gamma_t_restart_at_episode_ends():
    r = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0]).reshape(5, 1)
    done = torch.tensor([False, False, True, False, True]).reshape(5, 1)
    g = discounted_returns(r, 0.5, done=done, time_dim=-2).reshape(-1)
    torch.testing.assert_close(g, torch.tensor([1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3.0, 4 + 0.5 * 5, 5.0]))
    torch.testing.assert_close(gamma_t(done, 0.5).reshape(-1), torch.tensor([1.0, 0.5, 0.25, 1.0, 0.5]))


def test_reinforce_loss_on_a_hand_computed_episode(cartpole):
    """loss = −(1/T) Σ_t γ^t G_t log π(a_t|s_t) for one 3-step episode."""
    torch.manual_seed(1)
    obs = torch.randn(3, 4)
    td = episode_td(obs, torch.randn(3, 4), [1, 0, 1], [1.0, 1.0, 1.0], [False, False, True], [False] * 3)
    actor, _ = make_actor_critic(cartpole, critic=False)
    cfg = reinforce.Config(gamma=GAMMA)
    reinforce.estimate(cfg, td, None)
    g = [1 + GAMMA + GAMMA ** 2, 1 + GAMMA, 1.0]
    torch.testing.assert_close(td["advantage"].reshape(-1), torch.tensor([g[0], GAMMA * g[1], GAMMA ** 2 * g[2]]))
    logits = actor.module[0].module(obs)  # the policy network's logits, by hand
    log_pi = torch.log_softmax(logits, -1)[torch.arange(3), torch.tensor([1, 0, 1])]
    expected = -sum(GAMMA ** t * g[t] * log_pi[t] for t in range(3)) / 3
    out = PolicyGradientLoss(actor)(td)
    torch.testing.assert_close(out["loss_objective"], expected)


def entropy_after_descending(loss_module, actor, td, key="loss_entropy"):
    params = list(actor.parameters())
    before = actor.get_dist(td).entropy().mean().item()
    opt = torch.optim.SGD(params, lr=0.02)  # small steps: first order, no overshoot past the uniform policy
    for _ in range(3):
        opt.zero_grad()
        loss_module(td)[key].backward()
        opt.step()
    return before, actor.get_dist(td).entropy().mean().item()


@pytest.mark.parametrize("which", ["reinforce", "a2c", "ppo"])
def test_the_entropy_bonus_raises_entropy_when_minimised(which, cartpole):
    torch.manual_seed(2)
    td = episode_td(torch.randn(16, 4), torch.randn(16, 4), [0] * 16, [1.0] * 16, [False] * 16, [False] * 16)
    actor, critic = make_actor_critic(cartpole)
    with torch.no_grad():  # a peaked policy to start from, so that entropy can rise
        actor.module[0].module[-1].weight.mul_(0).add_(torch.randn_like(actor.module[0].module[-1].weight) * 3)
    td["advantage"] = torch.zeros(16, 1)
    td["value_target"] = torch.zeros(16, 1)
    td["action_log_prob"] = actor.get_dist(td).log_prob(td["action"]).detach()
    if which == "reinforce":
        loss = PolicyGradientLoss(actor, entropy_coef=0.1)
    elif which == "a2c":
        loss = actor_critic.make_loss(actor_critic.Config(entropy_coef=0.1), actor, critic)
    else:
        loss = ppo.make_loss(ppo.Config(entropy_coef=0.1), actor, critic)
    assert float(loss(td)["loss_entropy"].detach()) < 0  # a bonus: −c_H H
    before, after = entropy_after_descending(loss, actor, td)
    assert after > before + 1e-3


@pytest.mark.parametrize("advantage, ratio, clipped", [(1.0, 1.5, True), (1.0, 1.1, False), (-1.0, 1.5, False),
                                                      (-1.0, 0.5, True), (1.0, 0.5, False)])
def test_clipping_stops_the_ratio_gradient_outside_the_trust_region(advantage, ratio, clipped, cartpole):
    """min(ρA, clip(ρ, 1 ± ε)A) has zero gradient exactly where clipping picks the clipped term: ρ > 1 + ε with
    A > 0, ρ < 1 − ε with A < 0."""
    torch.manual_seed(3)
    td = episode_td(torch.randn(1, 4), torch.randn(1, 4), [1], [1.0], [False], [False])
    actor, critic = make_actor_critic(cartpole)
    loss = ppo.make_loss(ppo.Config(clip_epsilon=0.2, entropy_coef=0.0), actor, critic)
    log_pi = actor.get_dist(td).log_prob(td["action"]).detach()
    td["action_log_prob"] = log_pi - math.log(ratio)  # π_old chosen so that ρ = π/π_old = ratio
    td["advantage"] = torch.full((1, 1), advantage)
    td["value_target"] = torch.zeros(1, 1)
    actor.zero_grad()
    loss(td)["loss_objective"].backward()
    grad = sum(p.grad.abs().sum() for p in actor.parameters() if p.grad is not None)
    assert (grad == 0) == clipped, float(grad)


def test_clip_epsilon_decays_linearly_over_the_run(cartpole):
    cfg = ppo.Config(clip_epsilon=0.12, clip_epsilon_end=0.02, total_frames=1000)
    assert [round(ppo.clip_epsilon(cfg, f), 6) for f in (0, 500, 1000, 2000)] == [0.12, 0.07, 0.02, 0.02]
    actor, critic = make_actor_critic(cartpole)
    loss = ppo.make_loss(cfg, actor, critic)
    ppo.set_clip(cfg, loss, 250)
    assert float(loss.clip_epsilon) == pytest.approx(0.095)


def test_episode_batcher_joins_episodes_across_batches():
    def batch(dones):  # [N=2, T] with an index to follow each step
        d = torch.tensor(dones).unsqueeze(-1)
        return TensorDict({"i": torch.arange(d.numel()).reshape(d.shape), "next": {"done": d}}, batch_size=d.shape[:2])

    b = EpisodeBatcher()
    first = b.add(batch([[False, True, False], [False, False, False]]))
    assert first["i"].reshape(-1).tolist() == [0, 1]  # env 0's first episode; env 1 has none yet
    second = batch([[False, True, False], [True, False, False]])
    out = b.add(second)
    # env 0: its step 2 of batch 1 + steps 0-1 of batch 2; env 1: steps 3-5 of batch 1 + step 0 of batch 2
    assert out["i"].reshape(-1).tolist() == [2, 0, 1, 3, 4, 5, 3]
    assert out["next", "done"].reshape(-1).tolist() == [False, False, True, False, False, False, True]
    b.clear()
    assert b.add(batch([[False] * 3, [False] * 3])) is None


def test_evaluation_uses_the_training_observation_statistics_frozen():
    from envs.obs_norm import RunningObsNorm

    train_env = make_gym_env("InvertedPendulum-v5", num_envs=2, seed=0, obs_norm=True)
    eval_env = make_gym_env("InvertedPendulum-v5", num_envs=2, seed=1, obs_norm=True, train=False)
    train_env.rollout(50, break_when_any_done=False)
    sync_obs_norm(train_env, eval_env)
    live, frozen = find_transform(train_env, RunningObsNorm), find_transform(eval_env, RunningObsNorm)
    for k in ("mean", "var", "count"):
        torch.testing.assert_close(getattr(frozen.stats, k), getattr(live.stats, k))
    mean = frozen.stats.mean.clone()
    eval_env.rollout(50, break_when_any_done=False)  # evaluating does not move the statistics
    torch.testing.assert_close(frozen.stats.mean, mean)
    train_env.rollout(50, break_when_any_done=False)  # training moves them; the eval env waits for the next sync
    assert not torch.equal(live.stats.mean, mean)
    torch.testing.assert_close(frozen.stats.mean, mean)


def test_running_obs_norm_counts_each_observation_once():
    """Every step's new observations, plus the reset observations of only the envs that reset; the statistics
    equal those of all the raw observations (float64)."""
    from envs.obs_norm import RunningObsNorm
    from torchrl.collectors import Collector

    env = make_gym_env("InvertedPendulum-v5", num_envs=3, seed=0, obs_norm=True)
    norm = find_transform(env, RunningObsNorm)
    raw = []
    original = norm.update

    def recording_update(x):
        raw.append(x.reshape(-1, 4).to(torch.float64).clone())
        original(x)

    norm.update = recording_update
    collector = Collector(env, None, frames_per_batch=300, total_frames=300, auto_register_policy_transforms=False)
    data = next(iter(collector))
    resets = int(data["next", "done"].sum())
    assert resets > 3  # episodes end at different times in the 3 envs
    seen = torch.cat(raw)
    assert seen.shape[0] == 3 + 300 + resets  # the first reset, every step, each env's own resets
    stats = norm.stats
    assert float(stats.count) == pytest.approx(seen.shape[0] + 1e-4)
    torch.testing.assert_close(stats.mean, seen.mean(0), rtol=1e-3, atol=1e-6)
    torch.testing.assert_close(stats.var, seen.var(0, unbiased=False), rtol=1e-3, atol=1e-6)
    z = norm.normalize(seen[:5].float())
    torch.testing.assert_close(z, ((seen[:5] - stats.mean) / (stats.var + 1e-8).sqrt()).float().clamp(-10, 10))


def test_continuous_actions_are_clipped_for_the_env_only():
    env = make_gym_env("HalfCheetah-v5", num_envs=1, seed=0)
    td = env.reset()
    td["action"] = torch.tensor([[5.0, -5.0, 0.5, 0.0, 2.0, -0.3]])
    out = env.step(td)
    assert out["action"][0].tolist() == pytest.approx([5.0, -5.0, 0.5, 0.0, 2.0, -0.3])  # the sample, for log π
    ctrl = env.base_env._env.envs[0].unwrapped.data.ctrl.tolist()
    assert ctrl == pytest.approx([1.0, -1.0, 0.5, 0.0, 1.0, -0.3])  # what the simulator got


def test_return_scaler_divides_rewards_by_the_std_of_the_running_return():
    from modules.pg_losses import ReturnScaler

    torch.manual_seed(4)
    reward = torch.rand(3, 50, 1) * 10
    done = torch.zeros(3, 50, 1, dtype=torch.bool)
    done[1, 20] = True  # env 1's return restarts after step 20
    scaled = ReturnScaler(0.9)(reward, done)
    g, returns = torch.zeros(3), []
    for t in range(50):
        g = 0.9 * g + reward[:, t, 0]
        returns.append(g.clone())
        g = g * (~done[:, t, 0])
    std = torch.stack(returns).reshape(-1).double().var(unbiased=False).sqrt()
    torch.testing.assert_close(scaled, reward / std.float(), rtol=1e-3, atol=1e-5)


@pytest.mark.parametrize("env_id, shared, entropy", [("CartPole-v1", False, 0.01), ("CartPole-v1", True, 0.01),
                                                     ("InvertedPendulum-v5", False, 0.0),
                                                     ("InvertedPendulum-v5", False, 0.1)])
def test_lean_ppo_loss_equals_torchrl_clip_ppo_loss(env_id, shared, entropy):
    """On the same batch, with some ratios far outside 1 ± ε: the same losses and the same gradients from
    ClipPPOLoss, from LeanClipPPOLoss on tensors (its fast path, separate networks or a shared torso) and from
    LeanClipPPOLoss through the modules (--fast-path off)."""
    env = make_gym_env(env_id, num_envs=4, seed=0)
    torch.manual_seed(5)
    actor, critic = make_actor_critic(env, shared=shared)
    with torch.no_grad():
        td = env.rollout(16, actor, break_when_any_done=False).reshape(-1)
    td["action_log_prob"] = td["action_log_prob"].detach() + torch.randn(td.shape) * 0.5  # ρ spread around 1
    td["advantage"], td["value_target"] = torch.randn(td.shape + (1,)), torch.randn(td.shape + (1,))
    outs, grads = {}, {}
    for impl in ("torchrl", "lean", "lean modules"):
        cfg = ppo.Config(env=env_id, loss_impl=impl.split()[0], entropy_coef=entropy, clip_epsilon=0.1)
        loss = ppo.make_loss(cfg, actor, critic)
        if impl == "lean":
            assert loss.fast_path_why_not() is None  # (a shared torso too: its forms run torso then head)
            batch = td.select(*loss.minibatch_keys(), strict=False)
        if impl == "lean modules":
            loss.use_fast_path(False)
            assert loss.minibatch_keys() is None
        params = list(loss.parameters())
        torch.manual_seed(6)  # (an entropy without a closed form is estimated by sampling)
        out = loss(batch if impl == "lean" else td.clone())
        for p in params:
            p.grad = None
        sum(v for k, v in out.items() if k.startswith("loss_")).backward()
        outs[impl] = {k: v.detach() for k, v in out.items()}
        grads[impl] = [p.grad.clone() if p.grad is not None else None for p in params]
    assert outs["lean"].keys() == outs["lean modules"].keys()
    assert {k for k in outs["torchrl"] if k.startswith("loss_")} == {k for k in outs["lean"] if k.startswith("loss_")}
    assert 0 < float(outs["lean"]["clip_fraction"]) < 1
    for impl in ("lean", "lean modules"):
        for k in outs[impl]:
            torch.testing.assert_close(outs[impl][k], outs["torchrl"][k], rtol=1e-6, atol=1e-7, msg=k)
        for a, b in zip(grads["torchrl"], grads[impl], strict=True):
            assert (a is None) == (b is None)
            if a is not None:
                torch.testing.assert_close(b, a, rtol=1e-6, atol=1e-7)
    assert "clip_fraction" in outs["torchrl"] and "explained_variance" in outs["lean"]


def test_lean_ppo_loss_calls_the_modules_of_networks_without_forms(cartpole):
    """A user's actor or critic (no tensor form) sends the loss through the modules, as TorchRL would; the
    decision is made once and kept."""
    from tensordict.nn import TensorDictModule
    from torchrl.modules import ValueOperator

    actor, critic = make_actor_critic(cartpole)
    assert ppo.make_loss(ppo.Config(), actor, critic).fast_path_why_not() is None
    user_critic = ValueOperator(torch.nn.Linear(4, 1), in_keys=["observation"])
    loss = ppo.make_loss(ppo.Config(), actor, user_critic)
    assert "critic declares no tensor form" in loss.fast_path_why_not()
    assert loss.minibatch_keys() is None  # (undecided: decided at first use, as auto, then kept)
    user_actor = TensorDictModule(torch.nn.Linear(4, 2), in_keys=["observation"], out_keys=["logits"])
    assert "actor declares no tensor form" in ppo.make_loss(ppo.Config(), user_actor, critic).fast_path_why_not()


def test_lean_ppo_loss_refuses_what_it_does_not_compute(cartpole):
    from modules.pg_losses import LeanClipPPOLoss

    actor, critic = make_actor_critic(cartpole)
    with pytest.raises(ValueError, match="normalize_advantage"):
        LeanClipPPOLoss(actor, critic, normalize_advantage=True)


def test_lean_ppo_loss_without_a_critic_term_reads_no_value_target(cartpole):
    """c_V = 0 drops the critic's term: the minibatch keys leave value_target out and the loss still runs."""
    actor, critic = make_actor_critic(cartpole)
    loss = ppo.make_loss(ppo.Config(value_coef=0.0), actor, critic)
    keys = loss.minibatch_keys()
    assert keys is not None and "value_target" not in keys
    with torch.no_grad():
        td = cartpole.rollout(8, actor, break_when_any_done=False).reshape(-1)
    td["advantage"] = torch.randn(td.shape + (1,))
    out = loss(td.select(*keys, strict=False))
    assert "loss_critic" not in out.keys() and torch.isfinite(out["loss_objective"])


@pytest.mark.parametrize("env_id", ["CartPole-v1", "InvertedPendulum-v5"])
def test_lean_ppo_loss_without_a_closed_form_entropy_falls_back_as_torchrl(env_id, monkeypatch):
    """An entropy TorchRL must estimate by sampling sends the minibatch through the modules: the same losses,
    gradients and random draws as ClipPPOLoss, on the selected keys alone."""
    import modules.pg_losses as pg
    import torchrl.objectives.ppo as torchrl_ppo

    monkeypatch.setattr(pg, "has_analytic_entropy", lambda dist: False)
    monkeypatch.setattr(torchrl_ppo, "has_analytic_entropy", lambda dist: False)
    env = make_gym_env(env_id, num_envs=4, seed=0)
    torch.manual_seed(5)
    actor, critic = make_actor_critic(env)
    with torch.no_grad():
        td = env.rollout(8, actor, break_when_any_done=False).reshape(-1)
    td["advantage"], td["value_target"] = torch.randn(td.shape + (1,)), torch.randn(td.shape + (1,))
    outs, rng = {}, {}
    for impl in ("torchrl", "lean"):
        loss = ppo.make_loss(ppo.Config(env=env_id, loss_impl=impl, entropy_coef=0.1), actor, critic)
        batch = td.select(*loss.minibatch_keys(), strict=False) if impl == "lean" else td.clone()
        torch.manual_seed(6)
        outs[impl] = {k: v.detach() for k, v in loss(batch).items() if k.startswith("loss_")}
        rng[impl] = torch.get_rng_state()
    assert torch.equal(rng["lean"], rng["torchrl"])
    for k in outs["torchrl"]:
        torch.testing.assert_close(outs["lean"][k], outs["torchrl"][k], rtol=1e-6, atol=1e-7, msg=k)


def test_lean_ppo_loss_refuses_masks_and_other_reductions(cartpole):
    from modules.pg_losses import LeanClipPPOLoss

    actor, critic = make_actor_critic(cartpole)
    with pytest.raises(ValueError, match="reduction"):
        LeanClipPPOLoss(actor, critic, reduction="sum")
    loss = ppo.make_loss(ppo.Config(), actor, critic)
    with torch.no_grad():
        td = cartpole.rollout(8, actor, break_when_any_done=False).reshape(-1)
    td["advantage"], td["value_target"] = torch.randn(td.shape + (1,)), torch.randn(td.shape + (1,))
    td["collector", "mask"] = torch.ones(td.shape, dtype=torch.bool)
    assert ("collector", "mask") in td.select(*loss.minibatch_keys(), strict=False).keys(True)
    with pytest.raises(ValueError, match="does not mask frames"):
        loss(td)
