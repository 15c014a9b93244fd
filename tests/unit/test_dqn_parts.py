"""The pieces of chapters 7-8, each against numbers worked out by hand: the DQN and Double DQN targets, the
frozen target network and its hard update, the dueling aggregation, and proportional prioritized replay."""

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import OneHot
from torchrl.modules import QValueActor
from torchrl.objectives import HardUpdate

from envs.torchrl_private import priority_eps, priority_of
from modules.policies import q_value_actor
from modules.networks import DuelingMLP, dueling_aggregate, dueling_cnn, mlp_q_net, nature_cnn
from recipes import double_dqn, dqn, prioritized_dqn

GAMMA = 0.9

# Q(s, ·; θ) = W s with two features and two actions: every Q-value below can be checked with pencil and paper.
W_ONLINE = torch.tensor([[1.0, 0.0], [0.0, 1.0]])  # Q(s) = (s0, s1)
W_TARGET = torch.tensor([[2.0, 0.0], [0.0, -1.0]])  # Q⁻(s) = (2 s0, −s1)


def linear_actor(weight: torch.Tensor) -> tuple[QValueActor, nn.Linear]:
    net = nn.Linear(2, 2, bias=False)
    with torch.no_grad():
        net.weight.copy_(weight)
    return q_value_actor(net, OneHot(2)), net  # (with its Q form, as the recipes build it)


def make_loss(make, cfg=None):
    """A loss whose target network θ⁻ holds W_TARGET and whose online network θ holds W_ONLINE."""
    actor, net = linear_actor(W_TARGET)
    loss = make(cfg or dqn.Config(), actor)  # θ⁻ is created as a copy of θ = W_TARGET ...
    loss.make_value_estimator(gamma=GAMMA)
    with torch.no_grad():
        net.weight.copy_(W_ONLINE)  # ... then θ alone moves to W_ONLINE
    return loss, net


def batch() -> TensorDict:
    """Four transitions: #1 terminated, #3 truncated but not terminated (a time limit: it must bootstrap)."""
    obs = torch.tensor([[1.0, 2.0], [0.5, -1.0], [3.0, 0.0], [-1.0, 1.0]])
    action = torch.tensor([0, 1, 0, 1])
    next_obs = torch.tensor([[1.0, 1.5], [2.0, -3.0], [0.5, -0.25], [-2.0, 3.0]])
    reward = torch.tensor([1.0, 0.0, -1.0, 0.5])
    terminated = torch.tensor([False, True, False, False])
    truncated = torch.tensor([False, False, False, True])
    col = lambda x: x.unsqueeze(-1)  # noqa: E731
    return TensorDict({
        "observation": obs, "action": nn.functional.one_hot(action, 2),
        "next": {"observation": next_obs, "reward": col(reward), "terminated": col(terminated),
                 "truncated": col(truncated), "done": col(terminated | truncated)},
    }, batch_size=[4])


# The same four transitions by hand. Q(s, a; θ) = s_a:
Q_SA = [1.0, -1.0, 3.0, 1.0]
# Q⁻(s') = (2 s'_0, −s'_1): (2, −1.5), (4, 3), (1, 0.25), (−4, −3). No ties anywhere: TorchRL's one-hot greedy
# action marks every tied action, and chosen_action_value then sums the tied Q-values.
MAX_Q_TARGET = [2.0, 4.0, 1.0, -3.0]
# Double DQN: a' = argmax_a' Q(s'; θ) = argmax (s'_0, s'_1): 1, 0, 0, 1; evaluated by θ⁻: −1.5, 4, 1, −3
Q_TARGET_AT_ONLINE_ARGMAX = [-1.5, 4.0, 1.0, -3.0]
# No target network: max_a' Q(s'; θ) = max(s'_0, s'_1)
MAX_Q_ONLINE = [1.5, 2.0, 0.5, 3.0]
REWARD = [1.0, 0.0, -1.0, 0.5]
TERMINATED = [0, 1, 0, 0]


def targets(bootstrap):
    return [r + GAMMA * (1 - t) * q for r, t, q in zip(REWARD, TERMINATED, bootstrap)]


def expected_loss(y, loss="l2"):
    def L(d):  # δ² (l2) or Huber: δ²/2 for |δ| ≤ 1, |δ| − 1/2 beyond
        return d * d if loss == "l2" else (0.5 * d * d if abs(d) <= 1 else abs(d) - 0.5)
    return sum(L(yi - q) for yi, q in zip(y, Q_SA)) / len(y)


@pytest.mark.parametrize("make, bootstrap", [
    (dqn.make_loss, MAX_Q_TARGET),  # y = r + γ (1 − terminated) max_a' Q(s', a'; θ⁻)
    (double_dqn.make_loss, Q_TARGET_AT_ONLINE_ARGMAX),  # y = r + γ (1 − terminated) Q(s', argmax_a' Q(s', a'; θ); θ⁻)
], ids=["dqn", "double_dqn"])
@pytest.mark.parametrize("loss", ["l2", "huber"])
def test_loss_is_the_td_loss_to_the_hand_computed_target(make, bootstrap, loss):
    loss_module, _ = make_loss(make, dqn.Config(loss=loss))
    td = batch()
    y = targets(bootstrap)
    assert loss_module(td)["loss"].item() == pytest.approx(expected_loss(y, loss), rel=1e-6)
    # DQNLoss writes the squared TD error (y − Q(s, a))² as the priority of each transition
    delta2 = [(yi - q) ** 2 for yi, q in zip(y, Q_SA)]
    torch.testing.assert_close(td["td_error"].squeeze(-1), torch.tensor(delta2))


def test_dqn_and_double_dqn_targets_differ_on_this_batch():
    """Guards the test above: the batch tells max_a' Q⁻ from Q⁻ at argmax_a' Q, and θ from θ⁻."""
    ys = [targets(MAX_Q_TARGET), targets(Q_TARGET_AT_ONLINE_ARGMAX), targets(MAX_Q_ONLINE)]
    assert all(a != b for i, a in enumerate(ys) for b in ys[i + 1:])
    assert dqn.make_loss(dqn.Config(), linear_actor(W_ONLINE)[0]).delay_value


def test_truncated_transition_bootstraps_and_terminated_does_not():
    loss_module, _ = make_loss(dqn.make_loss)
    td = batch()
    loss_module(td)
    delta2 = td["td_error"].squeeze(-1)
    # #3 is truncated: y = 0.5 + 0.9 · (−3) = −2.2, δ² = (−2.2 − 1)² = 10.24; treating it as terminal would give 0.25
    assert delta2[3].item() == pytest.approx(10.24, rel=1e-6)
    assert delta2[3].item() != pytest.approx((0.5 - 1.0) ** 2)
    # #1 is terminated: y = r = 0 whatever Q⁻(s') is, δ² = (0 − (−1))² = 1
    assert delta2[1].item() == pytest.approx(1.0)


def test_without_target_network_the_target_uses_theta_and_is_a_semi_gradient():
    """--no-target-network: y = r + γ (1 − terminated) max_a' Q(s', a'; θ), and no gradient flows through y."""
    loss_module, net = make_loss(dqn.make_loss, dqn.Config(target_network=False, loss="l2"))
    assert not loss_module.delay_value
    td = batch()
    loss = loss_module(td)["loss"]
    y = targets(MAX_Q_ONLINE)
    assert loss.item() == pytest.approx(expected_loss(y), rel=1e-6)
    loss.backward()
    # semi-gradient: ∂L/∂W[a] = −2/N Σ_i [a_i = a] (y_i − Q(s_i, a)) s_i, with y held fixed
    obs, action = td["observation"], td["action"].argmax(-1)
    grad = torch.zeros(2, 2)
    for i in range(4):
        grad[action[i]] += -2 / 4 * (y[i] - Q_SA[i]) * obs[i]
    torch.testing.assert_close(net.weight.grad, grad)


def _target_params(loss_module) -> list[torch.Tensor]:
    return [p.clone() for p in loss_module.target_value_network_params.values(True, True)]


def _online_params(loss_module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in loss_module.value_network_params.values(True, True)]


def _mlp_loss(make=dqn.make_loss):
    torch.manual_seed(0)
    actor = q_value_actor(mlp_q_net(2, 2, (8,)), OneHot(2))
    loss_module = make(dqn.Config(), actor)
    loss_module.make_value_estimator(gamma=GAMMA)
    return loss_module


def test_target_network_is_frozen_during_a_gradient_step():
    loss_module = _mlp_loss()
    optim = dqn.make_optimizer(dqn.Config(lr=0.1), loss_module.parameters())
    # θ⁻ is not trained: it is not among the optimiser's parameters and receives no gradient
    target_ids = {id(p) for p in loss_module.target_value_network_params.values(True, True)}
    assert not target_ids & {id(p) for p in loss_module.parameters()}
    before_target, before_online = _target_params(loss_module), _online_params(loss_module)
    for _ in range(3):
        loss = loss_module(batch())["loss"]
        optim.zero_grad()
        loss.backward()
        optim.step()
    assert all(torch.equal(a, b) for a, b in zip(before_target, _target_params(loss_module)))
    assert any(not torch.equal(a, b) for a, b in zip(before_online, _online_params(loss_module)))


def _copies(loss_module, sync, n_updates) -> list[int]:
    """The updates k (1-based) right after which θ⁻ == θ, i.e. that copied θ into θ⁻ (θ moves at every update)."""
    optim = dqn.make_optimizer(dqn.Config(lr=0.05), loss_module.parameters())
    copied = []
    for k in range(1, n_updates + 1):
        loss = loss_module(batch())["loss"]
        optim.zero_grad()
        loss.backward()
        optim.step()
        sync.step()
        if all(torch.equal(a, b) for a, b in zip(_target_params(loss_module), _online_params(loss_module))):
            copied.append(k)
    return copied


@pytest.mark.parametrize("interval", [0, 1, 3])
def test_torchrl_hard_update_copies_every_interval_plus_one_updates(interval):
    """What TorchRL 0.14.1 does: HardUpdate copies when its counter *equals* the interval, then resets the counter
    to 0, so ``value_network_update_interval=I`` copies after updates I+1, 2(I+1), ... (I=0: every update)."""
    copied = _copies(lm := _mlp_loss(), HardUpdate(lm, value_network_update_interval=interval), 12)
    assert copied == [k for k in range(1, 13) if k % (interval + 1) == 0]


class RecordingHardUpdate(HardUpdate):
    """recipes/dqn.py's HardUpdate, recording the updates after which θ⁻ == θ."""

    instances: list = []

    def __init__(self, loss_module, **kw):
        super().__init__(loss_module, **kw)
        self.loss_module_ref, self.steps, self.copied = loss_module, 0, []
        RecordingHardUpdate.instances.append(self)

    def step(self):
        super().step()
        self.steps += 1
        lm = self.loss_module_ref
        if all(torch.equal(a, b) for a, b in zip(_target_params(lm), _online_params(lm))):
            self.copied.append(self.steps)


@pytest.mark.parametrize("C", [1, 5])
def test_dqn_recipe_copies_theta_into_target_exactly_every_C_updates(C, monkeypatch, quiet):
    """--target-update-every C: θ⁻ ← θ after updates C, 2C, 3C, ... (book 7.6: "every C steps reset Q̂ = Q").
    With TorchRL's counter (test above) the recipe must pass C − 1 to get period C."""
    RecordingHardUpdate.instances = []
    monkeypatch.setattr(dqn, "HardUpdate", RecordingHardUpdate)
    cfg = dqn.Config(target_update_every=C, total_frames=256, learning_starts=64, frames_per_batch=32, num_envs=4,
                     update_every=4, eval_episodes=1, eval_every=256, hidden=(16,), **quiet)
    dqn.train(cfg)
    (sync,) = RecordingHardUpdate.instances
    assert sync.steps > 4 * C
    assert sync.copied == [k for k in range(1, sync.steps + 1) if k % C == 0]


def test_hard_update_counter_is_what_the_checkpoint_keeps():
    """The recipe checkpoints HardUpdate.counter (Attributes(target_sync, "counter")): it is a plain int that moves
    with each step, so a resumed run syncs θ⁻ at the same updates."""
    sync = HardUpdate(_mlp_loss(), value_network_update_interval=4)
    counts = []
    for _ in range(6):
        sync.step()
        counts.append(sync.counter)
    assert len(set(counts)) > 1 and all(isinstance(c, int) for c in counts)


# --- dueling ---------------------------------------------------------------------------------------
def test_dueling_aggregate_is_v_plus_a_minus_mean_a():
    value = torch.tensor([[1.0], [-2.0]])
    advantage = torch.tensor([[1.0, 2.0, 6.0], [0.0, 0.0, 3.0]])  # means 3 and 1
    q = dueling_aggregate(value, advantage)
    torch.testing.assert_close(q, torch.tensor([[-1.0, 0.0, 4.0], [-3.0, -3.0, 0.0]]))
    torch.testing.assert_close(q.mean(-1, keepdim=True), value)  # mean_a Q = V


def test_dueling_mlp_combines_its_value_and_advantage_heads():
    torch.manual_seed(0)
    net = DuelingMLP(obs_dim=4, num_actions=3, hidden=(16, 8))
    x = torch.randn(5, 4)
    q = net(x)
    h = net.torso(x)
    v, a = net.value(h), net.advantage(h)
    assert q.shape == (5, 3) and v.shape == (5, 1)
    torch.testing.assert_close(q, v + a - a.mean(-1, keepdim=True))
    torch.testing.assert_close(q.mean(-1, keepdim=True), v)
    assert q.std() > 0  # not a degenerate network


@pytest.mark.parametrize("build", [nature_cnn, dueling_cnn])
def test_atari_networks_take_uint8_frame_stacks(build):
    torch.manual_seed(0)
    net = build(6)
    x = torch.randint(0, 256, (3, 4, 84, 84), dtype=torch.uint8)
    with torch.no_grad():
        q = net(x)
    assert q.shape == (3, 6) and q.dtype == torch.float32 and torch.isfinite(q).all()
    assert not torch.allclose(q[0], q[1])  # depends on the input


def test_dueling_cnn_mean_q_is_its_value_stream():
    torch.manual_seed(0)
    net = dueling_cnn(4)
    x = torch.randint(0, 256, (2, 4, 84, 84), dtype=torch.uint8)
    with torch.no_grad():
        q = net(x)
        inner = net[1]  # Scale255, then TorchRL's DuelingCnnDQNet
        v = inner.value(inner.features(x.float() / 255))
    torch.testing.assert_close(q.mean(-1, keepdim=True), v, rtol=1e-5, atol=1e-5)


# --- prioritized replay ------------------------------------------------------------------------------
def per_buffer(n=4, *, alpha=0.6, beta=0.4, batch_size=64, **kw):
    cfg = prioritized_dqn.Config(buffer_size=n, batch_size=batch_size, alpha=alpha, beta_start=beta, **kw)
    if getattr(cfg, "beta_frames", 0) is None:
        cfg.beta_frames = cfg.total_frames  # a β horizon option left to its default: the run's length
    buffer = prioritized_dqn.make_buffer(cfg, None)
    return cfg, buffer


def items(n, start=0):
    return TensorDict({"x": torch.arange(start, start + n, dtype=torch.float32)}, batch_size=[n])


def tree(buffer, i) -> float:
    """The sampler's stored p_i^α (TorchRL keeps (p + eps)^α in a sum tree)."""
    return priority_of(buffer.sampler, i)


def test_per_sampling_frequencies_follow_p_to_the_alpha():
    alpha = 0.6
    _, buffer = per_buffer(4, alpha=alpha, batch_size=1000)
    buffer.extend(items(4))
    priorities = torch.tensor([1.0, 2.0, 4.0, 8.0])
    buffer.update_priority(torch.arange(4), priorities)
    want = priorities ** alpha / (priorities ** alpha).sum()  # P(i) = p_i^α / Σ p^α: 0.11 0.17 0.26 0.45
    np_state = np.random.get_state()
    np.random.seed(0)  # TorchRL's CPU sampler draws from numpy's global RNG (so the checkpoint keeps numpy's state)
    try:
        counts = torch.zeros(4)
        for _ in range(20):
            counts += torch.bincount(buffer.sample()["x"].long(), minlength=4)
    finally:
        np.random.set_state(np_state)
    freq = counts / counts.sum()
    # 20 000 draws: the standard error of each frequency is < 0.004
    torch.testing.assert_close(freq, want, atol=0.015, rtol=0)


def test_per_is_weights_are_n_p_to_the_minus_beta_over_the_largest_weight():
    beta = 0.4
    _, buffer = per_buffer(4, alpha=1.0, beta=beta, batch_size=256)
    buffer.extend(items(4))
    priorities = torch.tensor([1.0, 2.0, 4.0, 8.0])
    buffer.update_priority(torch.arange(4), priorities)
    sample = buffer.sample()
    i = sample["x"].long()
    n, p = 4, priorities / priorities.sum()
    w = (n * p) ** -beta
    # TorchRL normalises by the largest weight *in the whole buffer* (the min-priority transition, here #0),
    # not by the largest weight in the minibatch: w_i / max_k w_k = (p_i / p_min)^−β.
    want = w[i] / w.max()
    torch.testing.assert_close(sample["priority_weight"].float(), want, rtol=1e-5, atol=1e-6)
    assert sample["priority_weight"].max() <= 1.0
    # every minibatch is normalised the same way, whether or not it contains the min-priority transition
    no_zero = i != 0
    assert no_zero.any()
    torch.testing.assert_close(sample["priority_weight"][no_zero].float(), ((p[i] / p[0]) ** -beta)[no_zero])


def test_per_new_transitions_get_the_largest_priority_so_far():
    _, buffer = per_buffer(8, alpha=1.0)
    buffer.extend(items(3))
    assert [tree(buffer, i) for i in range(3)] == pytest.approx([1.0] * 3, rel=1e-6)  # empty buffer: priority 1
    buffer.update_priority(torch.arange(3), torch.tensor([0.5, 7.0, 2.0]))
    buffer.update_priority(torch.tensor([1]), torch.tensor([0.1]))  # the max is the largest *seen*, not current
    buffer.extend(items(2, start=3))
    assert tree(buffer, 3) == pytest.approx(7.0, rel=1e-6) and tree(buffer, 4) == pytest.approx(7.0, rel=1e-6)
    # collector batches arrive without "td_error": the recipe's extend gives them the max priority too
    assert "td_error" not in items(1).keys()


def anneal(cfg, buffer, sample, fraction: float) -> None:
    """Calls update_priorities at ``fraction`` of β's annealing horizon, whichever its fourth argument is: the
    run's progress in [0, 1] (frames / total_frames), or the frame count (with a ``beta_frames`` option)."""
    import inspect

    name = list(inspect.signature(prioritized_dqn.update_priorities).parameters)[3]
    if name == "progress":
        prioritized_dqn.update_priorities(cfg, buffer, sample, fraction)
    else:
        horizon = getattr(cfg, "beta_frames", None) or cfg.total_frames
        prioritized_dqn.update_priorities(cfg, buffer, sample, round(fraction * horizon))


def test_per_update_priorities_sets_abs_td_error_and_anneals_beta():
    alpha, beta0 = 0.5, 0.4
    cfg, buffer = per_buffer(6, alpha=alpha, beta=beta0, batch_size=6, total_frames=1000)
    buffer.extend(items(6))
    sample = buffer.sample()
    delta = torch.tensor([0.5, -3.0, 2.0, 0.0, -1.0, 4.0])
    sample.set("td_error", (delta ** 2).unsqueeze(-1))  # what DQNLoss writes: δ²
    anneal(cfg, buffer, sample, 0.25)
    eps = priority_eps(buffer.sampler)
    index = sample["index"].tolist()
    for idx in index:  # p = |δ| (+ eps), stored as p^α; for a repeated index the last write wins
        last = max(k for k, i in enumerate(index) if i == idx)
        assert tree(buffer, idx) == pytest.approx((abs(delta[last].item()) + eps) ** alpha, rel=1e-5)
    assert buffer.sampler.beta == pytest.approx(beta0 + 0.25 * (1 - beta0))  # β: linear from β_0 ...
    anneal(cfg, buffer, sample, 1.0)
    assert buffer.sampler.beta == pytest.approx(1.0)  # ... to 1 at the end of the run
    anneal(cfg, buffer, sample, 1.7)
    assert buffer.sampler.beta == pytest.approx(1.0)  # and not beyond


def test_per_priorities_from_a_real_loss_are_abs_td_errors():
    """DQNLoss (Double DQN form) on a PER minibatch: after update_priorities, p_i = |y_i − Q(s_i, a_i)|."""
    cfg, buffer = per_buffer(4, alpha=1.0, batch_size=4)
    buffer.extend(batch())
    loss_module, _ = make_loss(double_dqn.make_loss)
    sample = buffer.sample()
    loss_module(sample)
    anneal(cfg, buffer, sample, 0.0)
    y = targets(Q_TARGET_AT_ONLINE_ARGMAX)
    abs_delta = [abs(yi - q) for yi, q in zip(y, Q_SA)]
    for idx in sample["index"].tolist():
        assert tree(buffer, idx) == pytest.approx(abs_delta[idx], rel=1e-5, abs=1e-6)


def test_per_loss_weights_each_squared_error_by_its_is_weight():
    """With "priority_weight" in the minibatch DQNLoss weights (y − Q)² by w_i. TorchRL's mean reduction is
    Σ w_i δ_i² / Σ w_i (a self-normalised mean); the book (and Schaul et al.) use (1/N) Σ w_i δ_i²."""
    loss_module, _ = make_loss(double_dqn.make_loss)
    td = batch()
    w = torch.tensor([1.0, 0.5, 0.25, 0.125])
    td.set("priority_weight", w)
    loss = loss_module(td)["loss"]
    y = targets(Q_TARGET_AT_ONLINE_ARGMAX)
    d2 = torch.tensor([(yi - q) ** 2 for yi, q in zip(y, Q_SA)])
    assert loss.item() == pytest.approx(float((w * d2).sum() / w.sum()), rel=1e-6)
    assert not math.isclose(loss.item(), float((w * d2).mean()), rel_tol=1e-3)
