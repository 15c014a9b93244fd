"""Chapter 14 part 1 from the command line: plain MCTS, the GTP engine, and the referee against GNU Go."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.conftest import PYTHON, ROOT

GNUGO = shutil.which("gnugo") or ("/usr/games/gnugo" if Path("/usr/games/gnugo").exists() else None)
needs_gnugo = pytest.mark.skipif(GNUGO is None, reason="GNU Go is not installed: scripts/setup.sh installs it "
                                 "as root with apt-get install -y gnugo (Debian package gnugo)")


def run(args, input=None, timeout=300):
    return subprocess.run([PYTHON, "-m", *args], cwd=ROOT, input=input, capture_output=True, text=True,
                          timeout=timeout)


SCRIPT = """protocol_version
1 name
2 known_command genmove
known_command fly
list_commands
boardsize 7
clear_board
komi 6.5
play b D4
play w D4
play w Z9
play purple C3
this is not gtp
\x01\x02 garbage bytes
genmove w
showboard
undo
undo
undo
final_score
play b pass
quit
"""


def responses(stdout):
    return [block for block in stdout.split("\n\n") if block]


def test_gtp_engine_answers_a_scripted_exchange_and_survives_garbage():
    proc = run(["recipes.alphazero_gtp", "--num-simulations", "16"], input=SCRIPT)
    assert proc.returncode == 0, proc.stderr
    r = responses(proc.stdout)
    assert r[0] == "= 2" and r[1] == "=1 art-of-rl-alphazero" and r[2] == "=2 true" and r[3] == "= false"
    assert r[4].startswith("= protocol_version\n") and "genmove" in r[4] and "final_score" in r[4]
    assert r[5:8] == ["=", "=", "="]  # boardsize, clear_board, komi
    assert r[8] == "=" and r[9] == "? illegal move" and r[10].startswith("? invalid vertex")
    assert r[11] == "? syntax error" and r[12] == "? unknown command" and r[13] == "? unknown command"
    move = r[14][2:]
    assert r[14].startswith("= ") and move != "D4"
    assert "X" in r[15] and "O" in r[15] and "A B C D E F G" in r[15]  # the showboard shows both stones
    assert r[16:18] == ["=", "="] and r[18] == "? cannot undo"
    assert r[19] == "= W+6.5"  # the empty board: komi only
    assert r[20] == "=" and r[21] == "="  # play pass, quit
    assert len(r) == 22  # nothing but GTP on stdout


def test_gtp_engine_with_settle_passes_rather_than_fill_its_own_eyes():
    # 3×3: black owns the board but its four corner eyes; the only legal moves fill them
    script = "boardsize 3\nclear_board\n" + "".join(f"play b {v}\n" for v in ("A2", "B2", "C2", "B1", "B3"))
    script += "genmove b\nquit\n"
    settled = responses(run(["recipes.alphazero_gtp", "--num-simulations", "16", "--settle", "on"],
                            input=script).stdout)
    plain = responses(run(["recipes.alphazero_gtp", "--num-simulations", "16"], input=script).stdout)
    assert settled[-2] == "= pass"
    assert plain[-2] in {"= A1", "= C1", "= A3", "= C3"}  # without the rule: an eye filled


def test_gtp_engine_with_a_checkpoint_and_a_corrupt_one(tmp_path):
    from modules.az_network import AlphaZeroNet

    net = AlphaZeroNet(9, 82, num_blocks=1, filters=8, fc=8)
    torch.save({"network": net.state_dict()}, tmp_path / "net.pt")
    proc = run(["recipes.alphazero_gtp", "--checkpoint", str(tmp_path / "net.pt"), "--num-simulations", "8"],
               input="genmove b\nquit\n")
    assert proc.returncode == 0 and responses(proc.stdout)[0].startswith("= "), proc.stderr
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    proc = run(["recipes.alphazero_gtp", "--checkpoint", str(tmp_path / "bad.pt")], input="quit\n")
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().splitlines()[-1].startswith("error: --checkpoint")
    assert "Traceback" not in proc.stderr


def test_the_book_layout_loads_with_its_sizes_read_from_the_state_dict():
    from modules.az_network import AlphaZeroNet

    book = AlphaZeroNet(13, 169, num_blocks=10, filters=40, fc=80, padding=3)
    state = book.state_dict()
    assert len(state) == 144 and state["policy_head.4.weight"].shape == (169, 578)
    net = AlphaZeroNet.from_state_dict(state, 13)
    assert net.sizes == dict(board_size=13, num_actions=169, num_blocks=10, filters=40, fc=80, padding=3, planes=17)
    x = torch.randn(2, 17, 13, 13)
    book.eval(), net.eval()
    assert torch.equal(book(x)[0], net(x)[0])


@pytest.mark.slow
def test_the_compiled_evaluator_gives_the_eager_priors_and_values_for_any_leaf_count():
    """network_evaluator(compile=True): the same prior and v as eager (to float rounding), for 1, 5 and 16 leaves
    (one graph: a single leaf is padded to two), and after new weights are loaded into the network."""
    from envs.board import Go
    from modules.az_network import AlphaZeroNet, network_evaluator
    from modules.players import random_player

    torch.manual_seed(0)
    net = AlphaZeroNet(9, 82, num_blocks=1, filters=8, fc=8)
    eager, compiled = network_evaluator(net), network_evaluator(net, compile=True)
    rng = np.random.default_rng(0)
    for n in (16, 1, 5):
        g = Go(n, 9)
        for _ in range(6):
            g.step(random_player(g, rng), check=False)
        for a, b in zip(eager(g), compiled(g)):
            assert a.shape == b.shape and np.allclose(a, b, atol=1e-5)
    with torch.no_grad():
        net.value_head[4].weight.mul_(-1)  # new weights in the same network: seen without a recompile
    assert np.allclose(eager(g)[1], compiled(g)[1], atol=1e-5)


@needs_gnugo
def test_a_full_game_against_gnu_go_finishes_with_no_illegal_move(tmp_path):
    proc = run(["recipes.gtp_referee", "--black", "python -m recipes.alphazero_gtp --num-simulations 16",
                "--white", "gnugo --mode gtp --chinese-rules --capture-all-dead --level 1 --positional-superko",
                "--out-dir", str(tmp_path)])
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    game = summary["games"][0]
    assert game["reason"] in ("two passes", "GNU Go resigned", "move limit 243"), game
    assert game["result"][-1] not in "FV" and "Void" not in game["result"], game  # no forfeit, no disagreement
    assert game["result"][0] in "BW" and game["moves"] > 20
    if game["reason"] == "two passes":  # GNU Go's own count (dead stones judged) names the same winner
        assert set(game["engine_scores"]) == {"GNU Go", "art-of-rl-alphazero"} and game["disputed_by"] == [], game
    sgf = (tmp_path / "game_001.sgf").read_text()
    assert sgf.startswith("(;FF[4]GM[1]SZ[9]") and "PW[GNU Go]" in sgf and f"RE[{game['result']}]" in sgf
    assert sgf.count(";B[") + sgf.count(";W[") == game["moves"]


def test_referee_names_a_missing_engine():
    proc = run(["recipes.gtp_referee", "--white", "no-such-engine --gtp"])
    assert proc.returncode == 2 and "error: --white" in proc.stderr and "Traceback" not in proc.stderr


def test_mcts_recipe_plays_tic_tac_toe_and_writes_its_win_rate(tmp_path):
    proc = run(["recipes.mcts", "--board-size", "3", "--win-length", "3", "--games", "6", "--num-simulations", "200",
                "--logger", "none", "--run-dir", str(tmp_path)])
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["win_rate"] + s["draw_rate"] + s["loss_rate"] == pytest.approx(1)
    assert s["as_black"]["games"] == 3 and s["as_white"]["games"] == 3
    assert "win rate" in proc.stdout


@pytest.mark.parametrize("args,flag", [(["--win-length", "7"], "--win-length"), (["--games", "0"], "--games"),
                                       (["--env", "chess"], "--env")])
def test_mcts_recipe_rejects_bad_options(args, flag):
    proc = run(["recipes.mcts", "--board-size", "5", *args])
    assert proc.returncode == 2 and flag in proc.stderr and "Traceback" not in proc.stderr


def test_gomoku_playout_in_one_shot_has_the_law_of_move_by_move_play():
    from envs.board import Gomoku

    rng = np.random.default_rng(0)
    g = Gomoku(1, 5, 4)
    for a in (12, 0, 13):
        g.step([a])
    batch = g.take(np.zeros(20000, int))
    one_shot = batch.random_outcome(rng)
    stepped = batch.take(np.arange(20000))
    while not stepped.done.all():
        legal = stepped.legal_mask()
        stepped.step(np.where(legal, rng.random(legal.shape), -1).argmax(-1), where=~stepped.done, check=False)
    for w in (1, 0, -1):  # 3 standard errors of a difference of two proportions near 0.7 is ≈ 0.014
        assert abs((one_shot == w).mean() - (stepped.winner == w).mean()) < 0.015
