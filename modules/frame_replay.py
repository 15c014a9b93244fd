"""Atari replay memory that stores every frame once (book chapters 7-8: DQN's 1,000,000-transition replay).

A collector hands the buffer 4-frame stacks (``CatFrames(N=4, dim=-3)``) for both s_t (``pixels``) and s_{t+1}
(``("next", "pixels")``). Kept as they arrive, one 84×84 transition costs 2 × 4 × 7056 bytes, so 1M
transitions need ~56 GB. Consecutive stacks of one episode share all but one frame, so this buffer keeps

* a ring of single frames, one ``[num_frames, H, W]`` uint8 tensor (in memory, or a tensordict
  ``MemoryMappedTensor`` file under ``scratch_dir``), and
* a TorchRL ``TensorDictReplayBuffer`` (``LazyTensorStorage``, or ``LazyMemmapStorage`` under ``scratch_dir``)
  of small per-transition items: action, reward, done flags, every other non-pixel key, and ``_frame_ids``,
  the ``stack + 1`` frame ids that make up s_t (first ``stack``) and s_{t+1} (last ``stack``),

and rebuilds the stacks with one gather at sampling time: ~7 KB per transition, under 8 GB for 1M.

Which frames are new? Within an episode the next stack is the current one shifted by one frame, so each step
adds one frame, the newest frame of ``("next", "pixels")``. The first stack of an episode (after a reset) is
stored frame by frame, its consecutive duplicates once (CatFrames' default padding repeats the reset frame,
so that costs one frame; zero padding costs two). Nothing else about the padding is assumed, so the rebuilt
stacks equal the given ones whatever it is. The final observation of an episode (``("next", "pixels")`` at a
done step) is kept like any other frame.

Frame ids are global counters (int64, never reused); frame ``i`` lives in ring slot ``i % num_frames``. The ring
holds ``capacity + num_envs * (stack + 1) + spare_frames`` frames: one per stored transition, the older frames
of the oldest stacks, and ``spare_frames`` for the reset frames. When reset frames outnumber the spare ones
(more than one episode per 500 steps with the default), the oldest stored transitions lose frames: ``sample``
never returns such a transition (it redraws them, and a prioritized sampler gets their priority set to zero),
so the buffer then effectively holds a few fewer transitions than ``capacity``; memory stays one frame each.

The frame ring is a plain tensor rather than a TorchRL storage because sampling gathers from it with
``index_select``: one gather kernel for the whole minibatch, without the per-call bookkeeping of tensor (or
TensorDict) advanced indexing, which costs more than the copy itself at these sizes.
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import MemoryMappedTensor, TensorDictBase
from torchrl.data import (
    LazyMemmapStorage,
    LazyTensorStorage,
    PrioritizedSampler,
    RandomSampler,
    TensorDictReplayBuffer,
)
from torchrl.data.replay_buffers.samplers import Sampler

from envs.torchrl_private import remove_from_sampling

FRAME_IDS = "_frame_ids"
_MAX_REDRAWS = 64  # each round redraws only lost transitions: with a fraction f lost, all fail w.p. f**64


class FrameStackReplay:
    """Replay buffer of ``[num_envs, T]`` collector batches of stacked frames that stores each frame once.

    Args:
        capacity: number of transitions kept (a ring: the oldest go first).
        num_envs: number of environments, i.e. rows of every batch given to :meth:`extend`.
        batch_size: default size of :meth:`sample`.
        stack: frames per stack (CatFrames' ``N``).
        frame_shape: shape of one frame; stacks are ``[stack, *frame_shape]``.
        prioritized: proportional prioritized replay (TorchRL ``PrioritizedSampler(alpha, beta, eps)``) instead
            of uniform (``RandomSampler``).
        sampler: any TorchRL ``Sampler`` instance; overrides ``prioritized``/``alpha``/``beta``/``eps``.
        priority_key: key read by :meth:`update_tensordict_priority` (``DQNLoss`` writes ``"td_error"``).
        scratch_dir: ``None`` keeps everything in memory; a path puts both in memory-mapped files under it
            (``frames.memmap`` and ``transitions/``); reusing a path overwrites what is there.
        spare_frames: extra ring slots for reset frames; default ``capacity // 500``: enough for one
            episode per 500 steps (Pong takes ~800 agent steps at its worst); shorter episodes cost the
            oldest transitions (see above). A slot is 7 KB, and a 1M buffer has little room under 8 GB.
        generator: the ``torch.Generator`` of all sampling; default: a fresh one seeded from torch's global
            generator (so ``torch.manual_seed`` fixes it). Its state is part of :meth:`state_dict`.
        pixels_key: the stacked-frame key (its next-state twin is ``("next", pixels_key)``).
        check_stacks: after every :meth:`extend`, rebuild all new stacks and compare them with the input;
            raises ``ValueError`` when the stream does not shift by one frame per step (slow; for tests).
    """

    def __init__(self, capacity: int, num_envs: int, *, batch_size: int, stack: int = 4,
                 frame_shape: tuple[int, ...] = (84, 84), prioritized: bool = False, alpha: float = 0.6,
                 beta: float = 0.4, eps: float = 1e-8, sampler: Sampler | None = None,
                 priority_key: str = "td_error", scratch_dir: str | Path | None = None,
                 spare_frames: int | None = None, generator: torch.Generator | None = None,
                 pixels_key: str = "pixels", check_stacks: bool = False):
        if capacity < 1 or num_envs < 1 or stack < 1:
            raise ValueError("capacity, num_envs and stack must be positive")
        self.capacity, self.num_envs, self.stack = capacity, num_envs, stack
        self.batch_size = batch_size
        self.frame_shape = tuple(frame_shape)
        self.pixels_key = pixels_key
        self.check_stacks = check_stacks
        spare = capacity // 500 if spare_frames is None else spare_frames
        self.num_frames = capacity + num_envs * (stack + 1) + spare
        self.scratch_dir = None if scratch_dir is None else Path(scratch_dir)

        if sampler is None:
            sampler = PrioritizedSampler(capacity, alpha, beta, eps) if prioritized else RandomSampler()
        if generator is None:
            generator = torch.Generator().manual_seed(int(torch.randint(2**62, ()).item()))
        self._frames: torch.Tensor | None = None  # [num_frames, *frame_shape], allocated by the first extend
        self._frames_file: MemoryMappedTensor | None = None  # keeps the memory map of scratch_dir open
        if self.scratch_dir is None:
            storage = LazyTensorStorage(capacity)
        else:
            storage = LazyMemmapStorage(capacity, scratch_dir=str(self.scratch_dir / "transitions"), existsok=True)
        self._rb = TensorDictReplayBuffer(storage=storage, sampler=sampler, priority_key=priority_key,
                                          generator=generator)
        # The stream position of every env: how many frames exist, the frame ids of each env's last next
        # stack (the current stack when its episode goes on) and whether its last step ended an episode.
        self._frames_written = 0
        self._item_bytes = 0  # bytes of one stored transition item (known after the first extend)
        self._last_ids = torch.zeros(num_envs, stack, dtype=torch.int64)
        self._last_done = torch.ones(num_envs, dtype=torch.bool)

    def _allocate_frames(self, dtype: torch.dtype) -> None:
        """The ring; untouched pages of ``torch.empty`` cost no memory until written."""
        shape = (self.num_frames, *self.frame_shape)
        if self.scratch_dir is None:
            self._frames = torch.empty(shape, dtype=dtype)
        else:
            self.scratch_dir.mkdir(parents=True, exist_ok=True)
            self._frames_file = MemoryMappedTensor.empty(shape, dtype=dtype, existsok=True,
                                                         filename=str(self.scratch_dir / "frames.memmap"))
            self._frames = self._frames_file.as_subclass(torch.Tensor)  # plain view, same memory

    # ---------------------------------------------------------------------------------------------------
    # Writing
    # ---------------------------------------------------------------------------------------------------
    def extend(self, data: TensorDictBase) -> torch.Tensor:
        """Adds a collector batch ``[num_envs, T]`` (or ``[num_envs]``: one step; or ``[T]`` if num_envs == 1).

        Returns the storage indices of the new transitions, in ``[num_envs, T]`` layout.
        """
        data = self._as_env_time(data)
        N, T = data.shape
        S, key = self.stack, self.pixels_key
        pixels, next_pixels = data.get(key), data.get(("next", key))
        expected = (N, T, S, *self.frame_shape)
        if tuple(pixels.shape) != expected or tuple(next_pixels.shape) != expected:
            raise ValueError(f"{key!r} and ('next', {key!r}) must have shape {expected}, got "
                             f"{tuple(pixels.shape)} and {tuple(next_pixels.shape)}")
        done = data.get(("next", "done")).reshape(N, T)
        starts = torch.cat([self._last_done[:, None], done[:, :-1]], 1)  # step t begins an episode

        # New frames get consecutive ids: first the newest frame of every next stack (time-major, so the
        # ring forgets the oldest steps first), then the distinct frames of every reset stack.
        base = self._frames_written
        next_id = base + torch.arange(N * T).view(T, N).t()  # [N, T]
        env, t0 = starts.nonzero(as_tuple=True)  # reset steps, ordered by env then time
        reset_stacks = pixels[env, t0]  # [K, S, *frame]
        fresh = torch.ones(len(env), S, dtype=torch.bool)  # which slices of a reset stack are new frames
        fresh[:, 1:] = (reset_stacks[:, 1:] != reset_stacks[:, :-1]).flatten(2).any(2)
        reset_ids = base + N * T + fresh.flatten().cumsum(0).view(-1, S) - 1  # [K, S]
        reset_frames = reset_stacks[fresh]
        num_new = N * T + len(reset_frames)
        if num_new > self.num_frames or N * T > self.capacity:
            raise ValueError(f"a batch of {N * T} transitions does not fit a buffer of capacity {self.capacity}")

        # Within an episode, s_t is the window [t, t + S) of the sequence "last stack, then every new frame".
        seq = torch.cat([self._last_ids, next_id], 1)  # [N, S + T]
        obs_ids = seq.unfold(1, S, 1)[:, :T].clone()  # [N, T, S]
        # The first S - 1 steps after a reset still see frames of the reset stack: step t0 + j starts with
        # its slices j.. (up to the next reset of the same env).
        later = torch.full_like(t0, T)
        same_env = env[1:] == env[:-1]
        later[:-1][same_env] = t0[1:][same_env]
        for j in range(S):
            m = t0 + j < later
            obs_ids[env[m], t0[m] + j, : S - j] = reset_ids[m, j:]
        frame_ids = torch.cat([obs_ids, next_id[..., None]], -1)  # [N, T, S + 1]: s_t = [:S], s_t+1 = [1:]

        if self._frames is None:
            self._allocate_frames(pixels.dtype)
        self._frames.index_copy_(0, (next_id % self.num_frames).flatten(), next_pixels[:, :, -1].flatten(0, 1))
        reset_slots = (base + N * T + torch.arange(len(reset_frames))) % self.num_frames
        self._frames.index_copy_(0, reset_slots, reset_frames)
        self._frames_written = base + num_new
        self._last_ids = frame_ids[:, -1, 1:].clone()
        self._last_done = done[:, -1].clone()
        if self.check_stacks:
            self._check(frame_ids, pixels, next_pixels)

        small = data.exclude(key, ("next", key), "collector", "index")
        small.set(FRAME_IDS, frame_ids)
        small = small.transpose(0, 1).contiguous().reshape(-1)  # time-major, like the frames
        self._item_bytes = sum(v[0].numel() * v.element_size() for v in small.values(True, True))
        index = self._rb.extend(small)
        return index.view(T, N).t()

    def _as_env_time(self, data: TensorDictBase) -> TensorDictBase:
        """Views a batch as ``[num_envs, T]``."""
        if data.ndim == 1:
            data = data.unsqueeze(0) if self.num_envs == 1 else data.unsqueeze(1)
        if data.ndim != 2 or data.shape[0] != self.num_envs:
            raise ValueError(f"expected a batch [num_envs={self.num_envs}, T], got {tuple(data.shape)}")
        return data

    def _check(self, frame_ids, pixels, next_pixels) -> None:
        """Raises if the stacks rebuilt from ``frame_ids`` differ from the given ones."""
        S = self.stack
        if not (torch.equal(self._gather(frame_ids[..., :S]), pixels)
                and torch.equal(self._gather(frame_ids[..., 1:]), next_pixels)):
            raise ValueError("the stacks do not shift by one frame per step within episodes (is ('next', "
                             "'done') set at every reset, and do consecutive batches continue each env?)")

    # ---------------------------------------------------------------------------------------------------
    # Reading
    # ---------------------------------------------------------------------------------------------------
    def sample(self, batch_size: int | None = None) -> TensorDictBase:
        """A batch ``[B]`` with full ``pixels`` and ``("next", "pixels")`` stacks, the stored keys, ``index``
        (storage index, for priority updates) and, with a prioritized sampler, ``priority_weight``."""
        B = self.batch_size if batch_size is None else batch_size
        td = self._rb.sample(B)
        for _ in range(_MAX_REDRAWS):
            lost = ~self._has_frames(td.get(FRAME_IDS))
            if not lost.any():
                break
            self._forget(td.get("index")[lost])
            td[lost] = self._rb.sample(int(lost.sum()))
        else:
            raise RuntimeError("the replay buffer holds no transition whose frames are still stored")
        return self._with_stacks(td)

    def get(self, index: torch.Tensor) -> TensorDictBase:
        """The stored transitions at storage ``index`` with their stacks rebuilt (no ``index`` key).

        No check that their frames still exist: only those where :meth:`sampleable` is True are exact.
        """
        return self._with_stacks(self._rb.storage.get(torch.as_tensor(index)))

    def _with_stacks(self, td: TensorDictBase) -> TensorDictBase:
        frame_ids = td.pop(FRAME_IDS)
        td.set(self.pixels_key, self._gather(frame_ids[..., :-1]))
        td.set(("next", self.pixels_key), self._gather(frame_ids[..., 1:]))
        return td

    def _gather(self, frame_ids: torch.Tensor) -> torch.Tensor:
        slots = (frame_ids % self.num_frames).flatten()
        return self._frames.index_select(0, slots).view(*frame_ids.shape, *self.frame_shape)

    def _has_frames(self, frame_ids: torch.Tensor) -> torch.Tensor:
        """Whether every frame of each transition is still in the ring (not overwritten)."""
        return frame_ids.min(-1).values >= self._frames_written - self.num_frames

    def _forget(self, index: torch.Tensor) -> None:
        """Takes transitions that lost frames out of prioritized sampling.

        ``PrioritizedSampler`` has no public way to give an item zero probability: its priorities are
        ``(p + eps) ** alpha``. Sum tree 0 and min tree +inf are the trees' neutral values, i.e. the item is
        absent from both the sampling mass and the minimum used to normalise the IS weights. Overwriting the
        slot later gives it the default priority again.
        """
        sampler = self._rb.sampler
        if isinstance(sampler, PrioritizedSampler):
            remove_from_sampling(sampler, index)

    def sampleable(self) -> torch.Tensor:
        """Boolean mask over the stored transitions: which ones ``sample`` may return."""
        if len(self) == 0:
            return torch.zeros(0, dtype=torch.bool)
        ids = self._rb.storage.get(slice(0, len(self))).get(FRAME_IDS)  # a view, no copy
        return self._has_frames(ids)

    def __len__(self) -> int:
        return len(self._rb)

    # ---------------------------------------------------------------------------------------------------
    # Priorities
    # ---------------------------------------------------------------------------------------------------
    def update_tensordict_priority(self, data: TensorDictBase) -> None:
        """Sets the priorities of a sampled batch from its ``priority_key`` entry (what ``DQNLoss`` writes)."""
        self._rb.update_tensordict_priority(data)

    def update_priority(self, index: torch.Tensor, priority: torch.Tensor) -> None:
        self._rb.update_priority(index, priority)

    @property
    def sampler(self) -> Sampler:
        return self._rb.sampler

    @property
    def beta(self) -> float:
        """IS exponent β of a prioritized sampler; assign to anneal it (e.g. 0.4 → 1 over training)."""
        return self._rb.sampler.beta

    @beta.setter
    def beta(self, value: float) -> None:
        self._rb.sampler.beta = value

    # ---------------------------------------------------------------------------------------------------
    # Checkpoints and accounting
    # ---------------------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything needed to resume: both storages, sampler (priorities), write cursor, generator state,
        and each env's stream position. Holds references to the storages, like ``nn.Module.state_dict``."""
        return {
            "transitions": self._rb.state_dict(),
            "frames": self._frames,
            "frames_written": self._frames_written,
            "last_ids": self._last_ids.clone(),
            "last_done": self._last_done.clone(),
        }

    def load_state_dict(self, state: dict) -> None:
        self._rb.load_state_dict(state["transitions"])
        frames = state["frames"]
        if frames is not None:
            if self._frames is None:
                self._allocate_frames(frames.dtype)
            self._frames.copy_(frames)
        self._frames_written = int(state["frames_written"])
        self._last_ids = state["last_ids"].clone()
        self._last_done = state["last_done"].clone()

    def memory_stats(self) -> dict:
        """Ring size (``frames``), frames stored so far (``frames_written``, one per transition plus the
        distinct frames of each reset stack), bytes allocated by both storages (touched or not) and
        their sum per transition of capacity."""
        frame_bytes = 0 if self._frames is None else self._frames.numel() * self._frames.element_size()
        transition_bytes = self.capacity * self._item_bytes
        return {
            "frames": self.num_frames,
            "frames_written": self._frames_written,
            "frame_bytes": frame_bytes,
            "transition_bytes": transition_bytes,
            "bytes_per_transition": (frame_bytes + transition_bytes) / self.capacity,
        }

