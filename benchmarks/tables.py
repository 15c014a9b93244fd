"""The results tables of the README and the documentation, generated from the data files in docs/results/.

    .venv/bin/python -m benchmarks.tables            # rewrites every generated region in README.md and docs/*.md
    .venv/bin/python -m benchmarks.tables --check    # exit 1 naming each file and region out of date with its data
    .venv/bin/python -m benchmarks.tables --list     # the table names this script knows

A page asks for a table with a region:

    <!-- generated: NAME -->
    (what this script writes: the table, then a line naming its data files and the command that made them)
    <!-- /generated: NAME -->

A re-measurement is a data commit: a benchmark writes its file under docs/results/ (with its command, date, commit
and machine: benchmarks/common.py ``write_results``), this script rewrites the tables, and the test suite fails
while a table is out of date with its data (tests/benchmarks/test_tables.py).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

from benchmarks.alphazero_runs import run_dir as alphazero_run_dir
from benchmarks.common import RESULTS, ROOT, mean_sd as common_mean_sd
from benchmarks.versus_commit import comparisons
from recipes.common.solved import threshold

START = re.compile(r"<!-- generated: ([A-Za-z0-9_.-]+) -->")
END = "<!-- /generated: {} -->"


# =====================================================================================================
# Regions
# =====================================================================================================
class RegionError(ValueError):
    pass


def regions(text: str) -> list[tuple[str, int, int]]:
    """(name, start, end) of each region's body: text[start:end] lies between its two marker lines."""
    out = []
    pos = 0
    while (m := START.search(text, pos)) is not None:
        name = m.group(1)
        end_marker = END.format(name)
        body_start = m.end()
        end = text.find(end_marker, body_start)
        nested = START.search(text, body_start)
        if end < 0:
            line = text.count("\n", 0, m.start()) + 1
            raise RegionError(f"line {line}: region {name!r} has no closing {end_marker}")
        if nested is not None and nested.start() < end:
            line = text.count("\n", 0, nested.start()) + 1
            raise RegionError(f"line {line}: region {nested.group(1)!r} opens inside region {name!r}")
        out.append((name, body_start, end))
        pos = end + len(end_marker)
    return out


def fill(text: str, render: Callable[[str], str]) -> str:
    """``text`` with the body of every region replaced by ``render(name)`` (between blank lines), indented as its
    opening marker is (a region inside a list item stays in it)."""
    out, pos = [], 0
    for name, start, end in regions(text):
        line_start = text.rfind("\n", 0, start) + 1
        indent = re.match(r"[ \t]*", text[line_start:]).group()
        body = "\n".join(indent + line if line else "" for line in render(name).strip("\n").split("\n"))
        out += [text[pos:start], "\n\n", body, "\n\n", indent]
        pos = end
    out.append(text[pos:])
    return "".join(out)


# =====================================================================================================
# Data
# =====================================================================================================
def load(name: str) -> dict:
    return json.loads((RESULTS / name).read_text())


def load_rows(name: str) -> list[dict]:
    return [json.loads(line) for line in (RESULTS / name).read_text().splitlines() if line.strip()]


def newest(pattern: str, has: Callable[[dict], bool]) -> tuple[str, dict]:
    """The newest file (by its ``date``) among docs/results/<pattern> whose data ``has`` what is asked."""
    found = []
    for path in sorted(RESULTS.glob(pattern)):
        d = json.loads(path.read_text())
        if has(d):
            found.append((str(d.get("date") or ""), path.name, d))
    if not found:
        raise FileNotFoundError(f"no docs/results/{pattern} holds the data asked for")
    _, name, d = max(found, key=lambda t: (t[0], t[1]))
    return name, d


# =====================================================================================================
# Formatting
# =====================================================================================================
def num(x, digits: int | None = 0) -> str:
    """1,234 / 1,234.5 / — (thousands separated; −0 shown as 0; ``digits`` None: one decimal below 1,000 where
    the value is not whole)."""
    if x is None or (isinstance(x, float) and x != x):
        return "—"
    if digits is None:
        digits = 1 if abs(x) < 1000 and abs(x - round(x)) >= 0.05 else 0
    s = f"{x:,.{digits}f}"
    return s[1:] if s.startswith("-") and float(s.replace(",", "")) == 0 else s


def kilo(x) -> str:
    """Frames as 52k / 1.2M."""
    if x is None:
        return "—"
    if x >= 1e6:
        return f"{x / 1e6:.1f}M".replace(".0M", "M")
    return f"{round(x / 1e3):,}k" if x >= 1e3 else str(int(x))


def rng(xs: list, digits: int = 0, f: Callable | None = None) -> str:
    """median [min–max] over seeds; seeds that have no value (never reached a target) shown as a count."""
    vals = [x for x in xs if x is not None]
    f = f or (lambda v: num(v, digits))
    if not vals:
        return "never" if xs else "—"
    s = f(statistics.median(vals))
    if len(vals) > 1:
        s += f" [{f(min(vals))}–{f(max(vals))}]"
    if len(vals) < len(xs):
        s += f" ({len(vals)}/{len(xs)})"
    return s


def ratio(x) -> str:
    return "—" if x is None else f"{x:.2f}×"


def by_seed(values: list, seeds: list | None = None, digits: int = 0) -> str:
    """500 ×5, or 0: 500, 1: 457, ... (``seeds`` given) or 500, 457, ..."""
    if len(values) > 1 and len(set(values)) == 1:
        return f"{num(values[0], digits)} ×{len(values)}"
    if seeds is not None:
        return ", ".join(f"{s}: {num(v, digits)}" for s, v in zip(seeds, values))
    return ", ".join(num(v, digits) for v in values)


def seed_span(seeds: list[int]) -> str:
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return ("seed " if len(seeds) == 1 else "seeds ") + ", ".join(map(str, seeds))


def cell(text) -> str:
    return str(text).replace("\n", " ").replace("|", "\\|") if "\\|" not in str(text) else str(text)


def table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


class Made:
    """The data files a table was made from, for the line under it."""

    def __init__(self):
        self.files: list[tuple[str, dict]] = []
        self.groups: list[str] = []  # many files of one pattern, named once
        self.commands: dict[str, str] = {}  # a file's rows' commands in one pattern, where they are many

    def add(self, name: str, data: dict | list, command: str = "") -> None:
        """A JSON file's data, or the rows of a JSON-lines file that the table uses (each carries its own
        command, date, commit and machine); ``command``: the pattern of many rows' commands, named instead."""
        if name not in [n for n, _ in self.files]:
            self.files.append((name, data if isinstance(data, list) else [data]))
            if command:
                self.commands[name] = command

    @staticmethod
    def how(rows: list[dict], command: str = "") -> str:
        """The command(s) and date(s) of a file's data, or where it was transcribed from (its commit and machine
        are in the file); ``command`` names the commands by their pattern."""
        def distinct(key: str, show: Callable[[object], str | None]) -> list[str]:
            return [t for t in dict.fromkeys(show(r.get(key)) for r in rows) if t]

        sources = distinct("source", lambda s: s if isinstance(s, str) else None)  # "transcribed from README at …"
        commands = [f"`{command}`"] if command else \
            distinct("command", lambda c: f"`{c}`" if c and str(c).startswith("python") else None)
        dates = distinct("date", lambda d: str(d)[:10] if d else None)
        return ", ".join(p for p in [" and ".join(commands), ", ".join(dates), *sources] if p)

    def line(self, prefix: str, short: bool = False) -> str:
        """The line under a table; ``short`` (the README, read first): the files only, their commands and dates
        being on the documentation's pages and in the files."""
        parts = [f"[{name}]({prefix}{name})"
                 + ("" if short or not (how := self.how(rows, self.commands.get(name, ""))) else f" ({how})")
                 for name, rows in self.files] + self.groups
        text = "Made by `python -m benchmarks.tables` from " + ("; " if not short else ", ").join(parts) + "."
        if short:
            text += " Each file holds its commands, dates, commits and machine."
        return textwrap.fill(text, width=116, break_long_words=False, break_on_hyphens=False)


# =====================================================================================================
# The tables
# =====================================================================================================
def final_returns_data(made: Made) -> dict[tuple[str, str], dict]:
    """(recipe, env) → seeds, final, best, threshold, budget, wall: the transcribed table, replaced task by task by
    benchmarks.final_returns' own rows (docs/results/final_returns/<recipe>@<env>.jsonl) where a task has them."""
    d = load("final_returns.json")
    made.add("final_returns.json", d)
    out = {(r["recipe"], r["env"]): dict(r) for r in d["rows"]}
    for path in sorted((RESULTS / "final_returns").glob("*@*.jsonl")):
        if "-" in path.stem.split("@", 1)[1].split("-v")[-1]:  # recipe@env-<tag>: an ablation, not the defaults
            continue
        rows = {r["seed"]: r for r in load_rows(f"final_returns/{path.name}")}  # the last row of each seed
        if not rows:
            continue
        rs = [rows[s] for s in sorted(rows)]
        walls = [r["wall_s"] / 60 for r in rs]
        wall = f"{min(walls):.1f} min" if max(walls) - min(walls) < 0.1 else f"{min(walls):.1f}-{max(walls):.1f} min"
        out[(rs[0]["recipe"], rs[0]["env"])] = dict(
            recipe=rs[0]["recipe"], env=rs[0]["env"], budget=kilo(rs[0]["frames"]), seeds=[r["seed"] for r in rs],
            final=[r["final"] for r in rs], best=[r["best"] for r in rs],
            threshold=threshold(rs[0]["recipe"], rs[0]["env"]), wall_per_run=wall)
        made.add(f"final_returns/{path.name}", rs)
    return out


def final_eval_text(r: dict) -> str:
    solved = sum(v >= r["threshold"] for v in r["final"])
    env = "" if r["env"] == "CartPole-v1" else f"{r['env']}: "
    return (f"{env}final eval {by_seed(r['final'])} ({seed_span(r['seeds'])}; {solved}/{len(r['final'])} ≥ "
            f"{num(r['threshold'])}); best {by_seed(r['best'])}; {r['budget'].split(' ')[0]} frames")


def t_final_returns(made: Made) -> str:
    data = final_returns_data(made)
    rows = []
    for r in data.values():
        solved = sum(v >= r["threshold"] for v in r["final"])
        rows.append([f"`{r['recipe']}`", f"{r['env']}, {r['budget']}", by_seed(r["final"], r["seeds"]),
                     f"**{solved}/{len(r['final'])}** (≥ {num(r['threshold'])})", by_seed(r["best"]),
                     r["wall_per_run"]])
    return table(["Recipe", "Env, budget", "Final evaluation, by seed", "Solved", "Best evaluation, by seed",
                  "Wall per run"], rows)


def t_final_returns_heldout(made: Made) -> str:
    """The same defaults on seeds nobody chose them on (5-9; benchmarks.final_returns --tag heldout) beside the
    seeds 0-4 they were chosen on; a task not measured on held-out seeds yet is left out."""
    data = final_returns_data(made)
    rows, dates = [], set()
    for (recipe, env), r in data.items():
        name = f"final_returns/{recipe}@{env}-heldout.jsonl"
        if not (RESULTS / name).is_file():
            continue
        held = {h["seed"]: h for h in load_rows(name)}  # the last row of each seed
        if not held:
            continue
        hs = [held[k] for k in sorted(held)]
        dates.update(str(h.get("date"))[:10] for h in hs if h.get("date"))
        finals = [h["final"] for h in hs]
        solved = sum(v >= r["threshold"] for v in r["final"])
        solved_held = sum(v >= r["threshold"] for v in finals)
        rows.append([f"`{recipe}`", f"{env}, {r['budget']}",
                     f"{by_seed(r['final'], r['seeds'])} (**{solved}/{len(r['final'])}**)",
                     f"{by_seed(finals, [h['seed'] for h in hs])} (**{solved_held}/{len(hs)}**)"])
    made.groups.append("the files `final_returns/<recipe>@<env>-heldout.jsonl` (`python -m benchmarks.final_returns "
                       "<recipe>@<env> --seeds 5 6 7 8 9 --tag heldout`, " + ", ".join(sorted(dates)) + ")")
    return table(["Recipe", "Env, budget", "Final evaluation, seeds the defaults were chosen on (solved)",
                  "Final evaluation, held-out seeds (solved)"], rows)


RECIPE_COMMAND = re.compile(r"^python -m recipes\.([a-z_0-9]+)$")


def chapter_rows(made: Made, keep: Callable[[dict], bool]) -> list[tuple[dict, str, dict]]:
    """(row, book, final-returns entry or None) of chapters.json's rows that ``keep`` keeps."""
    chapters, book = load("chapters.json"), load("book.json")
    made.add("chapters.json", chapters)
    made.add("book.json", book)
    books = {(b["chapter"], b["algorithm"]): b for b in book["rows"]}
    finals = final_returns_data(made)
    default_env = {}
    for recipe, env in finals:
        default_env.setdefault(recipe, env)
    out = []
    for r in chapters["rows"]:
        if not keep(r):
            continue
        m = RECIPE_COMMAND.match(r["command"])
        task = (m.group(1), default_env.get(m.group(1))) if m else None
        out.append((r, books[(r["chapter"], r["algorithm"])], finals.get(task)))
    return out


def alphazero_runs_text(made: Made, label: str, short: bool, rung: str) -> str:
    """A chapter row's result from benchmarks.alphazero_runs' rows under ``label`` (its latest run of each seed):
    the final networks' win rates against pure MCTS with ``rung`` playouts and their anchored Elo."""
    name = "alphazero_gumbel_runs.jsonl"
    latest = {r["seed"]: r for r in load_rows(name) if r["label"] == label}  # file order: the last one wins
    rs = [latest[k] for k in sorted(latest)]
    made.add(name, rs)
    wins = [100 * r["ladder_win_rates"][rung] for r in rs]
    games = rs[0]["ladder_games"]
    if short:
        return (f"{seed_span(sorted(latest))}: won {span(wins).replace('.0', '')}% of {games} games against pure "
                f"MCTS-{rung}; {kilo(statistics.mean(r['frames'] for r in rs))} positions")
    return (f"{seed_span(sorted(latest))}: **won {' / '.join(num(w) for w in wins)}%** of {games} games against pure "
            f"MCTS-{rung}; anchored Elo {signed_mean_sd([r['anchored_elo'] for r in rs])}; "
            f"{span([r['wall_s'] / 60 for r in rs])} min")


def signed_mean_sd(xs: list[float]) -> str:
    """+75 ± 20: an Elo difference's mean with its sign, and the sample sd over seeds."""
    return f"{statistics.mean(xs):+.0f}" + (f" ± {statistics.stdev(xs):.0f}" if len(xs) > 1 else "")


def row_ours(made: Made, r: dict, fr: dict | None, short: bool) -> str:
    """A chapter row's Ours: from the final returns, from the runs' data it names, or as transcribed."""
    if fr:
        return final_eval_text(fr)
    src = r.get("ours_from", "")
    if src.startswith("alphazero_runs:"):
        return alphazero_runs_text(made, src.split(":", 1)[1], short, r.get("rung", "500"))
    return r["ours_short" if short else "ours"]


def command_cell(r: dict) -> str:
    return f"`{r['command']}`" + (f" {r['command_note']}" if r.get("command_note") else "")


def t_chapters(made: Made) -> str:
    """The README's table: one line per chapter, linking to its page (chapters.json "headline")."""
    d = load("chapters.json")
    made.add("chapters.json", d)
    finals = final_returns_data(made)
    rows = []
    for h in d["headline"]:
        ours = h.get("ours")
        src = h.get("ours_from")
        if src and src.startswith("final_returns:"):  # compact: the env named where the book's is another
            recipe, env = src.split(":", 1)[1].split("@")
            fr = finals[(recipe, env)]
            name, vals = env.split("-v")[0], fr["final"]
            prefix = "" if name in h["book"] else f"{name} "
            if len(set(vals)) == 1:
                n = len(vals)
                ours = f"{prefix}{vals[0]:.0f} ×{n}" if prefix else f"{vals[0]:.0f} on {n}/{n} seeds"
            else:
                ours = prefix + ", ".join(f"{v:.0f}" for v in vals)
        elif src == "distributed_scaling:ppo":
            ppo = [r for r in load_rows("distributed_scaling_halfcheetah.jsonl") if r["side"] == "ppo"]
            top = max(r["frames"] for r in ppo)  # the 1M-frame runs; seeds from the seed-repeat runs
            rs = sorted((r for r in ppo if r["frames"] == top and "--repeats" in r["command"]),
                        key=lambda r: r["seed"]) or [max(ppo, key=lambda r: r["frames"])]
            made.add("distributed_scaling_halfcheetah.jsonl", rs)
            ours = f"HalfCheetah {by_seed([r['final'] for r in rs])}"
        elif src == "deep_sea:ppo_rnd@16":
            rs = [r for r in load_rows("deep_sea.jsonl") if r["method"] == "ppo_rnd" and r["size"] == 16]
            made.add("deep_sea.jsonl", rs)
            ours = f"DeepSea {by_seed([r['final_eval_return'] for r in rs], None, 2)}"
        rows.append([f"[{h['chapter']}][{h['page']}]", h["recipe"], f"`{h['command']}`", h["book"], ours])
    return table(["Ch.", "Recipe", "Command", "Book", "Ours"], rows)


def t_chapters_all(made: Made) -> str:
    """Every chapter row in one table, one line each (ours condensed)."""
    rows = []
    for r, b, fr in chapter_rows(made, lambda r: True):
        ours = row_ours(made, r, fr, short=True)
        rows.append([r["chapter"], r["algorithm"], command_cell(r), b["book_short"], ours])
    return table(["Ch.", "Algorithm", "Command", "Book", "Ours"], rows)


def part_table(keep: Callable[[dict], bool], label: tuple[str, str] | None = ("Algorithm", "algorithm"),
               book: str = "Book", ours: str = "Ours", test: bool = False) -> Callable[[Made], str]:
    """A Part's chapter rows in full: Ch., the row's ``label`` (column header, field), Command, the book's result,
    ours (a learning recipe's from the final returns, with the row's note), and optionally the test."""
    def make(made: Made) -> str:
        rows = []
        for r, b, fr in chapter_rows(made, keep):
            text = row_ours(made, r, fr, short=False) + (f"; {r['ours_note']}" if fr and r.get("ours_note") else "")
            rows.append([r["chapter"], *([r.get(label[1], r["algorithm"])] if label else []), command_cell(r),
                         b["book"], text, *([r["test"]] if test else [])])
        return table(["Ch.", *([label[0]] if label else []), "Command", book, ours, *(["Test"] if test else [])],
                     rows)

    return make


def chapter_of(r: dict) -> int:
    return int(re.match(r"\d+", r["chapter"]).group())


def t_tabular_speed(made: Made) -> str:
    d = load("tabular_speed.json")
    made.add("tabular_speed.json", d)
    if "rows" in d:
        rows = [[r["experiment"], r["plain"], r["ours"], r["speed_up"]] for r in d["rows"]]
    else:  # benchmarks.tabular_speed's own output: the plain loop timed on some runs, scaled to 100
        def secs(x: float) -> str:
            return f"{x:.2g} s" if x < 10 else f"{num(x, 1 if x < 100 else 0)} s"

        rows = [[e["experiment"], secs(e["baseline_s_100_runs"]), secs(e["ours_s"]), f"{e['speedup']:.1f}×"]
                for e in d["experiments"]]
        if d.get("table_5_3_vs_book"):
            b = d["table_5_3_vs_book"]
            rows.append([f"**Table 5.3 against the book's own code ({num(b['book_s'])} s)**", "",
                         f"{num(b['ours_s'], 1)} s", f"**{b['speedup']:.1f}×**"])
    return table(["Experiment (100 runs per budget)", "Plain per-run loop", "Ours", "Speed-up"], rows)


def speed_rows(runs: dict, labels: dict, sides: list[str], target: float) -> list[list]:
    rows = []
    for side in sides:
        rs = runs[side]
        rows.append([labels[side], rng([r["sps"] for r in rs]), rng([r["sps_excl_eval"] for r in rs]),
                     rng([r["frames_to_target"] for r in rs], f=kilo),
                     rng([r["wall_s_to_target"] for r in rs], 1)])
    return rows


def t_dqn_speed(made: Made) -> str:
    d = load("dqn_speed.json")
    made.add("dqn_speed.json", d)
    sides = list(d["runs"])
    tg = num(d["settings"]["target"])
    rows = speed_rows(d["runs"], d["labels"], sides, d["settings"]["target"])
    for side, q in d["ratios"].items():
        rows.append([f"ratio ours / {d['labels'][side]}", ratio(q.get("sps")), ratio(q.get("sps_excl_eval")),
                     ratio(q.get("frames_to_target")), ratio(q.get("wall_s_to_target"))])
    return table(["Implementation (same hyperparameters)", "SPS", "SPS without evaluation",
                  f"frames to first eval ≥ {tg}", f"seconds to {tg}"], rows)


def ppo_speed_file(made: Made, env: str) -> dict:
    name, d = newest("ppo_speed*.json", lambda d: env in d.get("runs", {}))
    made.add(name, d)
    return d


def t_ppo_speed_cartpole(made: Made) -> str:
    d = ppo_speed_file(made, "cartpole")
    tg = num(d["settings"]["target"])
    rows = speed_rows(d["runs"]["cartpole"], d["labels"], ["ours", "plain"], d["settings"]["target"])
    q = d["ratios"]["cartpole"]
    rows.append(["ratio ours / plain", ratio(q.get("sps")), ratio(q.get("sps_excl_eval")),
                 ratio(q.get("frames_to_target")), ratio(q.get("wall_s_to_target"))])
    return table(["Implementation (same hyperparameters)", "SPS", "SPS without evaluation",
                  f"frames to first eval ≥ {tg}", f"seconds to {tg}"], rows)


SPLIT = dict(collect="collecting", env_step="of which gymnasium's step", gae="GAE", update="updates",
             eval="evaluation", checkpoint_plot="checkpoint + plot")


def split_table(d: dict, env: str) -> str:
    rows = []
    for side in ("ours", "plain"):
        rs = d["runs"][env][side]
        t = {k: statistics.median(r["timers"][k] for r in rs) for k in SPLIT}
        rows.append([d["labels"][side], rng([r["sps"] for r in rs]), *(f"{num(t[k], 1)} s" for k in SPLIT),
                     f"{num(statistics.median(r['wall_s'] for r in rs), 1)} s"])
    return table(["Implementation", "SPS", *SPLIT.values(), "wall"], rows)


def t_ppo_speed_halfcheetah(made: Made) -> str:
    d = ppo_speed_file(made, "halfcheetah")
    rows = []
    for side in ("ours", "plain"):
        rs = d["runs"]["halfcheetah"][side]
        rows.append([d["labels"][side], rng([r["sps"] for r in rs]), rng([r["wall_s"] for r in rs], 1),
                     rng([r["final_eval_return"] for r in rs]), rng([r.get("final_train_return") for r in rs])])
    q = d["ratios"]["halfcheetah"]
    rows.append(["ratio ours / plain", ratio(q.get("sps")), ratio(q.get("wall_s")), "", ""])
    return table(["Implementation (same hyperparameters)", "SPS", "wall s", "final eval return",
                  "final train return"], rows) + "\n\nWhere the time goes (seconds per run, median over seeds):\n\n" + \
        split_table(d, "halfcheetah")


def t_ppo_speed_split(made: Made) -> str:
    return split_table(ppo_speed_file(made, "cartpole"), "cartpole")


def t_ppo_speed(made: Made) -> str:
    return (t_ppo_speed_cartpole(made) + "\n\nWhere the time goes in those CartPole runs (seconds per run, median "
            "over seeds):\n\n" + t_ppo_speed_split(made) + "\n\nHalfCheetah-v5:\n\n" + t_ppo_speed_halfcheetah(made))


def overhead_table(name: str) -> Callable[[Made], str]:
    def make(made: Made) -> str:
        d = load(name)
        made.add(name, d)
        rows = []
        for piece, cases in d["ms"].items():
            before = None  # each "now" or "(...)" case against the "before" case listed above it
            for i, (case, v) in enumerate(cases.items()):
                m = statistics.median(v)
                if case.startswith("before"):
                    before = m
                rows.append([piece if i == 0 else "", case, rng(v, 3),
                             ratio(m / before) if before and not case.startswith("before") else ""])
        return table([f"Piece ({d['env']}, {d['num_envs']} envs)", "Case", "ms per call, median [min–max] over "
                      f"{d['rounds']} rounds", "× before"], rows)

    return make


PEER_TASKS = {"cartpole": ("dqn-cartpole", "ppo-cartpole"), "halfcheetah": ("ppo-halfcheetah",),
              "pong": ("dqn-pong",)}


def t_peers(group: str) -> Callable[[Made], str]:
    def make(made: Made) -> str:
        rows = []
        for task in PEER_TASKS[group]:
            name, d = newest("peers_*.json", lambda d: task in d.get("runs", {}))
            made.add(name, d)
            st = d["settings"]["task_settings"][task]
            target = st.get("target")
            runs = d["runs"][task]
            for i, side in enumerate(("ours", "sb3")):
                rs = runs[side]
                rows.append([st["title"] if i == 0 else "", d["labels"][side], kilo(rs[0]["budget"]),
                             rng([r.get("wall_s_to_target") for r in rs], 1) if target else "—",
                             rng([r["final_eval_return"] for r in rs], None),
                             rng([r["best_eval_return"] for r in rs], None),
                             rng([r["sps"] for r in rs]), rng([r["wall_s"] for r in rs], 1),
                             rng([r.get("startup_s") for r in rs], 1)])
            q = d["summary"][task]["ratios"]
            rows.append(["", "**ours / SB3** (median of per-seed ratios)", "",
                         f"**{ratio(q.get('wall_s_to_target'))}**" if target else "", "", "",
                         f"**{ratio(q.get('sps'))}**", f"**{ratio(q.get('wall_s'))}**" if q.get("wall_s") else "",
                         ""])
        tg = next((num(d["settings"]["task_settings"][t].get("target")) for t in PEER_TASKS[group]
                   if d["settings"]["task_settings"].get(t, {}).get("target")), None)
        return table(["Task", "Side", "Budget", f"Wall s to {tg}" if tg else "Wall s to target", "Final eval",
                      "Best eval", "SPS", "Whole run, s", "Start-up, s"], rows)

    return make


def t_mcts_speed(made: Made) -> str:
    d = load("mcts_speed.json")
    made.add("mcts_speed.json", d)
    rows = d["rows"]
    cases = list(dict.fromkeys(r["case"] for r in rows))
    games = sorted({r["games"] for r in rows if r["side"] == "ours"})
    out = []
    for case in cases:
        book = next((r for r in rows if r["case"] == case and r["side"] == "book"), None)
        ours = {r["games"]: r for r in rows if r["case"] == case and r["side"] == "ours" and not r.get("compile")}
        book_rate = book["sims_per_s"] if book else next(iter(ours.values()))["book_sims_per_s"]
        best = max(r["sims_per_s"] for r in ours.values())
        out.append([case, num(book_rate), *(num(ours[g]["sims_per_s"]) if g in ours else "—" for g in games),
                    f"**{best / book_rate:.0f}×**" if best / book_rate >= 10 else f"{best / book_rate:.1f}×"])
    return table(["Case (simulations per second)", "Book mcts_v2 (B = 1)", *(f"Ours B = {g}" for g in games),
                  "Best ratio"], out)


def t_mcts_ladder(made: Made) -> str:
    """The newest calibration of each board: the rungs' Elo ± standard error, MCTS-1000 at 0."""
    name = "mcts_ladder.jsonl"
    newest_rows = {r["board"]: r for r in sorted(load_rows(name), key=lambda r: r["date"])}
    rows = list(newest_rows.values())
    made.add(name, rows)
    made.groups.append("shipped to the evaluator as `modules/mcts_ladder.json`")
    rungs = sorted({int(p) for r in rows for p in r["ratings"]})
    out = []
    for r in rows:
        cells = [("0 (anchor)" if r["ratings"][str(p)] == 0 and r["se"][str(p)] == 0 else
                  f"{r['ratings'][str(p)]:+.0f} ± {r['se'][str(p)]:.0f}".replace("-", "−"))
                 if str(p) in r["ratings"] else "—" for p in rungs]
        out.append([r["board"].replace("gomoku ", "Gomoku ").replace("x", "×").replace(" k", ", k "), *cells,
                    num(r["games_per_pair"]), f"{r['seconds'] / 60:.1f} min"])
    return table(["Board", *(f"MCTS-{num(p)}" for p in rungs), "games per pair", "calibration time"], out)


def t_alphazero_search(*minutes: float, ran: str | None = None) -> Callable[[Made], str]:
    """benchmarks.alphazero_search: per variant, each seed's final anchored Elo and win rates against MCTS-500 and
    MCTS-1000, then mean ± sd; of runs of any of ``minutes``, the newest invocation that ran variant ``ran`` (side
    by side in one invocation), or (None) each setting's newest run of each seed."""
    def make(made: Made) -> str:
        return alphazero_search_table(made, minutes, ran)

    return make


def setting(r: dict) -> str:
    """A benchmarks.alphazero_search row's variant with the options its --set added (ladder games aside), and its
    evaluation simulations where they are not its training search's (a preset's, recorded since rows carry them)."""
    sets = {k: v for k, v in r.get("sets", {}).items() if k not in ("ladder_games", "eval_games")}
    if r.get("eval_simulations", r.get("num_simulations")) != r.get("num_simulations"):
        sets.setdefault("eval_simulations", r["eval_simulations"])
    extra = ", ".join(f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}"
                      for k, v in sets.items())
    return r["variant"] + (f"`, `{extra}" if extra else "")


def alphazero_search_table(made: Made, minutes: tuple[float, ...], ran: str | None) -> str:
    name = "alphazero_search.jsonl"
    rows = [r for r in load_rows(name) if r["minutes"] in minutes]
    if ran is not None:  # file order: the last invocation wins
        invocation = [(r["command"], r["date"]) for r in rows if r["variant"] == ran][-1]
        rows = [r for r in rows if (r["command"], r["date"]) == invocation]
    else:  # each setting's newest run of each seed (a seed may come from a later invocation)
        rows = list({(setting(r), r["seed"]): r for r in rows}.values())
    made.add(name, rows)
    out = []
    for v in dict.fromkeys(setting(r) for r in rows):
        rs = sorted((r for r in rows if setting(r) == v), key=lambda r: r["seed"])
        for r in rs:
            w = r["final_win_rates"]
            out.append([f"`{v}`", r["seed"], num(r["final_anchored_elo"]), f"{num(100 * w['win_rate_vs_mcts500'])}%",
                        f"{num(100 * w['win_rate_vs_mcts1000'])}%", kilo(r["frames"]), num(r["games"]),
                        f"{r['wall_s'] / 60:.1f} min", f"{r['eval_s'] / 60:.1f} min"])
        if len(rs) < 2:
            continue  # one seed: no mean to give
        elo = mean_sd([r["final_anchored_elo"] for r in rs])
        out.append([f"**`{v}`, mean ± sd**", f"{len(rs)} seeds", f"**{elo}**",
                    f"{mean_sd([100 * r['final_win_rates']['win_rate_vs_mcts500'] for r in rs])}%",
                    f"{mean_sd([100 * r['final_win_rates']['win_rate_vs_mcts1000'] for r in rs])}%",
                    kilo(statistics.mean(r["frames"] for r in rs)), "", "", ""])
    return table(["Variant", "seed", "anchored Elo (final)", "vs MCTS-500", "vs MCTS-1000", "positions", "games",
                  "wall", "of it evaluating"], out)


def span(xs: list[float]) -> str:
    """1.0-2.2, or 2.6 when every value rounds alike."""
    lo, hi = f"{min(xs):.1f}", f"{max(xs):.1f}"
    return lo if lo == hi else f"{lo}-{hi}"


def t_alphazero_gumbel_runs(made: Made) -> str:
    """Runs with --search gumbel, one row per setting: tic-tac-toe's games lost to perfect play (of 36), Gomoku's
    anchored Elo and MCTS-500/1000 win rates, Go's games won against GNU Go (and the untrained network), seed by
    seed (a setting's latest run of each seed)."""
    name = "alphazero_gumbel_runs.jsonl"
    rows, used, out = load_rows(name), [], []
    for label in dict.fromkeys(r["label"] for r in rows):
        latest = {r["seed"]: r for r in rows if r["label"] == label}  # file order: a seed's last run wins
        rs = [latest[k] for k in sorted(latest)]
        used += rs
        if "vs_minimax" in rs[0]:
            result = "lost " + " / ".join(str(r["vs_minimax"]["losses"]) for r in rs) + " of 36 to perfect play"
        elif "gnugo_win_rates" in rs[0]:
            result = "; ".join(gnugo_text(r) for r in rs)
        else:
            result = "; ".join(f"{r['anchored_elo']:+.0f} Elo, {num(100 * r['ladder_win_rates']['500'])}% / "
                               f"{num(100 * r['ladder_win_rates']['1000'])}% vs MCTS-500 / 1000" for r in rs)
        board = rs[0]["board"].replace("x", "×").replace(" k", ", k ").replace("go ", "Go ")
        out.append([board, label, seed_span([r["seed"] for r in rs]),
                    result, span([r["wall_s"] / 60 for r in rs]) + " min"])
    made.add(name, used)
    return table(["Board", "Setting", "Seeds", "Final network, seed by seed", "wall"], out)


def t_alphazero_every_line(made: Made) -> str:
    """Tic-tac-toe settings of benchmarks.alphazero_runs whose final networks benchmarks.alphazero_eval_simulations
    played against every line of perfect play: the losing moves at each simulation count, seed by seed (a run's
    latest row per count)."""
    runs_name, lines_name = "alphazero_gumbel_runs.jsonl", "alphazero_eval_simulations.jsonl"
    lines = {}  # (run directory relative to the project, simulations) → its latest row
    for r in load_rows(lines_name):
        if r.get("opponent") == "perfect play, every line":
            lines[os.path.relpath(ROOT / r["run_dir"], ROOT), r["simulations"]] = r
    sims = sorted({k[1] for k in lines})
    runs_used, lines_used, out = [], [], []
    rows = [r for r in load_rows(runs_name) if r["board"] == "3x3 k3"]
    for label in dict.fromkeys(r["label"] for r in rows):
        latest = {r["seed"]: r for r in rows if r["label"] == label}
        where = {seed: os.path.relpath(alphazero_run_dir(label, seed), ROOT) for seed in latest}
        found = {(seed, n): lines[where[seed], n] for seed in latest for n in sims
                 if (where[seed], n) in lines and lines[where[seed], n]["date"] >= latest[seed]["date"]}  # this run's
        seeds = sorted({seed for seed, _ in found})
        if not seeds:
            continue
        runs_used += [latest[seed] for seed in seeds]
        lines_used += list(found.values())
        cells = []
        for n in sims:
            got = {seed: found[seed, n]["losing_moves"] for seed in seeds if (seed, n) in found}
            bad = [f"{k} on seed {seed}" for seed, k in got.items() if k]
            cells.append("—" if not got else ", ".join(bad) if bad else "none")
        out.append([label, seed_span(seeds), *cells])
    made.add(runs_name, runs_used)
    made.add(lines_name, lines_used, "python -m benchmarks.alphazero_eval_simulations <a setting's run directories> "
             "--simulations " + " ".join(map(str, sims)))
    return table(["Setting", "Seeds", *(f"losing moves at {n} simulations" for n in sims)], out)


def t_alphazero_curve(*labels: str) -> Callable[[Made], str]:
    """Gomoku runs of benchmarks.alphazero_runs under ``labels``, seed by seed and evaluation by evaluation: the
    whole wall time, positions, anchored Elo and win rates against the ladder's rungs."""
    def make(made: Made) -> str:
        name = "alphazero_gumbel_runs.jsonl"
        rows = [r for r in load_rows(name) if r["label"] in labels]
        made.add(name, rows)
        out = []
        for r in sorted(rows, key=lambda r: r["seed"]):
            for c in r["curve"]:
                out.append([r["seed"], f"{c['wall_s'] / 60:.0f} min", kilo(c["frames"]), f"{c['anchored_elo']:+.0f}",
                            *(f"{num(100 * v)}%" for v in c["ladder_win_rates"].values())])
        rungs = rows[0]["curve"][0]["ladder_win_rates"]
        return table(["seed", "wall at the evaluation", "positions", "anchored Elo",
                      *(f"vs MCTS-{p}" for p in rungs)], out)

    return make


def gnugo_text(r: dict) -> str:
    """A Go run's final network: won w of n games against GNU Go at each level, and against θ₀ if it played it."""
    n = r["gnugo_games"]
    out = ", ".join(f"{round(v * n)} of {n} against GNU Go level {lv}" for lv, v in r["gnugo_win_rates"].items())
    if "vs_initial" in r:
        vi = r["vs_initial"]
        out += f", {vi['final vs initial'] * vi['games']:g} of {vi['games']} against the untrained network"  # ½: draw
    return "won " + out


def t_distributed_scaling(frames: int | None = None) -> Callable[[Made], str]:
    def make(made: Made) -> str:
        name = "distributed_scaling_halfcheetah.jsonl"
        rows = [r for r in load_rows(name) if "--repeats" not in r["command"]]  # seed repeats: their own table
        if frames is not None:
            rows = [r for r in rows if abs(r["frames"] - frames) < 0.05 * frames]
        made.add(name, rows)
        out = []
        for f in sorted({r["frames"] for r in rows}):
            for r in (r for r in rows if r["frames"] == f):
                side = "`recipes.ppo`, one process" if r["side"] == "ppo" else \
                    f"`recipes.distributed_ppo`, {r['num_actors']} actor{'s' if r['num_actors'] > 1 else ''}"
                bcast = r.get("broadcast_put_ms", 0) + r.get("broadcast_fetch_ms", 0) if "num_actors" in r else None
                out.append([side, kilo(f), num(r["sps"]), f"{num(r['wall_s'], 1)} s",
                            num(r.get("frames_to_target")), f"{num(r.get('wall_to_target_s'), 1)} s",
                            num(r["final"]), num(r["best"]),
                            f"{num(r['learner_update_ms'])} ms" if "learner_update_ms" in r else "—",
                            f"{num(r['rollout_wait_ms'])} ms" if "rollout_wait_ms" in r else "—",
                            f"{num(bcast, 1)} ms" if bcast is not None else "—"])
        target = num(rows[0].get("target"))
        return table(["Side (64 envs in all)", "frames", "env frames/s", "wall", f"frames to {target}",
                      f"wall to {target}", "final eval", "best eval", "learner update per iteration",
                      "waiting for rollouts", "broadcast"], out)

    return make


def mean_sd(xs: list, digits: int = 0) -> str:
    """mean ± sample standard deviation over seeds, in the tables' number style."""
    return common_mean_sd(xs, lambda v: num(v, digits))


def t_distributed_parity(env: str) -> Callable[[Made], str]:
    """One process against 2 Ray actors, seed by seed (benchmarks.distributed_scaling --repeats: the runs whose
    command asked for several seeds), then mean ± sd of each column."""
    def make(made: Made) -> str:
        name = f"distributed_scaling_{env}.jsonl"
        rows = [r for r in load_rows(name) if "--repeats" in r["command"]]
        made.add(name, rows)
        sides = [("ppo", "one process"), *((f"ray×{a}", f"{a} Ray actors")
                                           for a in sorted({r["num_actors"] for r in rows if "num_actors" in r}))]
        seeds = sorted({r["seed"] for r in rows})
        get = {(r["side"], r["seed"]): r for r in rows}
        out = []
        for key, label in sides:
            rs = [get[(key, s)] for s in seeds if (key, s) in get]
            for r in rs:
                out.append([label, r["seed"], num(r["final"]), num(r["best"]), num(r["sps"]),
                            f"{num(r['wall_s'] / 60, 1)} min", num(r["load"][0], 1)])
            out.append([f"**{label}, mean ± sd**", f"{len(rs)} seeds", f"**{mean_sd([r['final'] for r in rs])}**",
                        mean_sd([r["best"] for r in rs]), mean_sd([r["sps"] for r in rs]),
                        f"{mean_sd([r['wall_s'] / 60 for r in rs], 1)} min", ""])
        frames = kilo(rows[0]["frames"]) if rows else "—"
        return table([f"Side ({frames} frames each)", "seed", "final eval", "best eval", "env frames/s", "wall",
                      "load at the end (1 min)"], out)

    return make


def t_deep_sea(made: Made) -> str:
    name = "deep_sea.jsonl"
    rows = load_rows(name)
    made.add(name, rows)
    out = []
    keys = sorted({(r["size"], r["method"]) for r in rows}, key=lambda k: (k[0], list(METHODS_ORDER).index(k[1])))
    for size, method in keys:
        rs = sorted((r for r in rows if r["size"] == size and r["method"] == method), key=lambda r: r["seed"])
        solved = sum(r["final_eval_return"] >= 0.9 for r in rs)
        out.append([size, method, f"{solved}/{len(rs)}", rng([r["frames_to_solve"] for r in rs]),
                    ", ".join(num(r["final_eval_return"], 2) for r in rs), num(rs[0]["budget"])])
    return table(["N", "method", "solved (final ≥ 0.9)", "frames to solve, median [min–max]",
                  "final eval per seed", "budget"], out)


def t_pg_lr_anneal(made: Made) -> str:
    d = load("ablation_pg_lr_anneal.json")
    made.add("ablation_pg_lr_anneal.json", d)
    rows = [[r["label"], by_seed(r["constant_lr"]["final"], r["constant_lr"]["seeds"], None),
             ", ".join(num(v, None) for v in r["annealed"]["final"])] for r in d["rows"]]
    return table(["Recipe", "Constant lr, by seed", "Annealed (the defaults), same seeds"], rows)


def t_linear_mc_alpha(made: Made) -> str:
    d = load("ablation_linear_mc_alpha.json")
    made.add("ablation_linear_mc_alpha.json", d)
    rows = []
    for r in d["rows"]:
        vals = (", ".join(num(v, None) for v in r["final"]) if r["seeds"] == list(range(5))
                else ", ".join(f"{s}: {num(v, None)}" for s, v in zip(r["seeds"], r["final"])))
        rows.append([f"**{r['label']}**", f"**{vals}**"] if r.get("default") else [r["label"], vals])
    return table(["α, truncation", "Final evaluation (seeds 0-4, or the seeds named)"], rows)


def t_actor_critic_changes(made: Made) -> str:
    d = load("ablation_actor_critic.json")
    made.add("ablation_actor_critic.json", d)
    rows = [[r["label"], ", ".join(f"{s}: {num(v, None)}" for s, v in zip(r["seeds"], r["final"]))]
            for r in d["rows"]]
    return table(["Change (lr 3e-4, 200k frames)", "Final evaluation, by seed"], rows)


def t_montezuma_cpu(made: Made) -> str:
    d = load("montezuma_cpu.json")
    made.add("montezuma_cpu.json", d)
    rows = [[r["side"], r["frames"], r["wall"], r["score"], r["rooms_visited"]] for r in d["rows"]]
    return table(["", "frames (agent steps)", "wall", "score (final eval, 3 episodes)", "rooms visited per episode"],
                 rows)


def t_distributed_ppo_results(made: Made) -> str:
    """Chapter 12's row, then one row per distributed_scaling run (HalfCheetah-v5, the sides one after the other)."""
    out = part_table(lambda r: chapter_of(r) == 12, label=None,
                     book="Book (final eval, 3 seeds, 4M steps per actor)")(made)
    name = "distributed_scaling_halfcheetah.jsonl"
    rows = [r for r in load_rows(name) if "--repeats" not in r["command"]]  # seed repeats: a table of their own
    made.add(name, rows)
    for command in dict.fromkeys(r["command"] for r in rows):
        rs = [r for r in rows if r["command"] == command]
        target = num(rs[0].get("target"))
        sides = []
        for r in sorted(rs, key=lambda r: -r.get("num_actors", 0)):
            who = (f"{r['num_actors']} actor{'s' if r['num_actors'] > 1 else ''}" if "num_actors" in r
                   else "one process")
            reach = (f", {target} first reached at {kilo(r['frames_to_target'])} frames, "
                     f"{num(r['wall_to_target_s'], 1)} s" if r.get("frames_to_target") else "")
            sides.append(f"{who} final eval {num(r['final'])}{reach}")
        seeds = sorted({r["seed"] for r in rs})
        out += (f"\n| 12 | `{command}` (HalfCheetah-v5, 64 envs in all, {kilo(rs[0]['frames'])} frames a side) | — | "
                f"{seed_span(seeds)}: " + "; ".join(sides) + " |")
    return out


def transcribed(name: str) -> Callable[[Made], str]:
    """A table kept as data as it was written (``header`` and ``rows``), e.g. history transcribed from the README."""
    def make(made: Made) -> str:
        d = load(name)
        made.add(name, d)
        return table(d["header"], d["rows"])

    return make


METHODS_ORDER = ("ppo", "ppo_rnd", "ppo_rnd_no_int")


def t_ppo_halfcheetah(made: Made) -> str:
    rows = load_rows("distributed_scaling_halfcheetah.jsonl")
    alone = max((r for r in rows if r["side"] == "ppo"), key=lambda r: r["frames"])
    made.add("distributed_scaling_halfcheetah.jsonl", [alone])
    name, peers = newest("peers_*.json", lambda d: "ppo-halfcheetah" in d.get("runs", {}))
    made.add(name, peers)
    sb = [r for r in peers["runs"]["ppo-halfcheetah"]["ours"]]
    out = [[f"`recipes.ppo --env HalfCheetah-v5`, seed {alone['seed']}, alone on the machine (the one-process side "
            f"of `benchmarks.distributed_scaling`)", f"**{num(alone['final'])}**", num(alone["best"]),
            f"{alone['wall_s'] / 60:.1f} min", num(alone["sps"])]]
    for r in sb:
        out.append([f"the same recipe, seed {r['seed']}, in the Stable-Baselines3 comparison (`benchmarks.peers`)",
                    num(r["final_eval_return"]), num(r["best_eval_return"]), f"{r['wall_s'] / 60:.1f} min",
                    num(r["sps"])])
    return table([f"Run ({kilo(alone['frames'])} steps)", "final eval", "best eval", "wall time", "SPS"], out)


def t_versus_commit(made: Made) -> str:
    """benchmarks.versus_commit: whole default runs and the overhead benchmark's pieces, this tree against a base
    commit's, back to back (median [min–max] over repetitions)."""
    name, d = newest("versus_*.json", lambda d: "cases" in d and "commits" in d)
    made.add(name, d)
    this, base = d["commits"].get("this"), d["commits"].get("base")
    rows = []
    for c in comparisons(d):
        digits = 3 if c["unit"] == "ms" else 1
        label = f"overhead, {c['label']}" if c["evals"] is None else f"`{' '.join(['python -m', *c['args']])}`"
        evals = "" if c["evals"] is None else " \\| ".join(
            ", ".join(num(v, 1) for v in c["evals"][side]) for side in ("this", "base"))
        rows.append([label, f"{rng(c['this'], digits)} {c['unit']}", f"{rng(c['base'], digits)} {c['unit']}",
                     ratio(statistics.median(c["this"]) / statistics.median(c["base"])), evals])
    return table(["Case", f"this ({this})", f"base ({base})", "this / base", "final eval (this \\| base)"], rows)


TABLES: dict[str, Callable[[Made], str]] = {
    # the README's chapter table: one line per chapter row, the learning rows' results from final_returns
    "chapters": t_chapters,
    "chapters_all": t_chapters_all,
    "final_returns": t_final_returns,
    "final_returns_heldout": t_final_returns_heldout,
    "pg_lr_anneal": t_pg_lr_anneal,
    "linear_mc_alpha": t_linear_mc_alpha,
    "actor_critic_changes": t_actor_critic_changes,
    # the Part tables, with the book's result and ours in full
    "tabular_results": part_table(lambda r: chapter_of(r) <= 5),
    "value_based_results": part_table(lambda r: 6 <= chapter_of(r) <= 8),
    "policy_gradient_results": part_table(lambda r: 9 <= chapter_of(r) <= 11),
    "distributed_ppo_results": t_distributed_ppo_results,
    "rnd_results": part_table(lambda r: chapter_of(r) == 13, label=None),
    "mcts_results": part_table(lambda r: chapter_of(r) == 14 and not r["algorithm"].startswith("AlphaZero")),
    "alphazero_results": part_table(lambda r: r["algorithm"].startswith("AlphaZero"), label=("Board", "board"),
                                    ours="Ours (details below)"),
    # benchmarks
    "tabular_speed": t_tabular_speed,
    "dqn_speed": t_dqn_speed,
    "ppo_speed": t_ppo_speed,
    "ppo_speed_cartpole": t_ppo_speed_cartpole,
    "ppo_speed_split": t_ppo_speed_split,
    "ppo_speed_halfcheetah": t_ppo_speed_halfcheetah,
    "ppo_halfcheetah": t_ppo_halfcheetah,
    "overhead": overhead_table("overhead_cartpole.json"),
    "overhead_cartpole": overhead_table("overhead_cartpole.json"),
    "overhead_halfcheetah": overhead_table("overhead_halfcheetah.json"),
    "peers": t_peers("cartpole"),
    "peers_cartpole": t_peers("cartpole"),
    "peers_halfcheetah": t_peers("halfcheetah"),
    "peers_pong": t_peers("pong"),
    "mcts_speed": t_mcts_speed,
    "mcts_ladder": t_mcts_ladder,
    "alphazero_search": t_alphazero_search(5, ran="puct"),
    "alphazero_search_caps": t_alphazero_search(5, ran="gumbel-caps"),
    "alphazero_goal_6x6": t_alphazero_search(18, 18.5),
    "alphazero_gumbel_runs": t_alphazero_gumbel_runs,
    "alphazero_every_line": t_alphazero_every_line,
    "alphazero_goal_8x8": t_alphazero_curve("8×8, Gumbel, 90 minutes", "8×8, Gumbel, 30 minutes"),
    "distributed_scaling": t_distributed_scaling(),
    "distributed_scaling_300k": t_distributed_scaling(300_000),
    "distributed_scaling_1m": t_distributed_scaling(1_000_000),
    "distributed_parity_halfcheetah": t_distributed_parity("halfcheetah"),
    "distributed_parity_cartpole": t_distributed_parity("cartpole"),
    "deep_sea": t_deep_sea,
    "montezuma_cpu": t_montezuma_cpu,
    "versus_commit": t_versus_commit,
    # history (docs/changelog.md), kept as it was measured
    "issue14_history": transcribed("history_issue14.json"),
}


def render(name: str, page: Path) -> str:
    """Table ``name`` as it belongs on ``page``: the table, then the line naming its data and command."""
    if name not in TABLES:
        raise KeyError(f"unknown table {name!r}; known: {', '.join(TABLES)}")
    made = Made()
    body = TABLES[name](made)
    prefix = os.path.relpath(RESULTS, page.resolve().parent).replace(os.sep, "/") + "/"
    return body + "\n\n" + made.line(prefix, short=page.name == "README.md")


# =====================================================================================================
# Pages
# =====================================================================================================
def pages(root: Path = ROOT) -> list[Path]:
    return [p for p in [root / "README.md", *sorted((root / "docs").rglob("*.md"))] if p.is_file()]


def updated(path: Path) -> tuple[str, str, list[str]]:
    """(old text, new text, names of the regions whose body changes)."""
    text = path.read_text()
    stale = []

    def one(name: str) -> str:
        new = render(name, path)
        return new

    new_text = fill(text, one)
    if new_text != text:
        for (name, s, e), (_, s2, e2) in zip(regions(text), regions(new_text)):
            if text[s:e] != new_text[s2:e2]:
                stale.append(name)
    return text, new_text, stale


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.tables", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--check", action="store_true", help="change nothing; exit 1 if a region is out of date")
    p.add_argument("--list", action="store_true", help="print the table names and exit")
    p.add_argument("files", nargs="*", type=Path, help="pages to process (default README.md and docs/**/*.md)")
    args = p.parse_args(argv)
    if args.list:
        print("\n".join(TABLES))
        return 0
    bad = 0
    for path in args.files or pages():
        try:
            old, new, stale = updated(path)
        except (RegionError, KeyError, FileNotFoundError) as e:
            print(f"{path}: {e}", file=sys.stderr)
            bad = 1
            continue
        rel = path.resolve().relative_to(ROOT) if path.resolve().is_relative_to(ROOT) else path
        if args.check:
            for name in stale:
                print(f"{rel}: region {name!r} is out of date with its data; run python -m benchmarks.tables",
                      file=sys.stderr)
                bad = 1
        elif new != old:
            path.write_text(new)
            print(f"{rel}: rewrote {', '.join(stale)}")
    return bad


if __name__ == "__main__":
    sys.exit(main())
