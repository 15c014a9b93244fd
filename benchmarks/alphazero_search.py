"""AlphaZero's search variants at equal wall time: anchored Elo (modules/mcts_ladder.py) against the time a run has
trained, per variant and seed, side by side in one invocation.

    .venv/bin/python -m benchmarks.alphazero_search                                  # 6×6 k 4: puct, gumbel
    .venv/bin/python -m benchmarks.alphazero_search --variants gumbel gumbel-caps --seeds 0 1 2 --minutes 8
    .venv/bin/python -m benchmarks.alphazero_search --variants gumbel --minutes 20 --eval-every 100000000  # a goal

Variants (each the recipe's defaults for the board, i.e. the CPU preset, plus):
  puct         --search puct, the book's search
  gumbel       --search gumbel
  puct-caps    --full-search-prob 0.25 (playout caps; the fast moves get a quarter of the simulations)
  gumbel-caps  --search gumbel --full-search-prob 0.25
``--set option=value`` adds the same option to every variant (e.g. --set num_simulations=16; a tuple with commas:
--set lr_milestones=20000,).

Each run stops at ``--minutes`` of whole wall time (``--time-limit-min``: self-play, learner and evaluations), with
an evaluation at the end; the runs go one after the other, variants alternating within each seed, so a change in
the machine's load hits all. Each evaluation plays the network against the ladder (pure MCTS, 250-4,000 playouts)
and the recipe's other references; its anchored Elo is recorded against the run's training time (wall time less the
time spent in evaluations, which differs between variants only through game lengths). One row per run (its curve,
the final anchored Elo and rung win rates, frames, wall, evaluation time) goes to docs/results/alphazero_search.jsonl.
Never run in CI.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from benchmarks.common import RESULTS, SCRATCH, append_rows, command_line, loadavg, mean_sd, parse_value

OUT = RESULTS / "alphazero_search.jsonl"
VARIANTS = {
    "puct": {"search": "puct"},
    "gumbel": {"search": "gumbel"},
    "puct-caps": {"full_search_prob": 0.25},
    "gumbel-caps": {"search": "gumbel", "full_search_prob": 0.25},
}


def parse_sets(items: list[str]) -> dict:
    """--set k=v pairs into options; a value with commas is a tuple (lr_milestones=20000,25000 or 20000,)."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"error: --set wants option=value, got {item!r}")
        out[key.replace("-", "_")] = tuple(parse_value(v) for v in value.split(",") if v) if "," in value else \
            parse_value(value)
    return out


def run_variant(name: str, seed: int, minutes: float, board: tuple[int, int], extra: dict,
                eval_every: int | None) -> dict:
    """One run of the recipe; returns its row (curve against training time, final ladder results)."""
    from recipes import alphazero
    from recipes.common.learning import listen_phases

    eval_s = []  # seconds of each evaluation, in order

    def on_phase(trainer, phase, seconds):
        if phase == "evaluate" and seconds is not None:
            eval_s.append(seconds)

    options = dict(board_size=board[0], win_length=board[1], seed=seed, time_limit_min=minutes,
                   total_frames=10**9, logger="none", quiet=True,
                   run_dir=str(SCRATCH / "alphazero_search" / f"{name}-{board[0]}x{board[0]}k{board[1]}-seed{seed}"),
                   **VARIANTS[name], **extra)
    if eval_every:
        options["eval_every"] = eval_every
    cfg = alphazero.Config(**options)
    with listen_phases(on_phase):
        s = alphazero.train(cfg)
    spent, curve = 0.0, []
    for (frames, _), wall, (_, extras), e in zip(s["eval_history"], s["eval_wall_s"], s["eval_extras_history"],
                                                 eval_s):
        spent += e
        curve.append({"frames": frames, "wall_s": wall, "train_s": round(wall - spent, 1),
                      "anchored_elo": extras.get("anchored_elo"),
                      **{k: v for k, v in extras.items() if k.startswith("win_rate_vs_mcts")}})
    last = s["eval_extras_history"][-1][1]
    return {"variant": name, "sets": extra, "board": f"{board[0]}x{board[0]} k{board[1]}", "seed": seed,
            "minutes": minutes,
            "options": {k: v for k, v in options.items() if k not in ("run_dir", "logger", "quiet")},
            "search": cfg.search, "num_simulations": cfg.num_simulations,
            "eval_simulations": cfg.evaluation_simulations(), "full_search_prob": cfg.full_search_prob,
            "fast_simulations": cfg.fast_simulations, "frames": s["frames"], "games": s["games"],
            "wall_s": s["wall_time_s"], "eval_s": round(sum(eval_s), 1), "learner_steps": s["learner_steps"],
            "final_anchored_elo": last.get("anchored_elo"), "final_anchored_elo_se": last.get("anchored_elo_se"),
            "final_win_rates": {k: v for k, v in last.items() if k.startswith("win_rate_vs")},
            "curve": curve, "load": loadavg()}


def elo_at(curve: list[dict], train_s: float) -> float | None:
    """The anchored Elo of the last evaluation at or before ``train_s`` of training (None before the first)."""
    before = [c["anchored_elo"] for c in curve if c["train_s"] <= train_s and c["anchored_elo"] is not None]
    return before[-1] if before else None


def report(rows: list[dict]) -> str:
    """Per variant: final anchored Elo by seed, mean ± sd, win rate against MCTS-1000, and Elo at matched training
    times (the shortest run's training time, and half of it)."""
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    common = min(r["curve"][-1]["train_s"] for r in rows)
    lines = [f"{'variant':<12} {'final anchored Elo by seed':<34} {'mean ± sd':>12} {'vs MCTS-1000':>13} "
             f"{'Elo @' + format(common / 2, '.0f') + ' s':>11} {'Elo @' + format(common, '.0f') + ' s':>11} "
             f"{'frames':>8} {'eval s':>7}"]
    for v in variants:
        rs = [r for r in rows if r["variant"] == v]
        finals = [r["final_anchored_elo"] for r in rs]
        wins = [r["final_win_rates"].get("win_rate_vs_mcts1000") for r in rs]
        by_seed = ", ".join(f"s{r['seed']} {mean_sd([r['final_anchored_elo']])}" for r in rs)
        frames, eval_s = statistics.mean(r["frames"] for r in rs), statistics.mean(r["eval_s"] for r in rs)
        lines.append(f"{v:<12} {by_seed:<34} {mean_sd(finals):>12} "
                     f"{mean_sd([100 * w for w in wins if w is not None]) + '%':>13} "
                     f"{mean_sd([elo_at(r['curve'], common / 2) for r in rs]):>11} "
                     f"{mean_sd([elo_at(r['curve'], common) for r in rs]):>11} {frames:>8.0f} {eval_s:>7.0f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--variants", nargs="+", default=["puct", "gumbel"], choices=list(VARIANTS),
                   help="search variants to compare (default: puct gumbel)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds of every variant (default 0 1 2)")
    p.add_argument("--minutes", type=float, default=8.0, help="whole wall time of each run (default 8)")
    p.add_argument("--board-size", type=int, default=6)
    p.add_argument("--win-length", type=int, default=4)
    p.add_argument("--eval-every", type=int, default=None, help="positions between evaluations (default: the "
                   "preset's)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="OPTION=VALUE",
                   help="an option of recipes.alphazero for every variant (repeatable)")
    p.add_argument("--out", default=str(OUT), help=f"JSON lines file the rows are appended to (default {OUT})")
    args = p.parse_args(argv)
    from recipes.common.config import configure_process

    configure_process()
    extra = parse_sets(args.sets)
    rows = []
    for seed in args.seeds:
        order = args.variants[seed % len(args.variants):] + args.variants[:seed % len(args.variants)]
        for name in order:
            row = run_variant(name, seed, args.minutes, (args.board_size, args.win_length), extra, args.eval_every)
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "curve"}), flush=True)
    append_rows(Path(args.out), rows, command_line("benchmarks.alphazero_search", argv))
    print("\n" + report(rows))
    return rows


if __name__ == "__main__":
    main()
