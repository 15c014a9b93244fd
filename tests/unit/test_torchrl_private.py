"""Every private name of TorchRL and tensordict the project touches is listed in envs/torchrl_private.py, exists in
the installed versions, and is used nowhere else: an upgrade that moves one fails here, by name."""

import re
from pathlib import Path

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.data import PrioritizedSampler

from envs import torchrl_private
from envs.gym_envs import make_gym_env
from modules.policies import make_actor_critic
from recipes import ppo

ROOT = Path(__file__).resolve().parents[2]
INSTANCE = "instance:"


def instances() -> dict:
    """One object of each owner whose private names are set in __init__."""
    env = make_gym_env("CartPole-v1", num_envs=2, seed=0)
    torch.manual_seed(0)
    actor, critic = make_actor_critic(env)
    collector = Collector(env, actor, frames_per_batch=4, total_frames=-1, auto_register_policy_transforms=False)
    next(iter(collector))  # (its buffers exist after the first batch)
    return {Collector: collector, PrioritizedSampler: PrioritizedSampler(8, alpha=0.6, beta=0.4),
            torchrl_private.ClipPPOLoss: ppo.make_loss(ppo.Config(), actor, critic)}


@pytest.fixture(scope="module")
def made():
    return instances()


@pytest.mark.parametrize("owner,name,use", torchrl_private.PRIVATE_NAMES,
                         ids=[f"{getattr(o, '__name__', o)}.{n}" for o, n, _ in torchrl_private.PRIVATE_NAMES])
def test_each_private_name_exists_in_the_installed_versions(owner, name, use, made):
    target = made[owner] if use.startswith(INSTANCE) else owner
    owner_name = getattr(owner, "__name__", owner)
    assert hasattr(target, name), f"{owner_name}.{name} ({use}) is gone: update envs/torchrl_private.py"


def project_files():
    for top in ("envs", "modules", "recipes", "benchmarks", "tests"):
        for path in (ROOT / top).rglob("*.py"):
            if path.name != "torchrl_private.py" and path != Path(__file__).resolve():
                yield path


def test_no_other_file_names_them():
    """The private names appear only in the adapter (extension points that subclasses define are exempt, and the
    Collector's generic counters _iter / _frames are checked only where another object's are read)."""
    extension = {n for _, n, use in torchrl_private.PRIVATE_NAMES if use.startswith("extension point")}
    generic = {"_iter", "_frames", "_eps"}
    found = []
    for _, name, _ in torchrl_private.PRIVATE_NAMES:
        if name in extension:
            continue
        pattern = re.compile(rf"(?<![\w.])(?!self\.)\w+\.{name}\b" if name in generic else rf"[.\"']{name}\b")
        for path in project_files():
            for i, line in enumerate(path.read_text().splitlines(), 1):
                if pattern.search(line) and not line.lstrip().startswith("#"):
                    found.append(f"{path.relative_to(ROOT)}:{i}: {name}")
    assert not found, "private TorchRL names outside envs/torchrl_private.py:\n" + "\n".join(found)
