"""Tile coding (modules/tile_coding.py): one tile per tiling, local generalisation, clipping, batching."""

import pytest
import torch
from torchrl.data import Categorical
from torchrl.modules import QValueActor
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from modules.tile_coding import CARTPOLE_HIGH, CARTPOLE_LOW, LinearQ, TileCoder

LOW, HIGH = torch.tensor(CARTPOLE_LOW), torch.tensor(CARTPOLE_HIGH)
WIDTH = (HIGH - LOW) / 16  # one tile width per dimension


def points(n: int, seed: int = 0) -> torch.Tensor:
    """n observations spread over the coder's ranges."""
    g = torch.Generator().manual_seed(seed)
    return LOW + (HIGH - LOW) * torch.rand(n, 4, generator=g)


def shared(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Tiles two batches of tile indices have in common, per row (tile k of one can only equal tile k of the other)."""
    return (a == b).sum(-1)


def test_shapes_dtype_and_the_books_index_space():
    coder = TileCoder.cartpole()
    assert coder.num_tilings == 8 and coder.num_features == 8 * 17**4
    for shape in [(4,), (5, 4), (2, 3, 4)]:
        tiles = coder(torch.zeros(shape))
        assert tiles.dtype == torch.int64 and tiles.shape == (*shape[:-1], 8)
    tiles = coder(points(1000))
    assert tiles.min() >= 0 and tiles.max() < coder.num_features


def test_a_point_activates_exactly_one_tile_per_tiling():
    coder = TileCoder.cartpole()
    tiles = coder(points(500))
    block = coder.num_features // coder.num_tilings  # tiling k owns indices [k·block, (k+1)·block)
    assert torch.equal(tiles // block, torch.arange(8).expand(500, 8))
    x = coder.features(points(10))  # dense x(s): 668,168 entries each
    assert torch.equal(x.sum(-1), torch.full((10,), 8.0)) and set(x.unique().tolist()) == {0.0, 1.0}


def test_nearby_points_share_most_tiles_far_points_few():
    coder = TileCoder.cartpole()
    s = points(2000).clamp(LOW + WIDTH, HIGH - WIDTH)  # away from the clipped edges
    for d in range(4):
        near = s.clone()
        near[:, d] += 0.1 * WIDTH[d]  # a tenth of a tile: the 8 offsets are 1/8 apart, so at most one tiling changes
        assert shared(coder(s), coder(near)).min() >= 7
        half = s.clone()
        half[:, d] += 0.5 * WIDTH[d]  # half a tile: on average half of the tilings change
        assert 3.0 <= shared(coder(s), coder(half)).float().mean() <= 5.0
    far = s + 1.01 * WIDTH  # more than a tile in every dimension: no tile in common
    assert shared(coder(s), coder(far)).max() == 0
    assert shared(coder(s[:1000]), coder(s[1000:])).float().mean() < 0.5  # random pairs rarely share a tile


def test_values_outside_the_range_are_clipped_to_the_edge_tiles():
    coder = TileCoder.cartpole()
    s = points(100)
    for d in range(4):
        out_low, at_low = s.clone(), s.clone()
        out_low[:, d], at_low[:, d] = LOW[d] - 100.0, LOW[d]
        out_high, at_high = s.clone(), s.clone()
        out_high[:, d], at_high[:, d] = HIGH[d] + 100.0, HIGH[d]
        assert torch.equal(coder(out_low), coder(at_low)) and torch.equal(coder(out_high), coder(at_high))
    inf = torch.tensor([[float("inf"), -float("inf"), 0.0, 0.0]])
    assert torch.equal(coder(inf), coder(torch.tensor([[4.8, -10.0, 0.0, 0.0]])))


def test_batched_equals_per_sample_and_is_deterministic():
    coder = TileCoder.cartpole()
    s = points(64, seed=3)
    batched = coder(s)
    assert torch.equal(batched, torch.stack([coder(x) for x in s]))
    assert torch.equal(coder(s.view(8, 8, 4)), batched.view(8, 8, 8))
    assert torch.equal(coder(s.double()), batched)  # float64 observations are coded the same


def test_offsets_are_the_asymmetric_displacements():
    coder = TileCoder.cartpole()
    assert torch.allclose(coder.offset[1], torch.tensor([1, 3, 5, 7]) / 8)  # tiling 1: (1, 3, 5, 7)/K tile widths
    assert torch.allclose(coder.offset[0], torch.zeros(4))


def test_bad_ranges_and_huge_index_spaces_are_refused():
    with pytest.raises(ValueError, match="high > low"):
        TileCoder([0.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="too many"):
        TileCoder([0.0] * 8, [1.0] * 8)  # 8 · 17⁸ tiles


def test_linear_q_sums_the_active_weights_and_its_gradient_is_x():
    coder = TileCoder.cartpole()
    q = LinearQ(coder, num_actions=2)
    assert q(torch.zeros(3, 4)).abs().sum() == 0  # w starts at 0, as in the book
    with torch.no_grad():
        q.w.copy_(torch.randn_like(q.w))
    s = points(5)
    tiles = coder(s)
    assert torch.allclose(q(s), q.w[tiles].sum(1))  # Q(s, a) = Σ_{i ∈ tiles(s)} w[i, a]
    assert q(s[0]).shape == (2,) and q(s.view(5, 1, 4)).shape == (5, 1, 2)
    q(s[:1])[0, 1].backward()
    grad = q.w.grad.to_dense()
    assert q.w.grad.is_sparse and torch.equal(grad[:, 1], coder.features(s[:1])[0]) and grad[:, 0].abs().sum() == 0


def test_linear_q_as_torchrl_modules():
    coder = TileCoder.cartpole()
    td = TensorDict(observation=points(6), batch_size=[6])
    TensorDictModule(coder, in_keys=["observation"], out_keys=["tiles"])(td)
    assert td["tiles"].shape == (6, 8)
    actor = QValueActor(LinearQ(coder, 2), in_keys=["observation"], spec=Categorical(2))
    out = actor(td)
    assert out["action_value"].shape == (6, 2) and out["action"].shape == (6,)
