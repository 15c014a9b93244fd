"""Our recipes side by side with Stable-Baselines3 (SB3) as its users run it: RL Zoo's tuned hyperparameters.

    cd /work/main && .venv/bin/python -m benchmarks.peers                      # every task, 3 seeds (hours)
    .venv/bin/python -m benchmarks.peers --tasks dqn-cartpole ppo-cartpole     # the CartPole tasks only
    .venv/bin/python -m benchmarks.peers --tasks ppo-halfcheetah --seeds 1     # HalfCheetah-v5, 1M steps, 1 seed
    .venv/bin/python -m benchmarks.peers --quick                               # smoke check, tiny budgets

SB3 is an optional dependency: ``.venv/bin/python -m pip install --no-deps stable-baselines3==2.9.2`` (or
``pip install -e .[peers]``). CleanRL is not run: it is not pip-installable in a working form here (its
algorithms are single-file scripts, not a package, and this machine reaches no network but package registries).

Tasks, each side with its own tuned settings and budget:

* dqn-cartpole: ours ``python -m recipes.dqn`` (defaults, 60k frames, 8 envs) against SB3 ``DQN`` with RL Zoo's
  CartPole-v1 entry (50k steps, 1 env).
* ppo-cartpole: ours ``python -m recipes.ppo`` (defaults, 100k frames) against SB3 ``PPO`` with RL Zoo's
  CartPole-v1 entry (8 envs, 100k steps, lr and clip range linear to 0).
* ppo-halfcheetah: ours ``python -m recipes.ppo --env HalfCheetah-v5 --total-frames 1000000`` (the CPU MuJoCo
  settings) against SB3 ``PPO`` with RL Zoo's HalfCheetah-v4 entry applied to v5 (``VecNormalize`` of
  observations and rewards, 1 env, 1M steps); the evaluation normalises observations with the training
  statistics, frozen, and sums the raw rewards.
* dqn-pong: speed only. ALE/Pong-v5 as ours makes it (emulator frameskip 1 with a 4-frame skip taking the max of
  the last two frames, no sticky actions, 1-30 no-ops at reset, 84×84 gray, episodes cut at 108k emulator
  frames, rewards clipped for learning), 20k agent steps; ours ``python -m recipes.dqn --env ALE/Pong-v5``
  (defaults, 8 envs; the final checkpoint without the replay buffer); SB3 ``DQN`` ``CnnPolicy`` on
  ``AtariWrapper`` + ``VecFrameStack(4)`` with RL Zoo's atari entry, except ``learning_starts`` = ours (1000
  instead of 100k, else SB3 would make no update in the budget). Differences left: SB3 presses FIRE at reset
  and ends episodes on a lost life (Pong has no lives), and skips the network for ε-random actions. One
  1-episode evaluation at the end on both sides.

How each run is measured: every run is a fresh process (``python -m benchmarks.peers --child ours|sb3 ...``, the
same runner for both sides), seeds 0..N-1, the two sides one after the other in an order that alternates with the
seed (a change in the machine's load hits both alike). The child of ours imports the recipe, listens to the run
loop's phase hooks (``learning.listen_phases``) to stamp each evaluation with ``time.perf_counter()``, and runs the
recipe's CLI ``main`` with ``--logger none --quiet --run-dir <tmp> --seed S --total-frames N --eval-every E
--eval-episodes K``; the benchmark reads ``<tmp>/summary.json``. The child of SB3 builds the env and model from RL
Zoo's values and runs ``model.learn`` with a callback that, every E frames of its own schedule and at the end, plays
the first episode of each of K separate envs with the deterministic (greedy) policy (the protocol of ours:
recipes/common/collector_source.py ``evaluate``), and stamps it. Times are counted from just before the process is
launched (Python start-up and imports included: the child's stamps are taken relative to its own start, plus the
launch-to-child-start offset on the shared monotonic clock); evaluation time counts on both sides.

Reported per side (median [min–max] over seeds; a count where some seeds never reach the target): wall time until
the first evaluation whose mean over K episodes reaches the target (CartPole: 475), the final evaluation (at the
end of the budget) and the best one, SPS = frames / whole-process wall time, the whole-process wall time, the
start-up (launch until training begins), and ours/SB3 ratios (median of the per-seed ratios). The goals of the
project's issue are printed with PASS/FAIL from the measured numbers: ours at most 0.7× SB3's wall time to 475 on
both CartPole tasks, and ahead of SB3 on HalfCheetah-v5 in return at 1M steps and in wall time. Results: tables
on stdout, every run's raw numbers in ``docs/results/peers_<tasks>.json`` with the git state and load averages.
"""

from __future__ import annotations

import time

_T0 = time.perf_counter()  # this process's start as the runner sees it (after the interpreter's own start-up)
_T0_WALL = time.time()

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

from benchmarks.common import (command_line, default_out, fmt, fmt_range, fmt_x, load_1min, loadavg, log, median,  # noqa: E402
                               source_state, write_results)

perf = time.perf_counter
ROOT = Path(__file__).resolve().parents[1]
SB3_VERSION = "2.9.2"
INSTALL_HINT = (f"stable-baselines3 is not installed: .venv/bin/python -m pip install --no-deps "
                f"stable-baselines3=={SB3_VERSION}  (or: pip install -e .[peers])")
CLEANRL_NOTE = ("CleanRL: not run (not pip-installable in a working form here: its algorithms are single-file "
                "scripts, not a package, and this machine reaches no network but package registries)")
SOURCE_FILES = ("benchmarks/peers.py", "recipes/dqn.py", "recipes/ppo.py", "recipes/common/learning.py",
                "recipes/common/on_policy.py", "recipes/common/collector_source.py", "envs/gym_envs.py",
                "envs/obs_norm.py", "modules/networks.py", "modules/policies.py", "modules/frame_replay.py")

# =====================================================================================================
# SB3's side: RL Zoo's tuned hyperparameters (rl-baselines3-zoo, the files named above each dict), as facts.
# "lin_X": linear from X at the start to 0 at the end (RL Zoo's notation).
# =====================================================================================================
# RL Zoo hyperparams/dqn.yml, CartPole-v1
SB3_DQN_CARTPOLE = dict(n_timesteps=50_000, policy="MlpPolicy", learning_rate=2.3e-3, batch_size=64,
                        buffer_size=100_000, learning_starts=1000, gamma=0.99, target_update_interval=10,
                        train_freq=256, gradient_steps=128, exploration_fraction=0.16, exploration_final_eps=0.04,
                        policy_kwargs=dict(net_arch=[256, 256]))
# RL Zoo hyperparams/ppo.yml, CartPole-v1
SB3_PPO_CARTPOLE = dict(n_envs=8, n_timesteps=100_000, policy="MlpPolicy", n_steps=32, batch_size=256,
                        gae_lambda=0.8, gamma=0.98, n_epochs=20, ent_coef=0.0, learning_rate="lin_0.001",
                        clip_range="lin_0.2")
# RL Zoo hyperparams/ppo.yml, HalfCheetah-v4 (applied to HalfCheetah-v5); normalize: VecNormalize (obs and
# reward, with the algorithm's γ)
SB3_PPO_HALFCHEETAH = dict(normalize=True, n_envs=1, policy="MlpPolicy", n_timesteps=1_000_000, batch_size=64,
                           n_steps=512, gamma=0.98, learning_rate=2.0633e-05, ent_coef=0.000401762, clip_range=0.1,
                           n_epochs=20, gae_lambda=0.92, max_grad_norm=0.8, vf_coef=0.58096,
                           policy_kwargs=dict(log_std_init=-2, ortho_init=False, activation_fn="ReLU",
                                              net_arch=dict(pi=[256, 256], vf=[256, 256])))
# RL Zoo hyperparams/dqn.yml, atari (every Atari game)
SB3_DQN_ATARI = dict(env_wrapper="AtariWrapper", frame_stack=4, policy="CnnPolicy", n_timesteps=10_000_000,
                     buffer_size=100_000, learning_rate=1e-4, batch_size=32, learning_starts=100_000,
                     target_update_interval=1000, train_freq=4, gradient_steps=1, exploration_fraction=0.1,
                     exploration_final_eps=0.01, optimize_memory_usage=False)
# ALE/Pong-v5 made as ours makes it (envs/gym_envs.py atari_env: the skip is the wrapper's; ours' default
# --sticky-actions 0; ATARI_MAX_FRAMES)
ATARI_ENV_KWARGS = dict(frameskip=1, repeat_action_probability=0.0, max_num_frames_per_episode=108_000)

# One entry per task. ours: the recipe, its extra flags and default budget (python -m recipes.<recipe> defaults);
# sb3: the algorithm, RL Zoo's values and the benchmark's overrides of them. eval_every None: only at the end.
TASKS = {
    "dqn-cartpole": dict(
        title="DQN on CartPole-v1", env="CartPole-v1", target=475.0, eval_every=4000, eval_episodes=10,
        ours=dict(recipe="dqn", args=[], frames=60_000),
        sb3=dict(algo="DQN", hyperparams=SB3_DQN_CARTPOLE, overrides={}),
        quick=dict(frames=3000, eval_every=1500)),
    "ppo-cartpole": dict(
        title="PPO on CartPole-v1", env="CartPole-v1", target=475.0, eval_every=10_000, eval_episodes=10,
        ours=dict(recipe="ppo", args=[], frames=100_000),
        sb3=dict(algo="PPO", hyperparams=SB3_PPO_CARTPOLE, overrides={}),
        quick=dict(frames=3000, eval_every=1500)),
    "ppo-halfcheetah": dict(
        title="PPO on HalfCheetah-v5", env="HalfCheetah-v5", target=None, eval_every=50_000, eval_episodes=10,
        ours=dict(recipe="ppo", args=["--env", "HalfCheetah-v5"], frames=1_000_000),
        sb3=dict(algo="PPO", hyperparams=SB3_PPO_HALFCHEETAH, overrides={}),
        quick=dict(frames=4096, eval_every=2048)),
    "dqn-pong": dict(
        title="DQN on ALE/Pong-v5 (speed only)", env="ALE/Pong-v5", target=None, eval_every=None, eval_episodes=1,
        ours=dict(recipe="dqn", args=["--env", "ALE/Pong-v5", "--no-checkpoint-buffer"], frames=20_000),
        sb3=dict(algo="DQN", hyperparams=SB3_DQN_ATARI, overrides=dict(n_timesteps=20_000, learning_starts=1000)),
        quick=dict(frames=2000, eval_every=None)),
}
SIDES = ("ours", "sb3")
LABELS = dict(ours="ours (TorchRL recipe)", sb3=f"SB3 {SB3_VERSION} + RL Zoo hyperparameters")
RATIO_GOAL = 0.7  # ours at most 0.7× SB3's wall time to 475 on both CartPole tasks


def budget(task: dict, side: str, quick: bool) -> int:
    if quick:
        return task["quick"]["frames"]
    if side == "ours":
        return task["ours"]["frames"]
    return int({**task["sb3"]["hyperparams"], **task["sb3"]["overrides"]}["n_timesteps"])


def eval_every(task: dict, frames: int, quick: bool) -> int:
    """Evaluation interval in frames; None in the task: only the final evaluation (an interval of the budget)."""
    every = task["quick"]["eval_every"] if quick else task["eval_every"]
    return frames if every is None else every


def ours_argv(task: dict, seed: int, frames: int, every: int, run_dir: str) -> list[str]:
    """The recipe's command-line options for one run (``python -m recipes.<recipe>`` + these)."""
    return [*task["ours"]["args"], "--seed", str(seed), "--total-frames", str(frames), "--eval-every", str(every),
            "--eval-episodes", str(task["eval_episodes"]), "--logger", "none", "--quiet", "--run-dir", run_dir]


# =====================================================================================================
# The children: one fresh process per run
# =====================================================================================================
def shared_clock() -> bool:
    """perf_counter is the system-wide monotonic clock (Linux), so stamps of two processes compare."""
    return "CLOCK_MONOTONIC" in time.get_clock_info("perf_counter").implementation


def launch_offset(launch_t: float, launch_wall: float) -> float:
    """Seconds from the parent's launch of this process to this process's start (``_T0``)."""
    return _T0 - launch_t if shared_clock() else _T0_WALL - launch_wall


def child_ours(a: argparse.Namespace) -> None:
    """Runs the recipe's CLI entry in this process, with each evaluation stamped (seconds since ``_T0``)."""
    import runpy

    from recipes.common import learning

    task = TASKS[a.task]
    stamps, marks = [], {}

    def on_phase(trainer, phase: str, seconds: float | None) -> None:
        """The run loop's phase hooks: training starts with the first collection; each evaluation is stamped."""
        now = perf()
        marks.setdefault("train_start", now - _T0)
        if phase == "evaluate" and seconds is not None:
            frames, ret = trainer.eval_history[-1]
            stamps.append(dict(frames=int(frames), ret=float(ret), t=now - _T0, eval_s=seconds))

    recipe = task["ours"]["recipe"]
    sys.argv = [f"python -m recipes.{recipe}", *ours_argv(task, a.seed, a.frames, a.eval_every, a.run_dir)]
    status = "ok"
    try:
        with learning.listen_phases(on_phase):
            runpy.run_module(f"recipes.{recipe}", run_name="__main__", alter_sys=True)
    except SystemExit as e:
        status = f"exit {e.code}"
        raise
    except BaseException as e:
        status = f"{type(e).__name__}: {e}"
        raise
    finally:
        write_child_result(a, dict(status=status, stamps=stamps, train_start_s=marks.get("train_start")))


def write_child_result(a: argparse.Namespace, result: dict) -> None:
    result.update(launch_to_child_s=launch_offset(a.launch_t, a.launch_wall), child_end_s=perf() - _T0)
    Path(a.result).write_text(json.dumps(result, indent=1) + "\n")


def linear(start: float):
    """SB3 schedule: ``start`` × progress_remaining (1 at the start, 0 at the end)."""
    return lambda progress_remaining: progress_remaining * start


def sb3_kwargs(hp: dict) -> dict:
    """RL Zoo's values → keyword arguments of the SB3 algorithm (schedules and activation resolved)."""
    import torch

    out = {}
    for k, v in hp.items():
        if isinstance(v, str) and v.startswith("lin_"):
            v = linear(float(v[4:]))
        elif k == "policy_kwargs" and isinstance(v.get("activation_fn"), str):
            v = {**v, "activation_fn": getattr(torch.nn, v["activation_fn"])}
        out[k] = v
    return out


def child_sb3(a: argparse.Namespace) -> None:
    """Trains SB3 with RL Zoo's hyperparameters; a callback evaluates (ours' protocol) and stamps."""
    import torch

    torch.set_num_threads(1)
    import gymnasium as gym
    import numpy as np
    import stable_baselines3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_atari_env, make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecNormalize

    task = TASKS[a.task]
    hp = {**task["sb3"]["hyperparams"], **task["sb3"]["overrides"]}
    hp.pop("n_timesteps")  # the budget is a.frames
    n_envs = hp.pop("n_envs", 1)
    normalize = hp.pop("normalize", False)
    wrapper = hp.pop("env_wrapper", None)
    frame_stack = hp.pop("frame_stack", None)
    policy = hp.pop("policy")
    env_id = task["env"]
    atari = wrapper == "AtariWrapper"

    if atari:
        import ale_py
        from stable_baselines3.common.atari_wrappers import AtariWrapper

        gym.register_envs(ale_py)
        env = make_atari_env(env_id, n_envs=n_envs, seed=a.seed, env_kwargs=ATARI_ENV_KWARGS)

        def make_eval():  # whole games, raw score
            return AtariWrapper(gym.make(env_id, **ATARI_ENV_KWARGS), terminal_on_life_loss=False, clip_reward=False)

        eval_env = DummyVecEnv([make_eval] * task["eval_episodes"])
    else:
        env = make_vec_env(env_id, n_envs=n_envs, seed=a.seed)
        eval_env = DummyVecEnv([lambda: gym.make(env_id)] * task["eval_episodes"])
    if frame_stack:
        env, eval_env = VecFrameStack(env, n_stack=frame_stack), VecFrameStack(eval_env, n_stack=frame_stack)
    if normalize:
        env = VecNormalize(env, gamma=hp["gamma"])
    algo = getattr(stable_baselines3, task["sb3"]["algo"])
    model = algo(policy, env, seed=a.seed, verbose=0, **sb3_kwargs(hp))
    stamps = []

    def evaluate(k: int) -> float:
        """Mean return of the first episode of each eval env, deterministic; observations normalised with the
        training statistics as they are now, not updated (VecNormalize.normalize_obs reads them only)."""
        norm = model.get_vec_normalize_env()
        n = eval_env.num_envs
        eval_env.seed(a.seed * 1_000_003 + 7_919 * (k + 1))
        obs = eval_env.reset()
        returns, running = np.full(n, np.nan), np.zeros(n)
        finished = np.zeros(n, dtype=bool)
        while not finished.all():
            action, _ = model.predict(norm.normalize_obs(obs) if norm is not None else obs, deterministic=True)
            obs, reward, done, _ = eval_env.step(action)
            running += reward  # the raw reward (the eval env has no reward wrapper)
            new = done & ~finished
            returns[new] = running[new]
            finished |= done
            running[done] = 0.0
        return float(returns.mean())

    class EvalStamps(BaseCallback):
        """Evaluates every ``every`` frames of SB3's own schedule and at the end; stamps each one."""

        def __init__(self, every: int):
            super().__init__(verbose=0)
            self.every, self.next_eval = every, every

        def _stamp(self) -> None:
            t = perf()
            ret = evaluate(len(stamps))
            t1 = perf()
            stamps.append(dict(frames=int(self.model.num_timesteps), ret=ret, t=t1 - _T0, eval_s=t1 - t))

        def _on_step(self) -> bool:
            if self.model.num_timesteps >= self.next_eval:
                self._stamp()
                self.next_eval = (self.model.num_timesteps // self.every + 1) * self.every
            return True

        def _on_training_end(self) -> None:
            if not stamps or stamps[-1]["frames"] != self.model.num_timesteps:
                self._stamp()

    def gradient_steps() -> int:  # SB3's PPO counts epochs in _n_updates, its DQN gradient steps
        n = int(getattr(model, "_n_updates", 0))
        if task["sb3"]["algo"] == "PPO":
            n *= math.ceil(model.n_steps * model.n_envs / model.batch_size)
        return n

    train_start = perf() - _T0
    status = "ok"
    try:
        model.learn(total_timesteps=a.frames, callback=EvalStamps(a.eval_every))
        learn_s = perf() - _T0 - train_start
    except BaseException as e:
        status, learn_s = f"{type(e).__name__}: {e}", None
        raise
    finally:
        write_child_result(a, dict(status=status, stamps=stamps, train_start_s=train_start, learn_s=learn_s,
                                   frames=int(model.num_timesteps), updates=gradient_steps(),
                                   sb3=stable_baselines3.__version__, torch_threads=torch.get_num_threads()))
    env.close()
    eval_env.close()


def child_main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.peers --child", description="one run (internal)")
    p.add_argument("--child", choices=SIDES, required=True)
    p.add_argument("--task", choices=list(TASKS), required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--frames", type=int, required=True)
    p.add_argument("--eval-every", type=int, required=True)
    p.add_argument("--result", required=True)
    p.add_argument("--run-dir", required=True)
    p.add_argument("--launch-t", type=float, required=True)
    p.add_argument("--launch-wall", type=float, required=True)
    a = p.parse_args(argv)
    (child_ours if a.child == "ours" else child_sb3)(a)


# =====================================================================================================
# The parent: launch, time, collect
# =====================================================================================================
def run_one(task_name: str, side: str, seed: int, quick: bool, tmp: Path, target: float | None) -> dict:
    task = TASKS[task_name]
    frames = budget(task, side, quick)
    every = eval_every(task, frames, quick)
    tag = f"{task_name}-{side}-{seed}"
    result, run_dir = tmp / f"{tag}.json", tmp / f"{tag}-run"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "WANDB_MODE": "offline"}
    l0 = load_1min()
    with open(tmp / f"{tag}.out", "w") as out, open(tmp / f"{tag}.err", "w") as err:
        launch_wall, launch_t = time.time(), perf()
        cmd = [sys.executable, "-m", "benchmarks.peers", "--child", side, "--task", task_name, "--seed", str(seed),
               "--frames", str(frames), "--eval-every", str(every), "--result", str(result),
               "--run-dir", str(run_dir), "--launch-t", repr(launch_t), "--launch-wall", repr(launch_wall)]
        rc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=out, stderr=err).wait()
        wall = perf() - launch_t
    if rc != 0:
        tail = (tmp / f"{tag}.err").read_text()[-3000:]
        raise RuntimeError(f"{tag}: the child exited with {rc}:\n{tail}")
    child = json.loads(result.read_text())
    offset = child["launch_to_child_s"]
    if side == "ours":
        summary = json.loads((run_dir / "summary.json").read_text())
        n_frames, updates, train_s = int(summary["frames"]), summary.get("updates"), summary["wall_time_s"]
        history = [(int(f), float(r)) for f, r in summary["eval_history"]]
        final_eval, best_eval = summary["final_eval_return"], summary["best_eval_return"]
        command = f"python -m recipes.{task['ours']['recipe']} " + " ".join(
            ours_argv(task, seed, frames, every, "<tmp>"))
    else:
        n_frames, updates, train_s = child["frames"], child["updates"], child["learn_s"]
        history = [(s["frames"], s["ret"]) for s in child["stamps"]]
        final_eval = history[-1][1] if history else None
        best_eval = max(r for _, r in history) if history else None
        command = f"SB3 {task['sb3']['algo']}({json.dumps({**task['sb3']['hyperparams'], **task['sb3']['overrides']})})"
    stamps = [dict(s, wall_s=offset + s["t"]) for s in child["stamps"]]  # seconds since the launch
    first = next((s for s in stamps if s["ret"] >= target), None) if target is not None else None
    eval_s = sum(s["eval_s"] for s in stamps)
    return dict(
        seed=seed, side=side, command=command, frames=n_frames, budget=frames, eval_every=every,
        eval_episodes=task["eval_episodes"], updates=updates, wall_s=wall, sps=n_frames / wall,
        sps_excl_eval=n_frames / max(wall - eval_s, 1e-9), eval_s=eval_s, launch_to_child_s=offset,
        startup_s=offset + child["train_start_s"] if child.get("train_start_s") is not None else None,
        train_s=train_s, final_eval_return=final_eval, best_eval_return=best_eval, eval_history=history,
        eval_stamps=stamps, wall_s_to_target=first["wall_s"] if first else None,
        frames_to_target=first["frames"] if first else None, load_1min_before=l0, load_1min_after=load_1min())


def per_seed_ratios(ours: list[dict], sb3: list[dict], key: str) -> list[float]:
    return [o[key] / s[key] for o, s in zip(ours, sb3) if o[key] is not None and s[key] is not None and s[key] > 0]


def ratio_unreached_infinite(ours: list[dict], sb3: list[dict], key: str) -> tuple[float | None, int]:
    """Median of the per-seed ratios with a run that never reached the target counted as taking forever (a seed
    neither side reached is left out), and the number of seeds counted."""
    rs = []
    for o, s in zip(ours, sb3):
        a, b = o[key], s[key]
        if a is None and b is None:
            continue
        rs.append(math.inf if a is None else 0.0 if b is None else a / b)
    return median(rs), len(rs)


def goals(runs: dict, quick: bool) -> list[dict]:
    """The issue's goals, judged from the measured numbers."""
    out = []
    for name in ("dqn-cartpole", "ppo-cartpole"):
        goal = f"{TASKS[name]['title']}: ours at most {RATIO_GOAL}× SB3's wall time to 475"
        if name not in runs:
            out.append(dict(task=name, goal=goal, verdict="not measured", detail=""))
            continue
        r, n = ratio_unreached_infinite(runs[name]["ours"], runs[name]["sb3"], "wall_s_to_target")
        ok = r is not None and r <= RATIO_GOAL
        shown = "∞" if r == math.inf else fmt(r, ".2f")
        detail = (f"median per-seed ratio {shown}× over {n} seed(s) (a run that never reaches 475 counts "
                  "as infinite time)" if r is not None else "neither side reached 475 in any seed")
        out.append(dict(task=name, goal=goal, verdict="PASS" if ok else "FAIL", detail=detail, ratio=r))
    name = "ppo-halfcheetah"
    goal = f"{TASKS[name]['title']}: ours ahead of SB3 in return at 1M steps (final evaluation) and in wall time"
    if name not in runs:
        out.append(dict(task=name, goal=goal, verdict="not measured", detail=""))
    else:
        o, s = runs[name]["ours"], runs[name]["sb3"]
        ret_o, ret_s = median([r["final_eval_return"] for r in o]), median([r["final_eval_return"] for r in s])
        wall_o, wall_s = median([r["wall_s"] for r in o]), median([r["wall_s"] for r in s])
        ok_ret = ret_o is not None and ret_s is not None and ret_o > ret_s
        ok_wall = wall_o < wall_s
        steps = {r["budget"] for r in o + s}
        detail = (f"final eval (median) ours {fmt(ret_o, '.1f')} vs SB3 {fmt(ret_s, '.1f')} "
                  f"({'ahead' if ok_ret else 'not ahead'}); wall time ours {fmt(wall_o, '.0f')} s vs SB3 "
                  f"{fmt(wall_s, '.0f')} s ({'ahead' if ok_wall else 'not ahead'})")
        if steps != {1_000_000}:
            detail += f"; budget {'/'.join(str(x) for x in sorted(steps))} steps, not 1M"
        out.append(dict(task=name, goal=goal, verdict="PASS" if ok_ret and ok_wall else "FAIL", detail=detail,
                        ahead_in_return=ok_ret, ahead_in_wall_time=ok_wall))
    if quick:
        for g in out:
            if g["verdict"] != "not measured":
                g["detail"] += "; --quick budgets: the verdict means nothing"
    return out


def print_table(name: str, rs: dict, args, goal_lines: list[dict]) -> dict:
    task = TASKS[name]
    target = task["target"]
    t_label = f"wall s to {target:g}" if target is not None else "wall s to target"
    n = len(rs["ours"])
    print()
    print(f"### {task['title']}: ours vs SB3 ({n} seed{'s' if n != 1 else ''}, median [min–max]"
          f"{', --quick budgets' if args.quick else ''})")
    print()
    print(f"| side | frames | updates | {t_label} | final eval | best eval | SPS | SPS excl. eval | wall s "
          "| start-up s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for side in SIDES:
        r = rs[side]
        print(f"| {LABELS[side]} | {fmt_range([x['frames'] for x in r])} | {fmt_range([x['updates'] for x in r])} "
              f"| {fmt_range([x['wall_s_to_target'] for x in r], '.1f') if target is not None else 'n/a'} "
              f"| {fmt_range([x['final_eval_return'] for x in r], '.1f')} "
              f"| {fmt_range([x['best_eval_return'] for x in r], '.1f')} "
              f"| {fmt_range([x['sps'] for x in r])} | {fmt_range([x['sps_excl_eval'] for x in r])} "
              f"| {fmt_range([x['wall_s'] for x in r], '.1f')} | {fmt_range([x['startup_s'] for x in r], '.1f')} |")
    ratios = {k: median(per_seed_ratios(rs["ours"], rs["sb3"], k))
              for k in ("wall_s_to_target", "sps", "sps_excl_eval", "wall_s")}
    both = len(per_seed_ratios(rs["ours"], rs["sb3"], "wall_s_to_target"))
    to_target = (f"{fmt_x(ratios['wall_s_to_target'])} ({both} seed{'s' if both != 1 else ''} both reached)"
                 if target is not None else "n/a")
    print(f"| ratio ours / SB3 (median of per-seed ratios) | | | {to_target} | | | {fmt_x(ratios['sps'])} "
          f"| {fmt_x(ratios['sps_excl_eval'])} | {fmt_x(ratios['wall_s'])} | |")
    print(f"| {CLEANRL_NOTE} | | | | | | | | | |")
    print()
    extra = "; SB3 learning_starts = ours' 1000 (RL Zoo: 100k)" if name == "dqn-pong" else ""
    k = task["eval_episodes"]
    print(f"Evaluation: {k} episode{'s' if k != 1 else ''}, deterministic, "
          + (f"every {eval_every(task, budget(task, 'ours', args.quick), args.quick)} frames and "
             if task["eval_every"] is not None and not (args.quick and task["quick"]["eval_every"] is None) else "")
          + f"at the end, on both sides; times from the process launch{extra}.")
    for g in goal_lines:
        if g["task"] == name:
            print(f"Goal: {g['goal']}: **{g['verdict']}** ({g['detail']})")
    keys = ("frames", "updates", "wall_s_to_target", "final_eval_return", "best_eval_return", "sps", "sps_excl_eval",
            "wall_s", "startup_s", "eval_s")
    per_side = {side: dict(label=LABELS[side], **{k: median([x[k] for x in rs[side]]) for k in keys},
                           reached_target=sum(x["wall_s_to_target"] is not None for x in rs[side])) for side in SIDES}
    return dict(ratios=ratios, seeds_both_reached=both, **per_side)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.peers", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", choices=list(TASKS), default=list(TASKS), metavar="TASK",
                   help=f"tasks to run, of {', '.join(TASKS)} (default: all)")
    p.add_argument("--seeds", type=int, default=3, metavar="N",
                   help="seeds 0..N-1, one fresh process per side and seed (default 3; with --quick 1)")
    p.add_argument("--quick", action="store_true",
                   help="smoke check: tiny budgets (CartPole 3000 frames, HalfCheetah 4096, Pong 2000) and 1 seed; "
                        "the numbers and verdicts mean nothing")
    p.add_argument("--out", type=Path, default=None,
                   help="JSON file to write (default docs/results/peers_<tasks>.json, e.g. peers_ppo_cartpole.json; "
                        "--quick: benchmarks/out/)")
    args = p.parse_args(argv)
    given = argv if argv is not None else sys.argv[1:]
    if args.quick and "--seeds" not in given:
        args.seeds = 1
    if args.seeds < 1:
        p.error(f"--seeds must be at least 1, got {args.seeds}")
    args.tasks = list(dict.fromkeys(args.tasks))
    if args.out is None:
        args.out = default_out("peers_" + "_".join(t.replace("-", "_") for t in args.tasks) + ".json", args.quick)
    return args


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        child_main(argv)
        return {}
    args = parse_args(argv)
    if importlib.util.find_spec("stable_baselines3") is None:
        print(INSTALL_HINT, file=sys.stderr)
        sys.exit(2)
    import stable_baselines3

    seeds = list(range(args.seeds))
    load_start = loadavg()
    source = source_state(SOURCE_FILES)
    log(f"peers: tasks {args.tasks}, seeds {seeds}{', --quick' if args.quick else ''}; source at {source['commit']}, "
        f"modified: {source['modified']}; loadavg at start {load_start}")
    t_start = perf()
    runs: dict[str, dict[str, list[dict]]] = {}
    with tempfile.TemporaryDirectory(prefix="peers_") as tmp:
        for name in args.tasks:
            runs[name] = {s: [] for s in SIDES}
            for i, seed in enumerate(seeds):
                order = SIDES[i % 2:] + SIDES[:i % 2]  # who goes first alternates with the seed
                for side in order:
                    r = run_one(name, side, seed, args.quick, Path(tmp), TASKS[name]["target"])
                    runs[name][side].append(r)
                    log(f"  {name} seed {seed} {side:4s}: {r['frames']} frames in {r['wall_s']:6.1f} s = "
                        f"{r['sps']:6.0f} SPS, start-up {fmt(r['startup_s'], '.1f')} s, final eval "
                        f"{fmt(r['final_eval_return'], '.1f')}, best {fmt(r['best_eval_return'], '.1f')}, target at "
                        f"{fmt(r['wall_s_to_target'], '.1f')} s; load {r['load_1min_before']} → "
                        f"{r['load_1min_after']}")
    load_end = loadavg()
    total_s = perf() - t_start
    goal_lines = goals(runs, args.quick)
    summary = {name: print_table(name, runs[name], args, goal_lines) for name in args.tasks}
    print()
    print("Goals (from the project's issue):")
    print()
    for g in goal_lines:
        print(f"- {g['verdict']}: {g['goal']}" + (f" ({g['detail']})" if g["detail"] else ""))
    print()
    print(CLEANRL_NOTE + ".")
    print(f"loadavg at start {load_start}, at end {load_end} ({os.cpu_count()} CPUs); {total_s:.0f} s in all")

    import gymnasium
    import torch

    out = dict(
        settings=dict(tasks=args.tasks, seeds=seeds, quick=args.quick, source=source, loadavg_start=load_start,
                      loadavg_end=load_end, total_s=total_s, sb3=stable_baselines3.__version__,
                      torch=torch.__version__, gymnasium=gymnasium.__version__, python=platform.python_version(),
                      machine=platform.machine(), cpus=os.cpu_count(), shared_clock=shared_clock(),
                      task_settings={n: TASKS[n] for n in args.tasks}, cleanrl=CLEANRL_NOTE),
        labels=LABELS, runs=runs, summary=summary, goals=goal_lines)
    write_results(args.out, out, command_line("benchmarks.peers", argv))
    return out


if __name__ == "__main__":
    main()
