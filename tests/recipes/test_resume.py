"""A run killed at any point and resumed with --resume finishes exactly as the uninterrupted run does: same
evaluations, same update count, bit-identical network weights (learning.py's determinism contract)."""

import dataclasses
import json
import os
import signal
import subprocess
import time

import pytest
import torch

from recipes import dqn, prioritized_dqn
from tests.conftest import PYTHON, ROOT

OPTIONS = dict(total_frames=4096, checkpoint_every=1024, eval_every=1024, learning_starts=256, frames_per_batch=128,
               seed=3, eval_episodes=2, hidden=(32, 32))


def argv(options: dict) -> list[str]:
    out = []
    for k, v in options.items():
        out += [f"--{k.replace('_', '-')}", *map(str, v if isinstance(v, tuple) else [v])]
    return out


def summary(run_dir) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


def final_state(run_dir) -> dict:
    return torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=False)["state"]


def assert_same_run(a_dir, b_dir):
    a, b = summary(a_dir), summary(b_dir)
    for key in ("frames", "updates", "final_eval_return", "best_eval_return", "eval_history"):
        assert a[key] == b[key], key
    sa, sb = final_state(a_dir), final_state(b_dir)
    assert sa["loss"].keys() == sb["loss"].keys()
    for k in sa["loss"]:  # θ and θ⁻
        assert torch.equal(sa["loss"][k], sb["loss"][k]), k
    assert sa["trainer"]["train_returns"] == sb["trainer"]["train_returns"]
    assert torch.equal(sa["explore"]["eps"], sb["explore"]["eps"])
    if "target_sync" in sa:
        assert sa["target_sync"] == sb["target_sync"]


class Crash(Exception):
    """Stands for a crash in the middle of a batch (between two gradient steps)."""


def crash_after(updates: int, then=None):
    """An after_update hook that raises Crash in the given gradient update (after ``then``, e.g. PER's)."""
    count = [0]

    def after_update(cfg, buffer, sample, *progress):
        if then is not None:
            then(cfg, buffer, sample, *progress)
        count[0] += 1
        if count[0] == updates:
            raise Crash

    return after_update


@pytest.mark.slow
def test_sigkill_then_resume_equals_the_uninterrupted_run(tmp_path):
    """Run B is a real process killed with SIGKILL once checkpoint.pt holds ≥ 2048 frames (possibly while it
    writes the next one), then resumed with the same command plus --resume."""
    a_dir, b_dir = tmp_path / "a", tmp_path / "b"
    dqn.train(dqn.Config(**OPTIONS, run_dir=str(a_dir), logger="none", quiet=True))

    cmd = [PYTHON, "-m", "recipes.dqn", *argv(OPTIONS), "--run-dir", str(b_dir), "--logger", "none", "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    killed_at, deadline = None, time.monotonic() + 120
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            ckpt = b_dir / "checkpoint.pt"
            if ckpt.exists():
                try:
                    frames = torch.load(ckpt, map_location="cpu", weights_only=False)["state"]["trainer"]["frames"]
                except Exception:  # noqa: BLE001 (replaced while we opened it: try again)
                    frames = 0
                if frames >= 2048:
                    os.kill(proc.pid, signal.SIGKILL)
                    killed_at = frames
                    break
            time.sleep(0.01)
    finally:
        if proc.poll() is None and killed_at is None:
            proc.kill()
        proc.communicate(timeout=60)
    assert killed_at is not None, "run B finished (or hung) before it could be killed"
    assert proc.returncode == -signal.SIGKILL
    assert not (b_dir / "summary.json").exists() and killed_at < OPTIONS["total_frames"]

    resumed = subprocess.run([*cmd, "--resume", str(b_dir)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert_same_run(a_dir, b_dir)
    assert summary(b_dir)["frames"] == OPTIONS["total_frames"]


# In-process variants of the test above, small enough for every test run: 16 batches of 64 frames, checkpoints
# every 256 frames, the crash raised from after_update between two gradient steps.
SMALL = dict(OPTIONS, total_frames=1024, checkpoint_every=256, eval_every=512, learning_starts=128,
             frames_per_batch=64, eval_episodes=1, hidden=(16, 16))


def per_train(cfg, **kw):
    """prioritized_dqn.train with another after_update (it passes update_priorities itself)."""
    if getattr(cfg, "beta_frames", 0) is None:  # a β horizon left to its default: the run's length
        cfg = dataclasses.replace(cfg, beta_frames=cfg.total_frames)
    return dqn.train(cfg, recipe="prioritized_dqn", make_loss=prioritized_dqn.double_dqn.make_loss,
                     make_buffer=prioritized_dqn.make_buffer, draw_minibatches=prioritized_dqn.draw_minibatches, **kw)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """Run A of each recipe, to SMALL's total_frames without a break (made once, on first use)."""
    runs = {}

    def get(mod):
        if mod not in runs:
            runs[mod] = tmp_path_factory.mktemp(mod.__name__.rsplit(".", 1)[-1]) / "a"
            mod.train(mod.Config(**SMALL, run_dir=str(runs[mod]), logger="none", quiet=True))
        return runs[mod]

    return get


@pytest.mark.parametrize("mod", [dqn, prioritized_dqn], ids=["dqn", "prioritized_dqn"])
def test_crash_mid_batch_then_resume_equals_the_uninterrupted_run(mod, uninterrupted, tmp_path):
    """PER adds state: the sum/min trees, the max priority, β, and numpy's RNG (TorchRL's CPU sampler draws there)."""
    b_dir = tmp_path / "b"
    cfg = mod.Config(**SMALL, run_dir=str(b_dir), logger="none", quiet=True)
    # D is ready after 2 batches, then 16 updates per batch: update 150 is in the batch after frame 640
    with pytest.raises(Crash):
        if mod is dqn:
            dqn.train(cfg, after_update=crash_after(150))
        else:
            per_train(cfg, after_update=crash_after(150, then=prioritized_dqn.update_priorities))
    assert final_state(b_dir)["trainer"]["frames"] == 512 and final_state(b_dir)["trainer"]["updates"] == 7 * 16
    mod.train(mod.Config(**SMALL, resume=str(b_dir), logger="none", quiet=True))
    assert_same_run(uninterrupted(mod), b_dir)


@pytest.mark.parametrize("mod", [dqn, prioritized_dqn], ids=["dqn", "prioritized_dqn"])
def test_resume_with_a_larger_budget_continues_the_shorter_run(mod, tmp_path):
    """Run to 512 frames, then --resume with --total-frames 1024 (allowed: total_frames is a run-control option):
    the same as one run to 1024.

    For PER this needs β's schedule not to depend on --total-frames: prioritized_dqn.update_priorities anneals β
    with progress = frames / total_frames, so the first 512 frames of a 512-frame run use another β than those of
    a 1024-frame run. With a ``beta_frames`` option (β reaches 1 after that many frames) the two runs give it the
    same value. The lr is constant here: annealed (the default), it decays to 0 at --total-frames, so an extended
    run follows the new, longer schedule from where it resumes (test below)."""
    b_dir = tmp_path / "b"
    fixed = {"beta_frames": SMALL["total_frames"]} if hasattr(mod.Config(), "beta_frames") else {}
    fixed["lr_anneal"] = False  # so run A is its own constant-lr run, not the shared uninterrupted one
    a_dir = tmp_path / "a"
    mod.train(mod.Config(**SMALL, **fixed, run_dir=str(a_dir), logger="none", quiet=True))
    mod.train(mod.Config(**dict(SMALL, total_frames=512), **fixed, run_dir=str(b_dir), logger="none", quiet=True))
    assert summary(b_dir)["frames"] == 512
    mod.train(mod.Config(**SMALL, **fixed, resume=str(b_dir), logger="none", quiet=True))
    assert_same_run(a_dir, b_dir)


@pytest.mark.slow
def test_atari_crash_then_resume_equals_the_uninterrupted_run(tmp_path):
    """Frame-stack replay (its frame ring, ids and sampling generator), life-loss terminals, no-op resets."""
    pytest.importorskip("modules.frame_replay")
    atari = dict(env="ALE/Pong-v5", num_envs=2, total_frames=240, checkpoint_every=120, eval_every=240,
                 learning_starts=60, buffer_size=1000, batch_size=8, frames_per_batch=20, eval_episodes=1, seed=1)
    a_dir, b_dir = tmp_path / "a", tmp_path / "b"
    dqn.train(dqn.Config(**atari, run_dir=str(a_dir), logger="none", quiet=True))
    with pytest.raises(Crash):
        # 5 updates per batch from the 3rd batch on: update 37 is in the batch after frame 180
        dqn.train(dqn.Config(**atari, run_dir=str(b_dir), logger="none", quiet=True), after_update=crash_after(37))
    assert final_state(b_dir)["trainer"]["frames"] == 120
    dqn.train(dqn.Config(**atari, resume=str(b_dir), logger="none", quiet=True))
    assert_same_run(a_dir, b_dir)


def test_an_extended_run_anneals_the_lr_toward_the_new_budget(tmp_path):
    """--resume with a larger --total-frames: lr = lr₀ (1 − frames / total_frames) with the new total."""
    b_dir = tmp_path / "b"
    dqn.train(dqn.Config(**dict(SMALL, total_frames=512), run_dir=str(b_dir), logger="none", quiet=True))
    lr_at_end = final_state(b_dir)["optim"]["param_groups"][0]["lr"]
    dqn.train(dqn.Config(**SMALL, resume=str(b_dir), logger="none", quiet=True))
    lr0 = SMALL.get("lr", dqn.Config().lr)
    assert lr_at_end == pytest.approx(lr0 * (1 - 448 / 512))  # set before the updates of the last batch
    assert final_state(b_dir)["optim"]["param_groups"][0]["lr"] == pytest.approx(lr0 * (1 - 960 / 1024))
