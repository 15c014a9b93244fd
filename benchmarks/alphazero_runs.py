"""Whole runs of recipes.alphazero as a user starts them, seed by seed: what each final network does against the
board's yardsticks (perfect play for tic-tac-toe, the MCTS ladder's rungs and anchored Elo for Gomoku, GNU Go's
levels for Go; with --vs-initial also the untrained network of its sizes), its positions and whole wall time. One
row per run goes to docs/results/alphazero_gumbel_runs.jsonl, under a label, and the AlphaZero page's tables are
generated from those rows.

    .venv/bin/python -m benchmarks.alphazero_runs --label "small-Gomoku preset" --seeds 0 1 2 3 4 -- \\
        --board-size 6 --win-length 4
    .venv/bin/python -m benchmarks.alphazero_runs --label "gumbel, 8 simulations" --seeds 0 1 2 3 -- \\
        --board-size 3 --win-length 3 --num-simulations 8 --eval-simulations 8

Everything after ``--`` is the recipe's own command line (without --seed); the runs go one after the other, so
each has the machine to itself if nothing else runs. A run made otherwise, e.g. in sittings with --time-limit-min
and --resume, gives its row once it has finished:

    .venv/bin/python -m benchmarks.alphazero_runs --label "8×8, Gumbel, 3 hours" --from-run runs/az8 -- \
        --board-size 8 --win-length 5 --search gumbel --total-frames 1000000000 --time-limit-min 180

(after ``--``: the command that started it, recorded as the row's command). Never run in CI.
"""

from __future__ import annotations

import argparse
import json
import shlex
from pathlib import Path

from benchmarks.common import RESULTS, SCRATCH, append_rows, command_line, loadavg

OUT = RESULTS / "alphazero_gumbel_runs.jsonl"


def run_dir(label: str, seed: int) -> Path:
    """Where the run of ``label`` and ``seed`` goes (benchmarks.tables finds its other rows by it)."""
    return SCRATCH / "alphazero_runs" / f"{label.replace(' ', '_')}-seed{seed}"


def row(label: str, command: str, cfg, s: dict) -> dict:
    """One run's row from its config and summary."""
    board = f"go {cfg.board_size}x{cfg.board_size}" if cfg.env == "go" else \
        f"{cfg.board_size}x{cfg.board_size} k{cfg.win_length}"
    out = {"label": label, "board": board, "seed": cfg.seed,
           "search": cfg.search, "num_simulations": cfg.num_simulations,
           "eval_simulations": cfg.evaluation_simulations(), "frames": s["frames"],
           "wall_s": s["wall_time_s"], "final_eval_win_rate_vs_random": s.get("final_eval_win_rate_vs_random"),
           "final_eval_win_rate_vs_mcts": s.get("final_eval_win_rate_vs_mcts"),
           "games": s.get("games"), "learner_steps": s.get("learner_steps"),
           "evaluations": len(s.get("eval_history", [])), "timers": s.get("timers"), "command": command,
           "load": loadavg()}
    if cfg.search == "gumbel":
        out["gumbel_scale"] = cfg.gumbel_scale
    if "vs_minimax" in s:
        out |= {"vs_minimax": s["vs_minimax"], "value_sign_agreement": s["value_sign_agreement"],
                "minimax_losses_by_eval": [m["minimax_losses"] for _, m in s["eval_extras_history"]]}
    if "anchored_elo" in s:
        out |= {"anchored_elo": s["anchored_elo"], "anchored_elo_se": s["anchored_elo_se"],
                "ladder_win_rates": {p: v["win_rate"] for p, v in s["vs_mcts_ladder"].items()},
                "ladder_games": cfg.ladder_games or cfg.eval_games,
                # every evaluation's anchored Elo and rung win rates, at its positions and whole wall time
                "curve": [{"frames": f, "wall_s": w, "anchored_elo": e["anchored_elo"],
                           "ladder_win_rates": {p: e[f"win_rate_vs_mcts{p}"] for p in s["vs_mcts_ladder"]}}
                          for (f, e), w in zip(s["eval_extras_history"], s["eval_wall_s"])]}
    # Go: the final evaluation's games against each --gnugo-level (none where GNU Go was not installed)
    levels = [lv for lv in sorted(set(cfg.gnugo_level)) if f"final_eval_win_rate_vs_gnugo_level{lv}" in s]
    if cfg.env == "go" and levels:
        out |= {"gnugo_win_rates": {str(lv): s[f"final_eval_win_rate_vs_gnugo_level{lv}"] for lv in levels},
                "gnugo_games": cfg.gnugo_games, "gnugo_forfeits": s.get("final_eval_gnugo_forfeits", 0),
                "gnugo_disputed": s.get("final_eval_gnugo_disputed", 0)}
    return out


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--label", required=True, help="the setting's name in the tables, e.g. 'small-Gomoku preset'")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds, one run each (default 0 1 2)")
    p.add_argument("--out", default=str(OUT), help=f"JSON lines file the rows are appended to (default {OUT})")
    p.add_argument("--from-run", metavar="RUN_DIR", help="no run: the row of this finished run directory (its "
                   "config.json and summary.json); after --, the command that started it")
    p.add_argument("--vs-initial", type=int, default=0, metavar="GAMES",
                   help="also play each final network against the untrained one of its sizes, GAMES games with the "
                   "run's search (recipes.alphazero.vs_initial; 0: not, the default)")
    p.add_argument("recipe_args", nargs=argparse.REMAINDER, help="after --: the recipe's options, without --seed")
    args = p.parse_args(argv)
    recipe_argv = [a for a in args.recipe_args if a != "--"]
    command = " ".join(["python -m recipes.alphazero", *map(shlex.quote, recipe_argv)])
    import tyro

    from recipes import alphazero
    from recipes.common.config import configure_process, from_command_line, saved_options

    if args.from_run:
        summary = Path(args.from_run) / "summary.json"
        if not summary.is_file():
            p.error(f"--from-run {args.from_run}: no summary.json (has the run finished?)")
        cfg = alphazero.Config(**saved_options(alphazero.Config, args.from_run))
        rows = [row(args.label, command, cfg, json.loads(summary.read_text()))]
        if args.vs_initial:
            configure_process()
            rows[0]["vs_initial"] = alphazero.vs_initial(args.from_run, args.vs_initial)
        print(json.dumps(rows[0]), flush=True)
        append_rows(Path(args.out), rows, command_line("benchmarks.alphazero_runs", argv))
        return rows
    if any(a == "--seed" or a.startswith("--seed=") for a in recipe_argv):
        p.error("give seeds with --seeds, not the recipe's --seed")
    configure_process()
    rows = []
    for seed in args.seeds:
        run_argv = [*recipe_argv, "--seed", str(seed), "--logger", "none", "--quiet",
                    "--run-dir", str(run_dir(args.label, seed))]
        parsed = tyro.cli(alphazero.Config, args=run_argv)
        cfg = from_command_line(alphazero.Config, run_argv, parsed)
        r = row(args.label, command + " --seed <seed>", cfg, alphazero.train(cfg))
        if args.vs_initial:
            r["vs_initial"] = alphazero.vs_initial(cfg.run_dir, args.vs_initial)
        rows.append(r)
        print(json.dumps(r), flush=True)
    append_rows(Path(args.out), rows, command_line("benchmarks.alphazero_runs", argv))
    return rows


if __name__ == "__main__":
    main()
