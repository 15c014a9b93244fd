"""Atari (ALE/Pong-v5) throughput of our pipeline, from the bare gymnasium env stack to the full DQN recipe.

    cd /work/main && .venv/bin/python -m benchmarks.atari_speed           # 8 envs, 3 rounds, a 5120-step dqn.train
    .venv/bin/python -m benchmarks.atari_speed --num-envs 4 --train-steps 8192
    .venv/bin/python -m benchmarks.atari_speed --quick                    # smoke check, tiny budgets

All cases use N envs in one gymnasium ``SyncVectorEnv`` (SAME_STEP autoreset) of envs/gym_envs.py's Atari stack
(``AtariPreprocessing``: 1-30 no-ops, frame skip 4 with max-pooling, 84×84 gray; the ``LifeLoss`` wrapper), and
count agent steps (one agent step = 4 emulator frames) summed over the N envs:

* (a)  raw: that vector env stepped with ``action_space.sample()``, no TorchRL;
* (a') raw + the transforms' work in NumPy: (a) plus a 4-frame stack, reward clipping and the episode return,
  i.e. what TorchRL's CatFrames / RewardClipping / RewardSum do in ``make_gym_env`` (the fair bare baseline);
* (b)  ``make_gym_env("ALE/Pong-v5", num_envs=N).rollout(T, break_when_any_done=False)``: random actions drawn by
  TorchRL (``env.rand_action``), TensorDicts, transforms;
* (b') a TorchRL ``Collector`` over the same env with the recipe's ε-greedy Nature-CNN policy (ε = 0.5, so the
  network runs every step), ``frames_per_batch`` 256, no learning: what collecting costs inside ``dqn.train``;
* (c)  ``recipes.dqn.train`` on ALE/Pong-v5 with the book's update cadence (one update every 4 agent steps,
  batch 32, Nature CNN), ``modules/frame_replay.py``'s ``FrameStackReplay``, a short budget
  (``--train-steps``, ``learning_starts`` 1024); its wall time is split (the run loop's phase timers and the
  buffer's, as in benchmarks/dqn_speed.py) into collection, replay extend / sample, gradient updates,
  evaluation and checkpoint. The benchmark skips the recipe's evaluation (it records NaN) unless ``--eval``.

(a), (a') and (b) are timed in ``--rounds`` interleaved rounds (median reported); (b') and (c) once. A last
table times the pieces of (c) (policy forward, replay extend / sample, loss, one update) with micro-benchmarks.
torch uses one thread. Results: tables on stdout and ``docs/results/atari_speed.json``.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import importlib
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from benchmarks.common import (PhaseProbe, command_line, default_out, fmt, loadavg, log, source_state,
                               time_alternating, time_per_call, write_results)
from benchmarks.dqn_speed import RECIPE_FILES, recipe_keys, timed_make_buffer
from envs.gym_envs import atari_env, make_gym_env, require_discrete
from recipes.common.config import configure_process
from recipes import dqn
from recipes.common import learning

ENV_ID = "ALE/Pong-v5"
perf = time.perf_counter


def frame_replay_status() -> str | None:
    """None when modules/frame_replay.py (the Atari replay buffer dqn uses) imports, else why not."""
    try:
        importlib.import_module("modules.frame_replay").FrameStackReplay  # noqa: B018
    except Exception as e:  # noqa: BLE001 (any failure means (c) cannot run yet)
        return f"{type(e).__name__}: {e}"
    return None


# =====================================================================================================
# (a), (a'): the gymnasium vector env without TorchRL
# =====================================================================================================
def raw_vec_env(num_envs: int, sticky: float = 0.0) -> gym.vector.SyncVectorEnv:
    return gym.vector.SyncVectorEnv([lambda: atari_env(ENV_ID, sticky, False)] * num_envs,
                                    autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


def time_raw(envs: gym.vector.SyncVectorEnv, steps: int, seed: int, transforms: bool) -> float:
    """Agent steps per second of ``steps`` vector steps with random actions (after one untimed step)."""
    envs.action_space.seed(seed)
    obs, _ = envs.reset(seed=seed)
    n = envs.num_envs
    stack = np.repeat(obs[:, None], 4, axis=1)  # [N, 4, 84, 84], the reset frame repeated (CatFrames' padding)
    episode_return = np.zeros(n)
    envs.step(envs.action_space.sample())
    t = perf()
    for _ in range(steps):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        if transforms:
            done = terminated | truncated
            final = info.get("_final_obs")
            nxt = obs  # s' of the step: the true final frame where an episode ended, else the new frame
            if final is not None and final.any():
                nxt = obs.copy()
                nxt[final] = np.stack(info["final_obs"][final])
            next_stack = np.concatenate([stack[:, 1:], nxt[:, None]], axis=1)
            clipped = np.clip(reward, -1.0, 1.0)  # noqa: F841  (the learning reward)
            episode_return += reward
            life_lost = info["life_lost"]  # noqa: F841
            stack = next_stack
            if done.any():  # the next episode starts from its reset frame, repeated
                stack[done] = np.repeat(obs[done][:, None], 4, axis=1)
                episode_return[done] = 0.0
    return steps * n / (perf() - t)


# =====================================================================================================
# (b), (b'): TorchRL
# =====================================================================================================
def time_rollout(env, steps: int, seed: int) -> float:
    env.set_seed(seed)
    env.rollout(2, break_when_any_done=False)  # warm-up
    t = perf()
    env.rollout(steps, break_when_any_done=False)
    return steps * env.batch_size[0] / (perf() - t)


def make_policy(env, num_actions: int, eps: float):
    from tensordict.nn import TensorDictSequential
    from torchrl.modules import EGreedyModule, QValueActor

    from modules.networks import nature_cnn

    q_net = nature_cnn(num_actions)
    actor = QValueActor(q_net, in_keys=["pixels"], spec=env.action_spec)
    explore = EGreedyModule(env.action_spec, eps_init=eps, eps_end=eps, annealing_num_steps=1)
    return q_net, actor, explore, TensorDictSequential(actor, explore)


def time_collector(env, num_actions: int, frames_per_batch: int, batches: int) -> float:
    from torchrl.collectors import Collector

    torch.manual_seed(0)
    *_, policy = make_policy(env, num_actions, 0.5)
    collector = Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=-1,
                          auto_register_policy_transforms=False)
    it = iter(collector)
    next(it)  # warm-up batch
    t = perf()
    for _ in range(batches):
        next(it)
    sps = batches * frames_per_batch / (perf() - t)
    collector.shutdown()
    return sps


# =====================================================================================================
# (c): dqn.train
# =====================================================================================================
@contextmanager
def without_evaluation(skip: bool):
    """dqn.train's evaluator scores NaN without playing (a Pong game takes seconds and is not what is measured)."""
    orig = dqn.ReturnEvaluator
    if skip:
        class SkippedEvaluation(orig):
            def __call__(self, k: int) -> dict:
                return {"return": float("nan")}

        dqn.ReturnEvaluator = SkippedEvaluation
    try:
        yield
    finally:
        dqn.ReturnEvaluator = orig


def train_config(args) -> dqn.Config:
    return dqn.Config(env=ENV_ID, num_envs=args.num_envs, frames_per_batch=args.frames_per_batch,
                      update_every=4, batch_size=32, total_frames=args.train_steps,
                      learning_starts=args.learning_starts, buffer_size=args.buffer_size,
                      epsilon_decay_frames=max(1, args.train_steps - args.learning_starts),
                      eval_every=10 ** 9, eval_episodes=1, checkpoint_every=10 ** 9, checkpoint_buffer=False)


def run_train(cfg: dqn.Config, evaluate: bool) -> dict:
    probe, buffer_timers = PhaseProbe(), dict(extend=0.0, sample=0.0)
    with tempfile.TemporaryDirectory(prefix="atari_speed_") as tmp:
        run_cfg = dataclasses.replace(cfg, run_dir=str(Path(tmp) / "run"), logger="none", quiet=True)
        with learning.listen_phases(probe), without_evaluation(not evaluate):
            summary = dqn.train(run_cfg, make_buffer=timed_make_buffer(buffer_timers))
    wall = float(summary["wall_time_s"])
    frames = int(summary["frames"])
    timers = dict(collect=probe.get("collect"), extend=buffer_timers["extend"], sample=buffer_timers["sample"],
                  update=probe.get("update") - buffer_timers["extend"] - buffer_timers["sample"],
                  eval=probe.get("evaluate"), checkpoint_plot=probe.get("checkpoint") + probe.get("plot"))
    # after learning_starts every frame costs its collection and extend plus its share of the updates
    learn_frames = max(1, frames - cfg.frames_per_batch * math.ceil(cfg.learning_starts / cfg.frames_per_batch))
    s_per_step = (timers["collect"] + timers["extend"]) / frames + (timers["update"] + timers["sample"]) / learn_frames
    return dict(frames=frames, updates=int(summary["updates"]), wall_s=wall, sps=frames / wall,
                sps_excl_eval=frames / max(wall - timers["eval"], 1e-9), timers=timers,
                learning_phase_sps=1.0 / s_per_step, recipe_sps=summary["sps"])


def pieces(cfg: dqn.Config, num_actions: int, repeats: int, scale: float) -> dict:
    """Seconds per call of (c)'s parts, built as dqn.train builds them."""
    from torchrl.collectors import Collector
    from torchrl.envs.utils import ExplorationType, set_exploration_type
    from torchrl.objectives import HardUpdate

    torch.manual_seed(0)
    n = lambda k: max(1, int(k * scale))  # noqa: E731
    env = make_gym_env(cfg.env, num_envs=cfg.num_envs, seed=0)
    q_net, actor, explore, policy = make_policy(env, num_actions, 0.5)
    loss_module = dqn.make_loss(cfg, actor)
    loss_module.make_value_estimator(gamma=cfg.gamma)
    loss_module.set_keys(terminated="life_lost")
    target_sync = HardUpdate(loss_module, value_network_update_interval=cfg.target_update_every - 1)  # as dqn.train
    optim = dqn.make_optimizer(cfg, loss_module.parameters())
    res = {}
    with tempfile.TemporaryDirectory(prefix="atari_speed_") as tmp:
        buffer = dqn.make_buffer(cfg, Path(tmp))
        collector = Collector(env, policy, frames_per_batch=cfg.frames_per_batch, total_frames=-1,
                              auto_register_policy_transforms=False)
        it = iter(collector)
        data = recipe_keys(next(it), "pixels")
        td = env.reset()
        x = td["pixels"]
        with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):  # alternated: fair on a busy machine
            res.update(time_alternating(dict(policy_forward=lambda: policy(td.clone(False)),
                                             cnn_forward_plain=lambda: q_net(x).argmax(-1)), n(40), repeats))
        action = env.action_spec.rand()

        def env_step():
            nonlocal td
            td.set("action", action)
            _, td = env.step_and_maybe_reset(td)

        raw = raw_vec_env(cfg.num_envs)
        raw.reset(seed=0)
        raw_action = raw.action_space.sample()
        steps = time_alternating(dict(torchrl=env_step, raw=lambda: raw.step(raw_action)), n(40), repeats)
        res["env_step_per_agent_step"] = steps["torchrl"] / cfg.num_envs
        res["raw_env_step_per_agent_step"] = steps["raw"] / cfg.num_envs
        raw.close()
        more = max(1, -(-2 * cfg.batch_size // cfg.frames_per_batch)) - 1
        batches = [data] + [recipe_keys(next(it), "pixels") for _ in range(more)]
        for b in batches:
            buffer.extend(b)
        # re-adding the last batch: the frame ids come out wrong, the work is the same
        res["replay_extend_batch"] = time_per_call(lambda: buffer.extend(batches[-1]), n(10), repeats)
        res["replay_sample"] = time_per_call(buffer.sample, n(40), repeats)
        sample = buffer.sample()
        res["loss_forward"] = time_per_call(lambda: loss_module(sample), n(10), repeats)

        def update():
            s = buffer.sample()
            loss = loss_module(s)["loss"]
            optim.zero_grad()
            loss.backward()
            if cfg.max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(loss_module.parameters(), cfg.max_grad_norm)
            optim.step()
            target_sync.step()

        # the same update on plain tensors (a tensor-level TD loss): how much of it is TorchRL's
        target_q = copy.deepcopy(q_net).requires_grad_(False)
        s = buffer.sample()
        obs, nobs = s["pixels"], s["next", "pixels"]
        act = s["action"].argmax(-1, keepdim=True)
        rew, term = s["next", "reward"].squeeze(-1), s["next", "life_lost"].squeeze(-1).float()

        def tensor_update():
            with torch.no_grad():
                y = rew + cfg.gamma * (1 - term) * target_q(nobs).max(-1).values
            loss = (q_net(obs).gather(-1, act).squeeze(-1) - y).pow(2).mean()
            optim.zero_grad()
            loss.backward()
            if cfg.max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(q_net.parameters(), cfg.max_grad_norm)
            optim.step()

        res.update(time_alternating(dict(update=update, update_tensor_loss_no_sample=tensor_update), n(10), repeats))
        collector.shutdown()
    env.close()
    return res


PIECES = [  # key, label, per
    ("env_step_per_agent_step", "TorchRL env step (step_and_maybe_reset), per agent step"),
    ("raw_env_step_per_agent_step", "↳ the gymnasium vector env's step alone, per agent step"),
    ("policy_forward", "policy forward (QValueActor + EGreedy, Nature CNN), per call of N obs"),
    ("cnn_forward_plain", "↳ the Nature CNN + argmax alone on N obs (plain tensors)"),
    ("replay_extend_batch", "FrameStackReplay extend, per frames_per_batch steps"),
    ("replay_sample", "FrameStackReplay sample (32, stacks rebuilt)"),
    ("loss_forward", "DQNLoss forward (batch 32)"),
    ("update", "one gradient update (sample + DQNLoss + backward + clip + Adam + target sync)"),
    ("update_tensor_loss_no_sample", "↳ the same update with a tensor-level loss, sample excluded"),
]


# =====================================================================================================
# Main
# =====================================================================================================
def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.atari_speed", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    d = dqn.Config()
    p.add_argument("--num-envs", type=int, default=d.num_envs, help=f"N (default the recipe's {d.num_envs})")
    p.add_argument("--steps", type=int, default=200, help="vector steps per timing of (a), (a'), (b) (default 200)")
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds of (a), (a'), (b) (default 3)")
    p.add_argument("--collector-batches", type=int, default=4, help="timed batches of (b') (default 4)")
    p.add_argument("--frames-per-batch", type=int, default=d.frames_per_batch,
                   help=f"(b') and (c) (default the recipe's {d.frames_per_batch})")
    p.add_argument("--train-steps", type=int, default=5120, help="(c): agent steps of dqn.train (default 5120)")
    p.add_argument("--learning-starts", type=int, default=1024, help="(c): default 1024")
    p.add_argument("--buffer-size", type=int, default=10_000, help="(c): replay capacity (default 10000)")
    p.add_argument("--eval", action="store_true", help="(c): keep the recipe's final evaluation (1 Pong game)")
    p.add_argument("--no-train", action="store_true", help="skip (c) and its pieces")
    p.add_argument("--quick", action="store_true",
                   help="smoke check: 2 envs, tiny budgets, < 30 s; the numbers mean nothing")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None,
                   help="JSON file to write (default docs/results/atari_speed.json; --quick: benchmarks/out/)")
    args = p.parse_args(argv)
    given = argv if argv is not None else sys.argv[1:]
    if args.out is None:
        args.out = default_out("atari_speed.json", args.quick)
    if args.quick:
        quick = {"--num-envs": ("num_envs", 2), "--steps": ("steps", 15), "--rounds": ("rounds", 1),
                 "--collector-batches": ("collector_batches", 1), "--frames-per-batch": ("frames_per_batch", 32),
                 "--train-steps": ("train_steps", 96), "--learning-starts": ("learning_starts", 32),
                 "--buffer-size": ("buffer_size", 1000)}
        for flag, (name, value) in quick.items():
            if flag not in given:
                setattr(args, name, value)
    for name in ("num_envs", "steps", "rounds", "collector_batches", "frames_per_batch", "train_steps",
                 "buffer_size"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be at least 1")
    if args.frames_per_batch % args.num_envs or args.frames_per_batch % 4:
        p.error(f"--frames-per-batch {args.frames_per_batch} must be a multiple of --num-envs and of 4")
    return args


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    configure_process()  # one torch thread, headless MuJoCo, quiet TorchRL logs (as the CLI entry)
    N = args.num_envs
    load_start = loadavg()
    source = source_state(RECIPE_FILES)
    log(f"atari_speed: recipe at {source['commit']}, modified: {source['modified']}")
    log(f"atari_speed: {ENV_ID}, {N} envs, loadavg at start {load_start}")
    t_start = perf()
    num_actions = require_discrete(ENV_ID, "atari_speed")
    raw = raw_vec_env(N)
    env = make_gym_env(ENV_ID, num_envs=N, seed=args.seed)
    rates = {"a": [], "a_t": [], "b": []}
    for r in range(args.rounds):
        order = ["a", "a_t", "b"][r % 3:] + ["a", "a_t", "b"][:r % 3]
        for case in order:
            seed = args.seed + 1000 * r
            rates[case].append(time_rollout(env, args.steps, seed) if case == "b" else
                               time_raw(raw, args.steps, seed, transforms=case == "a_t"))
        log(f"  round {r}: " + ", ".join(f"{k} {v[-1]:.0f}" for k, v in rates.items()) + " agent steps/s")
    raw.close()
    rates["b_c"] = [time_collector(env, num_actions, args.frames_per_batch, args.collector_batches)]
    log(f"  (b') collector + ε-greedy Nature CNN: {rates['b_c'][0]:.0f} agent steps/s")
    env.close()

    train, piece_times, skipped = None, {}, None
    cfg = train_config(args)
    if args.no_train:
        skipped = "--no-train"
    else:
        skipped = frame_replay_status()
    if skipped is None:
        log(f"  (c) dqn.train: {cfg.total_frames} agent steps, learning_starts {cfg.learning_starts}, "
            f"{(cfg.total_frames - cfg.learning_starts) // cfg.update_every} updates or so...")
        train = run_train(cfg, args.eval)
        log(f"  (c) {train['frames']} steps in {train['wall_s']:.1f} s = {train['sps']:.1f} SPS "
            f"({train['updates']} updates)")
        piece_times = pieces(cfg, num_actions, 2 if args.quick else 3, 0.25 if args.quick else 1.0)
    else:
        log(f"  (c) skipped: {skipped}")
    load_end = loadavg()
    total_s = perf() - t_start

    med = {k: statistics.median(v) for k, v in rates.items()}
    base = med["a"]
    rows = [("(a) raw gymnasium vector env, random actions", med["a"], rates["a"]),
            ("(a') raw + 4-frame stack, reward clip, episode return in NumPy", med["a_t"], rates["a_t"]),
            ("(b) TorchRL make_gym_env rollout, random actions", med["b"], rates["b"]),
            ("(b') TorchRL Collector + ε-greedy Nature CNN, no learning", med["b_c"], rates["b_c"])]
    if train is not None:
        rows += [("(c) dqn.train, whole run (eval skipped)" if not args.eval else "(c) dqn.train, whole run",
                  train["sps"], [train["sps"]]),
                 ("(c) dqn.train, after learning_starts (collect + learn)", train["learning_phase_sps"],
                  [train["learning_phase_sps"]])]
    print()
    print(f"### {ENV_ID} throughput, {N} envs in one SyncVectorEnv (agent steps/s; one step = 4 emulator frames; "
          f"median of {args.rounds} round{'s' if args.rounds > 1 else ''} for (a)-(b)"
          f"{'; --quick budgets' if args.quick else ''})")
    print()
    print("| case | agent steps/s | ms per agent step | ratio to (a) | slower than (a) |")
    print("|---|---|---|---|---|")
    for label, v, all_v in rows:
        spread = f" [{min(all_v):.0f}–{max(all_v):.0f}]" if len(all_v) > 1 else ""
        print(f"| {label} | {v:.1f}{spread} | {1e3 / v:.2f} | {v / base:.3f} | {base / v:.1f}× |")
    if skipped:
        print(f"| (c) dqn.train | skipped: {skipped} | | | |")
    if train is not None:
        t = train["timers"]
        print()
        print(f"Where (c)'s {train['wall_s']:.1f} s go ({train['frames']} agent steps, {train['updates']} updates of "
              f"batch {cfg.batch_size}, learning_starts {cfg.learning_starts}, frames_per_batch "
              f"{cfg.frames_per_batch}):")
        print()
        names = [("collect", "collect (env + policy + Collector)"), ("extend", "replay extend"),
                 ("sample", "replay sample"), ("update", "gradient updates (DQNLoss, backward, Adam, sync)"),
                 ("eval", "evaluation"), ("checkpoint_plot", "checkpoint + plot")]
        print("| part | s | share | per agent step (ms) |")
        print("|---|---|---|---|")
        for k, label in names:
            print(f"| {label} | {t[k]:.2f} | {100 * t[k] / train['wall_s']:.0f}% | "
                  f"{1e3 * t[k] / train['frames']:.2f} |")
        rest = train["wall_s"] - sum(t.values())
        print(f"| other (Trainer bookkeeping) | {rest:.2f} | {100 * rest / train['wall_s']:.0f}% | "
              f"{1e3 * rest / train['frames']:.2f} |")
        per_update = t["update"] / max(train["updates"], 1)
        print(f"\nper update: {1e3 * per_update:.1f} ms; at one update per {cfg.update_every} steps the learning "
              f"phase is capped near {cfg.update_every / (per_update + t['sample'] / max(train['updates'], 1)):.0f} "
              "agent steps/s by the updates alone")
    if piece_times:
        print()
        print("Pieces of (c) (micro-benchmarks, ms per call, median of repeats):")
        print()
        print("| piece | ms |")
        print("|---|---|")
        for key, label in PIECES:
            print(f"| {label} | {fmt(1e3 * piece_times[key], '.2f')} |")
    print()
    print(f"loadavg at start {load_start}, at end {load_end} ({os.cpu_count()} CPUs); {total_s:.0f} s in all")

    out = dict(settings=dict(env=ENV_ID, source=source, num_envs=N, steps=args.steps, rounds=args.rounds,
                             frames_per_batch=args.frames_per_batch, quick=args.quick, eval=args.eval,
                             train_config=dataclasses.asdict(cfg), loadavg_start=load_start, loadavg_end=load_end,
                             total_s=total_s, torch_threads=torch.get_num_threads(), torch=torch.__version__,
                             gymnasium=gym.__version__, python=platform.python_version(), cpus=os.cpu_count()),
               rates=rates, median=med, ratio_to_raw={k: v / base for k, v in med.items()},
               train=train, train_skipped=skipped, pieces=piece_times)
    if train is not None:
        out["ratio_to_raw"]["c"] = train["sps"] / base
        out["ratio_to_raw"]["c_learning_phase"] = train["learning_phase_sps"] / base
    write_results(args.out, out, command_line("benchmarks.atari_speed", argv))
    return out


if __name__ == "__main__":
    main()
