"""Atomic checkpoints: round trip, meta checks, corrupt and missing files, a crash mid-write."""

import io
import os

import pytest
import torch

from recipes.common import checkpoint as ckpt
from recipes.common.checkpoint import CheckpointError, load_checkpoint, save_checkpoint

META = {"recipe": "q_learning", "env": "service-dog", "seed": 0}


def state(value=1.0):
    return {
        "q": torch.full((5, 6), value, dtype=torch.float64),
        "step": 12,
        "nested": {
            "visits": torch.arange(30).reshape(5, 6),
            "legal": torch.eye(3, dtype=torch.bool),
            "deeper": {"returns": [torch.tensor([1.5, -2.0]), 3], "name": "run-α"},
        },
        "generator": torch.Generator().manual_seed(3).get_state(),
    }


def assert_same(a, b):
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b)
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys()
        for k in a:
            assert_same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b)
        for x, y in zip(a, b):
            assert_same(x, y)
    else:
        assert a == b and type(a) is type(b)


def test_round_trip(tmp_path):
    path = tmp_path / "deep" / "dir" / "ckpt.pt"  # parents are created
    assert save_checkpoint(path, state(), META) == path
    assert_same(load_checkpoint(path), state())
    assert_same(load_checkpoint(path, expect=META), state())
    assert_same(load_checkpoint(str(path), expect={"recipe": "q_learning"}), state())


def test_assert_same_can_fail():
    with pytest.raises(AssertionError):
        assert_same(state(1.0), state(2.0))
    with pytest.raises(AssertionError):
        assert_same({"x": torch.zeros(2)}, {"x": torch.zeros(2, dtype=torch.float64)})


def test_save_overwrites_and_leaves_only_the_checkpoint(tmp_path):
    path = tmp_path / "ckpt.pt"
    save_checkpoint(path, state(1.0), META)
    save_checkpoint(path, state(2.0), META)
    assert_same(load_checkpoint(path), state(2.0))
    assert sorted(os.listdir(tmp_path)) == ["ckpt.pt"]


@pytest.mark.parametrize(
    "expect,key",
    [
        ({"recipe": "sarsa"}, "recipe"),
        ({"env": "student"}, "env"),
        ({"recipe": "q_learning", "env": "casino"}, "env"),
        ({"algorithm": "dqn"}, "algorithm"),  # a key the checkpoint does not have
    ],
)
def test_meta_mismatch_names_the_key(tmp_path, expect, key):
    path = save_checkpoint(tmp_path / "ckpt.pt", state(), META)
    with pytest.raises(CheckpointError) as e:
        load_checkpoint(path, expect=expect)
    assert f"{key}=" in str(e.value) and repr(expect[key]) in str(e.value)


def _valid_bytes():
    buf = io.BytesIO()
    torch.save({"meta": META, "state": state()}, buf)
    return buf.getvalue()


@pytest.mark.parametrize(
    "content",
    [
        pytest.param(lambda: _valid_bytes()[: len(_valid_bytes()) // 2], id="truncated"),
        pytest.param(lambda: _valid_bytes()[:-1], id="last-byte-missing"),
        pytest.param(lambda: b"\x00\xffnot a checkpoint" * 100, id="garbage"),
        pytest.param(lambda: b"", id="empty"),
        pytest.param(lambda: b"\x80\x04K*.", id="pickle-of-an-int"),
    ],
)
def test_corrupt_file_raises_checkpoint_error(tmp_path, content):
    path = tmp_path / "ckpt.pt"
    path.write_bytes(content())
    with pytest.raises(CheckpointError, match="ckpt.pt"):
        load_checkpoint(path, expect=META)


@pytest.mark.parametrize("blob", [[1, 2, 3], {"state": {}}, {"meta": META}])
def test_a_torch_file_that_is_not_a_checkpoint(tmp_path, blob):
    path = tmp_path / "other.pt"
    torch.save(blob, path)
    with pytest.raises(CheckpointError, match="not a checkpoint"):
        load_checkpoint(path)


@pytest.mark.parametrize("where", ["missing", "directory"])
def test_missing_checkpoint(tmp_path, where):
    path = tmp_path / "nope.pt"
    if where == "directory":
        path.mkdir()
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(path)


@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_crash_mid_write_keeps_the_previous_checkpoint(tmp_path, monkeypatch, exc):
    path = save_checkpoint(tmp_path / "ckpt.pt", state(1.0), META)
    before = path.read_bytes()
    head = _valid_bytes()[:100]

    def torn_save(obj, f, *args, **kwargs):
        f.write(head)  # some bytes reach the disk, then the write dies
        raise exc

    monkeypatch.setattr(ckpt.torch, "save", torn_save)
    with pytest.raises(type(exc)) as e:
        save_checkpoint(path, state(2.0), META)
    assert e.value is exc
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert_same(load_checkpoint(path, expect=META), state(1.0))
    assert sorted(os.listdir(tmp_path)) == ["ckpt.pt"], "no temporary file may be left behind"


def test_crash_on_the_first_write_leaves_nothing(tmp_path, monkeypatch):
    def torn_save(obj, f, *args, **kwargs):
        f.write(b"PK\x03\x04")
        raise OSError("no space left on device")

    monkeypatch.setattr(ckpt.torch, "save", torn_save)
    with pytest.raises(OSError):
        save_checkpoint(tmp_path / "ckpt.pt", state(), META)
    assert os.listdir(tmp_path) == []
    with pytest.raises(CheckpointError):
        load_checkpoint(tmp_path / "ckpt.pt")


def test_crash_at_the_rename_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    path = save_checkpoint(tmp_path / "ckpt.pt", state(1.0), META)

    def failing_replace(src, dst):
        raise OSError("rename failed")

    monkeypatch.setattr(ckpt.os, "replace", failing_replace)
    with pytest.raises(OSError, match="rename failed"):
        save_checkpoint(path, state(2.0), META)
    monkeypatch.undo()
    assert_same(load_checkpoint(path), state(1.0))
    assert sorted(os.listdir(tmp_path)) == ["ckpt.pt"]
