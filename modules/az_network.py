"""The book's AlphaZero network (14.3): a conv block, residual blocks, a policy head and a value head.

    net = AlphaZeroNet(board_size=9, num_actions=82, num_blocks=10, filters=128, fc=128)        # Go "11b128"
    net = AlphaZeroNet(board_size=13, num_actions=169, num_blocks=10, filters=40, fc=80, padding=3)  # Gomoku
    logits, v = net(obs)        # obs (B, 17, N, N); logits (B, A); v (B,) in [−1, 1] for the player to move

The parameter names follow the book's checkpoints (conv_block.0, res_blocks.<i>.conv_block1/2, policy_head.0/1/4,
value_head.0/1/4/6), so a state_dict of that layout loads as it is; ``from_state_dict`` reads the sizes from it.
Gomoku pads the first convolution by 3, which makes the feature maps N + 4 wide.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


def _conv_bn(cin: int, cout: int, kernel: int, padding: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, kernel, padding=padding, bias=False), nn.BatchNorm2d(cout))


class ResBlock(nn.Module):
    def __init__(self, filters: int):
        super().__init__()
        self.conv_block1 = nn.Sequential(*_conv_bn(filters, filters, 3, 1), nn.ReLU())
        self.conv_block2 = _conv_bn(filters, filters, 3, 1)

    def forward(self, x):
        return torch.relu(x + self.conv_block2(self.conv_block1(x)))  # ReLU after the skip sum


class AlphaZeroNet(nn.Module):
    def __init__(self, board_size: int, num_actions: int, num_blocks: int = 10, filters: int = 128, fc: int = 128,
                 padding: int = 1, planes: int = 17):
        super().__init__()
        self.sizes = dict(board_size=board_size, num_actions=num_actions, num_blocks=num_blocks, filters=filters,
                          fc=fc, padding=padding, planes=planes)
        width = board_size + 2 * padding - 2  # after the first 3×3 convolution
        self.conv_block = nn.Sequential(*_conv_bn(planes, filters, 3, padding), nn.ReLU())
        self.res_blocks = nn.Sequential(*[ResBlock(filters) for _ in range(num_blocks)])
        self.policy_head = nn.Sequential(*_conv_bn(filters, 2, 1, 0), nn.ReLU(), nn.Flatten(),
                                         nn.Linear(2 * width * width, num_actions))
        self.value_head = nn.Sequential(*_conv_bn(filters, 1, 1, 0), nn.ReLU(), nn.Flatten(),
                                        nn.Linear(width * width, fc), nn.ReLU(), nn.Linear(fc, 1), nn.Tanh())

    def forward(self, obs: torch.Tensor):
        x = self.res_blocks(self.conv_block(obs))
        return self.policy_head(x), self.value_head(x).squeeze(-1)

    @classmethod
    def from_state_dict(cls, state: dict, board_size: int) -> "AlphaZeroNet":
        """A network sized from a state_dict of the book's layout (for ``board_size``), with its weights."""
        filters, planes = state["conv_block.0.weight"].shape[:2]
        num_blocks = len({k.split(".")[1] for k in state if k.startswith("res_blocks.")})
        fc, width_sq = state["value_head.4.weight"].shape
        width = int(round(np.sqrt(width_sq)))
        padding = (width - board_size + 2) // 2
        if width != board_size + 2 * padding - 2:
            raise ValueError(f"this network's value head reads {width}x{width} maps, which no padding of a "
                             f"{board_size}x{board_size} board gives")
        num_actions = state["policy_head.4.weight"].shape[0]
        net = cls(board_size, num_actions, num_blocks, filters, fc, padding, planes)
        net.load_state_dict(state)
        return net


def network_evaluator(net: nn.Module, device: str | torch.device = "cpu", channels_last: bool | None = None,
                      compile: bool = False):
    """An MCTS evaluation function: softmax of the policy logits as the prior, the value head as v.

    ``channels_last`` (default: on for boards of 9×9 and up) stores the network and its input as NHWC, which the
    CPU's convolutions run faster on for maps that big; on 3×3 and 6×6 boards the reordering costs more than it
    saves, hence the size threshold.
    ``compile``: the forward pass through ``torch.compile`` (inductor), one graph for every batch size (a batch
    of one leaf is padded to two, which would otherwise compile a graph of its own). The first call compiles;
    ``net`` keeps its parameters, so loading new weights into it needs no recompile. On one CPU thread the
    compiled search was not reliably faster than the eager one (benchmarks/mcts_speed.py --compile), so the
    recipes search eager."""
    net.eval()
    if channels_last is None:
        channels_last = getattr(net, "sizes", {}).get("board_size", 0) >= 9
    fmt = torch.channels_last if channels_last else torch.contiguous_format
    net.to(memory_format=fmt)
    forward = torch.compile(net, dynamic=True) if compile else net

    @torch.inference_mode()
    def evaluate(states):
        obs = torch.as_tensor(states.observation(), device=device)
        n = len(obs)
        if compile and n == 1:
            obs = torch.cat([obs, obs])
        logits, v = forward(obs.contiguous(memory_format=fmt))
        return torch.softmax(logits[:n].float(), -1).cpu().numpy(), v[:n].float().cpu().numpy()

    return evaluate


def read_network(spec: str, board_size: int) -> AlphaZeroNet:
    """The network of ``spec``: ``book:<file>`` (the book's .ckpt, {"network": state_dict, ...}), a run directory
    (its checkpoint.pt), a checkpoint.pt/best.pt of recipes.alphazero, or a bare state_dict file. Raises ValueError
    naming what is wrong."""
    from pathlib import Path

    path = Path(spec.removeprefix("book:"))
    if path.is_dir():
        path = path / "checkpoint.pt"
    if not path.is_file():
        raise ValueError("no such file (give a .pt/.ckpt file, book:<file> or a run directory)")
    try:
        try:  # the book's files and bare state_dicts hold tensors only
            saved = torch.load(path, map_location="cpu", weights_only=True)
        except Exception:  # this project's checkpoints also hold RNG states (numpy arrays)
            saved = torch.load(path, map_location="cpu", weights_only=False)
        if isinstance(saved, dict) and isinstance(saved.get("state"), dict):  # recipes.alphazero: {"meta", "state"}
            saved = saved["state"]
        state = saved.get("network", saved) if isinstance(saved, dict) else None
        if not isinstance(state, dict) or "conv_block.0.weight" not in state:
            raise ValueError("it holds no network of the book's layout (conv_block.0.weight missing)")
        return AlphaZeroNet.from_state_dict(state, board_size)
    except Exception as e:  # a truncated file, another format, or a network of another shape
        raise ValueError(f"not a network of the book's layout ({type(e).__name__}: "
                         f"{str(e).splitlines()[0][:160]})") from None
