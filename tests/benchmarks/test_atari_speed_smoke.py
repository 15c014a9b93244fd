"""Smoke test of benchmarks/atari_speed.py: --quick runs in-process and prints the tables with finite numbers."""

import json
import math

from benchmarks import atari_speed


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def test_quick_prints_throughput_table(tmp_path, capsys):
    out = tmp_path / "atari_speed.json"
    result = atari_speed.main(["--quick", "--out", str(out)])
    printed = capsys.readouterr().out
    assert json.loads(out.read_text()) == json.loads(json.dumps(result, default=str))

    lines = printed.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| case | agent steps/s"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append(cells(line))
    expected = ["(a)", "(a')", "(b)", "(b')"]
    if result["train_skipped"] is None:  # modules/frame_replay.py imports: (c) runs
        expected += ["(c)", "(c)"]
    assert [r[0].split()[0] for r in rows] == expected
    for r in rows:
        sps, ms, ratio = float(r[1].split()[0]), float(r[2]), float(r[3])
        assert sps > 0 and ms > 0 and ratio > 0 and all(map(math.isfinite, (sps, ms, ratio)))
    assert float(rows[0][3]) == 1.0
    if result["train_skipped"] is None:
        train = result["train"]
        assert train["frames"] >= 96 and train["updates"] > 0
        assert all(t >= 0 for t in train["timers"].values())
        for key, _ in atari_speed.PIECES:
            assert math.isfinite(result["pieces"][key]) and result["pieces"][key] > 0, key
        assert "Where (c)'s" in printed and "| piece | ms |" in printed
