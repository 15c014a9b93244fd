"""The run loop of every learning recipe (Parts II-IV): counters, the evaluation/checkpoint/log schedule, the
NaN guard, exact resume, summary.json and the learning curve. Where data comes from and how a policy is judged
are injected, so the same loop drives a local Collector, Ray actors or self-play games.

    with Trainer("dqn", cfg, evaluate=ReturnEvaluator(actor, eval_env, episodes=10, seed=cfg.seed)) as tr:
        tr.track(loss=loss_module, optim=optim, source=source)   # what a checkpoint holds
        for data in tr.batches(source):       # evaluates, logs and checkpoints between batches
            ...                               # the algorithm's update
            tr.check_finite(loss)             # NaN/inf stops the run, naming the step
        return tr.finish()

The two injected pieces:
    source    next() → a batch; state_dict()/load_state_dict() (exact resume); optional: frames(batch) (default
              batch.numel()), episode_returns(batch) (training returns for the curve), close()
    evaluate  evaluate(k) → {metric: value, ...} for the k-th evaluation (k = 0, 1, ...), e.g. {"return": 480.2} or
              {"win_rate": 0.8, "elo": 1250}; ``metric`` names the headline one; a "video" entry (a list of
              frames) is written to <run-dir>/videos and logged

Determinism across a crash: a checkpoint is written between batches with everything the run depends on (the
tracked state, the source's state, the global RNGs); a resumed run restores it and continues exactly as the
uninterrupted run would (tests/recipes/test_resume.py).

Timing: ``Trainer.timers`` holds the seconds the loop spent in each of its phases (PHASES: collect = the source's
next(), update = the loop body between two batches, evaluate, checkpoint = save(), plot); a benchmark that wants
them as they happen listens with ``listen_phases(callback)``. The hooks only read the clock: a run's results are
the same with or without a listener.
"""

from __future__ import annotations

import dataclasses
import math
import random
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from envs.errors import ConfigError, TrainingError
from recipes.common.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from recipes.common.config import RUN_CONTROL, RunConfig, check_int, resolved
from recipes.common.device import Device, check_device
from recipes.common.fast_path import FastPath
from recipes.common.run import Run


@dataclass
class LearningConfig(RunConfig):
    """Options of every learning recipe."""

    total_frames: int = 100_000
    """training budget in environment steps summed over the training envs (Atari: agent steps, 4 emulator frames
    each)"""
    num_envs: int = 8
    """training environments stepped together as one batch (amortises TorchRL's per-step cost)"""
    eval_every: int = 10_000
    """evaluate every this many frames, and at the end"""
    eval_episodes: int = 10
    """episodes per evaluation, on separate environments, greedy/deterministic policy"""
    checkpoint_every: int = 50_000
    """write <run-dir>/checkpoint.pt every this many frames, and at the end (atomically; training envs keep their
    episodes)"""
    checkpoint_buffer: bool = True
    """include the replay buffer in checkpoints (exact resume; turn off for a 1M-frame Atari buffer)"""
    resume: str | None = None
    """continue the run in this run directory from its checkpoint, with the options in its config.json (a flag
    given beside it must agree, except run-control ones such as a larger --total-frames)"""
    save_video: bool = False
    """record the first episode of each evaluation to <run-dir>/videos/*.mp4 (and to wandb)"""
    stop_return: float | None = None
    """stop early once an evaluation's mean return reaches this (e.g. 475 on CartPole-v1); none: use the budget"""
    time_limit_min: float | None = None
    """stop once the run's wall time (resumed sittings summed) reaches this many minutes, after a final evaluation
    and checkpoint; none: the frame budget alone"""
    device: Device = "auto"
    """where networks, losses and updates run (envs always step on the CPU); auto: cuda when there is one"""

    def validate(self) -> None:
        super().validate()
        for name in ("total_frames", "num_envs", "eval_every", "eval_episodes", "checkpoint_every"):
            check_int(self, name)
        if self.time_limit_min is not None and not self.time_limit_min > 0:
            raise ConfigError("time_limit_min", self.time_limit_min, "must be > 0 minutes (leave it out for none)")
        check_device(self)


class NonFiniteLoss(TrainingError):
    """A loss became NaN or inf; the last good checkpoint is kept."""


def _rng_state() -> dict:
    state = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}
    if torch.cuda.is_available() and torch.cuda.is_initialized():  # --device cuda: ε-greedy draws on the GPU
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def _set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def gradient_step(optim: torch.optim.Optimizer, loss: torch.Tensor, params, max_grad_norm: float | None) -> None:
    """θ ← optimiser step on ∇θ loss, with the gradient norm clipped to ``max_grad_norm`` (None: not clipped)."""
    optim.zero_grad()
    loss.backward()
    if max_grad_norm is not None:
        torch.nn.utils.clip_grad_norm_(params, max_grad_norm)
    optim.step()


def linear_decay(value: float, frames: int, total_frames: int) -> float:
    """``value`` decayed linearly to 0 at ``total_frames`` (a step size annealed over the run)."""
    return value * max(0.0, 1.0 - frames / total_frames)


def anneal_lr(optim: torch.optim.Optimizer, base_lrs: list[float], frames: int, total_frames: int) -> None:
    """Sets each parameter group's lr to its base lr decayed linearly to 0 at ``total_frames``. Set from the frame
    count, so a resumed run follows the same schedule; the last updates barely move θ, which keeps the final
    network (what a run leaves) close to the one its last evaluations scored."""
    for group, lr in zip(optim.param_groups, base_lrs):
        group["lr"] = linear_decay(lr, frames, total_frames)


def write_video(path: Path, frames: list, fps: int) -> Path:
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimwrite(path, [np.asarray(f) for f in frames], fps=fps, macro_block_size=1)
    return path


def _next_multiple(every: int, frames: int) -> int:
    return (frames // every + 1) * every


PHASES = ("collect", "update", "evaluate", "checkpoint", "plot")
_listeners: list[Callable] = []


@contextmanager
def listen_phases(callback: Callable) -> Iterator[Callable]:
    """While the block runs, every Trainer calls ``callback(trainer, phase, None)`` when one of its PHASES starts
    and ``callback(trainer, phase, seconds)`` when it ends (a benchmark's timers; nothing a run computes
    changes)."""
    _listeners.append(callback)
    try:
        yield callback
    finally:
        _listeners.remove(callback)


class Trainer:
    """Run directory, logger, evaluation schedule, checkpoints/resume and the summary of a learning recipe."""

    def __init__(self, recipe: str, cfg: LearningConfig, *, evaluate, metric: str = "return", video_fps: int = 30,
                 curves: tuple[str, ...] = ()):
        cfg.validate()
        self.recipe, self.cfg = recipe, cfg
        self.evaluate, self.metric, self.video_fps = evaluate, metric, video_fps
        if cfg.resume:
            run_dir = Path(cfg.resume)
            if not (run_dir / "checkpoint.pt").is_file():
                raise ConfigError("resume", cfg.resume, f"has no checkpoint.pt (is it a {recipe} run directory?)")
            cfg = dataclasses.replace(cfg, run_dir=str(run_dir))
            self._saved = self._load_for_resume(run_dir / "checkpoint.pt")
        self.run = Run(recipe, cfg, env=cfg.env)
        self.dir = self.run.dir
        self.tracked: dict = {}
        self.frames = 0
        self.updates = 0
        self.eval_history: list[tuple[int, float]] = []
        self.eval_extras: list[tuple[int, dict]] = []
        self.eval_wall_s: list[float] = []  # the run's wall time when each evaluation ended (resumes included)
        self.curves: dict[str, list] = {k: [] for k in curves}  # logged metrics kept for training_curves.png
        self.train_returns: list[tuple[int, float]] = []
        self.wall_before = 0.0  # wall time spent before a resume
        self.paths: dict = {}  # which path each part took (choose_paths)
        self._next_eval = cfg.eval_every
        self._next_ckpt = cfg.checkpoint_every
        self._last_log: int | None = None
        self.timers: dict[str, float] = dict.fromkeys(PHASES, 0.0)  # seconds spent in each phase (this process)
        self._t0 = time.perf_counter()

    def __enter__(self) -> "Trainer":
        return self

    def _start(self, phase: str) -> float:
        for callback in tuple(_listeners):
            callback(self, phase, None)
        return time.perf_counter()

    def _stop(self, phase: str, t0: float) -> None:
        seconds = time.perf_counter() - t0
        self.timers[phase] += seconds
        for callback in tuple(_listeners):
            callback(self, phase, seconds)

    @contextmanager
    def _phase(self, phase: str) -> Iterator[None]:
        t0 = self._start(phase)
        try:
            yield
        finally:
            self._stop(phase, t0)

    def __exit__(self, *exc) -> None:
        self.run.__exit__(*exc)

    # --- checkpoint content ------------------------------------------------------------------
    def track(self, **stateful) -> None:
        """Objects with state_dict()/load_state_dict() that a checkpoint holds (networks, optimiser, ε, buffer,
        the data source)."""
        self.tracked.update({k: v for k, v in stateful.items() if v is not None})

    def _meta(self) -> dict:
        config = {k: v for k, v in resolved(self.cfg).items() if k not in RUN_CONTROL}
        return {"recipe": self.recipe, "env": self.cfg.env, "config": config}

    def save(self) -> Path:
        with self._phase("checkpoint"):
            state = {name: obj.state_dict() for name, obj in self.tracked.items()
                     if name != "buffer" or self.cfg.checkpoint_buffer}
            state["trainer"] = {"frames": self.frames, "updates": self.updates, "eval_history": self.eval_history,
                                "eval_extras": self.eval_extras, "eval_wall_s": self.eval_wall_s,
                                "curves": self.curves, "train_returns": self.train_returns,
                                "wall": self.wall_time_s, "rng": _rng_state()}
            return save_checkpoint(self.dir / "checkpoint.pt", state, self._meta())

    def save_best(self, k: int, value: float) -> Path:
        """best.pt: the networks (and observation statistics) of the best evaluation so far, atomically, with the
        evaluation they scored; load_policy(run_dir, which="best") rebuilds that policy."""
        state = {name: obj.state_dict() for name, obj in self.tracked.items()
                 if name not in ("buffer", "source", "optim")}
        state["best"] = {"frames": self.frames, "eval_index": k, self.metric: value}
        return save_checkpoint(self.dir / "best.pt", state, self._meta())

    def _load_for_resume(self, path: Path) -> dict:
        """The checkpoint's state, or a ConfigError when it is corrupt or from another recipe, env or options."""
        meta = self._meta()
        try:
            state = load_checkpoint(path, expect={"recipe": meta["recipe"], "env": meta["env"]})
            saved = torch.load(path, map_location="cpu", weights_only=False)["meta"]["config"]
        except CheckpointError as e:
            raise ConfigError("resume", self.cfg.resume, str(e)) from None
        # an option the saved run did not have (a newer version's) counts as its default: the run did without it
        defaults = {f.name: f.default for f in dataclasses.fields(self.cfg) if f.default is not dataclasses.MISSING}
        was = {k: saved.get(k, defaults.get(k)) for k in meta["config"]}
        diff = [f"--{k.replace('_', '-')} {was[k]!r} (this run: {v!r})" for k, v in meta["config"].items()
                if was[k] != v]
        if diff:
            raise ConfigError("resume", self.cfg.resume, "was run with other options: " + ", ".join(diff))
        return state

    def _restore(self) -> None:
        state = self._saved
        t = state["trainer"]
        self.frames, self.updates, self.wall_before = t["frames"], t["updates"], t["wall"]
        # the source last: restarting envs that could not be saved runs hooks that clear what came before
        for name, obj in sorted(self.tracked.items(), key=lambda item: item[0] == "source"):
            if name in state:
                obj.load_state_dict(state[name])
        self.eval_history = [tuple(x) for x in t["eval_history"]]
        self.eval_extras = [tuple(x) for x in t.get("eval_extras", [])]
        self.eval_wall_s = t.get("eval_wall_s", [None] * len(self.eval_history))  # older checkpoints: unknown
        self.curves.update(t.get("curves", {}))
        self.train_returns = [tuple(x) for x in t["train_returns"]]
        _set_rng_state(t["rng"])
        self._next_eval = _next_multiple(self.cfg.eval_every, self.frames)
        self._next_ckpt = _next_multiple(self.cfg.checkpoint_every, self.frames)
        self.run.print(f"resumed {self.dir} at {self.frames} frames")

    def choose_paths(self, **parts) -> dict:
        """The run's one --fast-path decision for ``collection=``, ``loss=`` and ``evaluation=`` components
        (recipes/common/fast_path.py): told to each, printed where a part falls back, kept in config.json and
        summary.json under "paths". --fast-path require stops here (a ConfigError) when a part cannot run fast."""
        plan = FastPath(getattr(self.cfg, "fast_path", "auto"))
        self.paths = plan.decide(**parts)
        for line in plan.fallbacks():
            self.run.print(line)
        self.run.add_config(paths=self.paths)
        return self.paths

    # --- the loop ------------------------------------------------------------------------------
    def batches(self, source):
        """Yields the source's batches until ``total_frames``; between batches evaluates, logs, checkpoints."""
        self._source = source  # closed by finish(), after the final checkpoint (which holds its state)
        if self.cfg.resume:
            self._restore()
        if self.frames >= self.cfg.total_frames or self.solved or (self.cfg.resume and self.out_of_time):
            return  # (a fresh run out of time before its first batch still plays one and evaluates it)
        frames_of = getattr(source, "frames", None) or (lambda batch: batch.numel())
        returns_of = getattr(source, "episode_returns", None)
        with self.run.progress(self.cfg.total_frames, "frames", unit="frame") as bar:
            bar.update(self.frames)
            while True:
                with self._phase("collect"):
                    data = source.next()
                t0 = self._start("update")
                yield data
                self._stop("update", t0)
                n = frames_of(data)
                self.frames += n
                bar.update(n)
                if returns_of is not None:
                    self._record_train_returns(returns_of(data))
                out_of_time = self.out_of_time  # read once: the final evaluation and the stop agree
                if self.frames >= self._next_eval or self.frames >= self.cfg.total_frames or out_of_time:
                    with self._phase("evaluate"):
                        self._evaluate()
                    bar.set_postfix({f"eval_{self.metric}": f"{self.eval_history[-1][1]:.1f}"})
                    self._next_eval = _next_multiple(self.cfg.eval_every, self.frames)
                if self.frames >= self.cfg.total_frames or self.solved or out_of_time:
                    break
                if self.frames >= self._next_ckpt:
                    self.save()
                    self._next_ckpt = _next_multiple(self.cfg.checkpoint_every, self.frames)

    @property
    def out_of_time(self) -> bool:
        """--time-limit-min reached (the wall time of every sitting of the run)."""
        limit = getattr(self.cfg, "time_limit_min", None)
        return limit is not None and self.wall_time_s >= 60.0 * limit

    @property
    def solved(self) -> bool:
        stop = self.cfg.stop_return
        return stop is not None and bool(self.eval_history) and self.eval_history[-1][1] >= stop

    def _record_train_returns(self, returns: list[float]) -> None:
        if returns:
            self.train_returns.extend((self.frames, r) for r in returns)
            self.run.log({"train/episode_return": sum(returns) / len(returns)}, step=self.frames)

    def _evaluate(self) -> None:
        k = len(self.eval_history)
        metrics = dict(self.evaluate(k))
        video = metrics.pop("video", None)
        value = float(metrics[self.metric])
        if value > max((v for _, v in self.eval_history), default=-math.inf):
            self.save_best(k, value)
        self.eval_history.append((self.frames, value))
        self.eval_wall_s.append(round(self.wall_time_s, 2))
        extra = {k: v for k, v in metrics.items() if k not in (self.metric, f"{self.metric}_min", f"{self.metric}_max")}
        if extra:  # what an env reports beyond the return (e.g. rooms visited): in summary.json too
            self.eval_extras.append((self.frames, extra))
        if video:
            path = write_video(self.dir / "videos" / f"eval_{self.frames:09d}.mp4", video, self.video_fps)
            if hasattr(self.run.logger, "log_video"):
                self.run.logger.log_video("eval/video", path, self.frames)
        self.run.log({**{f"eval/{k}": v for k, v in metrics.items()}, "sps": self.sps}, step=self.frames)

    def log(self, metrics: dict) -> None:
        """Training metrics, at most once per 1000 frames (the book's presets collect 2-4 frames per batch)."""
        if self._last_log is None or self.frames - self._last_log >= 1000:
            self.run.log(metrics, step=self.frames)
            self._last_log = self.frames
            for k, points in self.curves.items():
                if k in metrics:
                    points.append((self.frames, float(metrics[k])))

    def check_finite(self, loss: torch.Tensor, name: str = "loss") -> None:
        """Stops the run when ``loss`` is NaN or inf; checkpoint.pt still holds the last good state."""
        if not torch.isfinite(loss).all():
            bad = int((~torch.isfinite(loss)).sum())
            value = loss.item() if loss.numel() == 1 else f"non-finite in {bad} of {loss.numel()} values"
            raise NonFiniteLoss(f"{name} is {value} at frame {self.frames} (update {self.updates}); "
                                f"stopping. The last good checkpoint is {self.dir / 'checkpoint.pt'} "
                                "(if one was written); try a smaller learning rate")

    # --- results -------------------------------------------------------------------------------
    @property
    def wall_time_s(self) -> float:
        return self.wall_before + time.perf_counter() - self._t0

    @property
    def sps(self) -> float:
        return self.frames / max(self.wall_time_s, 1e-9)

    def finish(self, **results) -> dict:
        """Final checkpoint, learning-curve PNG and summary.json (frames, sps, final/best evaluation, history)."""
        self.save()
        if hasattr(getattr(self, "_source", None), "close"):
            self._source.close()
        with self._phase("plot"):
            self.plot()
        evals = [r for _, r in self.eval_history]
        m = self.metric
        # the book reports the mean training-episode return of its last iteration (here: the last eval_every frames,
        # or the last num_envs episodes when none ended then, e.g. 64 MuJoCo envs with 1000-step episodes)
        last = [r for f, r in self.train_returns if f > self.frames - self.cfg.eval_every] or [
            r for _, r in self.train_returns[-self.cfg.num_envs:]]
        summary = self.run.finish(
            frames=self.frames, updates=self.updates, sps=round(self.sps, 1),
            **{f"final_eval_{m}": evals[-1] if evals else None, f"best_eval_{m}": max(evals) if evals else None,
               f"mean_last3_eval_{m}": sum(evals[-3:]) / len(evals[-3:]) if evals else None},
            best_eval_frames=max(self.eval_history, key=lambda fv: fv[1])[0] if evals else None,
            final_train_return=sum(last) / len(last) if last else None,
            eval_history=self.eval_history, eval_wall_s=self.eval_wall_s,
            wall_time_s=round(self.wall_time_s, 3),  # includes time before a resume
            stopped_by="time limit" if self.out_of_time and self.frames < self.cfg.total_frames else
            "solved" if self.solved else "frame budget",
            timers={k: round(v, 2) for k, v in self.timers.items()},
            **({"paths": self.paths} if self.paths else {}), **self._extra_summary(), **results)
        if evals:
            self.run.print(f"final eval {m} {evals[-1]:.1f}, best {max(evals):.1f}, "
                           f"{self.frames} frames at {summary['sps']:.0f} frames/s")
        return summary

    def _extra_summary(self) -> dict:
        """final_eval_<k> and max_eval_<k> of every extra evaluation metric (none for most envs), and their history."""
        if not self.eval_extras:
            return {}
        keys = self.eval_extras[-1][1]
        return {**{f"final_eval_{k}": self.eval_extras[-1][1][k] for k in keys},
                **{f"max_eval_{k}": max(m.get(k, -math.inf) for _, m in self.eval_extras) for k in keys},
                "eval_extras_history": self.eval_extras}

    def plot(self) -> Path | None:
        if not self.eval_history:
            return None
        from recipes.common.plots import plt

        fig, ax = plt.subplots(figsize=(8, 5))
        if self.train_returns:
            x, y = zip(*self.train_returns)
            w = max(1, len(y) // 50)
            smooth = np.convolve(y, np.ones(w) / w, mode="valid")
            ax.plot(x[w - 1:], smooth, color="C0", alpha=0.5, label=f"training episodes (mean of {w})")
        x, y = zip(*self.eval_history)
        label = (f"evaluation (mean of {self.cfg.eval_episodes})" if self.metric == "return"
                 else f"evaluation: {self.metric}")
        ax.plot(x, y, color="C1", marker="o", markersize=3, label=label)
        best = max(self.eval_history, key=lambda fv: fv[1])
        ax.plot(*best, color="C3", marker="*", markersize=14, linestyle="none",
                label=f"best: {best[1]:.1f} at {best[0]} frames (best.pt)")
        ax.set_xlabel("frames")
        ax.set_ylabel("episode return" if self.metric == "return" else self.metric)
        ax.set_title(f"{self.recipe} on {self.cfg.env}, seed {self.cfg.seed}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = self.dir / "learning_curve.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        self.plot_curves()
        return path

    def plot_curves(self) -> Path | None:
        """training_curves.png: one panel per metric named in ``curves`` (e.g. RND's intrinsic reward)."""
        shown = {k: v for k, v in self.curves.items() if v}
        if not shown:
            return None
        from recipes.common.plots import plt

        fig, axes = plt.subplots(len(shown), 1, figsize=(8, 2.4 * len(shown)), sharex=True, squeeze=False)
        for ax, (name, points) in zip(axes[:, 0], shown.items()):
            ax.plot(*zip(*points), color="C0")
            ax.set_ylabel(name.removeprefix("train/"), fontsize=8)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("frames")
        axes[0, 0].set_title(f"{self.recipe} on {self.cfg.env}, seed {self.cfg.seed}")
        fig.tight_layout()
        path = self.dir / "training_curves.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path


class Attributes:
    """Checkpoints plain attributes of an object, e.g. ``Attributes(target_updater, "counter")``."""

    def __init__(self, obj, *names: str):
        self.obj, self.names = obj, names

    def state_dict(self) -> dict:
        return {n: getattr(self.obj, n) for n in self.names}

    def load_state_dict(self, state: dict) -> None:
        for n in self.names:
            setattr(self.obj, n, state[n])
