"""FrameStackReplay (modules/frame_replay.py) against a naive reference that keeps every stack as given."""

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from modules.frame_replay import FrameStackReplay

torch.set_num_threads(1)

N, S, SHAPE, A = 3, 4, (6, 6), 3


class ReferenceStream:
    """Collector-shaped batches ``[N, T]`` of CatFrames(N=S, dim=-3) stacks, built by hand.

    Every env plays episodes of 1-6 steps of random frames. A reset stack is the reset frame repeated
    (CatFrames' default) or, with ``padding="zeros"``, zero frames then the reset frame; each step shifts in
    one new frame; at a done step ``("next", "pixels")`` holds the true final frame. Every transition gets a
    unique ``("next", "uid")`` so a sample can be looked up in ``self.pixels`` / ``self.next_pixels``.
    """

    def __init__(self, seed=0, padding="same", num_envs=N, max_len=6):
        self.g = torch.Generator().manual_seed(seed)
        self.padding, self.num_envs, self.max_len = padding, num_envs, max_len
        self.stacks = [None] * num_envs  # current stack of each env (None: next step resets)
        self.left = [0] * num_envs
        self.pixels, self.next_pixels = [], []  # by uid
        self.done_at_batch_end = self.resets = 0

    def _frame(self):
        return torch.randint(0, 256, SHAPE, dtype=torch.uint8, generator=self.g)

    def batch(self, T):
        n = self.num_envs
        pix = torch.empty(n, T, S, *SHAPE, dtype=torch.uint8)
        nxt = torch.empty_like(pix)
        done = torch.zeros(n, T, 1, dtype=torch.bool)
        uid = torch.empty(n, T, 1, dtype=torch.int64)
        for t in range(T):
            for e in range(n):
                if self.stacks[e] is None:
                    reset = self._frame()
                    pad = reset if self.padding == "same" else torch.zeros_like(reset)
                    self.stacks[e] = [pad] * (S - 1) + [reset]
                    self.resets += 1
                    self.left[e] = int(torch.randint(1, self.max_len + 1, (), generator=self.g))
                pix[e, t] = torch.stack(self.stacks[e])
                self.stacks[e] = self.stacks[e][1:] + [self._frame()]
                nxt[e, t] = torch.stack(self.stacks[e])
                self.left[e] -= 1
                done[e, t] = self.left[e] == 0
                if done[e, t]:
                    self.stacks[e] = None
                uid[e, t] = len(self.pixels)
                self.pixels.append(pix[e, t])
                self.next_pixels.append(nxt[e, t])
        self.done_at_batch_end += int(done[:, -1].sum())
        action = nn.functional.one_hot(torch.randint(0, A, (n, T), generator=self.g), A)
        truncated = torch.zeros_like(done)
        return TensorDict({
            "pixels": pix, "action": action, "collector": {"traj_ids": torch.zeros(n, T, dtype=torch.int64)},
            "next": {"pixels": nxt, "done": done, "terminated": done.clone(), "truncated": truncated,
                     "end-of-life": done.clone(), "reward": torch.randn(n, T, 1, generator=self.g), "uid": uid},
        }, [n, T])

    def assert_matches(self, td):
        """Every transition of ``td`` carries exactly the stacks the stream gave for it."""
        uid = td["next", "uid"].squeeze(-1)
        assert torch.equal(td["pixels"], torch.stack([self.pixels[i] for i in uid]))
        assert torch.equal(td["next", "pixels"], torch.stack([self.next_pixels[i] for i in uid]))


CHUNKS = [5, 1, 7, 3, 4, 2, 6, 1, 8, 5]


def make(capacity, **kwargs):
    kwargs.setdefault("generator", torch.Generator().manual_seed(0))
    return FrameStackReplay(capacity, N, batch_size=32, stack=S, frame_shape=SHAPE, **kwargs)


@pytest.mark.parametrize("padding", ["same", "zeros"])
def test_rebuilt_stacks_equal_the_given_ones(padding):
    stream, buf = ReferenceStream(padding=padding), make(1000, spare_frames=1000, check_stacks=True)
    for T in CHUNKS:
        index = buf.extend(stream.batch(T))
        assert index.shape == (N, T)
        stream.assert_matches(buf.sample(64))
    total = N * sum(CHUNKS)
    assert len(buf) == total and bool(buf.sampleable().all())
    assert stream.done_at_batch_end > 0  # episodes also ended on the last step of a batch
    stored = buf.get(torch.arange(total))
    stream.assert_matches(stored)
    assert set(stored.keys(True, True)) >= {"action", ("next", "reward"), ("next", "done"), ("next", "terminated"),
                                            ("next", "truncated"), ("next", "end-of-life")}
    assert "collector" not in stored.keys() and "_frame_ids" not in stored.keys()
    sample = buf.sample()
    assert sample.batch_size == (32,) and sample["pixels"].dtype == torch.uint8
    assert sample["action"].dtype == torch.int64 and sample["action"].shape == (32, A)
    assert torch.equal(sample["index"], sample["index"].clamp(0, total - 1))
    # Frames are stored once: one per transition plus one per reset ("same") or two ("zeros": 0 and reset).
    assert buf.memory_stats()["frames_written"] == total + stream.resets * (1 if padding == "same" else 2)


@pytest.mark.parametrize("prioritized", [False, True])
def test_wraparound_never_samples_a_transition_whose_frames_are_gone(prioritized):
    stream = ReferenceStream(seed=1, max_len=3)  # short episodes: reset frames outrun the ring's margin
    buf = make(40, spare_frames=0, prioritized=prioritized)
    saw_lost = False
    for _ in range(12):
        for T in CHUNKS[:6]:
            buf.extend(stream.batch(T))
            assert len(buf) == min(40, len(stream.pixels))
            sample = buf.sample(64)
            stream.assert_matches(sample)
            uid = sample["next", "uid"]
            assert bool((uid >= len(stream.pixels) - 40).all())  # only the newest `capacity` transitions
            if prioritized:
                assert bool(torch.isfinite(sample["priority_weight"]).all())
            # sampleable() is exactly "all frames intact": rebuilt stacks equal the reference.
            stored, ok = buf.get(torch.arange(len(buf))), buf.sampleable()
            uid = stored["next", "uid"].squeeze(-1)
            intact = torch.tensor([torch.equal(stored["pixels"][k], stream.pixels[u])
                                   and torch.equal(stored["next", "pixels"][k], stream.next_pixels[u])
                                   for k, u in enumerate(uid.tolist())])
            assert torch.equal(ok, intact)
            saw_lost |= not bool(ok.all())
    assert saw_lost


def test_wraparound_keeps_every_transition_sampleable_with_enough_spare_frames():
    stream = ReferenceStream(seed=2, max_len=40)
    buf = make(60, spare_frames=30)
    for _ in range(6):
        for T in CHUNKS:
            buf.extend(stream.batch(T))
            assert bool(buf.sampleable().all())
    stream.assert_matches(buf.sample(200))


def test_batches_of_one_step_or_one_env():
    stream, buf = ReferenceStream(seed=3), make(100, check_stacks=True)
    for _ in range(10):
        buf.extend(stream.batch(1)[:, 0])  # [N]: one step of every env
    stream.assert_matches(buf.sample(64))
    one = ReferenceStream(seed=4, num_envs=1)
    single = FrameStackReplay(100, 1, batch_size=8, frame_shape=SHAPE, check_stacks=True)
    for T in CHUNKS:
        single.extend(one.batch(T)[0])  # [T]: one env
    one.assert_matches(single.sample(64))
    with pytest.raises(ValueError):
        buf.extend(stream.batch(3)[:2])  # wrong number of envs


def test_check_stacks_rejects_a_stream_without_its_done_flags():
    stream, buf = ReferenceStream(seed=5), make(100, check_stacks=True)
    data = stream.batch(8)
    data["next", "done"].zero_()
    with pytest.raises(ValueError, match="shift by one frame"):
        buf.extend(data)


def filled_prioritized(alpha=0.6, beta=0.4, capacity=50):
    stream = ReferenceStream(seed=6)
    buf = make(capacity, spare_frames=capacity, prioritized=True, alpha=alpha, beta=beta)
    while len(buf) < capacity:
        buf.extend(stream.batch(5))
    return stream, buf


def test_prioritized_frequencies_follow_p_to_the_alpha_and_weights_are_normalised():
    alpha, beta, n = 0.6, 0.4, 50
    stream, buf = filled_prioritized(alpha, beta, n)
    p = torch.rand(n, generator=torch.Generator().manual_seed(7)) * 2 + 0.1
    buf.update_priority(torch.arange(n), p)
    counts = torch.zeros(n)
    P = p.double() ** alpha / (p.double() ** alpha).sum()
    for i in range(400):
        sample = buf.sample(64)
        if i % 50 == 0:
            stream.assert_matches(sample)
        counts += torch.bincount(sample["index"], minlength=n)
        # IS weights: (n P_i)^-β divided by their maximum over the buffer
        w = (n * P) ** -beta
        expected = (w / w.max())[sample["index"]].float()
        torch.testing.assert_close(sample["priority_weight"], expected, rtol=1e-4, atol=0)
    expected_counts = counts.sum() * P
    chi2 = float(((counts - expected_counts) ** 2 / expected_counts).sum())
    assert chi2 < 100, chi2  # 49 degrees of freedom: mean 49, sd 10

    buf.beta = 1.0
    assert buf.beta == 1.0 and buf.sampler.beta == 1.0
    sample = buf.sample(64)
    expected = (P.min() / P)[sample["index"]].float()
    torch.testing.assert_close(sample["priority_weight"], expected, rtol=1e-4, atol=0)


def q_loss():
    from torchrl.data import OneHot
    from torchrl.modules import QValueActor
    from torchrl.objectives import DQNLoss

    net = nn.Sequential(nn.Flatten(-3), nn.Linear(S * SHAPE[0] * SHAPE[1], A))

    class Scale(nn.Module):
        def forward(self, pixels):
            return net(pixels.float() / 255)

    actor = QValueActor(Scale(), in_keys=["pixels"], spec=OneHot(A))
    loss = DQNLoss(actor, delay_value=True, action_space="one-hot")
    loss.make_value_estimator(gamma=0.99)
    return loss


@pytest.mark.filterwarnings("ignore:No target network updater")
def test_dqn_loss_reads_the_sample_and_its_td_error_updates_priorities():
    stream, buf = filled_prioritized()
    loss = q_loss()
    sample = buf.sample(32)
    out = loss(sample)
    assert torch.isfinite(out["loss"]) and "td_error" in sample.keys()
    buf.update_tensordict_priority(sample)
    # Give one transition a huge TD error: it should then dominate the samples.
    sample = buf.sample(16)
    favourite = sample["index"][0]
    sample["td_error"] = torch.where(sample["index"] == favourite, 1e6, 1e-4)
    buf.update_tensordict_priority(sample)
    hits = sum(int((buf.sample(64)["index"] == favourite).sum()) for _ in range(10))
    assert hits > 0.9 * 640


@pytest.mark.parametrize("prioritized", [False, True])
def test_state_dict_round_trip_gives_identical_batches(prioritized, tmp_path):
    stream = ReferenceStream(seed=8)
    buf = make(60, prioritized=prioritized)
    for T in CHUNKS:
        buf.extend(stream.batch(T))
    if prioritized:
        s = buf.sample()
        s["td_error"] = torch.rand(32)
        buf.update_tensordict_priority(s)
    path = tmp_path / "buffer.pt"
    torch.save(buf.state_dict(), path)
    copy = make(60, prioritized=prioritized, generator=torch.Generator().manual_seed(123))
    copy.load_state_dict(torch.load(path, weights_only=False))
    assert len(copy) == len(buf)
    for _ in range(3):
        a, b = buf.sample(), copy.sample()
        assert (a == b).all()
        stream.assert_matches(b)
    # Both go on identically: the stream position of every env came along.
    data = stream.batch(4)
    buf.extend(data.clone())
    copy.extend(data.clone())
    a, b = buf.sample(), copy.sample()
    assert (a == b).all()
    stream.assert_matches(b)


def test_memmap_storage_under_scratch_dir(tmp_path):
    stream, buf = ReferenceStream(seed=9), make(50, scratch_dir=tmp_path / "rb")
    for T in CHUNKS:
        buf.extend(stream.batch(T))
    sample = buf.sample(64)
    stream.assert_matches(sample)
    assert type(sample["pixels"]) is torch.Tensor
    assert (tmp_path / "rb" / "frames.memmap").stat().st_size == buf.memory_stats()["frame_bytes"]
    assert (tmp_path / "rb" / "transitions").is_dir()


def test_each_atari_frame_is_stored_once():
    """84×84 frames: the buffer allocates one frame (7056 bytes) per transition plus ~1% and a few bytes."""
    capacity, envs, T = 1000, 2, 100
    buf = FrameStackReplay(capacity, envs, batch_size=32, frame_shape=(84, 84))
    frames = torch.randint(0, 256, (envs, T + S, 84, 84), dtype=torch.uint8)
    stacks = frames.unfold(1, S, 1).permute(0, 1, 4, 2, 3)  # [envs, T + 1, S, 84, 84], one long episode
    done = torch.zeros(envs, T, 1, dtype=torch.bool)
    buf.extend(TensorDict({"pixels": stacks[:, :T], "action": torch.zeros(envs, T, 6, dtype=torch.int64),
                           "next": {"pixels": stacks[:, 1:], "done": done, "terminated": done,
                                    "reward": torch.zeros(envs, T, 1)}}, [envs, T]))
    stats = buf.memory_stats()
    assert stats["frames_written"] == envs * T + envs * S  # one frame per step; the first stacks whole
    assert stats["frame_bytes"] == stats["frames"] * 84 * 84
    assert stats["frames"] <= capacity * 1.01 + envs * (S + 1)
    assert stats["transition_bytes"] / capacity < 128  # action 48 B, frame ids 40 B, reward and flags
    assert stats["bytes_per_transition"] < 1.02 * 84 * 84 + 128
    sample = buf.sample()
    assert sample["pixels"].shape == (32, S, 84, 84)
    assert torch.equal(sample["pixels"][:, 1:], sample["next", "pixels"][:, :-1])


def test_stacks_from_torchrl_catframes_through_a_collector():
    """The real thing: CatFrames(N=4, dim=-3) on a batched env, collected in [N, T] batches."""
    from torchrl.collectors import Collector
    from torchrl.data import Bounded, Composite, OneHot, Unbounded
    from torchrl.envs import CatFrames, EnvBase, SerialEnv, TransformedEnv

    class Flicker(EnvBase):
        """Random 1×6×6 frames, episodes of 1-6 steps; ``uid`` numbers the observations."""

        def __init__(self, seed):
            super().__init__(batch_size=[])
            self.observation_spec = Composite(pixels=Bounded(0, 255, shape=(1, *SHAPE), dtype=torch.uint8),
                                              uid=Unbounded(shape=(1,), dtype=torch.int64))
            self.action_spec, self.reward_spec = OneHot(A), Unbounded(shape=(1,))
            self.g, self.count, self.left = torch.Generator().manual_seed(seed), seed * 10**6, 0

        def _obs(self, **kwargs):
            self.count += 1
            pixels = torch.randint(0, 256, (1, *SHAPE), dtype=torch.uint8, generator=self.g)
            return TensorDict(pixels=pixels, uid=torch.tensor([self.count]), **kwargs)

        def _reset(self, td):
            self.left = int(torch.randint(1, 7, (), generator=self.g))
            return self._obs(done=torch.tensor([False]), terminated=torch.tensor([False]))

        def _step(self, td):
            self.left -= 1
            done = torch.tensor([self.left == 0])
            return self._obs(reward=torch.ones(1), done=done, terminated=done)

        def _set_seed(self, seed):
            pass

    env = TransformedEnv(SerialEnv(N, [lambda i=i: Flicker(i) for i in range(N)]),
                         CatFrames(N=S, dim=-3, in_keys=["pixels"]))
    collector = Collector(env, policy=None, frames_per_batch=N * 7, total_frames=N * 7 * 8,
                          auto_register_policy_transforms=False)
    buf = make(N * 7 * 8, spare_frames=N * 7 * 8, check_stacks=True)  # 1-6 step episodes: many resets
    reference = {}
    for batch in collector:
        assert batch.shape == (N, 7)
        flat = batch.reshape(-1)
        for uid, pix, nxt in zip(flat["next", "uid"].squeeze(-1).tolist(), flat["pixels"], flat["next", "pixels"]):
            reference[uid] = (pix, nxt)
        buf.extend(batch)
    collector.shutdown()
    assert bool(buf.sampleable().all())
    sample = buf.sample(64)
    for uid, pix, nxt in zip(sample["next", "uid"].squeeze(-1).tolist(), sample["pixels"], sample["next", "pixels"]):
        assert torch.equal(pix, reference[uid][0]) and torch.equal(nxt, reference[uid][1])
