"""Smoke test of benchmarks/dqn_speed.py: --quick runs in-process and prints the tables with finite numbers."""

import json
import math
import re

from benchmarks import dqn_speed
from recipes.common import learning

SIDES = ["ours", "plain8", "plain1"]


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def test_quick_prints_tables_with_finite_numbers(tmp_path, capsys):
    methods = {name: getattr(learning.Trainer, name) for name in ("batches", "_evaluate", "save", "plot")}
    out = tmp_path / "dqn_speed.json"
    result = dqn_speed.main(["--quick", "--out", str(out)])
    printed = capsys.readouterr().out
    assert json.loads(out.read_text()) == json.loads(json.dumps(result, default=str))
    assert all(getattr(learning.Trainer, n) is f for n, f in methods.items())  # the timers are removed again

    lines = printed.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| implementation | SPS"))
    rows = [cells(line) for line in lines[start + 2:start + 7]]
    labels = [result["labels"][s] for s in SIDES]
    assert [r[0] for r in rows[:3]] == labels
    assert [r[0] for r in rows[3:]] == [f"ratio ours / {label}" for label in labels[1:]]
    for r in rows[:3]:
        sps, sps_excl_eval, wall = (float(r[i]) for i in (1, 2, 3))
        assert 0 < sps <= sps_excl_eval and wall > 0 and math.isfinite(float(r[6]))  # best eval return
    for r in rows[3:]:
        assert float(r[1].rstrip("×")) > 0 and float(r[2].rstrip("×")) > 0

    for side in SIDES:
        runs = result["runs"][side]
        assert len(runs) == 1 and runs[0]["frames"] >= 1536 and runs[0]["updates"] > 0
        assert runs[0]["eval_history"] and all(t >= 0 for t in runs[0]["timers"].values())
        assert sum(runs[0]["timers"].values()) <= runs[0]["wall_s"] * 1.05
        pieces = result["pieces"][side]
        for key, _, _ in dqn_speed.PIECES:
            assert math.isfinite(pieces[key]) and pieces[key] > 0, (side, key)
    # the pieces table: one row per piece and suggestion, a number in every side's column
    start = next(i for i, line in enumerate(lines) if line.startswith("| piece |"))
    piece_rows = [cells(line) for line in lines[start + 2:start + 2 + len(dqn_speed.PIECES)]]
    assert [r[0] for r in piece_rows] == [label for _, label, _ in dqn_speed.PIECES]
    for r in piece_rows:
        assert all(math.isfinite(float(c)) and float(c) > 0 for c in r[1:4])
    assert re.search(r"loadavg at start [\d.]+ [\d.]+ [\d.]+, at end", printed)
