"""Smoke test of benchmarks/az_replay_memory.py: a few thousand Go positions in-process, compact and sampleable."""

import json

from benchmarks import az_replay_memory


def test_small_fill_is_compact_and_samples_the_network_planes(tmp_path, capsys):
    out = tmp_path / "az_replay_memory.json"
    result = az_replay_memory.main(["--positions", "3000", "--chunk", "1000", "--out", str(out)])
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    assert result["positions"] == 3000
    # 8 boards of int8 stones, π as float16 over 82 actions, z, the to-play flag: 648 + 164 + 4 + 1 bytes
    assert result["bytes_per_position"] == 8 * 81 + 2 * 82 + 4 + 1
    assert result["observation_shape"] == [1024, 17, 9, 9]
    assert result["peak_rss"] >= result["rss_before"] > 0 and result["pass"]
    assert "PASS: peak RSS" in capsys.readouterr().out
