"""What every learning recipe (Parts II-IV) shares: options, evaluation, checkpoints and resume, the NaN guard,
the summary and the learning curve. A recipe keeps its algorithm; this file keeps the plumbing.

    with Trainer("dqn", cfg, eval_env=..., eval_policy=...) as tr:
        tr.track(loss=loss_module, optim=optim, explore=egreedy, buffer=buffer)  # what a checkpoint holds
        for data in tr.batches(collector):     # evaluates, logs and checkpoints between batches
            ...                                # the algorithm's update
            tr.check_finite(loss)              # NaN/inf stops the run, naming the step
        return tr.finish()

Determinism across a crash: a checkpoint is written between batches, and right after it the training envs
start new episodes from seeds derived from (seed, frames). A resumed run restores the checkpoint and starts
the same episodes, so it continues exactly as the uninterrupted run would (tests/recipes/test_resume.py).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import random
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from recipes.common.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from recipes.common.config import RunConfig, check_int, resolved
from recipes.common.errors import ConfigError, TrainingError
from recipes.common.run import Run

logging.getLogger("torchrl").setLevel(logging.WARNING)  # TorchRL logs spec checks at INFO on every env build

# Options that may differ between a run and its resumption (they do not change what is computed).
RUN_CONTROL = ("run_dir", "logger", "quiet", "resume", "total_frames", "save_video", "stop_return")


@dataclass
class LearningConfig(RunConfig):
    """Options of every learning recipe."""

    total_frames: int = 100_000
    """training budget in environment steps summed over the training envs (Atari: agent steps, 4 emulator frames each)"""
    num_envs: int = 8
    """training environments stepped together as one batch (amortises TorchRL's per-step cost)"""
    eval_every: int = 10_000
    """evaluate every this many frames, and at the end"""
    eval_episodes: int = 10
    """episodes per evaluation, on separate environments, greedy/deterministic policy"""
    checkpoint_every: int = 50_000
    """write <run-dir>/checkpoint.pt every this many frames, and at the end (atomically)"""
    checkpoint_buffer: bool = True
    """include the replay buffer in checkpoints (exact resume; turn off for a 1M-frame Atari buffer)"""
    resume: str | None = None
    """continue the run in this run directory from its checkpoint (same options; --total-frames may grow)"""
    save_video: bool = False
    """record the first episode of each evaluation to <run-dir>/videos/*.mp4 (and to wandb)"""
    stop_return: float | None = None
    """stop early once an evaluation's mean return reaches this (e.g. 475 on CartPole-v1); none: use the budget"""

    def validate(self) -> None:
        super().validate()
        for name in ("total_frames", "num_envs", "eval_every", "eval_episodes", "checkpoint_every"):
            check_int(self, name)


class NonFiniteLoss(TrainingError):
    """A loss became NaN or inf; the last good checkpoint is kept."""


def _rng_state() -> dict:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}


def _set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


@torch.no_grad()
def evaluate(policy, env, episodes: int, *, seed: int, video: list | None = None) -> list[float]:
    """Returns of the first episode of each of ``env``'s ``episodes`` envs, acting deterministically.

    ``env`` is reseeded, so an evaluation depends only on the policy and ``seed``; the global RNG is left
    untouched (an ε > 0 evaluation policy draws from a forked stream). ``video`` collects env 0's frames.
    """
    from envs.gym_envs import vector_env

    env.set_seed(seed)
    forget_last_step(env)
    td = env.reset()
    returns = torch.full((episodes,), float("nan"))
    finished = torch.zeros(episodes, dtype=torch.bool)
    with torch.random.fork_rng(), set_exploration_type(ExplorationType.DETERMINISTIC):
        torch.manual_seed(seed)
        while not finished.all():
            if video is not None and not finished[0]:
                video.append(vector_env(env).envs[0].render())
            td, td_next = env.step_and_maybe_reset(policy(td))
            done = td["next", "done"].reshape(episodes) & ~finished
            returns[done] = td["next", "episode_reward"].reshape(episodes)[done]
            finished |= done
            td = td_next
    return returns.tolist()


def forget_last_step(env) -> None:
    """Makes the next ``env.reset()`` a full reset. TorchRL 0.14.1's VecGymEnvTransform reads a reset without
    "_reset" as a reset of the envs that were done at the last step and writes the last step's observations back
    for all envs (stale ones for the envs that were not done, while gymnasium did reset them)."""
    from torchrl.envs.transforms import VecGymEnvTransform

    for t in env.transform.modules() if hasattr(env, "transform") else ():
        if isinstance(t, VecGymEnvTransform):
            t._memo.clear()


def write_video(path: Path, frames: list, fps: int) -> Path:
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimwrite(path, [np.asarray(f) for f in frames], fps=fps, macro_block_size=1)
    return path


class Trainer:
    """Run directory, logger, evaluation schedule, checkpoints/resume and the summary of a learning recipe."""

    def __init__(self, recipe: str, cfg: LearningConfig, *, eval_env, eval_policy, env_seed_fn=None,
                 video_fps: int = 30, extra_summary=None, before_eval=None, on_new_episodes=None):
        cfg.validate()
        self.recipe, self.cfg = recipe, cfg
        self.eval_env, self.eval_policy, self.video_fps = eval_env, eval_policy, video_fps
        self.before_eval = before_eval  # e.g. give the eval env the training observation statistics
        self.on_new_episodes = on_new_episodes  # e.g. forget unfinished episodes (the envs restart theirs)
        self.extra_summary = extra_summary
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
        self.train_returns: list[tuple[int, float]] = []
        self.wall_before = 0.0  # wall time spent before a resume
        self._next_eval = cfg.eval_every
        self._next_ckpt = cfg.checkpoint_every
        self._last_log: int | None = None
        self._t0 = time.perf_counter()

    def __enter__(self) -> "Trainer":
        return self

    def __exit__(self, *exc) -> None:
        self.run.__exit__(*exc)

    # --- checkpoint content ------------------------------------------------------------------
    def track(self, **stateful) -> None:
        """Objects with state_dict()/load_state_dict() that a checkpoint holds (networks, optimiser, ε, buffer)."""
        self.tracked.update({k: v for k, v in stateful.items() if v is not None})

    def _meta(self) -> dict:
        config = {k: v for k, v in resolved(self.cfg).items() if k not in RUN_CONTROL}
        return {"recipe": self.recipe, "env": self.cfg.env, "config": config}

    def save(self) -> Path:
        state = {name: obj.state_dict() for name, obj in self.tracked.items()
                 if name != "buffer" or self.cfg.checkpoint_buffer}
        state["trainer"] = {"frames": self.frames, "updates": self.updates, "eval_history": self.eval_history,
                            "train_returns": self.train_returns, "wall": self.wall_time_s, "rng": _rng_state()}
        return save_checkpoint(self.dir / "checkpoint.pt", state, self._meta())

    def _load_for_resume(self, path: Path) -> dict:
        """The checkpoint's state, or a ConfigError when it is corrupt or from another recipe, env or options."""
        meta = self._meta()
        try:
            state = load_checkpoint(path, expect={"recipe": meta["recipe"], "env": meta["env"]})
            saved = torch.load(path, map_location="cpu", weights_only=False)["meta"]["config"]
        except CheckpointError as e:
            raise ConfigError("resume", self.cfg.resume, str(e)) from None
        diff = [f"--{k.replace('_', '-')} {saved.get(k)!r} (this run: {v!r})" for k, v in meta["config"].items()
                if saved.get(k) != v]
        if diff:
            raise ConfigError("resume", self.cfg.resume, "was run with other options: " + ", ".join(diff))
        return state

    def _restore(self) -> None:
        state = self._saved
        for name, obj in self.tracked.items():
            if name in state:
                obj.load_state_dict(state[name])
        t = state["trainer"]
        self.frames, self.updates, self.wall_before = t["frames"], t["updates"], t["wall"]
        self.eval_history = [tuple(x) for x in t["eval_history"]]
        self.train_returns = [tuple(x) for x in t["train_returns"]]
        _set_rng_state(t["rng"])
        every = self.cfg.eval_every, self.cfg.checkpoint_every
        self._next_eval = (self.frames // every[0] + 1) * every[0]
        self._next_ckpt = (self.frames // every[1] + 1) * every[1]
        self.run.print(f"resumed {self.dir} at {self.frames} frames")

    def _new_episodes(self, collector) -> None:
        """Training envs start fresh episodes from seeds fixed by (seed, frames): the resume point."""
        collector.set_seed(self.cfg.seed * 1_000_003 + self.frames)
        forget_last_step(collector.env)
        collector.reset()
        if self.on_new_episodes is not None:
            self.on_new_episodes()

    # --- the loop ------------------------------------------------------------------------------
    def batches(self, collector):
        """Yields the collector's batches until ``total_frames``; between batches evaluates, logs, checkpoints.
        ``on_new_episodes()`` runs whenever the envs restart their episodes (at the start and after checkpoints)."""
        if self.cfg.resume:
            self._restore()
        if self.frames >= self.cfg.total_frames or self.solved:
            return
        self._new_episodes(collector)
        with self.run.progress(self.cfg.total_frames, "frames", unit="frame") as bar:
            bar.update(self.frames)
            for data in collector:
                yield data
                n = data.numel()
                self.frames += n
                bar.update(n)
                self._record_train_returns(data)
                if self.frames >= self._next_eval or self.frames >= self.cfg.total_frames:
                    self._evaluate()
                    bar.set_postfix(eval_return=f"{self.eval_history[-1][1]:.1f}")
                    self._next_eval += self.cfg.eval_every * max(1, math.ceil(
                        (self.frames - self._next_eval + 1) / self.cfg.eval_every))
                if self.frames >= self.cfg.total_frames or self.solved:
                    break
                if self.frames >= self._next_ckpt:
                    self.save()
                    self._next_ckpt += self.cfg.checkpoint_every * max(1, math.ceil(
                        (self.frames - self._next_ckpt + 1) / self.cfg.checkpoint_every))
                    self._new_episodes(collector)
        collector.shutdown()

    @property
    def solved(self) -> bool:
        stop = self.cfg.stop_return
        return stop is not None and bool(self.eval_history) and self.eval_history[-1][1] >= stop

    def _record_train_returns(self, data) -> None:
        done = data["next", "done"].squeeze(-1)
        if done.any():
            rets = data["next", "episode_reward"].squeeze(-1)[done]
            for r in rets.tolist():
                self.train_returns.append((self.frames, r))
            self.run.log({"train/episode_return": float(rets.mean())}, step=self.frames)

    def _evaluate(self) -> None:
        video = [] if self.cfg.save_video else None
        if self.before_eval is not None:
            self.before_eval()
        k = len(self.eval_history)
        returns = evaluate(self.eval_policy, self.eval_env, self.cfg.eval_episodes,
                           seed=self.cfg.seed * 1_000_003 + 7_919 * (k + 1), video=video)
        mean = float(np.mean(returns))
        self.eval_history.append((self.frames, mean))
        metrics = {"eval/return": mean, "eval/return_min": min(returns), "eval/return_max": max(returns),
                   "sps": self.sps}
        if video:
            path = write_video(self.dir / "videos" / f"eval_{self.frames:09d}.mp4", video, self.video_fps)
            if hasattr(self.run.logger, "log_video"):
                self.run.logger.log_video("eval/video", path, self.frames)
        self.run.log(metrics, step=self.frames)

    def log(self, metrics: dict) -> None:
        """Training metrics, at most once per 1000 frames (the book's presets collect 2-4 frames per batch)."""
        if self._last_log is None or self.frames - self._last_log >= 1000:
            self.run.log(metrics, step=self.frames)
            self._last_log = self.frames

    def check_finite(self, loss: torch.Tensor, name: str = "loss") -> None:
        """Stops the run when ``loss`` is NaN or inf; checkpoint.pt still holds the last good state."""
        if not torch.isfinite(loss).all():
            value = loss.item() if loss.numel() == 1 else f"non-finite in {int((~torch.isfinite(loss)).sum())} of {loss.numel()} values"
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
        """Final checkpoint, learning-curve PNG and summary.json (frames, sps, final/best eval return, history)."""
        self.save()
        self.plot()
        evals = [r for _, r in self.eval_history]
        # the book reports the mean training-episode return of its last iteration (here: the last eval_every frames,
        # or the last num_envs episodes when none ended then, e.g. 64 MuJoCo envs with 1000-step episodes)
        last = [r for f, r in self.train_returns if f > self.frames - self.cfg.eval_every] or [
            r for _, r in self.train_returns[-self.cfg.num_envs:]]
        summary = self.run.finish(
            frames=self.frames, updates=self.updates, sps=round(self.sps, 1),
            final_eval_return=evals[-1] if evals else None, best_eval_return=max(evals) if evals else None,
            final_train_return=sum(last) / len(last) if last else None,
            eval_history=self.eval_history, wall_time_s=round(self.wall_time_s, 3),  # includes time before a resume
            **(self.extra_summary() if self.extra_summary else {}), **results)
        self.run.print(f"final eval return {summary['final_eval_return']:.1f}, best {summary['best_eval_return']:.1f}, "
                       f"{self.frames} frames at {summary['sps']:.0f} frames/s")
        return summary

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
        ax.plot(x, y, color="C1", marker="o", markersize=3, label=f"evaluation (mean of {self.cfg.eval_episodes})")
        ax.set_xlabel("frames")
        ax.set_ylabel("episode return")
        ax.set_title(f"{self.recipe} on {self.cfg.env}, seed {self.cfg.seed}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = self.dir / "learning_curve.png"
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


def apply_preset(cfg, values: dict):
    """Sets ``values`` on every option still at its default and not given on the command line (an option given
    there wins, even when it equals the default; from code, an option equal to its default counts as not given)."""
    defaults = {f.name: f.default for f in dataclasses.fields(cfg)}
    given = getattr(cfg, "_given", frozenset())
    changes = {k: v for k, v in values.items() if k not in given and getattr(cfg, k) == defaults[k]}
    new = dataclasses.replace(cfg, **changes)
    new._given = given
    return new
