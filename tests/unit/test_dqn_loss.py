"""LeanDQNLoss against TorchRL's DQNLoss on the same batches: bit-equal losses, gradients and priorities, for DQN
and Double DQN, with and without θ⁻, L2 and Huber, prioritized weights; target updates and checkpoints reach it."""

import copy

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Categorical, OneHot
from torchrl.modules import MLP, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate
from torchrl.objectives.utils import ValueEstimators

from modules.dqn_loss import LeanDQNLoss
from modules.policies import q_value_actor

B, OBS, ACTIONS = 64, 4, 3


def actor(one_hot: bool = True) -> QValueActor:
    """A QValueActor with its Q form, as the recipes build it (modules/policies.q_value_actor)."""
    torch.manual_seed(0)
    spec = OneHot(ACTIONS) if one_hot else Categorical(ACTIONS)
    return q_value_actor(MLP(in_features=OBS, out_features=ACTIONS, num_cells=[32, 32]), spec)


def batch(seed: int, one_hot: bool = True, weights: bool = False, terminated_key: str = "terminated") -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    a = torch.randint(ACTIONS, (B,), generator=g)
    terminated = torch.rand(B, 1, generator=g) < 0.2
    td = TensorDict({
        "observation": torch.randn(B, OBS, generator=g),
        "action": torch.nn.functional.one_hot(a, ACTIONS) if one_hot else a,
        "next": {"observation": torch.randn(B, OBS, generator=g), "reward": torch.randn(B, 1, generator=g),
                 "done": terminated | (torch.rand(B, 1, generator=g) < 0.1), terminated_key: terminated},
    }, batch_size=[B])
    if weights:
        td["priority_weight"] = torch.rand(B, generator=g)
    return td


def pair(one_hot: bool = True, **kwargs):
    """DQNLoss and LeanDQNLoss on two copies of one network, θ⁻ moved away from θ the same way in both."""
    net = actor(one_hot)
    ours, theirs = LeanDQNLoss(copy.deepcopy(net), **kwargs), DQNLoss(copy.deepcopy(net), **kwargs)
    for loss in (ours, theirs):
        loss.make_value_estimator(gamma=0.97)
    assert ours.fast_path_why_not() is None  # (so that ours computes on tensors: else both would be DQNLoss)
    if kwargs.get("delay_value", True):
        g = torch.Generator().manual_seed(1)
        with torch.no_grad():
            for t in theirs.target_value_network_params.values(True, True):
                t.add_(0.1 * torch.randn(t.shape, generator=g))
            ours.target_value_network_params.update_(theirs.target_value_network_params)
    return ours, theirs


def step(loss, td):
    loss.zero_grad()
    out = loss(td)["loss"]
    out.backward()
    return out.detach(), [p.grad.clone() for p in loss.parameters()], td["td_error"].clone()


def assert_same(ours, theirs):
    (lo, go, po), (lt, gt, pt) = ours, theirs
    assert torch.equal(lo, lt) and torch.equal(po, pt)
    assert len(go) == len(gt) and all(torch.equal(a, b) for a, b in zip(go, gt))


@pytest.mark.parametrize("double_dqn,delay_value", [(False, True), (True, True), (False, False)])  # Double needs θ⁻
@pytest.mark.parametrize("loss_function", ["l2", "smooth_l1"])
def test_lean_dqn_loss_equals_dqnloss_bit_for_bit(double_dqn, delay_value, loss_function):
    ours, theirs = pair(delay_value=delay_value, double_dqn=double_dqn, loss_function=loss_function)
    for seed in range(3):
        assert_same(step(ours, batch(seed)), step(theirs, batch(seed)))


@pytest.mark.parametrize("one_hot,weights", [(False, False), (True, True)])
def test_categorical_actions_and_prioritized_weights_match(one_hot, weights):
    ours, theirs = pair(one_hot=one_hot, delay_value=True)
    assert_same(step(ours, batch(5, one_hot, weights)), step(theirs, batch(5, one_hot, weights)))


@pytest.mark.parametrize("case", ["steps_to_next_obs", "no terminated key", "sum reduction", "tied Q-values"])
def test_the_rest_of_dqnlosss_inputs_give_the_same_results(case):
    kwargs = dict(reduction="sum") if case == "sum reduction" else {}
    ours, theirs = pair(delay_value=True, double_dqn=case == "tied Q-values", **kwargs)
    td = batch(9)
    if case == "steps_to_next_obs":  # n-step transitions: γ^n
        td["steps_to_next_obs"] = torch.randint(1, 4, (B, 1))
    if case == "no terminated key":  # DQNLoss falls back to done
        del td["next", "terminated"]
    if case == "tied Q-values":  # a network that starts at 0 everywhere (linear_q's): every action ties
        with torch.no_grad():
            for loss in (ours, theirs):
                for p in list(loss.value_network_params.values(True, True))[-2:]:
                    p.zero_()
                for t in list(loss.target_value_network_params.values(True, True))[-2:]:
                    t.zero_()
    assert_same(step(ours, td.clone()), step(theirs, td.clone()))


def test_a_renamed_terminated_key_is_read_as_dqnloss_reads_it():  # Atari sets terminated="life_lost"
    ours, theirs = pair(delay_value=True)
    for loss in (ours, theirs):
        loss.set_keys(terminated="life_lost")
    td = batch(7, terminated_key="life_lost")
    assert torch.equal(step(ours, td.clone())[0], step(theirs, td.clone())[0])


@pytest.mark.parametrize("updater", [HardUpdate, SoftUpdate])
def test_target_updates_and_checkpoints_reach_the_lean_target(updater):
    ours, theirs = pair(delay_value=True)
    kw = dict(value_network_update_interval=1) if updater is HardUpdate else dict(eps=0.9)
    up_ours, up_theirs = updater(ours, **kw), updater(theirs, **kw)
    opt_ours = torch.optim.SGD(ours.parameters(), lr=0.1)
    opt_theirs = torch.optim.SGD(theirs.parameters(), lr=0.1)
    for seed in range(4):  # θ moves, θ⁻ follows through the updater: both losses keep agreeing
        for loss, opt, up in ((ours, opt_ours, up_ours), (theirs, opt_theirs, up_theirs)):
            step(loss, batch(seed))
            opt.step()
            up.step()
        assert torch.equal(step(ours, batch(10 + seed))[0], step(theirs, batch(10 + seed))[0])
    assert list(ours.state_dict()) == list(theirs.state_dict())  # the same checkpoint layout as DQNLoss
    fresh = LeanDQNLoss(actor(), delay_value=True)
    fresh.make_value_estimator(gamma=0.97)
    fresh.load_state_dict(theirs.state_dict())  # a checkpoint loads into θ and θ⁻ alike
    assert torch.equal(step(fresh, batch(20))[0], step(theirs, batch(20))[0])
    ours.load_state_dict(theirs.state_dict())  # also into a loss whose θ⁻ copy is already linked
    assert torch.equal(step(ours, batch(21))[0], step(theirs, batch(21))[0])


def test_a_pickled_or_copied_loss_links_its_own_target():
    import pickle

    ours, theirs = pair(delay_value=True)
    step(ours, batch(0))  # linked
    for clone in (pickle.loads(pickle.dumps(ours)), copy.deepcopy(ours)):
        assert_same(step(clone, batch(1)), step(theirs, batch(1)))
        with torch.no_grad():  # θ⁻ moved in place (as HardUpdate does) reaches the clone's copy, not ours
            for t in clone.target_value_network_params.values(True, True):
                t.mul_(0.5)
        assert not torch.equal(step(clone, batch(1))[0], step(theirs, batch(1))[0])
        assert torch.equal(step(ours, batch(1))[0], step(theirs, batch(1))[0])


def test_a_network_with_buffers_moved_with_the_loss():
    class Scaled(torch.nn.Module):  # like linear_q's tile coder: fixed tensors as buffers
        def __init__(self):
            super().__init__()
            self.register_buffer("scale", torch.linspace(0.5, 2.0, OBS))
            self.net = MLP(in_features=OBS, out_features=ACTIONS, num_cells=[16])

        def forward(self, x):
            return self.net(x * self.scale)

    torch.manual_seed(0)
    net = q_value_actor(Scaled(), OneHot(ACTIONS))
    ours, theirs = LeanDQNLoss(copy.deepcopy(net)).double(), DQNLoss(copy.deepcopy(net)).double()
    for loss in (ours, theirs):
        loss.make_value_estimator(gamma=0.97)
    assert ours.fast_path_why_not() is None  # (so that ours computes on tensors: else both would be DQNLoss)
    td = batch(4).apply(lambda t: t.double() if t.is_floating_point() else t)
    assert_same(step(ours, td.clone()), step(theirs, td.clone()))


def test_moving_the_loss_relinks_the_target():
    ours, theirs = pair(delay_value=True)
    step(ours, batch(2))  # linked before the move
    ours, theirs = ours.double(), theirs.double()
    td = batch(3).apply(lambda t: t.double() if t.is_floating_point() else t)
    assert_same(step(ours, td.clone()), step(theirs, td.clone()))


def test_other_value_networks_take_dqnlosss_own_path():
    """A value network without a Q form (a user's own) gets DQNLoss's forward: the same results, no error."""
    net = actor()
    plain = QValueActor(copy.deepcopy(net.module[0].module), in_keys=["observation"], spec=OneHot(ACTIONS))
    ours, theirs = LeanDQNLoss(plain, delay_value=True), DQNLoss(copy.deepcopy(plain), delay_value=True)
    for loss in (ours, theirs):
        loss.make_value_estimator(gamma=0.97)
    assert "declares no tensor form" in ours.fast_path_why_not()
    assert_same(step(ours, batch(4)), step(theirs, batch(4)))
    ours, _ = pair()
    ours.make_value_estimator(ValueEstimators.TDLambda, gamma=0.97, lmbda=0.9)
    assert "TD(0)" in ours.fast_path_why_not()
