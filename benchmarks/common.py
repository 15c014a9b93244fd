"""What the benchmarks share: where results go (docs/results/) and what each file says about how it was made
(command, date, commit, machine), the machine's load, the git state measured, timing helpers, the plain gymnasium
vector env and SAME_STEP autoreset's true s' of the plain loops, the per-seed summary of a training run, and the
median [min–max] formatting of their tables."""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import shlex
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"  # the data files the README's and the docs' tables are generated from
SCRATCH = ROOT / "benchmarks" / "out"  # smoke runs' results and run directories (not kept)
perf = time.perf_counter


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def parse_value(text: str):
    """A command-line option's value: an int, a float, true/false/none, or the word as it is."""
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False, "none": None}.get(text.lower(), text)


def loadavg() -> str:
    """The 1, 5 and 15 minute load averages (other jobs share this machine's cores)."""
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "n/a"


def load_1min() -> float | None:
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError):
        return None


def source_state(files: tuple[str, ...]) -> dict:
    """The git commit and which of ``files`` differ from it (what exactly was measured)."""
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                                timeout=10).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--", *files], cwd=root, capture_output=True,
                                text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return dict(commit=None, modified=None)
    return dict(commit=commit or None, modified=[line[3:] for line in status.splitlines()])


def true_next_obs(next_obs: np.ndarray, info: dict) -> np.ndarray:
    """SAME_STEP autoreset: a finished env's slot holds its reset observation; its real s' is in final_obs."""
    mask = info.get("_final_obs")
    if mask is None or not mask.any():
        return next_obs
    out = next_obs.copy()
    out[mask] = np.stack(info["final_obs"][mask])
    return out


def median(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def mean_sd(xs: list, show: Callable = lambda v: f"{v:.0f}") -> str:
    """mean ± sample standard deviation over seeds, each number written by ``show`` (one value: itself; none: —)."""
    xs = [x for x in xs if x is not None]
    if not xs:
        return "—"
    return f"{show(statistics.mean(xs))} ± {show(statistics.stdev(xs))}" if len(xs) > 1 else show(xs[0])


def fmt(x, spec: str = ".0f", none: str = "—") -> str:
    return none if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def fmt_x(x, spec: str = ".2f") -> str:
    return "—" if x is None else f"{format(x, spec)}×"


def fmt_range(xs: list, spec: str = ".0f") -> str:
    """median [min–max] over seeds; runs that never reached the target show as a count."""
    vals = [x for x in xs if x is not None]
    if not vals:
        return "—"
    s = fmt(statistics.median(vals), spec)
    if len(xs) > 1:
        s += f" [{fmt(min(vals), spec)}–{fmt(max(vals), spec)}]"
    if len(vals) < len(xs):
        s += f" ({len(vals)}/{len(xs)})"
    return s


# --- what a results file says about how it was made ------------------------------------------------------
def cpu_model() -> str | None:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def machine() -> dict:
    """The machine a result was measured on: CPU model, cores, OS, Python and library versions."""
    versions = {}
    for name in ("torch", "torchrl", "gymnasium"):
        module = sys.modules.get(name)
        versions[name] = getattr(module, "__version__", None) if module is not None else None
    return dict(cpu=cpu_model(), cores=os.cpu_count(), arch=platform.machine(), os=platform.system(),
                python=platform.python_version(), **versions)


def command_line(module: str, argv: list[str] | None) -> str:
    """The command that reproduces a run: ``python -m <module> <argv>`` (argv None: this process's)."""
    args = sys.argv[1:] if argv is None else argv
    return " ".join(["python -m", module, *map(shlex.quote, map(str, args))])


def provenance(command: str | None = None, files: tuple[str, ...] = ()) -> dict:
    """command, date (UTC), commit (and which of ``files`` differ from it) and machine: what every results file
    carries."""
    source = source_state(files)
    return dict(command=command, date=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                commit=source["commit"], modified=source["modified"], machine=machine())


def default_out(name: str, quick: bool = False) -> Path:
    """Where a benchmark writes ``name`` unless told: docs/results/, or benchmarks/out/ for a --quick smoke run
    (whose numbers mean nothing and must not replace the measured ones)."""
    return (SCRATCH if quick else RESULTS) / name


def slug(env_id: str) -> str:
    """A results file's short name of an env: HalfCheetah-v5 → halfcheetah, ALE/Pong-v5 → pong."""
    return env_id.split("/")[-1].split("-v")[0].lower()


def write_results(path: Path, out: dict, command: str | None = None) -> None:
    """A benchmark's results as JSON at ``path`` (its folder made if missing), with the provenance fields added to
    ``out`` where it lacks them; says where on stdout."""
    for k, v in provenance(command).items():
        out.setdefault(k, v)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2, ensure_ascii=False, default=str) + "\n")
    print(f"\nwrote {path}")


def append_rows(path: Path, rows: list[dict], command: str | None = None) -> None:
    """Rows appended to the JSON-lines file ``path`` (two processes can share one), each with the provenance
    fields it lacks."""
    stamp = provenance(command)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as f:
        for row in rows:
            for k, v in stamp.items():
                row.setdefault(k, v)
            f.write(json.dumps(row, ensure_ascii=False, default=str) + "\n")


# --- timing -----------------------------------------------------------------------------------------------
def time_per_call(fn: Callable, calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean seconds per call (after one warm-up call)."""
    fn()
    out = []
    for _ in range(repeats):
        t = perf()
        for _ in range(calls):
            fn()
        out.append((perf() - t) / calls)
    return statistics.median(out)


def time_alternating(fns: dict[str, Callable], calls: int, repeats: int) -> dict[str, float]:
    """``time_per_call`` of several functions, their repeats interleaved (fair comparisons on a busy machine)."""
    for fn in fns.values():
        fn()
    out = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t = perf()
            for _ in range(calls):
                fn()
            out[k].append((perf() - t) / calls)
    return {k: statistics.median(v) for k, v in out.items()}


class PhaseProbe:
    """Listens to the run loop's phase hooks (recipes/common/learning.py: ``listen_phases``): seconds per phase of
    every Trainer made while it listens, each evaluation stamped (frames, return, wall time, evaluation seconds so
    far), and ``current``, the phase running now (so a timer elsewhere can tell evaluation from training)."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self.stamps: list[dict] = []
        self.current: str | None = None

    def __call__(self, trainer, phase: str, seconds: float | None) -> None:
        if seconds is None:
            self.current = phase
            return
        self.current = None
        self.seconds[phase] = self.seconds.get(phase, 0.0) + seconds
        if phase == "evaluate" and trainer.eval_history:
            frames, ret = trainer.eval_history[-1]
            self.stamps.append(dict(frames=frames, ret=ret, wall_s=trainer.wall_time_s,
                                    eval_s=self.seconds["evaluate"]))

    def get(self, phase: str) -> float:
        return self.seconds.get(phase, 0.0)


# --- the plain loops' pieces and a training run's summary --------------------------------------------------
def plain_vec_env(env_id: str, n: int):
    """``n`` gymnasium envs in a SyncVectorEnv with SAME_STEP autoreset (the plain loops' vector env)."""
    import gymnasium as gym

    return gym.vector.SyncVectorEnv([lambda: gym.make(env_id)] * n, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


def summarise(frames: int, wall: float, history: list, stamps: list, timers: dict, updates: int,
              target_return: float | None, **extra) -> dict:
    """One side's run: SPS (with and without evaluation), the best and final evaluation, and frames and wall time
    until the first evaluation at or above ``target_return`` (None: not asked or not reached); ``extra`` added."""
    first = next((s for s in stamps if s["ret"] >= target_return), None) if target_return is not None else None
    evals = [r for _, r in history]
    return dict(
        frames=int(frames), wall_s=wall, sps=frames / wall, sps_excl_eval=frames / max(wall - timers["eval"], 1e-9),
        updates=int(updates), best_eval_return=max(evals) if evals else None,
        final_eval_return=evals[-1] if evals else None, **extra, eval_history=history,
        frames_to_target=first["frames"] if first else None, wall_s_to_target=first["wall_s"] if first else None,
        train_s_to_target=first["wall_s"] - first["eval_s"] if first else None, timers=timers)
