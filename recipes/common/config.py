"""Typed recipe configs, their validation, and the CLI generated from them (``--help`` from field docstrings)."""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from typing import Callable, Literal, TypeVar

from recipes.common.errors import ConfigError, TrainingError

C = TypeVar("C")


@dataclass
class RunConfig:
    """Options every recipe has."""

    seed: int = 0
    """random seed; the same seed gives the same results, bit for bit, on the same machine"""
    run_dir: str | None = None
    """where config.json, summary.json, plots and logs go (default: runs/<recipe>/<timestamp>)"""
    logger: Literal["wandb", "csv", "none"] = "wandb"
    """metrics logger; wandb always runs offline (upload later with `wandb sync <run-dir>/wandb/offline-run-*`)"""
    quiet: bool = False
    """print nothing but errors: no tables, no progress bars"""

    def validate(self) -> None:
        """Raises ConfigError for the first invalid option (subclasses extend it)."""
        check_int(self, "seed", lo=0)


@dataclass
class TabularConfig(RunConfig):
    """Options of every Part I recipe: a finite environment and a discount."""

    env: str = "service-dog"
    """environment: service-dog, service-dog-mrp, student, student-mrp, casino, max-bias, or a gymnasium toy-text id (FrozenLake-v1, CliffWalking-v1, Taxi-v4, Blackjack-v1)"""
    env_kwargs: tuple[str, ...] = ()
    """keyword arguments for a gymnasium environment as key=value, e.g. --env-kwargs map_name=8x8 is_slippery=false"""
    gamma: float = 0.9
    """discount factor γ in [0, 1]"""

    def validate(self) -> None:
        super().validate()
        check_unit(self, "gamma")


# --- validation helpers: each names the option, the value and what is allowed -----------------
def check_unit(cfg, name: str, *, open_low: bool = False) -> None:
    v = getattr(cfg, name)
    values = v if isinstance(v, tuple) else () if v is None else (v,)
    for x in values:
        if not (0.0 < x <= 1.0 if open_low else 0.0 <= x <= 1.0) or x != x:
            raise ConfigError(name, x, "must be in (0, 1]" if open_low else "must be in [0, 1]")


def check_positive(cfg, name: str) -> None:
    v = getattr(cfg, name)
    values = v if isinstance(v, tuple) else (v,)
    if not values:
        raise ConfigError(name, v, "give at least one value")
    for x in values:
        if not x > 0:  # also catches NaN
            raise ConfigError(name, x, "must be > 0")


def check_int(cfg, name: str, *, lo: int = 1) -> None:
    v = getattr(cfg, name)
    values = v if isinstance(v, tuple) else (v,)
    if not values:
        raise ConfigError(name, v, "give at least one value")
    for x in values:
        if x < lo:
            raise ConfigError(name, x, f"must be an integer >= {lo}")


def resolved(cfg) -> dict:
    """The config as a JSON-ready dict (what config.json holds)."""
    return dataclasses.asdict(cfg)


# --- CLI ---------------------------------------------------------------------------------------
def given_options(argv: list[str], config_cls) -> frozenset[str]:
    """Field names set on the command line: ``--total-frames 5`` and ``--no-replay`` give total_frames, replay."""
    fields = {f.name for f in dataclasses.fields(config_cls)}
    names = set()
    for token in argv:
        if token.startswith("--"):
            name = token[2:].split("=", 1)[0].replace("-", "_")
            names.add(name[3:] if name not in fields and name.startswith("no_") else name)
    return frozenset(names & fields)


def main(config_cls: type[C], train: Callable[[C], object], description: str | None = None) -> None:
    """``python -m recipes.<name>``: parse flags into ``config_cls``, run ``train``; user errors exit 2."""
    import torch
    import tyro

    torch.set_num_threads(1)  # more threads make small-tensor work slower on this kind of machine
    cfg = tyro.cli(config_cls, description=description)
    cfg._given = given_options(sys.argv[1:], config_cls)  # presets leave these alone, even when equal to a default
    try:
        train(cfg)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except TrainingError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
