"""Learner data parallelism (book 12.3): k learner replicas share each minibatch, gradients all-reduced.

    group = LearnerGroup(cfg, build, loss_module, optim)      # rank 0 is this process; k − 1 Ray actors
    out = group.update(update, data, frames, check=...)       # instead of update(cfg, data, loss, optim, frames)

Every replica holds the same networks and optimiser (rank 0's state, sent at the first update and after a
resume). Each iteration every replica receives the whole batch (Ray's object store), estimates A_t on all of
it (so advantage standardisation sees the whole batch), draws the same minibatches (one seed per iteration,
drawn by rank 0), and computes the loss on every k-th frame of each minibatch. Each parameter's gradient is
all-reduced (torch.distributed: gloo on CPU) and divided by k as backward produces it, so every replica clips and
steps on the mean gradient, which is the whole minibatch's gradient: the k replicas stay identical to one
learner on the whole batch (tests/recipes/test_distributed_ppo.py, to 1e-6).
"""

from __future__ import annotations

import socket

import ray
import torch
import torch.distributed as dist

from recipes.common.learning import anneal_lr


def average_gradients_across(params, world: int) -> None:
    """Hooks that replace each parameter's gradient by its mean over the ``world`` processes, as it is made."""
    def hook(p):
        dist.all_reduce(p.grad, op=dist.ReduceOp.SUM)
        p.grad.div_(world)

    for p in params:
        p.register_post_accumulate_grad_hook(hook)


def sharded_update(cfg, update, data, loss_module, optim, frames: int, *, seed: int, rank: int, world: int,
                   check=None) -> dict:
    """One learner's part of a data-parallel update: the minibatches drawn from ``seed`` (the same on every
    replica), this replica's shard of each."""
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        return update(cfg, data, loss_module, optim, frames, check=check, shard=(rank, world))


class LearnerReplica:
    """Learner rank r ≥ 1 (a Ray actor): ``build(cfg)`` gives its (loss module, optimiser), as rank 0's."""

    def __init__(self, cfg, rank: int, build):
        torch.set_num_threads(1)
        self.cfg, self.rank = cfg, rank
        self.loss_module, self.optim = build(cfg)
        self.base_lrs = [g["lr"] for g in self.optim.param_groups]

    def join(self, address: str, world: int) -> None:
        dist.init_process_group("gloo", init_method=address, rank=self.rank, world_size=world)
        average_gradients_across([p for g in self.optim.param_groups for p in g["params"]], world)

    def load(self, loss_state: dict, optim_state: dict, base_lrs: list) -> None:
        self.loss_module.load_state_dict(loss_state)
        self.optim.load_state_dict(optim_state)
        self.base_lrs = list(base_lrs)

    def state(self) -> dict:
        return self.loss_module.state_dict()

    def update(self, update, data, frames: int, seed: int) -> None:
        if self.cfg.lr_anneal:  # rank 0's lr is set by the run loop; a replica sets its own the same way
            anneal_lr(self.optim, self.base_lrs, frames, self.cfg.total_frames)
        sharded_update(self.cfg, update, data, self.loss_module, self.optim, frames, seed=seed, rank=self.rank,
                       world=dist.get_world_size())


def free_address() -> str:
    """tcp://<this node's IP>:<a free port> for the process group's rendezvous."""
    host = ray.util.get_node_ip_address()
    with socket.socket() as s:
        s.bind((host, 0))
        return f"tcp://{host}:{s.getsockname()[1]}"


class LearnerGroup:
    """k data-parallel learners: this process (rank 0, whose networks the run checkpoints) and k − 1 Ray actors."""

    def __init__(self, cfg, build, loss_module, optim, *, actor_options: dict):
        self.cfg, self.world = cfg, cfg.num_learners
        self.loss_module, self.optim = loss_module, optim
        self.base_lrs = [g["lr"] for g in optim.param_groups]
        replica = ray.remote(LearnerReplica).options(**{**actor_options, "max_restarts": 0})
        self.replicas = [replica.remote(cfg, r, build) for r in range(1, self.world)]
        address = free_address()
        joined = [r.join.remote(address, self.world) for r in self.replicas]
        dist.init_process_group("gloo", init_method=address, rank=0, world_size=self.world)
        ray.get(joined)
        average_gradients_across([p for g in optim.param_groups for p in g["params"]], self.world)
        self.synced = False

    def sync(self) -> None:
        """Rank 0's networks and optimiser state to every replica (at the start, and after a resume)."""
        loss_state, optim_state = self.loss_module.state_dict(), self.optim.state_dict()
        ray.get([r.load.remote(loss_state, optim_state, self.base_lrs) for r in self.replicas])
        self.synced = True

    def update(self, update, data, frames: int, *, check=None) -> dict:
        if not self.synced:
            self.sync()
        seed = int(torch.randint(2**31 - 1, ()))  # from rank 0's RNG, which checkpoints hold
        data_ref = ray.put(data)
        done = [r.update.remote(update, data_ref, frames, seed) for r in self.replicas]
        out = sharded_update(self.cfg, update, data, self.loss_module, self.optim, frames, seed=seed, rank=0,
                             world=self.world, check=check)
        ray.get(done)
        return out

    def close(self) -> None:
        """The replicas go (killed: one may wait in an all-reduce that rank 0 left after an error), then the group."""
        for r in self.replicas:
            ray.kill(r)
        self.replicas = []
        if dist.is_initialized():
            dist.destroy_process_group()
