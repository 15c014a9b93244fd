"""Chapter 14, AlphaZero: self-play on a local Ray instance, the learner, the evaluator (Elo, random, perfect play),
exact resume, an actor killed mid-run, the book's checkpoint layout, Go end to end into the GTP engine, and the
command line's errors."""

import io
import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest
import torch

pytest.importorskip("ray")

from envs.errors import ConfigError  # noqa: E402
from modules.az_network import AlphaZeroNet, network_evaluator, read_network  # noqa: E402
from modules.gtp import gnugo_path  # noqa: E402
from recipes import alphazero, alphazero_gtp  # noqa: E402
from recipes.common import ray_self_play  # noqa: E402
from recipes.common.config import saved_options  # noqa: E402
from tests.conftest import PYTHON, ROOT, kill_actor_mid_run, run_main  # noqa: E402

# tic-tac-toe, tiny: a few rounds of 8 games per actor
SMOKE = dict(env="gomoku", board_size=3, win_length=3, num_actors=2, games_per_actor=8, num_simulations=8,
             num_blocks=1, filters=8, fc=8, batch_size=32, min_games=8, total_frames=400, eval_every=200,
             checkpoint_every=100, eval_games=2, eval_simulations=8, logger="none", quiet=True)


class Crash(RuntimeError):
    pass


def test_a_tic_tac_toe_run_writes_what_every_recipe_writes(local_ray, tmp_path):
    s = alphazero.train(alphazero.Config(**SMOKE, run_dir=str(tmp_path / "run")))
    run = tmp_path / "run"
    for name in ("config.json", "summary.json", "checkpoint.pt", "best.pt", "learning_curve.png", "win_rates.png"):
        assert (run / name).is_file(), name
    assert list((run / "sgf").glob("selfplay_*.sgf"))
    assert s["frames"] >= 400 and s["games"] >= 16 and s["learner_steps"] > 0 and len(s["eval_history"]) == 2
    assert set(s["vs_minimax"]) == {"wins", "draws", "losses"} and sum(s["vs_minimax"].values()) == 36
    assert 0.0 <= s["value_sign_agreement"] <= 1.0
    assert {"final_eval_elo", "final_eval_win_rate_vs_random", "final_eval_score_vs_previous"} <= set(s)
    assert len(s["actors"]) == 2 and s["actor_restarts"] == 0 and all(a["positions"] > 0 for a in s["actors"])
    assert json.loads((run / "summary.json").read_text())["games"] == s["games"]
    # the run directory is what benchmarks/alphazero_vs_initial.py reads: final network against θ₀ and random
    row = alphazero.vs_initial(str(run), games=4, simulations=8)
    assert {"final vs initial", "initial vs random", "final vs random"} <= set(row)
    assert all(0.0 <= row[k] <= 1.0 for k in ("final vs initial", "initial vs random", "final vs random"))


def test_gumbel_search_and_playout_caps_are_one_option_each(local_ray, tmp_path):
    """The same tiny run with --search gumbel and --full-search-prob 0.5: it trains and evaluates (against perfect
    play too), and config.json records the resolved fast-search budget."""
    s = alphazero.train(alphazero.Config(**SMOKE, search="gumbel", full_search_prob=0.5,
                                         run_dir=str(tmp_path / "run")))
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert (cfg["search"], cfg["full_search_prob"], cfg["fast_simulations"]) == ("gumbel", 0.5, 2)
    assert s["learner_steps"] > 0 and sum(s["vs_minimax"].values()) == 36 and len(s["eval_history"]) == 2
    assert alphazero.Config(full_search_prob=0.25, num_simulations=40).fast_simulations == 10


def test_a_self_play_actor_passes_the_search_options_on(local_ray, monkeypatch):
    """What the actor hands play_games is what the run asked for (Gumbel's scale and considered actions, caps, the
    value target's mix, random opening moves)."""
    import ray

    from modules.self_play import Resignation

    cfg = alphazero.Config(**SMOKE, search="gumbel", gumbel_scale=2.5, max_considered_actions=4, full_search_prob=0.5,
                           search_value_weight=0.5, random_opening_moves=2)
    seen = {}

    def spy(game, evaluate, **kwargs):
        seen.update(kwargs)
        raise StopIteration

    monkeypatch.setattr(ray_self_play, "play_games", spy)
    worker = ray_self_play.SelfPlayWorker(cfg, 0, alphazero.make_game, alphazero.make_network)
    with pytest.raises(StopIteration):
        worker.play([ray.put(worker.net.state_dict())], Resignation(), worker.state_dict())
    assert (seen["search"], seen["gumbel_scale"], seen["max_considered"]) == ("gumbel", 2.5, 4)
    assert (seen["num_simulations"], seen["full_search_prob"]) == (cfg.num_simulations, 0.5)
    assert (seen["search_value_weight"], seen["random_moves"]) == (0.5, 2)


def test_crash_then_resume_equals_the_uninterrupted_run(local_ray, tmp_path, monkeypatch):
    """The round in flight (its θ and the actors' RNG states), the replay, the learner and the evaluator are in
    the checkpoint: a resumed run ends bit-identical to one that never stopped."""
    a = alphazero.train(alphazero.Config(**SMOKE, run_dir=str(tmp_path / "a")))
    calls, step = [0], alphazero.gradient_step

    def crashing_step(*args, **kwargs):
        calls[0] += 1
        if calls[0] == a["learner_steps"] - 2:  # in the last round, after the checkpoint before it
            raise Crash
        return step(*args, **kwargs)

    monkeypatch.setattr(alphazero, "gradient_step", crashing_step)
    with pytest.raises(Crash):
        alphazero.train(alphazero.Config(**SMOKE, run_dir=str(tmp_path / "b")))
    monkeypatch.setattr(alphazero, "gradient_step", step)
    b = alphazero.train(alphazero.Config(**SMOKE, resume=str(tmp_path / "b")))
    for key in ("frames", "games", "learner_steps", "eval_history", "vs_minimax", "value_sign_agreement"):
        assert a[key] == b[key], key
    sa, sb = (torch.load(tmp_path / d / "checkpoint.pt", weights_only=False)["state"] for d in "ab")
    for k in sa["network"]:
        assert torch.equal(sa["network"][k], sb["network"][k]), k


@pytest.mark.slow  # Ray actors start in seconds to minutes on a loaded 2-core machine
def test_a_self_play_actor_killed_with_sigkill_is_restarted_and_its_round_replayed(local_ray, tmp_path,
                                                                                    monkeypatch):
    killer = kill_actor_mid_run(monkeypatch, ray_self_play.SelfPlaySource, lambda source: source.rounds >= 2)
    s = alphazero.train(alphazero.Config(**{**SMOKE, "total_frames": 800}, run_dir=str(tmp_path / "run")))
    killer.join(timeout=5)
    assert s["actor_restarts"] >= 1 and s["frames"] >= 800


@pytest.mark.slow
def test_go_runs_end_to_end_and_its_network_plays_through_the_gtp_engine(local_ray, tmp_path):
    """Go 9×9, small: self-play with resignation, learner steps, an evaluation (random player, GNU Go levels 1 and 3
    through GTP with no illegal move); then the run directory is the GTP engine's --checkpoint."""
    s = alphazero.train(alphazero.Config(env="go", num_actors=2, games_per_actor=2, num_simulations=8,
                                         num_blocks=1, filters=8, fc=8, batch_size=32, min_games=4,
                                         resign_threshold=-0.9, resign_after=10, total_frames=300, eval_every=300,
                                         eval_games=2, gnugo_level=(1, 3), gnugo_games=2, logger="none", quiet=True,
                                         run_dir=str(tmp_path / "go")))
    assert s["learner_steps"] > 0 and s["resign_threshold"] is not None and "final_eval_win_rate_vs_random" in s
    run = str(tmp_path / "go")
    assert alphazero_gtp.trained_with(run, "settle", False)  # the CPU preset's: the engine follows it
    assert alphazero_gtp.trained_with(run, "search", "puct") == "gumbel"  # the Go preset's search, recorded
    assert not alphazero_gtp.trained_with("", "settle", False) and \
        alphazero_gtp.trained_with("book:x.ckpt", "search", "puct") == "puct"
    for search in ("auto", "puct"):  # the run's own search (gumbel), and the book's PUCT through GTP
        out = io.StringIO()
        cfg = alphazero_gtp.Config(checkpoint=run, num_simulations=8, search=search)
        alphazero_gtp.serve(cfg, stdin=io.StringIO("genmove b\ngenmove w\nquit\n"), stdout=out)
        replies = [r for r in out.getvalue().split("\n") if r.startswith("=")]  # two moves, then quit's "="
        assert len(replies) == 3 and all(r[2:].strip().upper() not in ("", "RESIGN") for r in replies[:2]), replies
    if gnugo_path() is None:
        pytest.skip("GNU Go is not installed: scripts/setup.sh installs it as root (apt-get install -y gnugo)")
    assert {"final_eval_win_rate_vs_gnugo_level1", "final_eval_elo_vs_gnugo_level3"} <= set(s)
    assert s["final_eval_gnugo_forfeits"] == 0  # no illegal move either way, at either level
    assert s["final_eval_gnugo_disputed"] in range(5)  # games whose winner GNU Go's own count disputes (4 games)
    assert len(list((tmp_path / "go" / "sgf").glob("eval*_gnugo[13]_game*.sgf"))) == 4


def book_state(path, **sizes):
    """A file of the book's .ckpt layout: {"network": state_dict, "optimizer", "lr_scheduler", "training_steps"}."""
    net = AlphaZeroNet(**sizes)
    torch.save({"network": net.state_dict(), "optimizer": {}, "lr_scheduler": {}, "training_steps": 219_000}, path)
    return net


def test_the_books_checkpoint_layout_loads_with_init_from(tmp_path):
    net = book_state(tmp_path / "gomoku.ckpt", board_size=13, num_actions=169, num_blocks=10, filters=40, fc=80,
                     padding=3)
    loaded = alphazero.initial_network(alphazero.Config(preset="book", init_from=f"book:{tmp_path / 'gomoku.ckpt'}"))
    for k, v in net.state_dict().items():
        assert torch.equal(loaded.state_dict()[k], v), k
    with pytest.raises(ConfigError, match=r"--init-from .*--num-blocks 10.*--filters 40"):
        alphazero.initial_network(alphazero.Config(init_from=f"book:{tmp_path / 'gomoku.ckpt'}"))  # the CPU sizes
    (tmp_path / "torn.ckpt").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(ConfigError, match="--init-from"):
        alphazero.initial_network(alphazero.Config(init_from=f"book:{tmp_path / 'torn.ckpt'}"))


def test_the_gtp_engine_takes_a_book_go_checkpoint(tmp_path):
    book_state(tmp_path / "go.ckpt", board_size=9, num_actions=82, num_blocks=11, filters=64, fc=64)  # "12b64"
    out = io.StringIO()
    cfg = alphazero_gtp.Config(checkpoint=f"book:{tmp_path / 'go.ckpt'}", num_simulations=4)
    alphazero_gtp.serve(cfg, stdin=io.StringIO("genmove b\nquit\n"), stdout=out)
    assert out.getvalue().startswith("= ")


@pytest.mark.parametrize("argv, option", [
    (["--board-size", "5", "--win-length", "6"], "--win-length"),
    (["--num-simulations", "0"], "--num-simulations"),
    (["--init-from", "book:/nowhere/training_steps_1.ckpt"], "--init-from"),
    (["--resign-threshold", "-2"], "--resign-threshold"),
    (["--full-search-prob", "0"], "--full-search-prob"),
    (["--full-search-prob", "0.25", "--num-simulations", "8", "--fast-simulations", "9"], "--fast-simulations"),
    (["--max-considered-actions", "0"], "--max-considered-actions"),
    (["--gumbel-scale", "-1"], "--gumbel-scale"),
    (["--search-value-weight", "1.5"], "--search-value-weight"),
    (["--random-opening-moves", "-1"], "--random-opening-moves"),
])
def test_bad_options_are_one_line_and_exit_2(argv, option, monkeypatch, capsys):
    code, out, err = run_main("alphazero", [*argv, "--logger", "none"], monkeypatch, capsys)
    assert code == 2 and err.startswith(f"error: {option}") and len(err.strip().splitlines()) == 1, err


def test_presets_follow_the_game():
    assert alphazero.Config(env="go").board_size == 9 and alphazero.Config().board_size == 13
    book = alphazero.Config(env="go", preset="book")
    assert (book.num_blocks, book.filters, book.num_simulations, book.batch_size) == (10, 128, 200, 1024)
    gomoku = alphazero.Config(preset="book")
    assert (gomoku.filters, gomoku.padding, gomoku.num_simulations, gomoku.min_games) == (40, 3, 380, 5000)
    ttt = alphazero.Config(board_size=3, win_length=3)
    assert ttt.env_family() == "tic-tac-toe" and ttt.num_blocks == 2
    assert alphazero.Config(board_size=3, win_length=3, num_blocks=3).num_blocks == 3  # given options win
    small = alphazero.Config(board_size=6, win_length=4)
    assert small.env_family() == "small-gomoku" and (small.num_simulations, small.total_frames) == (32, 30_000)
    assert small.eval_simulations == 128
    assert small.search == "gumbel" and alphazero.Config(board_size=6, win_length=4, search="puct").search == "puct"
    assert alphazero.Config().search == alphazero.Config(env="go").search == "gumbel"  # every CPU preset's ...
    assert ttt.search == "puct" and ttt.gumbel_scale == 3  # ... but tic-tac-toe's (Gumbel's noise there: 3)
    assert small.gumbel_scale == alphazero.Config(board_size=3, win_length=3, gumbel_scale=1).gumbel_scale == 1
    assert alphazero.Config(preset="book").search == alphazero.Config(env="go", preset="book").search == "puct"
    assert alphazero.Config(board_size=8).env_family() == "gomoku"


@pytest.mark.slow  # a whole default run
def test_tic_tac_toe_from_scratch_never_loses_against_perfect_play(local_ray, tmp_path):
    """The tic-tac-toe preset's defaults (25k self-play positions), seed 0. On each of seeds 0-3 the final network
    with 64 simulations lost no game against perfect play from every first move, both colours, and its raw value
    had the minimax value's sign on more of the reachable decided positions than the bar asks."""
    s = alphazero.train(alphazero.Config(board_size=3, win_length=3, seed=0, logger="none", quiet=True,
                                         run_dir=str(tmp_path / "run")))
    assert s["vs_minimax"]["losses"] == 0 and sum(s["vs_minimax"].values()) == 36, s["vs_minimax"]
    assert s["value_sign_agreement"] >= 0.9
    assert s["final_eval_win_rate_vs_random"] >= 0.7  # a perfect player draws some games against a random one


@pytest.mark.slow  # a whole run
def test_tic_tac_toe_from_scratch_with_gumbel_search_at_8_simulations_never_loses_to_perfect_play(local_ray, tmp_path):
    """The tic-tac-toe preset (Gumbel scale 3 in self-play) with --search gumbel at 8 simulations, in self-play and
    in evaluation, a random first move in every self-play game, 50k positions, the learning rate cut to a tenth at
    2,500 steps: no game of the evaluation's 36 lost, and no losing move over every line of perfect play (every
    first move, both colours, every best reply) at 8 simulations. Seed 3, one that without the random first move
    lost to perfect play (the docs' every-line table)."""
    s = alphazero.train(alphazero.Config(board_size=3, win_length=3, search="gumbel", num_simulations=8,
                                         eval_simulations=8, random_opening_moves=1, total_frames=50_000,
                                         lr_milestones=(2500,), eval_every=25_000, seed=3, logger="none", quiet=True,
                                         run_dir=str(tmp_path / "run")))
    assert s["vs_minimax"]["losses"] == 0 and sum(s["vs_minimax"].values()) == 36, s["vs_minimax"]
    assert s["value_sign_agreement"] >= 0.9
    assert s["final_eval_win_rate_vs_random"] >= 0.7
    cfg = alphazero.Config(**saved_options(alphazero.Config, tmp_path / "run"))
    me = alphazero.eval_player(cfg, network_evaluator(read_network(str(tmp_path / "run"), 3)), 8, opening_moves=0)
    assert alphazero.perfect_play(cfg).every_line(me, np.random.default_rng(0))["losing_moves"] == 0


@pytest.mark.slow  # a whole default run
def test_small_gomoku_from_scratch_in_six_minutes_beats_pure_mcts_with_500_playouts(local_ray, tmp_path):
    """Gomoku 6×6, k 4, with the small-Gomoku preset's defaults (Gumbel search, 30k self-play positions, 128
    simulations in evaluation), seed 0, stopped at 6 minutes of whole wall time if it has not finished: the final
    network against pure MCTS with 500 random-rollout playouts (the ladder's rung), 50 games, colours alternating.
    Seeds 0-4 each won more than the bars below ask (docs/results/alphazero_gumbel_runs.jsonl)."""
    s = alphazero.train(alphazero.Config(board_size=6, win_length=4, seed=0, time_limit_min=6, logger="none",
                                         quiet=True, run_dir=str(tmp_path / "run")))
    assert s["vs_mcts_ladder"]["500"]["win_rate"] >= 0.7, s["eval_extras_history"]
    assert s["final_eval_win_rate_vs_mcts"] >= 0.7  # plain MCTS with the network's 128 evaluation simulations
    assert s["final_eval_win_rate_vs_random"] >= 0.9


@pytest.mark.slow  # two recipe processes, each starting its own Ray instance
def test_a_run_killed_with_sigkill_resumes_from_its_last_checkpoint(tmp_path):
    """`python -m recipes.alphazero` killed (the learner and the Ray instance it started, SIGKILL) after its first
    checkpoint; `--resume RUN_DIR` then finishes the run with its budget and evaluation schedule."""
    run = tmp_path / "run"
    flags = ["--board-size", "3", "--win-length", "3", "--num-actors", "1", "--games-per-actor", "8",
             "--num-simulations", "8", "--num-blocks", "1", "--filters", "8", "--fc", "8", "--batch-size", "32",
             "--min-games", "8", "--total-frames", "1200", "--eval-every", "400", "--checkpoint-every", "100",
             "--eval-games", "2", "--eval-simulations", "8", "--logger", "none", "--quiet", "--run-dir", str(run)]
    proc = subprocess.Popen([PYTHON, "-m", "recipes.alphazero", *flags], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 600
    while time.time() < deadline and proc.poll() is None and not (run / "checkpoint.pt").is_file():
        time.sleep(0.2)
    assert proc.poll() is None, proc.stderr.read()
    os.killpg(proc.pid, signal.SIGKILL)  # the learner and every Ray process it started
    proc.wait(timeout=30)
    assert not (run / "summary.json").exists()
    done = subprocess.run([PYTHON, "-m", "recipes.alphazero", "--resume", str(run), "--quiet"], cwd=ROOT,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    s = json.loads((run / "summary.json").read_text())
    assert s["frames"] >= 1200 and [f for f, _ in s["eval_history"]] == sorted(f for f, _ in s["eval_history"])
    assert len(s["eval_history"]) == 3 and s["learner_steps"] > 0
