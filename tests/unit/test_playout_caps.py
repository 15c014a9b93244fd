"""Playout cap randomisation (KataGo): which moves get the full search, what is stored for them, what trains."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from envs.board import Gomoku
from modules import mcts
from modules.az_data import augment, position_buffer
from modules.az_loss import AlphaZeroLoss
from modules.self_play import play_games
from tests.unit.test_alphazero_parts import Fixed


def recorded_searches(monkeypatch, module):
    """Patches ``module``'s search to record, per call, each searched game and its budget (in call order)."""
    calls = []
    real = getattr(mcts, module)

    def spy(tree, evaluate, num_simulations, *args, **kwargs):
        budget = np.broadcast_to(np.asarray(num_simulations), (tree.num_games,))
        live = np.flatnonzero(~tree.terminal[:, 0])
        calls.append((live, budget[live].copy(), kwargs.get("noise_games")))
        return real(tree, evaluate, num_simulations, *args, **kwargs)

    monkeypatch.setattr(f"modules.self_play.mcts.{module}", spy)
    return calls


@pytest.mark.parametrize("search", ["puct", "gumbel"])
def test_only_full_search_moves_are_policy_targets_and_every_move_trains_the_value(monkeypatch, search):
    calls = recorded_searches(monkeypatch, "search")  # Gumbel's search runs on mcts.search too
    out = play_games(Gomoku(12, 4, 3), mcts.uniform_evaluator, num_simulations=16, rng=np.random.default_rng(0),
                     search=search, full_search_prob=0.3, fast_simulations=3)
    pos = out.positions
    assert pos.shape[0] == int(out.lengths.sum())  # every move is stored (its z trains the value) …
    budgets = [(g, n) for live, n, _ in calls if n.max() > 0 for g, n in zip(live, n)]
    games = np.array([g for g, _ in budgets])
    order = np.argsort(games, kind="stable")  # positions are stored game by game, in move order
    sims = np.array([n for _, n in budgets])[order]
    weight = pos["policy_weight"].numpy()
    assert set(np.unique(sims)) == {3, 16} and len(sims) == pos.shape[0]
    assert ((weight == 1) == (sims == 16)).all()  # … a policy target exactly where the search was full
    assert 0.15 < weight.mean() < 0.45  # about the probability asked
    if search == "puct":  # root noise on full searches only (KataGo's fast searches are plain)
        noisy = [(n == 16) == mask[live] for live, n, mask in calls if mask is not None]
        assert noisy and all(x.all() for x in noisy)
    z = pos["z"].numpy()
    start = np.concatenate([[0], np.cumsum(out.lengths)[:-1]])
    assert (z[start] == out.winners).all()  # the outcome for the player to move, fast positions included


def test_the_policy_loss_leaves_fast_search_positions_out():
    logits = torch.tensor([[2.0, 0.0, -1.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    v = torch.tensor([0.5, -0.2, 0.0])
    pi = torch.tensor([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    z = torch.tensor([1.0, -1.0, 1.0])
    loss = AlphaZeroLoss(TensorDictModule(Fixed(logits, v), ["observation"], ["logits", "state_value"]))
    batch = TensorDict({"observation": torch.zeros(3, 1), "pi": pi, "z": z,
                        "policy_weight": torch.tensor([1.0, 0.0, 1.0])}, batch_size=[3])
    out = loss(batch)
    log_p = torch.log_softmax(logits, -1)
    ce = -((pi[0] * log_p[0]).sum() + (pi[2] * log_p[2]).sum()) / 2  # rows 0 and 2 only
    assert out["loss_policy"].item() == pytest.approx(ce.item(), rel=1e-6)
    assert out["loss_value"].item() == pytest.approx(((z - v) ** 2).mean().item(), rel=1e-6)  # all three rows
    batch["policy_weight"] = torch.zeros(3)  # a batch of fast moves only: no policy gradient, no NaN
    assert loss(batch)["loss_policy"].item() == 0.0


def test_the_weight_goes_through_the_replay_and_the_symmetries():
    out = play_games(Gomoku(6, 4, 3), mcts.uniform_evaluator, num_simulations=8, rng=np.random.default_rng(1),
                     full_search_prob=0.5, fast_simulations=2)
    buffer = position_buffer(1000, 16)
    buffer.extend(out.positions)
    batch = augment(buffer.sample(), 4)
    assert batch["policy_weight"].shape == (16,) and set(batch["policy_weight"].tolist()) <= {0.0, 1.0}
    plain = play_games(Gomoku(2, 4, 3), mcts.uniform_evaluator, num_simulations=8, rng=np.random.default_rng(1))
    assert "policy_weight" not in plain.positions.keys()  # without caps the stored positions are as before
