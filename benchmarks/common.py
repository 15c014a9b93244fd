"""What the speed benchmarks share: the machine's load, the git state measured, SAME_STEP autoreset's true s', and
the median [min–max] formatting of their tables."""

from __future__ import annotations

import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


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


def write_results(path: Path, out: dict) -> None:
    """A benchmark's results as JSON at ``path`` (its folder made if missing); says where on stdout."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2, ensure_ascii=False, default=str) + "\n")
    print(f"\nwrote {path}")
