"""Go and Gomoku rules on hand-made positions, and the batched stepper against a one-game loop."""

import numpy as np
import pytest

from envs.board import BLACK, WHITE, Go, Gomoku, make_game
from tests.conftest import go_position


def put(g, colour, *vertices, game=0):
    """Plays each vertex for ``colour`` in a one-game batch, letting the other side pass in between."""
    for v in vertices:
        if g.to_play[game] != colour:
            g.step([g.pass_action])
        g.step([g.gtp_to_action(v)])


def legal(g, vertex):
    return bool(g.legal_mask()[0, g.gtp_to_action(vertex)])


def stone(g, vertex):
    return int(g.board[0, g.gtp_to_action(vertex)])


def test_single_and_multi_stone_captures():
    g = Go(1, 9)
    put(g, WHITE, "E5")
    put(g, BLACK, "D5", "F5", "E4", "E6")  # the last liberty taken: E5 is captured
    assert stone(g, "E5") == 0
    g = Go(1, 9)
    put(g, WHITE, "A1", "B1")
    put(g, BLACK, "A2", "B2", "C1")
    assert stone(g, "A1") == stone(g, "B1") == 0 and stone(g, "C1") == BLACK


def test_suicide_is_illegal_but_a_capturing_move_into_no_liberties_is_legal():
    g = Go(1, 9)
    put(g, BLACK, "A2", "B1")
    g.step([g.pass_action]) if g.to_play[0] == BLACK else None
    assert g.to_play[0] == WHITE and not legal(g, "A1")  # white at A1 would have no liberty
    with pytest.raises(ValueError, match="illegal move A1"):
        g.step([g.gtp_to_action("A1")])
    g = Go(1, 9)
    put(g, BLACK, "A2", "B1")
    put(g, WHITE, "A3", "B2", "C1")  # black A2/B1 now each have one liberty: A1 for white captures both
    assert g.to_play[0] == BLACK
    g.step([g.pass_action])
    assert legal(g, "A1")
    g.step([g.gtp_to_action("A1")])
    assert stone(g, "A2") == stone(g, "B1") == 0 and stone(g, "A1") == WHITE


def ko_position(rule):
    """Black takes a ko at D5 (capturing white E5... a lone stone); white's immediate retake at E5 is the ko."""
    g = Go(1, 9, ko=rule)
    put(g, BLACK, "D4", "C5", "D6")
    put(g, WHITE, "E4", "F5", "E6", "D5")
    put(g, BLACK, "E5")  # captures D5: a single stone, and E5 has one liberty (D5)
    assert stone(g, "D5") == 0 and g.to_play[0] == WHITE
    return g


@pytest.mark.parametrize("rule", ["simple", "positional"])
def test_simple_ko_forbids_the_immediate_retake_then_allows_it_after_a_move_elsewhere(rule):
    g = ko_position(rule)
    assert not legal(g, "D5")
    put(g, WHITE, "J9")
    put(g, BLACK, "J1")
    assert legal(g, "D5")  # the board differs now (J9, J1), so even superko allows it
    g.step([g.gtp_to_action("D5")])
    assert stone(g, "E5") == 0


def test_positional_superko_forbids_a_repeat_the_simple_rule_allows():
    for rule, allowed in (("simple", True), ("positional", False)):
        g = ko_position(rule)
        g.ko[:] = -1  # forget the simple-ko point: only the position history can now forbid the retake
        assert legal(g, "D5") == allowed, rule


def test_two_passes_end_the_game_and_area_scoring_counts_stones_and_surrounded_empty_points():
    g = Go(1, 5, komi=0.5)
    put(g, BLACK, "B1", "B2", "B3", "B4", "B5")  # a wall on column B: A is black's
    put(g, WHITE, "D1", "D2", "D3", "D4", "D5")  # and column D white's; column C touches both: neutral
    if g.to_play[0] == WHITE:
        g.step([g.pass_action])
    g.step([g.pass_action])
    assert not g.done[0]
    g.step([g.pass_action])
    assert g.done[0]
    # black: 5 stones + column A (5); white: 5 stones + column E (5); C is neutral; komi 0.5 to white
    assert g.score()[0] == pytest.approx(-0.5) and g.winner[0] == WHITE
    assert "RE[W+0.5]" in g.sgf(0) and g.sgf(0).count(";B[") + g.sgf(0).count(";W[") == g.move_count[0]


def eyes(g):
    return {g.action_to_gtp(int(a)) for a in np.flatnonzero(g.own_eyes()[0])}


def test_own_eyes_are_surrounded_points_with_at_most_one_opponent_diagonal_none_on_the_edge():
    wall = ("B1", "A2", "C2", "B3", "D2", "D1")
    assert eyes(go_position(5, wall)) == {"A1", "B2", "C1"}  # a corner, an interior point, an edge point
    assert eyes(go_position(5, wall, to_play=WHITE)) == set()  # black's eyes are not white's
    ring = ("B2", "A3", "C3", "B4")  # around B3
    assert "B3" in eyes(go_position(5, ring, ["A4"]))  # one opponent diagonal: still an eye
    assert "B3" not in eyes(go_position(5, ring, ["A4", "C4"]))  # two: a false eye
    assert "A1" not in eyes(go_position(5, ["A2", "B1"], ["B2"]))  # on the edge a single one spoils it


def test_settling_moves_fill_no_own_eye_and_pass_only_when_forced_or_winning():
    wall = ("B1", "A2", "C2", "B3", "D2", "D1")
    g = go_position(5, wall, ["E5"], komi=0.5)
    moves = g.settling_moves(g.legal_mask())[0]
    assert not moves[[g.gtp_to_action(v) for v in ("A1", "B2", "C1")]].any()  # black's own eyes
    assert moves[g.gtp_to_action("E1")] and not moves[g.pass_action]  # moves are left: no pass
    g = go_position(5, wall, ["E5"], komi=0.5, passes=1)  # white has just passed; black leads on the count
    assert g.score()[0] > 0 and g.settling_moves(g.legal_mask())[0, g.pass_action]  # the pass that wins
    g = go_position(5, wall, ["E5"], komi=20.5, passes=1)  # the same, behind: black plays on
    assert g.score()[0] < 0 and not g.settling_moves(g.legal_mask())[0, g.pass_action]
    g = go_position(3, ["A2", "B2", "C2", "B1", "B3"], komi=20.5)  # nothing is left but eye fills: a forced pass
    moves = g.settling_moves(g.legal_mask())[0]
    assert moves[g.pass_action] and not moves[:-1].any()


def test_seki_like_shared_liberties_are_neutral():
    g = Go(1, 5, komi=0.0)
    # black and white chains sharing the two empty points C3 and C4 neither side can fill
    put(g, BLACK, "A3", "B3", "B4", "A4", "C5", "B5")
    put(g, WHITE, "C2", "D3", "D4", "D5", "B2", "A2")
    assert (g.board[0] != 0).sum() == 12  # nothing was captured
    stones = (g.board[0] == BLACK).sum() - (g.board[0] == WHITE).sum()
    assert g.score()[0] == stones + _territory(g)
    # the empty points both chains touch count for neither side
    assert _territory(g) == 1 - (25 - 12 - 1 - 2)  # A5 black's; C3, C4 neutral; the rest white's


def _territory(g):
    """Reference Tromp-Taylor territory difference by flood fill, one empty region at a time."""
    N, board = g.size, g.board[0].reshape(g.size, g.size)
    seen, diff = set(), 0
    for r in range(N):
        for c in range(N):
            if board[r, c] or (r, c) in seen:
                continue
            region, border, todo = set(), set(), [(r, c)]
            while todo:
                p = todo.pop()
                if p in region:
                    continue
                region.add(p)
                for q in ((p[0] + 1, p[1]), (p[0] - 1, p[1]), (p[0], p[1] + 1), (p[0], p[1] - 1)):
                    if 0 <= q[0] < N and 0 <= q[1] < N:
                        if board[q] == 0:
                            todo.append(q)
                        else:
                            border.add(int(board[q]))
            seen |= region
            if border == {BLACK}:
                diff += len(region)
            elif border == {WHITE}:
                diff -= len(region)
    return diff - g.komi


def test_area_score_matches_a_flood_fill_on_random_positions():
    rng = np.random.default_rng(0)
    g = Go(16, 7)
    for _ in range(60):
        legal_ = g.legal_mask()
        legal_[:, -1] = False
        a = np.where(legal_, rng.random(legal_.shape), -1).argmax(-1)
        g.step(a, where=legal_.any(-1), check=False)
    scores = g.score()
    for i in range(16):
        assert scores[i] == pytest.approx(_territory(g.take([i])) + (g.board[i] == 1).sum() - (g.board[i] == -1).sum())


@pytest.mark.parametrize("line", [["C3", "D3", "E3", "F3", "G3"], ["C3", "C4", "C5", "C6", "C7"],
                                  ["C3", "D4", "E5", "F6", "G7"], ["G3", "F4", "E5", "D6", "C7"]])
def test_gomoku_five_in_a_row_wins_in_each_direction(line):
    g = Gomoku(1, 9, 5)
    others = ["A9", "B9", "C9", "D9"]  # white's moves, far away
    for i, v in enumerate(line):
        g.step([g.gtp_to_action(v)])
        if i < 4:
            assert not g.done[0]
            g.step([g.gtp_to_action(others[i])])
    assert g.done[0] and g.winner[0] == BLACK


def test_gomoku_overline_wins_and_a_full_board_is_a_draw():
    g = Gomoku(1, 9, 5)
    for b, w in zip(["A1", "B1", "C1", "E1", "F1"], ["A9", "B9", "C9", "D9", None]):
        g.step([g.gtp_to_action(b)])
        if w:
            g.step([g.gtp_to_action(w)])
    assert not g.done[0]
    g.step([g.gtp_to_action("J9")])
    g.step([g.gtp_to_action("D1")])  # A1-F1: six in a row, an overline, wins in freestyle
    assert g.done[0] and g.winner[0] == BLACK
    t = Gomoku(1, 3, 3)  # tic-tac-toe: X O X / X O O / O X X is a draw
    for a in [0, 1, 2, 4, 3, 5, 7, 6, 8]:
        t.step([a])
    assert t.done[0] and t.winner[0] == 0 and not t.legal_mask().any()


@pytest.mark.parametrize("game,size", [("go", 7), ("gomoku", 9)])
def test_batched_stepper_equals_a_one_game_loop(game, size):
    rng = np.random.default_rng(1)
    B = 12
    batch = make_game(game, B, size)
    singles = [make_game(game, 1, size) for _ in range(B)]
    for _ in range(2 * size * size + 5):
        if batch.done.all():
            break
        full = batch.legal_mask()
        mask = full.copy()
        if game == "go":
            mask[:, -1] &= rng.random(B) < 0.05
        live = ~batch.done & mask.any(-1)
        a = np.where(mask, rng.random(mask.shape), -1).argmax(-1)
        r = batch.step(a, where=live)
        for i in np.flatnonzero(live):
            assert np.array_equal(singles[i].legal_mask()[0], full[i])
            ri = singles[i].step([a[i]])
            assert ri[0] == r[i]
    for i in range(B):
        for name in batch.FIELDS:
            assert np.array_equal(getattr(batch, name)[i], getattr(singles[i], name)[0]), name
    assert batch.done.any()


def test_observation_planes_are_from_the_player_to_move():
    g = Go(1, 9)
    put(g, BLACK, "E5")
    obs = g.observation()
    assert obs.shape == (1, 17, 9, 9)
    e5 = np.unravel_index(g.gtp_to_action("E5"), (9, 9))
    assert obs[0, 1][e5] == 1 and obs[0, 0].sum() == 0  # white to move: E5 is the opponent's
    assert obs[0, 16].sum() == 0  # the to-play plane is 1 only for black
    assert obs[0, 3][e5] == 0  # one move ago (before E5) the board was empty


def test_bad_arguments_name_the_option():
    with pytest.raises(ValueError, match="ko must be one of positional, simple"):
        Go(1, 9, ko="super")
    with pytest.raises(ValueError, match="win_length"):
        Gomoku(1, 5, 6)
    with pytest.raises(ValueError, match="unknown game"):
        make_game("chess")
    with pytest.raises(ValueError, match="invalid vertex"):
        Go(1, 9).gtp_to_action("Z3")


@pytest.mark.parametrize("game,rules", [("gomoku", dict(size=3, win_length=3)), ("go", dict(size=5))])
def test_torchrl_view_passes_check_env_specs_and_plays_legal_moves(game, rules):
    from torchrl.envs.utils import check_env_specs

    from envs.board.torchrl_env import BoardEnv

    env = BoardEnv(game, 4, **rules)
    env.set_seed(0)
    check_env_specs(env)
    td = env.reset()
    for _ in range(8):
        td = env.rand_action(td)
        mask = td["action_mask"]
        assert mask.gather(-1, td["action"].unsqueeze(-1)).all() or td["done"].any()
        td = env.step(td)["next"]
    assert td["observation"].shape == (4, 17, rules["size"], rules["size"])


def test_go_group_labels_kept_by_each_move_equal_labels_computed_from_scratch():
    rng = np.random.default_rng(3)
    g = Go(32, 7)
    for _ in range(90):
        mask = g.legal_mask()
        mask[:, -1] &= ~mask[:, :-1].any(-1)
        live = ~g.done & mask.any(-1)
        g.step(np.where(mask, rng.random(mask.shape), -1).argmax(-1), where=live, check=False)
        assert np.array_equal(g.label, g.label_groups(g.board))
    assert g.captured.sum() > 10  # the random games did capture
