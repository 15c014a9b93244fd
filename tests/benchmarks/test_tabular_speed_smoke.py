"""Smoke test of benchmarks/tabular_speed.py: --quick runs in-process and writes a JSON of positive timings."""

import json

from benchmarks import tabular_speed


def test_quick_writes_json_with_positive_numbers(tmp_path):
    out = tmp_path / "tabular_speed.json"
    result = tabular_speed.main(["--quick", "--out", str(out)])
    data = json.loads(out.read_text())
    assert data == json.loads(json.dumps(result))
    rows = data["experiments"]
    assert [r["experiment"].split()[1] for r in rows] == ["4.3", "5.1", "5.2", "5.3", "5.4"]
    for r in rows:
        for key in ("baseline_s", "baseline_s_100_runs", "ours_s", "speedup"):
            assert r[key] > 0, (r["experiment"], key, r[key])
        assert r["baseline_s_100_runs"] >= r["baseline_s"]
        for check in r["check"].values():
            assert set(check["ours"]) == {"room1", "room2", "room3", "outside"}
