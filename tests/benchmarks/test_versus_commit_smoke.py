"""benchmarks/versus_commit.py runs a case in both trees and writes its numbers (timings are not checked); here
the "base" is this checkout itself, so both sides must give the same final evaluation."""

import json
from pathlib import Path

import pytest

from benchmarks import versus_commit

ROOT = Path(__file__).resolve().parents[2]


def test_versus_commit_runs_a_case_in_both_trees(tmp_path, capsys):
    out = versus_commit.main(["--base", str(ROOT), "--cases", "ppo_book", "--reps", "1", "--quick",
                              "--out", str(tmp_path / "v.json")])
    reps = out["cases"]["ppo_book"]["reps"]
    assert reps["this"][0]["final_eval"] == reps["base"][0]["final_eval"]
    assert reps["this"][0]["wall_time_s"] > 0 and reps["this"][0]["paths"]["loss"]["fast"]
    assert json.loads((tmp_path / "v.json").read_text())["commits"]["this"] == out["commits"]["base"]
    assert "ppo_book" in capsys.readouterr().out


def test_versus_commit_refuses_a_folder_that_is_not_a_checkout(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        versus_commit.main(["--base", str(tmp_path)])
    assert e.value.code == 2
    assert "not a checkout of this project" in capsys.readouterr().err
