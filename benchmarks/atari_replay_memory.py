"""Resident memory of the DQN Atari replay (book chapters 7-8) at 1,000,000 transitions: goal < 8 GB.

    cd /work/main && .venv/bin/python -m benchmarks.atari_replay_memory                 # 1M transitions, 8 envs
    .venv/bin/python -m benchmarks.atari_replay_memory --transitions 20000              # quick look
    .venv/bin/python -m benchmarks.atari_replay_memory --scratch-dir /tmp/rb --prioritized

Fills a ``FrameStackReplay`` (modules/frame_replay.py) of capacity ``--transitions`` with synthetic collector
batches ``[num_envs, steps_per_batch]`` of uint8 84×84 4-frame stacks (no emulator, so it takes seconds), then
writes ``--overfill`` × capacity more so that the rings wrap and every frame slot is in use (steady state).
Every ``--report-every`` transitions written it prints the process's resident memory (VmRSS, peak VmHWM and
their anonymous/file-backed split, from /proc/self/status) and the time so far. Then it checks sampled
stacks against the stream, times ``sample()`` of batches of 32, and prints PASS/FAIL for the goal: the buffer's
resident memory, i.e. the process's peak RSS minus its RSS just before the buffer was made, below 8 GB (8e9
bytes). It also says whether the whole process stayed below 8 GB: that includes torch's and torchrl's own
(code and their own heap) that any training process carries anyway.
Results also go to ``docs/results/atari_replay_memory.json``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from benchmarks.common import RESULTS, command_line, write_results
from modules.frame_replay import FrameStackReplay
from recipes.common.config import configure_process

STACK, H, W, ACTIONS = 4, 84, 84, 6
GOAL_BYTES = 8e9
DEFAULT_OUT = RESULTS / "atari_replay_memory.json"


def proc_status() -> dict[str, int]:
    """VmRSS, VmHWM, RssAnon, RssFile of this process in bytes."""
    fields = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        name, _, value = line.partition(":")
        if name in ("VmRSS", "VmHWM", "RssAnon", "RssFile"):
            fields[name] = int(value.split()[0]) * 1024
    return fields


class SyntheticAtari:
    """Collector-shaped batches of CatFrames-like 4-frame stacks over per-env frame streams.

    The frame at stream position p of env e is ``pool[p % len(pool)]`` with its first row stamped with p
    (8 bytes) and e, so a sampled stack can be checked from its pixels alone. Stacks are windows (views) of
    the stream, which is cheap but lets an episode end only at the last step of a batch (an env ends one
    there with probability T / ``episode_length``). The next batch then opens with CatFrames' reset stack: a
    new reset frame (stamped with the position before the batch and a reset mark) repeated four times.
    """

    def __init__(self, num_envs: int, episode_length: int, seed: int = 0):
        self.g = torch.Generator().manual_seed(seed)
        self.num_envs, self.episode_length = num_envs, episode_length
        self.pool = torch.randint(0, 256, (251, H, W), dtype=torch.uint8, generator=self.g)
        self.pos = 0  # stream position of the next new frame (the same for every env)
        self.tail = self.frames(torch.tensor([-1]), reset=True).expand(-1, STACK, H, W)  # current stacks
        self.episode_start = torch.full((num_envs,), -1)  # position of each env's reset frame

    def frames(self, positions: torch.Tensor, reset: bool = False) -> torch.Tensor:
        """[num_envs, len(positions), H, W] frames of every env at these stream positions."""
        out = self.pool[positions % len(self.pool)].expand(self.num_envs, -1, H, W).clone()
        out[:, :, 0, :8] = positions.view(-1, 1).view(torch.uint8).view(1, -1, 8)
        out[:, :, 0, 8] = torch.arange(self.num_envs, dtype=torch.uint8)[:, None]
        out[:, :, 0, 9] = int(reset)
        return out

    def batch(self, T: int) -> TensorDict:
        N = self.num_envs
        positions = torch.arange(self.pos, self.pos + T)
        seq = torch.cat([self.tail, self.frames(positions)], 1)  # [N, STACK + T, H, W]
        stacks = seq.unfold(1, STACK, 1).permute(0, 1, 4, 2, 3)  # [N, T + 1, STACK, H, W], views
        done = torch.zeros(N, T, 1, dtype=torch.bool)
        done[:, -1, 0] = torch.rand(N, generator=self.g) < T / self.episode_length
        episode_start = self.episode_start.clone()
        self.pos += T
        self.tail = seq[:, -STACK:].clone()
        ended = done[:, -1, 0]
        self.tail[ended] = self.frames(torch.tensor([self.pos - 1]), reset=True)[ended]  # repeated reset frame
        self.episode_start[ended] = self.pos - 1
        action = torch.nn.functional.one_hot(torch.randint(0, ACTIONS, (N, T), generator=self.g), ACTIONS)
        int32 = dict(dtype=torch.int32)
        return TensorDict({
            "pixels": stacks[:, :T], "action": action, "done": torch.zeros_like(done),
            "env": torch.arange(N, **int32)[:, None, None].expand(N, T, 1).clone(),
            "episode_start": episode_start.to(torch.int32)[:, None, None].expand(N, T, 1).clone(),
            "next": {"pixels": stacks[:, 1:], "done": done, "terminated": done.clone(),
                     "truncated": torch.zeros_like(done), "end-of-life": done.clone(),
                     "reward": torch.randint(-1, 2, (N, T, 1), generator=self.g).float(),
                     "position": positions.to(torch.int32).view(1, T, 1).expand(N, T, 1).clone()},
        }, [N, T])


def check_sample(sample: TensorDict, stream: SyntheticAtari) -> bool:
    """Sampled stacks hold the stream's frames: s_t+1 ends at ("next", "position"), s_t one frame earlier,
    and slots before the episode's start repeat its reset frame."""
    newest = sample["next", "position"].long().view(-1, 1)
    start = sample["episode_start"].long().view(-1, 1)
    env = sample["env"].view(-1, 1).to(torch.uint8)
    ok = True
    for key, last in (("pixels", newest - 1), (("next", "pixels"), newest)):
        pixels = sample[key]
        positions = torch.maximum(last - STACK + 1 + torch.arange(STACK), start)  # [B, STACK]
        stamped = pixels[:, :, 0, :8].contiguous().view(torch.int64).squeeze(-1)
        ok &= torch.equal(stamped, positions) and torch.equal(pixels[:, :, 0, 8], env.expand_as(positions))
        ok &= torch.equal(pixels[:, :, 1:], stream.pool[positions % len(stream.pool)][:, :, 1:])
    return bool(ok)


def gb(x: float) -> str:
    return f"{x / 1e9:6.2f} GB"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--transitions", type=int, default=1_000_000, help="buffer capacity")
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--steps-per-batch", type=int, default=200, help="T of each [num_envs, T] batch")
    parser.add_argument("--episode-length", type=int, default=1000, help="mean steps per episode")
    parser.add_argument("--overfill", type=float, default=0.01, help="extra writes after full, x capacity")
    parser.add_argument("--scratch-dir", default=None, help="memory-mapped storages under this folder")
    parser.add_argument("--prioritized", action="store_true", help="PrioritizedSampler(0.6, 0.4)")
    parser.add_argument("--report-every", type=int, default=100_000)
    parser.add_argument("--sample-batches", type=int, default=200, help="timed sample() calls of 32")
    parser.add_argument("--out", default=str(DEFAULT_OUT))
    args = parser.parse_args(argv)
    configure_process()  # one torch thread, headless MuJoCo, quiet TorchRL logs (as the CLI entry)

    stream = SyntheticAtari(args.num_envs, args.episode_length)
    base = proc_status()
    print(f"FrameStackReplay: {args.transitions:,} transitions, {args.num_envs} envs, batches "
          f"[{args.num_envs}, {args.steps_per_batch}], {'prioritized' if args.prioritized else 'uniform'}, "
          f"{'memmap ' + args.scratch_dir if args.scratch_dir else 'in memory'}; RSS before: {gb(base['VmRSS'])}")
    buf = FrameStackReplay(args.transitions, args.num_envs, batch_size=32, prioritized=args.prioritized,
                           scratch_dir=args.scratch_dir, generator=torch.Generator().manual_seed(0))
    print(f"{'written':>12} {'stored':>12} {'RSS':>9} {'peak RSS':>9} {'anon':>9} {'file':>9} {'time s':>8}")
    rows, start, next_report, written = [], time.perf_counter(), args.report_every, 0
    total = round(args.transitions * (1 + args.overfill))
    while written < total:
        T = min(args.steps_per_batch, -(-(total - written) // args.num_envs))
        buf.extend(stream.batch(T))
        written += args.num_envs * T
        if written >= next_report or written >= total:
            status, elapsed = proc_status(), time.perf_counter() - start
            rows.append({"written": written, "stored": len(buf), "rss": status["VmRSS"],
                         "peak_rss": status["VmHWM"], "rss_anon": status["RssAnon"],
                         "rss_file": status["RssFile"], "seconds": elapsed})
            print(f"{written:>12,} {len(buf):>12,} {gb(status['VmRSS'])} {gb(status['VmHWM'])} "
                  f"{gb(status['RssAnon'])} {gb(status['RssFile'])} {elapsed:8.1f}")
            while next_report <= written:
                next_report += args.report_every
    fill_s = time.perf_counter() - start

    checked = all(check_sample(buf.sample(), stream) for _ in range(20))
    times = []
    for _ in range(args.sample_batches):
        t = time.perf_counter()
        buf.sample()
        times.append(time.perf_counter() - t)
    end = proc_status()
    stats = buf.memory_stats()
    result = {
        "transitions": len(buf), "written": written, "num_envs": args.num_envs,
        "steps_per_batch": args.steps_per_batch, "episode_length": args.episode_length,
        "prioritized": args.prioritized, "scratch_dir": args.scratch_dir, "fill_seconds": fill_s,
        "rss_before": base["VmRSS"], "rss": end["VmRSS"], "peak_rss": end["VmHWM"],
        "rss_per_transition": (end["VmRSS"] - base["VmRSS"]) / len(buf),
        "allocated_per_transition": stats["bytes_per_transition"], "frames": stats["frames"],
        "frames_written": stats["frames_written"], "sampleable": int(buf.sampleable().sum()),
        "sample_us_median": statistics.median(times) * 1e6, "sample_us_mean": statistics.fmean(times) * 1e6,
        "samples_match_stream": checked, "goal_bytes": GOAL_BYTES,
        "buffer_peak_rss": end["VmHWM"] - base["VmRSS"], "process_under_goal": end["VmHWM"] < GOAL_BYTES,
        "passed": end["VmHWM"] - base["VmRSS"] < GOAL_BYTES and checked, "reports": rows,
        "torch_threads": torch.get_num_threads(), "python": sys.version.split()[0],
    }
    print(f"wrote {written:,} transitions in {fill_s:.1f} s ({stats['frames_written']:,} frames); ring of "
          f"{stats['frames']:,} frames; {len(buf):,} stored, {result['sampleable']:,} sampleable")
    print(f"bytes per transition: {result['rss_per_transition']:,.0f} resident (RSS growth / transitions), "
          f"{result['allocated_per_transition']:,.0f} allocated (one 84x84 frame = {H * W:,})")
    print(f"sample(32): median {result['sample_us_median']:.0f} us, mean {result['sample_us_mean']:.0f} us "
          f"over {args.sample_batches} batches; sampled stacks match the stream: {checked}")
    verdict = "PASS" if result["passed"] else "FAIL"
    buffer_peak = result["buffer_peak_rss"]
    print(f"{verdict}: the buffer's peak resident memory is {gb(buffer_peak).strip()} ({buffer_peak / 2**30:.2f} GiB) "
          f"vs goal < {gb(GOAL_BYTES).strip()}; whole process peak RSS {gb(end['VmHWM']).strip()} "
          f"({'under' if result['process_under_goal'] else 'OVER'} 8 GB; {gb(base['VmRSS']).strip()} of it "
          f"before the buffer existed)")
    write_results(Path(args.out), result, command_line("benchmarks.atari_replay_memory", argv))
    return result


if __name__ == "__main__":
    main()
