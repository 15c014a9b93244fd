"""Shared test setup: one torch thread (more are slower here), wandb offline, outputs under tmp_path."""

import importlib
import sys
from pathlib import Path

import pytest

from envs.board import BLACK, WHITE, Go
from recipes.common.config import configure_process

configure_process()  # what the CLI entry does: one torch thread, headless MuJoCo, quiet TorchRL logs, wandb offline

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable


@pytest.fixture
def quiet(tmp_path):
    """Keyword arguments that keep a recipe's train() silent and inside tmp_path."""
    return {"run_dir": str(tmp_path / "run"), "logger": "none", "quiet": True}


def run_main(recipe, argv, monkeypatch, capsys):
    """Runs ``python -m recipes.<recipe> argv`` in-process; returns (exit code, stdout, stderr)."""
    mod = importlib.import_module(f"recipes.{recipe}")
    monkeypatch.setattr(sys, "argv", [recipe, *argv])
    code = 0
    try:
        mod.main(mod.Config, mod.train, description=mod.__doc__)
    except SystemExit as e:
        code = e.code
    out = capsys.readouterr()
    return code, out.out, out.err


def start_local_ray() -> None:
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)


@pytest.fixture(scope="module")
def ray_instance():
    """One local Ray instance for a module's tests (a recipe joins a session its caller owns)."""
    import ray

    start_local_ray()
    yield
    ray.shutdown()


@pytest.fixture
def local_ray(ray_instance):
    """The module's instance, started again if a test before this one shut Ray down (a cluster test does)."""
    import ray

    if not ray.is_initialized():
        start_local_ray()


def kill_actor_mid_run(monkeypatch, source_cls, started, actor: int = 1, timeout_s: float = 300):
    """Captures the data source a recipe builds (an instance of ``source_cls``) and, from a thread, SIGKILLs the
    process of its actor ``actor`` once ``started(source)`` holds; returns the thread (join it after the run)."""
    import os
    import signal
    import threading
    import time

    sources = []
    init = source_cls.__init__

    def keep(self, *args, **kwargs):
        init(self, *args, **kwargs)
        sources.append(self)

    monkeypatch.setattr(source_cls, "__init__", keep)

    def kill():
        deadline = time.time() + timeout_s
        while time.time() < deadline and not (sources and started(sources[0])):
            time.sleep(0.05)
        if sources:
            os.kill(sources[0].places[actor]["pid"], signal.SIGKILL)

    thread = threading.Thread(target=kill, daemon=True)
    thread.start()
    return thread


def go_position(size, black=(), white=(), to_play=BLACK, komi=7.5, passes=0):
    """A one-game Go position set up directly (no move history), ``to_play`` to move after ``passes`` passes."""
    g = Go(1, size, komi=komi)
    for colour, vertices in ((BLACK, black), (WHITE, white)):
        for v in vertices:
            g.board[0, g.gtp_to_action(v)] = colour
    g.label = g.label_groups(g.board).astype(g.label.dtype)
    g.to_play[0], g.passes[0] = to_play, passes
    return g
