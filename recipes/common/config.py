"""Typed recipe configs, their validation, and the CLI generated from them (``--help`` from field docstrings)."""

from __future__ import annotations

import dataclasses
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, ClassVar, Literal, TypeVar

from envs.errors import ConfigError, TrainingError

C = TypeVar("C")

# Options that may differ between a run and its resumption (they do not change what is computed).
RUN_CONTROL = ("run_dir", "logger", "quiet", "resume", "total_frames", "save_video", "stop_return", "checkpoint_every",
               "ray_address", "device", "fast_path", "time_limit_min")


@dataclass
class RunConfig:
    """Options every recipe has.

    Presets: a config with a ``preset`` field takes, at construction, the preset's value of every option that was
    not passed to the constructor (``Config(preset="book", lr=1e-3)`` keeps lr = 1e-3 and takes the book's value
    of the rest). ``PRESETS`` maps preset → env family → values; ``preset_values()`` picks them (recipes with
    other rules override it). The object then holds the effective values, which config.json records;
    ``dataclasses.replace`` passes every field, so it never re-applies a preset.
    """

    PRESETS: ClassVar[dict[str, dict[str, dict]]] = {}

    seed: int = 0
    """random seed; the same seed gives the same results, bit for bit, on the same machine"""
    run_dir: str | None = None
    """where config.json, summary.json, plots and logs go (default: runs/<recipe>/<timestamp>)"""
    logger: Literal["wandb", "csv", "none"] = "wandb"
    """metrics logger; wandb always runs offline (upload later with `wandb sync <run-dir>/wandb/offline-run-*`)"""
    quiet: bool = False
    """print nothing but errors: no tables, no progress bars"""

    def __new__(cls, *args, **kwargs):
        self = super().__new__(cls)
        if args:  # positional arguments are fields in declaration order
            kwargs = {**dict(zip((f.name for f in dataclasses.fields(cls)), args)), **kwargs}
        if kwargs:  # (unpickling and copying call __new__ without arguments, and no __post_init__)
            object.__setattr__(self, "_passed", frozenset(kwargs))
        return self

    def __post_init__(self) -> None:
        passed = self.__dict__.pop("_passed", frozenset())
        for name, value in self.preset_values().items():
            if name not in passed:
                setattr(self, name, value)

    def env_family(self) -> str:
        """The env family a preset's values depend on (see envs/gym_envs.env_family)."""
        from envs.gym_envs import env_family

        return env_family(self.env)

    def preset_values(self) -> dict:
        """The values this config's preset sets for its env (empty without a preset)."""
        preset = getattr(self, "preset", None)
        return self.PRESETS.get(preset, {}).get(self.env_family(), {}) if self.PRESETS.get(preset) else {}

    def validate(self) -> None:
        """Raises ConfigError for the first invalid option (subclasses extend it)."""
        check_int(self, "seed", lo=0)


@dataclass
class TabularConfig(RunConfig):
    """Options of every Part I recipe: a finite environment and a discount."""

    env: str = "service-dog"
    """environment: service-dog, service-dog-mrp, student, student-mrp, casino, max-bias, or a gymnasium toy-text id
    (FrozenLake-v1, CliffWalking-v1, Taxi-v4, Blackjack-v1)"""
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
def apply_run_settings() -> None:
    """The process settings a run's results depend on, the same from code (every recipe's seed_everything calls
    this) as from the CLI: one torch thread (more threads make small-tensor work slower on this kind of machine,
    and a sum may round differently), and no distribution argument checks (the recipes' actions come from the
    policy itself; a NaN still stops the run at the loss, the NaN guard, rather than at an argument check)."""
    import torch

    torch.set_num_threads(1)
    torch.distributions.Distribution.set_default_validate_args(False)


def configure_process() -> None:
    """The process-wide settings of a run, made once by the CLI entry (and by tests/conftest.py): the run settings
    (apply_run_settings) and the quiet, offline, headless environment."""
    import importlib.util
    import logging
    import os
    import sys

    apply_run_settings()
    # tensordict 0.14's TensorDict.from_any, called for every tensor a TensorDictModule writes (each policy and
    # value call), ends in importlib.util.find_spec("pandas"): a walk over sys.path on every call when pandas is
    # not installed. A None in sys.modules gives the same "not installed" at once.
    if "pandas" not in sys.modules and importlib.util.find_spec("pandas") is None:
        sys.modules["pandas"] = None
    if not os.environ.get("DISPLAY"):
        os.environ.setdefault("MUJOCO_GL", "egl")  # MuJoCo renders video frames headless (no X server here)
    logging.getLogger("torchrl").setLevel(logging.WARNING)  # TorchRL logs spec checks at INFO on every env build
    os.environ["WANDB_MODE"] = "offline"  # wandb never contacts the network (runs also pass mode="offline")
    os.environ.setdefault("WANDB_SILENT", "true")


def given_options(argv: list[str], config_cls) -> frozenset[str]:
    """Field names set on the command line: ``--total-frames 5`` and ``--no-replay`` give total_frames, replay."""
    fields = {f.name for f in dataclasses.fields(config_cls)}
    names = set()
    for token in argv:
        if token.startswith("--"):
            name = token[2:].split("=", 1)[0].replace("-", "_")
            names.add(name[3:] if name not in fields and name.startswith("no_") else name)
    return frozenset(names & fields)


def saved_options(config_cls, run_dir: str) -> dict:
    """The options recorded in ``run_dir``/config.json (lists back to tuples), for --resume RUN_DIR alone."""
    path = Path(run_dir) / "config.json"
    if not path.is_file():
        return {}
    try:
        saved = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ConfigError("resume", run_dir, f"its config.json is unreadable ({type(e).__name__})") from None
    fields = {f.name for f in dataclasses.fields(config_cls)}
    return {k: tuple(v) if isinstance(v, list) else v for k, v in saved.items() if k in fields}


def from_command_line(config_cls: type[C], argv: list[str], parsed: C) -> C:
    """The config a command line means: the options it gives, the preset's values for the rest (or, with
    --resume RUN_DIR, the run's recorded options, where a given flag must agree unless it is run control)."""
    given = {k: getattr(parsed, k) for k in given_options(argv, config_cls)}
    resume = given.get("resume")
    saved = saved_options(config_cls, resume) if resume else {}
    return config_cls(**{**{k: v for k, v in saved.items() if k != "resume"}, **given})


def preset_help(config_cls) -> str:
    """What each preset sets, per env family, for --help."""
    lines = []
    for preset, families in config_cls.PRESETS.items():
        for family, values in families.items():
            shown = ", ".join(f"{k}={v}" for k, v in values.items())
            lines.append(f"  --preset {preset}, {family}: {shown}")
    if not lines:
        return ""
    return ("\n\nPresets (each sets the options not given on the command line; the help's defaults are the "
            "preset-free values):\n" + "\n".join(lines))


def main(config_cls: type[C], train: Callable[[C], object], description: str | None = None) -> None:
    """``python -m recipes.<name>``: parse flags into ``config_cls``, run ``train``; user errors exit 2."""
    import tyro

    configure_process()
    argv = sys.argv[1:]
    parsed = tyro.cli(config_cls, description=(description or "") + preset_help(config_cls), args=argv)
    try:
        train(from_command_line(config_cls, argv, parsed))
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except TrainingError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
