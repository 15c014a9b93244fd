"""Smoke test of benchmarks/atari_replay_memory.py: 20k transitions in-process, sane memory and timings."""

import json

from benchmarks import atari_replay_memory

FRAME = 84 * 84


def test_small_fill_reports_one_frame_per_transition(tmp_path, capsys):
    out = tmp_path / "atari_replay_memory.json"
    result = atari_replay_memory.main(["--transitions", "20000", "--num-envs", "4", "--report-every", "5000",
                                       "--sample-batches", "50", "--out", str(out)])
    printed = capsys.readouterr().out
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    assert result["transitions"] == 20000 and result["written"] == 20200  # 1% overfill wraps the rings
    assert result["sampleable"] == 20000 and result["samples_match_stream"]
    rows = result["reports"]
    written = [r["written"] for r in rows]  # a report after the first batch past each 5000
    assert len(rows) == 5 and written == sorted(written) and written[-1] == 20200
    assert all(r["peak_rss"] >= r["rss"] > 0 for r in rows) and rows[-1]["rss"] > rows[0]["rss"]
    # One 84×84 frame per transition plus ~0.3% spare frames and ~120 bytes of small keys and frame ids.
    assert FRAME < result["allocated_per_transition"] < 1.01 * FRAME + 200
    assert 0.8 * FRAME < result["rss_per_transition"] < 2 * FRAME  # RSS growth includes a few MB of temporaries
    assert result["sample_us_median"] > 0  # measured, not bounded: a loaded machine makes any bound flaky
    assert result["passed"] and result["process_under_goal"]
    assert "PASS: the buffer" in printed and "bytes per transition" in printed
