"""Rollouts on Ray actors for a learner in this process (chapter 12): the run loop's data source, distributed.

    source = RaySource(cfg, make_env, make_networks, policy=actor, obs_norm=learner_norm)
    data = source.next()    # θ out through the object store, then one rollout of every actor: [N·E, T]

Each ``RolloutWorker`` is a long-lived Ray actor that steps its own ``envs_per_actor`` envs with a policy-only
copy of π_θ (the book: policy on the actors, V on the learner) through a TorchRL Collector, T steps per call.

Observation statistics shared by all actors: every iteration the learner sends the merged statistics with the
weights; an actor normalises with them, frozen, and returns what it saw (count, mean, M2 of its new
observations); the learner merges those into its statistics (Chan's formula, envs/running_stats.py). Every
actor therefore normalises alike, and evaluation uses the merged statistics, frozen.

Faults: Ray restarts an actor whose process dies (``max_restarts=-1``); its rollout of that iteration is asked
again from the new process (fresh envs, reseeded by the restart count), so the run keeps its frame budget.
The restarts are counted in ``stats()``.
"""

from __future__ import annotations

import os
import time

import ray
import torch
from tensordict import TensorDict

from envs.errors import TrainingError
from envs.gym_envs import find_transform
from envs.obs_norm import RunningObsNorm
from envs.running_stats import RunningMeanStd
from recipes.common.collector_source import CollectorSource
from recipes.common.ray_cluster import actor_options


# what ray.get raises for a task of an actor whose process died (restarting, or gone before it answered)
ACTOR_GONE = (ray.exceptions.RayActorError, ray.exceptions.ActorUnavailableError)


def actor_seed(seed: int, index: int) -> int:
    """Seed of actor ``index``'s envs (each actor its own stream)."""
    return seed + 10_007 * (index + 1)


class RolloutWorker:
    """One actor: its envs, a policy-only copy of π_θ and a Collector (run as a Ray actor by RaySource)."""

    def __init__(self, cfg, index: int, make_env, make_networks):
        torch.set_num_threads(1)  # one core per actor; more threads slow small nets down
        self.index, self.seed = index, actor_seed(cfg.seed, index)
        torch.manual_seed(self.seed)  # π_θ samples actions from this process's RNG (checkpointed below)
        self.env = make_env(cfg, index)
        self.actor, _ = make_networks(cfg, self.env, critic=False)
        self.norm = find_transform(self.env, RunningObsNorm)
        if self.norm is not None:  # normalise with the learner's merged statistics, report what it sees
            self.norm.frozen = True
        self.source = CollectorSource(self.env, self.actor, frames_per_batch=cfg.envs_per_actor * cfg.rollout_len,
                                      seed=self.seed)
        # the run's --fast-path rule, applied here too (a restarted actor applies it again); the learner reports it
        self.why_not = "--fast-path off" if cfg.fast_path == "off" else self.source.fast_path_why_not()
        self.source.use_fast_path(self.why_not is None)
        self.busy_s = 0.0  # seconds spent stepping envs (this process)

    def fast_path_why_not(self) -> str | None:
        return self.why_not

    def where(self) -> dict:
        ctx = ray.get_runtime_context()
        return {"node_id": ctx.get_node_id(), "pid": os.getpid()}

    def reseed(self, restarts: int) -> None:
        """A restarted actor's new episodes, seeded by how many restarts came before."""
        self.source.seed = self.seed + 7_919 * restarts
        torch.manual_seed(self.source.seed)
        self.source.restart(0)

    def rollout(self, weights_ref: list, obs_stats: dict | None) -> tuple:
        """T steps of every env with the published θ (and observation statistics): (batch, what the
        observation statistics saw, timings)."""
        t0 = time.perf_counter()
        weights = ray.get(weights_ref[0])  # inside a list: Ray hands the ref over, so the fetch can be timed
        fetch_s = time.perf_counter() - t0
        weights.to_module(self.actor)
        seen = None
        if self.norm is not None:
            self.norm.stats.load_state_dict(obs_stats)
            self.norm.seen = seen = RunningMeanStd(self.norm.stats.mean.shape)
        t1 = time.perf_counter()
        data = self.source.next()
        collect_s = time.perf_counter() - t1
        self.busy_s += collect_s
        return data, (None if seen is None else seen.state_dict()), {"fetch_s": fetch_s, "collect_s": collect_s}

    def state_dict(self) -> dict:
        return {"source": self.source.state_dict(), "episode_seed": self.source.seed, "rng": torch.get_rng_state()}

    def load_state_dict(self, state: dict) -> None:
        self.source.seed = state["episode_seed"]
        self.source.load_state_dict(state["source"])
        torch.set_rng_state(state["rng"])

    def busy(self) -> float:
        return self.busy_s

    def close(self) -> None:
        self.source.close()


class RaySource:
    """The run loop's data source (recipes/common/learning.py: Trainer.batches) over ``num_actors`` Ray actors.

    ``make_env(cfg, index)`` builds actor ``index``'s envs and ``make_networks(cfg, env, critic=False)`` its
    policy, whose weights follow the learner's ``policy``; ``obs_norm`` is the learner's RunningObsNorm (frozen,
    the evaluation env's), which holds the merged statistics (None without observation normalisation)."""

    def __init__(self, cfg, make_env, make_networks, *, policy, obs_norm: RunningObsNorm | None = None):
        processes = cfg.num_actors + getattr(cfg, "num_learners", 1) - 1  # rollout actors and learner replicas
        worker = ray.remote(RolloutWorker).options(**actor_options(processes))
        self.workers = [worker.remote(cfg, i, make_env, make_networks) for i in range(cfg.num_actors)]
        self.policy, self.obs_norm = policy, obs_norm
        self.restarts = 0
        self.actor_frames = [0] * cfg.num_actors  # the book counts steps per actor
        self.weights_ref = None
        self.timing = {"put_s": 0.0, "fetch_s": 0.0, "wait_s": 0.0, "iterations": 0}
        self.places = ray.get([w.where.remote() for w in self.workers])

    def publish(self) -> None:
        """θ into the object store, once per iteration; every actor fetches it for its next rollout."""
        t0 = time.perf_counter()
        self.weights_ref = ray.put(TensorDict.from_module(self.policy).data.to("cpu").clone())  # actors act on CPUs
        self.timing["put_s"] += time.perf_counter() - t0

    def _rollout(self, i: int):
        stats = None if self.obs_norm is None else self.obs_norm.stats.state_dict()
        return self.workers[i].rollout.remote([self.weights_ref], stats)

    def next(self):
        """θ published, then one rollout of every actor, concatenated along the env dim; an actor that died is
        asked again."""
        self.publish()
        t0 = time.perf_counter()
        refs = [self._rollout(i) for i in range(len(self.workers))]
        results = []
        for i, ref in enumerate(refs):
            while True:
                try:
                    results.append(ray.get(ref))
                    break
                except ACTOR_GONE:  # its process died: Ray restarts it (max_restarts=-1); ask the new one
                    self._recover(i)
                    ref = self._rollout(i)
        self.timing["wait_s"] += time.perf_counter() - t0
        self.timing["iterations"] += 1
        if self.obs_norm is not None:  # what every actor saw, merged into the learner's statistics
            for _, seen, _ in results:
                self.obs_norm.stats.merge(seen["count"], seen["mean"], seen["var"])
        self.timing["fetch_s"] += max(t["fetch_s"] for _, _, t in results)
        for i, (data, _, _) in enumerate(results):
            self.actor_frames[i] += data.numel()
        return torch.cat([data for data, _, _ in results], dim=0)

    def _recover(self, i: int, timeout_s: float = 300.0) -> None:
        """Waits for Ray to restart actor ``i``, then reseeds the new process's envs."""
        self.restarts += 1
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                ray.get(self.workers[i].reseed.remote(self.restarts))
                self.places[i] = ray.get(self.workers[i].where.remote())
                return
            except ACTOR_GONE:
                if time.monotonic() > deadline:
                    raise TrainingError(f"actor {i} died and Ray did not bring it back within {timeout_s:.0f} s; "
                                        "the last checkpoint can be resumed with --resume") from None
                time.sleep(0.2)

    def fast_path_why_not(self) -> str | None:
        """Why the actors' collection does not run on tensors (None: it does); each actor applied the run's
        --fast-path rule to its own CollectorSource when it started."""
        return ray.get(self.workers[0].fast_path_why_not.remote())

    frames = staticmethod(CollectorSource.frames)
    episode_returns = staticmethod(CollectorSource.episode_returns)

    def stats(self) -> dict:
        """Restarts, where each actor ran, its frames and frames/s, and the broadcast's share of an iteration."""
        busy = ray.get([w.busy.remote() for w in self.workers])
        n = max(self.timing["iterations"], 1)
        return {"actor_restarts": self.restarts,
                "actors": [{"index": i, "node_id": p["node_id"], "frames": f,
                            "collect_sps": round(f / b, 1) if b else None}
                           for i, (p, f, b) in enumerate(zip(self.places, self.actor_frames, busy))],
                "broadcast_put_ms": round(1e3 * self.timing["put_s"] / n, 3),
                "broadcast_fetch_ms": round(1e3 * self.timing["fetch_s"] / n, 3),
                "rollout_wait_ms": round(1e3 * self.timing["wait_s"] / n, 3)}

    def state_dict(self) -> dict:
        return {"workers": ray.get([w.state_dict.remote() for w in self.workers]), "restarts": self.restarts,
                "actor_frames": list(self.actor_frames)}

    def load_state_dict(self, state: dict) -> None:
        if len(state["workers"]) != len(self.workers):
            raise ValueError(f"the checkpoint has {len(state['workers'])} actors, this run {len(self.workers)}")
        self.restarts, self.actor_frames = state["restarts"], list(state["actor_frames"])
        ray.get([w.load_state_dict.remote(s) for w, s in zip(self.workers, state["workers"])])

    def close(self) -> None:
        for w in self.workers:
            ray.kill(w)
        self.workers = []
