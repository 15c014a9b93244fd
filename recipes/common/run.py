"""A run: its directory (config.json, summary.json, plots), its metrics logger and its progress bars.

    with Run("q_learning", cfg, env=cfg.env) as run:
        run.log({"V/room1": 6.2}, step=100)
        run.finish(values=...)          # writes summary.json
"""

from __future__ import annotations

import csv
import json
import os
import sys
import time
from datetime import datetime
from pathlib import Path

from tqdm import tqdm

from recipes.common.config import resolved


def write_json(path: Path, obj) -> None:
    """Writes JSON atomically (temporary file, then rename)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2, allow_nan=True) + "\n")
    os.replace(tmp, path)


def default_run_dir(recipe: str) -> Path:
    base = Path("runs") / recipe / datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    path, i = base, 1
    while path.exists():
        path, i = base.with_name(f"{base.name}-{i}"), i + 1
    return path


class CSVLogger:
    """metrics.csv in the run directory, one row per (step, name, value)."""

    def __init__(self, run_dir: Path):
        path = run_dir / "metrics.csv"
        resumed = path.is_file() and path.stat().st_size > 0  # a resumed run appends to its metrics
        self._f = open(path, "a", newline="")
        self._w = csv.writer(self._f)
        if not resumed:
            self._w.writerow(["step", "name", "value"])

    def log(self, metrics: dict, step: int) -> None:
        for k, v in metrics.items():
            self._w.writerow([step, k, v])
        self._f.flush()  # a run killed (not crashed) keeps what it logged

    def close(self) -> None:
        self._f.close()


class WandbLogger:
    """wandb in offline mode, files under <run-dir>/wandb; nothing contacts the network or $HOME."""

    def __init__(self, run_dir: Path, recipe: str, config: dict):
        for var, sub in (("WANDB_DIR", ""), ("WANDB_CACHE_DIR", "wandb/cache"), ("WANDB_CONFIG_DIR", "wandb/config"),
                         ("WANDB_DATA_DIR", "wandb/data")):
            os.environ.setdefault(var, str((run_dir / sub).resolve()))
        import wandb  # offline: mode="offline" below (and WANDB_MODE=offline from configure_process in the CLI)

        self._run = wandb.init(mode="offline", dir=str(run_dir), project="art-of-rl-recipes", job_type=recipe,
                               name=f"{recipe}-{run_dir.name}", config=config, reinit="create_new")

    def log(self, metrics: dict, step: int) -> None:
        self._run.log(metrics, step=step)

    def log_video(self, name: str, path: Path, step: int) -> None:
        import wandb

        self._run.log({name: wandb.Video(str(path), format="mp4")}, step=step)

    def close(self) -> None:
        self._run.finish()


class NullLogger:
    def log(self, metrics: dict, step: int) -> None:
        pass

    def close(self) -> None:
        pass


class Run:
    """Creates the run directory and logger; ``finish`` writes summary.json with the results."""

    def __init__(self, recipe: str, cfg, *, env: str, extra_config: dict | None = None):
        self.recipe, self.cfg, self.env = recipe, cfg, env
        self.dir = Path(cfg.run_dir) if cfg.run_dir else default_run_dir(recipe)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.config = {"recipe": recipe, **resolved(cfg), **(extra_config or {})}
        write_json(self.dir / "config.json", self.config)
        self.logger = (
            WandbLogger(self.dir, recipe, self.config) if cfg.logger == "wandb"
            else CSVLogger(self.dir) if cfg.logger == "csv" else NullLogger()
        )
        self.quiet = cfg.quiet
        self._t0 = time.perf_counter()

    def __enter__(self) -> "Run":
        return self

    def __exit__(self, *exc) -> None:
        self.logger.close()

    def log(self, metrics: dict, step: int) -> None:
        self.logger.log(metrics, step)

    def add_config(self, **entries) -> None:
        """Adds ``entries`` (what the run decided once it started, e.g. its fast paths) to config.json."""
        self.config.update(entries)
        write_json(self.dir / "config.json", self.config)

    def print(self, *args) -> None:
        if not self.quiet:
            print(*args)

    def progress(self, total: int, desc: str, unit: str = "it") -> tqdm:
        """A progress bar with rate and ETA on stderr; silent with --quiet or when stderr is not a TTY."""
        return tqdm(total=total, desc=desc, unit=unit, unit_scale=True, mininterval=0.5, leave=False,
                    disable=self.quiet or not sys.stderr.isatty())

    @property
    def wall_time_s(self) -> float:
        return time.perf_counter() - self._t0

    def finish(self, **results) -> dict:
        """Writes summary.json: recipe, env, seed, wall_time_s, then the results."""
        summary = {"recipe": self.recipe, "env": self.env, "seed": self.cfg.seed,
                   "wall_time_s": round(self.wall_time_s, 3), **results}
        write_json(self.dir / "summary.json", summary)
        self.print(f"\nwrote {self.dir / 'summary.json'} ({summary['wall_time_s']:.2f} s)")
        return summary
