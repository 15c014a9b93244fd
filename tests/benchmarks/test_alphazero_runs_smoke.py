"""Smoke test of benchmarks/alphazero_runs.py: the recipe's own command line after --, a tiny tic-tac-toe run and a
tiny 4×4 run with two cheap rungs; each row holds what its board's yardstick says about the final network."""

import json

import pytest

from benchmarks import alphazero_runs

pytest.importorskip("ray")

TINY = ["--num-actors", "1", "--games-per-actor", "4", "--num-simulations", "4", "--num-blocks", "1", "--filters",
        "8", "--fc", "8", "--batch-size", "16", "--min-games", "4", "--total-frames", "100", "--eval-every", "100",
        "--checkpoint-every", "100", "--eval-games", "2", "--eval-simulations", "4"]


def test_a_seed_given_to_the_recipe_and_an_unfinished_run_are_refused(tmp_path):
    with pytest.raises(SystemExit):
        alphazero_runs.main(["--label", "x", "--out", str(tmp_path / "r.jsonl"), "--", "--seed", "3"])
    with pytest.raises(SystemExit):
        alphazero_runs.main(["--label", "x", "--out", str(tmp_path / "r.jsonl"), "--from-run", str(tmp_path)])
    assert not (tmp_path / "r.jsonl").exists()


@pytest.mark.slow  # two short recipe runs on a local Ray instance
def test_rows_carry_each_boards_yardstick(tmp_path, monkeypatch):
    monkeypatch.setattr(alphazero_runs, "SCRATCH", tmp_path)
    out = tmp_path / "rows.jsonl"
    ttt = alphazero_runs.main(["--label", "tiny ttt", "--seeds", "0", "--out", str(out), "--",
                               "--board-size", "3", "--win-length", "3", *TINY])
    gomoku = alphazero_runs.main(["--label", "tiny 4x4", "--seeds", "1", "--out", str(out), "--",
                                  "--board-size", "4", "--win-length", "3", "--ladder", "4", "8",
                                  "--ladder-calibration-games", "2", *TINY])
    assert sum(ttt[0]["vs_minimax"].values()) == 36 and len(ttt[0]["minimax_losses_by_eval"]) >= 1
    g = gomoku[0]
    assert g["seed"] == 1 and g["board"] == "4x4 k3" and set(g["ladder_win_rates"]) == {"4", "8"}
    assert g["ladder_games"] == 2 and g["frames"] >= 100 and g["search"] == "gumbel"  # the small-Gomoku preset's
    assert len(g["curve"]) == g["evaluations"] and g["curve"][-1]["ladder_win_rates"] == g["ladder_win_rates"]
    saved = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["label"] for r in saved] == ["tiny ttt", "tiny 4x4"] and "date" in saved[0]
    assert saved[1]["command"].startswith("python -m recipes.alphazero --board-size 4") and \
        saved[1]["command"].endswith("--seed <seed>")
    # a finished run's row from its directory: the same as the row written when it ran
    again = alphazero_runs.main(["--label", "tiny 4x4", "--out", str(out), "--from-run",
                                 str(tmp_path / "alphazero_runs" / "tiny_4x4-seed1"), "--", "--board-size", "4"])
    assert {k: v for k, v in again[0].items() if k not in ("command", "load", "date")} == \
        {k: v for k, v in g.items() if k not in ("command", "load", "date")}


def test_a_go_runs_row_has_gnugos_levels_and_the_table_counts_games_won():
    from benchmarks import tables
    from recipes import alphazero

    cfg = alphazero.Config(env="go", search="gumbel", gnugo_level=(10, 1), gnugo_games=4)
    summary = {"frames": 1000, "wall_time_s": 60.0, "final_eval_win_rate_vs_random": 1.0,
               "final_eval_win_rate_vs_gnugo_level10": 0.0, "final_eval_win_rate_vs_gnugo_level1": 0.25,
               "final_eval_gnugo_forfeits": 0, "final_eval_gnugo_disputed": 1}
    r = alphazero_runs.row("go", "python -m recipes.alphazero --env go", cfg, summary)
    assert r["board"] == "go 9x9" and list(r["gnugo_win_rates"].items()) == [("1", 0.25), ("10", 0.0)]
    assert r["gnugo_games"] == 4 and r["gnugo_disputed"] == 1 and "anchored_elo" not in r
    r["vs_initial"] = {"final vs initial": 0.9375, "games": 64}
    assert tables.gnugo_text(r) == ("won 1 of 4 against GNU Go level 1, 0 of 4 against GNU Go level 10, "
                                    "60 of 64 against the untrained network")


def test_a_gomoku_runs_row_has_every_evaluations_ladder_results_and_the_curve_table_shows_them(monkeypatch):
    from benchmarks import tables
    from recipes import alphazero

    cfg = alphazero.Config(board_size=8, win_length=5, ladder_games=50)
    evals = [(100, {"anchored_elo": -20.0, "win_rate_vs_mcts500": 0.5, "win_rate_vs_mcts1000": 0.4}),
             (200, {"anchored_elo": 150.0, "win_rate_vs_mcts500": 0.9, "win_rate_vs_mcts1000": 0.76})]
    summary = {"frames": 200, "wall_time_s": 600.0, "eval_history": [[100, 0.0], [200, 0.0]],
               "eval_extras_history": evals, "eval_wall_s": [300.0, 600.0], "anchored_elo": 150.0,
               "anchored_elo_se": 30.0, "vs_mcts_ladder": {"500": {"win_rate": 0.9}, "1000": {"win_rate": 0.76}}}
    r = alphazero_runs.row("8x8 run", "python -m recipes.alphazero --board-size 8", cfg, summary)
    assert r["ladder_games"] == 50 and r["ladder_win_rates"] == {"500": 0.9, "1000": 0.76}
    assert r["curve"] == [{"frames": 100, "wall_s": 300.0, "anchored_elo": -20.0,
                           "ladder_win_rates": {"500": 0.5, "1000": 0.4}},
                          {"frames": 200, "wall_s": 600.0, "anchored_elo": 150.0,
                           "ladder_win_rates": {"500": 0.9, "1000": 0.76}}]
    monkeypatch.setattr(tables, "load_rows", lambda name: [r])
    text = tables.t_alphazero_curve("8x8 run")(tables.Made())
    assert text.splitlines()[:4] == [
        "| seed | wall at the evaluation | positions | anchored Elo | vs MCTS-500 | vs MCTS-1000 |",
        "|---|---|---|---|---|---|", "| 0 | 5 min | 100 | -20 | 50% | 40% |", "| 0 | 10 min | 200 | +150 | 90% | 76% |"]


def test_the_runs_table_shows_each_settings_latest_run_of_each_seed(monkeypatch):
    """A setting re-measured (its preset changed) appends rows under the same label: the table shows the newest of
    each seed, and names only the rows it shows."""
    from benchmarks import tables

    def gomoku(seed, elo, date):
        return {"label": "preset", "board": "6x6 k4", "seed": seed, "anchored_elo": elo, "wall_s": 120.0,
                "ladder_win_rates": {"500": 0.8, "1000": 0.6}, "command": "python -m recipes.alphazero", "date": date}

    rows = [gomoku(0, 10.0, "old"), gomoku(1, 20.0, "old"), gomoku(0, 30.0, "new"), gomoku(1, 40.0, "new")]
    monkeypatch.setattr(tables, "load_rows", lambda name: rows)
    made = tables.Made()
    text = tables.t_alphazero_gumbel_runs(made)
    assert "+30 Elo" in text and "+40 Elo" in text and "+10 Elo" not in text and "seeds 0, 1" in text
    assert [r["date"] for _, used in made.files for r in used] == ["new", "new"]


def test_a_search_rows_setting_names_its_evaluation_simulations_whether_set_or_the_presets():
    """A preset that evaluates with more simulations than it trains with groups with the runs that --set them, not
    with the rows made before the preset did."""
    from benchmarks import tables

    old = {"variant": "gumbel", "sets": {}, "num_simulations": 32}
    forced = {"variant": "gumbel", "sets": {"eval_simulations": 128}, "num_simulations": 32}
    preset = {"variant": "gumbel", "sets": {}, "num_simulations": 32, "eval_simulations": 128}
    assert tables.setting(old) == "gumbel"
    assert tables.setting(forced) == tables.setting(preset) == "gumbel`, `--eval-simulations 128"
    assert tables.setting({**preset, "eval_simulations": 32}) == "gumbel"

