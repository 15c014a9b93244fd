"""AlphaZero's pieces by hand: the loss, the 8 symmetries, the compact positions, resignation, Elo, perfect play."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from envs.board import Go, Gomoku
from modules import mcts
from modules.az_data import augment, dihedral, observation, position_buffer, positions, transform_pi
from modules.az_loss import AlphaZeroLoss
from modules.minimax import Minimax
from modules.players import elo_k, elo_update, play_match, random_player
from modules.self_play import Resignation, play_games


class Fixed(torch.nn.Module):
    """Returns given logits and values whatever the input."""

    def __init__(self, logits, values):
        super().__init__()
        self.logits, self.values = logits, values

    def forward(self, obs):
        return self.logits, self.values


def test_loss_is_cross_entropy_plus_squared_error():
    logits = torch.tensor([[2.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    v = torch.tensor([0.5, -0.2])
    pi = torch.tensor([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]])
    z = torch.tensor([1.0, -1.0])
    loss = AlphaZeroLoss(TensorDictModule(Fixed(logits, v), ["observation"], ["logits", "state_value"]))
    out = loss(TensorDict({"observation": torch.zeros(2, 1), "pi": pi, "z": z}, batch_size=[2]))
    p = np.exp(logits.numpy()) / np.exp(logits.numpy()).sum(-1, keepdims=True)
    ce = -(0.5 * np.log(p[0, 0]) + 0.5 * np.log(p[0, 1]) + np.log(p[1, 2])) / 2
    mse = ((1 - 0.5) ** 2 + (-1 + 0.2) ** 2) / 2
    assert out["loss_policy"].item() == pytest.approx(ce, rel=1e-5)
    assert out["loss_value"].item() == pytest.approx(mse, rel=1e-5)
    assert out["policy_top1"].item() == pytest.approx(0.5)  # argmaxes agree in row 0 (0, 0), not in row 1 (0, 2)
    assert loss.network is not None and isinstance(loss, torch.nn.Module)


def test_the_eight_symmetries_are_distinct_and_move_pi_with_the_stones():
    N = 4
    grid = torch.arange(N * N).reshape(N, N)
    images = {tuple(dihedral(grid, k).flatten().tolist()) for k in range(8)}
    assert len(images) == 8  # the dihedral group of the square
    for k in range(8):
        stones = torch.zeros(1, 8, N, N, dtype=torch.int8)
        stones[0, 0, 0, 1] = 1  # one own stone at (0, 1) on the current board
        pi = torch.zeros(1, N * N + 1)
        pi[0, 1], pi[0, -1] = 0.75, 0.25  # most mass on that point, the rest on pass
        s, p = dihedral(stones, k), transform_pi(pi, k, N)
        assert int(s[0, 0].flatten().argmax()) == int(p[0, : N * N].argmax())  # π moved with the board
        assert p[0, -1].item() == 0.25 and p.sum().item() == pytest.approx(1.0)  # pass stays, mass kept


def test_augment_draws_symmetries_and_builds_the_planes():
    rng = np.random.default_rng(0)
    game = Go(64, 5)
    for _ in range(12):
        game.step(game.random_actions(rng), where=~game.done)
    c = game.to_play
    stones = (game.history * c[:, None, None]).reshape(64, 8, 5, 5)
    pos = positions(stones, c == 1, np.full((64, 26), 1 / 26), np.zeros(64))
    assert np.array_equal(observation(pos["stones"], pos["black_to_play"]).numpy(), game.observation())
    assert pos["stones"].dtype == torch.int8 and pos["pi"].dtype == torch.float16  # compact storage
    buffer = position_buffer(100, 32)
    buffer.extend(pos)
    batch = augment(buffer.sample(), 5, torch.Generator().manual_seed(0))
    assert batch["observation"].shape == (32, 17, 5, 5) and batch["pi"].shape == (32, 26)
    assert len(set(batch["symmetry"].tolist())) > 4
    # the to-play plane and the number of stones do not change under a symmetry
    assert torch.equal(batch["observation"][:, 16].sum((1, 2)) > 0, batch["observation"][:, 16, 0, 0] > 0)


def white_despairs(states):
    """A value of −1 for white and +1 for black wherever they are to move: white always wants to resign."""
    legal = states.legal_mask().astype(np.float32)
    return legal / legal.sum(-1, keepdims=True), np.where(states.to_play == 1, 1.0, -1.0).astype(np.float32)


def test_resignation_bookkeeping():
    resign = Resignation(threshold=-0.5, after_moves=6, playout_fraction=0.5)
    out = play_games(Go(40, 5, max_moves=30), white_despairs, num_simulations=8, rng=np.random.default_rng(1),
                     resignation=resign)
    r = out.resigned
    assert r.any() and (~r).any()
    assert (out.winners[r] == 1).all()  # white resigned, black won
    assert (out.lengths[r] == 7).all()  # white's first turn at move 6 or later: after moves 0..6, 7 moves played
    assert out.played_out == int((~r).sum())  # the played-out games are the ones kept from resigning
    white_won = int(((out.winners == -1) & ~r).sum())
    assert out.false_positives == white_won  # white would have resigned in every one of them
    assert len(out.winner_min_values) == int(((out.winners != 0) & ~r).sum())
    # calibration: 5% of winners below the threshold
    cal = Resignation(threshold=-0.88)
    assert cal.calibrate([-0.9] * 10) == -0.88  # too few games: unchanged
    values = list(np.linspace(-1.0, 0.0, 101))
    assert cal.calibrate(values) == pytest.approx(-0.95)
    assert cal.calibrate([-1.0] * 100) == -0.99  # kept in [−0.99, −0.5]


def test_a_resigned_game_is_searched_no_more(monkeypatch):
    """Its tree stops at the resignation; searched on, it grew with every move (tree reuse keeps the chosen
    child's subtree) until a Go 9×9 run's tree overflowed."""
    searched = []  # per move: which games' roots the search would still expand
    real = mcts.search

    def search(tree, *args, **kwargs):
        searched.append(~tree.terminal[:, 0].copy())
        return real(tree, *args, **kwargs)

    monkeypatch.setattr("modules.self_play.mcts.search", search)
    out = play_games(Go(16, 5, max_moves=30), white_despairs, num_simulations=8, rng=np.random.default_rng(1),
                     resignation=Resignation(threshold=-0.5, after_moves=6, playout_fraction=0.5))
    r = np.flatnonzero(out.resigned)
    assert len(r) and len(searched) > 7
    for move, live in enumerate(searched):
        assert not live[r[out.lengths[r] < move]].any(), move  # after the search that resigned it: left alone


def test_positions_and_outcomes_of_self_play():
    out = play_games(Gomoku(16, 3, 3), mcts.uniform_evaluator, num_simulations=16, rng=np.random.default_rng(0))
    P = out.positions.shape[0]
    assert P == int(out.lengths.sum())  # one position per move played
    pi = out.positions["pi"].float()
    assert torch.allclose(pi.sum(-1), torch.ones(P), atol=1e-2)
    # z is the outcome for the player to move: the first position of each game is black's
    first = np.concatenate([[0], np.cumsum(out.lengths)[:-1]])
    assert np.array_equal(out.positions["z"].numpy()[first], out.winners.astype(np.float32))
    assert out.positions["black_to_play"][first].all()
    assert out.sgf[0].startswith("(;FF[4]GM[1]SZ[3]")


def test_elo():
    assert elo_update(0.0, 0.0, 1.0) == pytest.approx(16.0)  # K 32, expected ½
    assert elo_update(0.0, 0.0, 0.5) == pytest.approx(0.0)
    assert elo_update(400.0, 0.0, 1.0) == pytest.approx(400 + 32 * (1 - 10 / 11))
    assert (elo_k(2000), elo_k(2200), elo_k(2500)) == (32, 24, 16)


def test_minimax_solves_tic_tac_toe():
    solver = Minimax(Gomoku(1, 3, 3))
    game = Gomoku(1, 3, 3)
    assert solver.value(game)[0] == 0  # a draw with perfect play
    for a in (0, 3, 1):  # X a3, O a2, X b3: X threatens c3
        game.step([a])
    game.step([4])  # O takes the centre; X to move wins with c3 (top row)
    assert solver.value(game)[0] == 1 and solver.action_values(game)[2] == 1
    wins = play_match(Gomoku(40, 3, 3), solver.player(), random_player, np.random.default_rng(0))
    assert (wins >= 0).all() and (wins == 1).mean() > 0.8
    assert solver.reachable().num_games == 4520  # non-terminal positions of tic-tac-toe (5478 with the ends)


def test_every_line_of_perfect_play_finds_each_losing_move():
    """Perfect play against every line of itself loses nowhere; perfect play but for one position, reached on one
    line only (white's reply to a corner opening, where only the centre draws), loses exactly there; a player that
    takes the first empty point loses somewhere, a random player too."""
    solver = Minimax(Gomoku(1, 3, 3))
    rng, perfect = np.random.default_rng(0), solver.player()
    assert solver.every_line(perfect, rng)["losing_moves"] == 0
    corner = np.zeros(9, np.int8)
    corner[0] = 1

    def blunders_once(game, rng):
        actions = perfect(game, rng)
        actions[(game.board == corner).all(-1)] = 1  # an edge: black wins from there
        return actions

    assert solver.every_line(blunders_once, rng)["losing_moves"] == 1
    seen = solver.every_line(lambda game, rng: game.legal_mask().argmax(-1), rng)
    assert 0 < seen["losing_moves"] <= seen["positions"]
    assert solver.every_line(random_player, rng)["losing_moves"] > 0
