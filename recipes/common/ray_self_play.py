"""Self-play on Ray actors for AlphaZero's learner in this process (chapter 14, on the chapter-12 machinery).

    source = SelfPlaySource(cfg, make_game, make_network, network=net)
    games = source.next()      # every actor's batch of finished games, played with the latest published θ

Each ``SelfPlayWorker`` is a long-lived Ray actor holding a copy of the network; one call plays
``games_per_actor`` games at once (modules/self_play.py), so the leaves of all its games go to the network in
one batch. No gating, as the book: actors always play with the newest θ. The learner does not wait for them:
``next`` returns the games played with the previous θ and at once starts the next round with the current one,
so self-play runs while the learner trains on what came back.

Exact resume: a round is defined by the θ it was started with and the actors' RNG states at its start; both are
in ``state_dict``, so a resumed run plays the round it had in flight again, move for move. Every round is sent with
the actor's RNG state and returns the state after it, so an actor whose process dies (mid-round or between
rounds) is restarted by Ray and replays its round from that state (counted in ``stats()["actor_restarts"]``).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np
import ray
import torch

from envs.errors import TrainingError
from modules.self_play import Resignation, SelfPlayGames, play_games
from recipes.common.ray_cluster import actor_options
from recipes.common.ray_rollouts import ACTOR_GONE, actor_seed


class SelfPlayWorker:
    """One actor: a network copy and an RNG; ``play`` runs one round of self-play games."""

    def __init__(self, cfg, index: int, make_game, make_network, device: str = "cpu"):
        torch.set_num_threads(1)
        from modules.az_network import network_evaluator

        self.cfg, self.index, self.make_game, self.device = cfg, index, make_game, device
        self.rng = np.random.default_rng(actor_seed(cfg.seed, index))
        self.net = make_network(cfg).to(device)
        self.evaluate = network_evaluator(self.net, device)
        self.busy_s, self.positions = 0.0, 0

    def where(self) -> dict:
        return {"node_id": ray.get_runtime_context().get_node_id(), "pid": os.getpid()}

    def play(self, weights_ref: list, resignation: Resignation, state: dict):
        """One round from RNG state ``state`` (what the learner recorded for this actor); returns its games and the
        state after it, so a process restarted by Ray can take over from any round."""
        self.load_state_dict(state)
        t0 = time.perf_counter()
        self.net.load_state_dict(ray.get(weights_ref[0]))
        self.net.eval()
        cfg = self.cfg
        out = play_games(self.make_game(cfg, cfg.games_per_actor), self.evaluate, num_simulations=cfg.num_simulations,
                         rng=self.rng, leaves_per_round=cfg.leaves_per_round,
                         dirichlet=(cfg.dirichlet_epsilon, cfg.dirichlet_alpha) if cfg.dirichlet_epsilon > 0 else None,
                         opening_moves=cfg.opening_moves, resignation=resignation, sgf_games=1,
                         pass_after=cfg.pass_after, settle=cfg.settle, search=cfg.search,
                         max_considered=cfg.max_considered_actions, gumbel_scale=cfg.gumbel_scale,
                         full_search_prob=cfg.full_search_prob,
                         fast_simulations=cfg.fast_simulations, search_value_weight=cfg.search_value_weight,
                         random_moves=cfg.random_opening_moves,
                         names=(f"actor{self.index}", f"actor{self.index}"))
        self.busy_s += time.perf_counter() - t0
        self.positions += out.positions.shape[0]
        return out, self.state_dict()

    def busy(self) -> tuple[float, int]:
        return self.busy_s, self.positions

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]


@dataclass
class Round:
    """A round of self-play: the θ it is played with, the actors' states at its start, and its pending results."""

    weights: dict
    states: list
    resignation: Resignation
    refs: list = field(default_factory=list)


class SelfPlaySource:
    """The run loop's data source (recipes/common/learning.py) over ``cfg.num_actors`` self-play actors."""

    def __init__(self, cfg, make_game, make_network, *, network: torch.nn.Module, resignation: Resignation,
                 device: str = "cpu"):
        options = actor_options(cfg.num_actors)
        if torch.device(device).type == "cuda":  # Ray hides GPUs from actors that ask for none: they share them
            options["num_gpus"] = min(1.0, ray.cluster_resources().get("GPU", 0.0) / cfg.num_actors)
        worker = ray.remote(SelfPlayWorker).options(**options)
        self.workers = [worker.remote(cfg, i, make_game, make_network, device) for i in range(cfg.num_actors)]
        self.network, self.resignation = network, resignation
        self.pending: Round | None = None
        self.restarts, self.rounds = 0, 0
        self.wait_s = 0.0
        self.places = ray.get([w.where.remote() for w in self.workers])
        self.initial_states = ray.get([w.state_dict.remote() for w in self.workers])

    def _start(self, rnd: Round) -> Round:
        ref = ray.put(rnd.weights)
        rnd.refs = [w.play.remote([ref], rnd.resignation, s) for w, s in zip(self.workers, rnd.states)]
        return rnd

    def _new_round(self, states: list) -> Round:
        weights = {k: v.detach().cpu().clone() for k, v in self.network.state_dict().items()}
        return self._start(Round(weights, states, Resignation(**vars(self.resignation))))

    def next(self):
        """The games of the round in flight (started now if none is), then the next round started with the
        current θ; returns the games of all actors, concatenated."""
        if self.pending is None:
            self.pending = self._new_round(self.initial_states)
        elif not self.pending.refs:  # restored from a checkpoint: replay the round that was in flight
            self._start(self.pending)
        rnd, t0 = self.pending, time.perf_counter()
        results = []
        for i in range(len(self.workers)):
            while True:
                try:
                    results.append(ray.get(rnd.refs[i]))
                    break
                except ACTOR_GONE:  # restarted by Ray: the new process replays this round from its start state
                    self._recover(i, rnd)
        self.wait_s += time.perf_counter() - t0
        self.rounds += 1
        self.pending = self._new_round([state for _, state in results])
        return merge([games for games, _ in results])

    def _recover(self, i: int, rnd: Round, timeout_s: float = 300.0) -> None:
        self.restarts += 1
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.places[i] = ray.get(self.workers[i].where.remote())
                rnd.refs[i] = self.workers[i].play.remote([ray.put(rnd.weights)], rnd.resignation, rnd.states[i])
                return
            except ACTOR_GONE:
                if time.monotonic() > deadline:
                    raise TrainingError(f"self-play actor {i} died and Ray did not bring it back within "
                                        f"{timeout_s:.0f} s; resume the last checkpoint with --resume") from None
                time.sleep(0.2)

    @staticmethod
    def frames(games) -> int:
        return int(games.positions.shape[0])

    def stats(self) -> dict:
        busy = ray.get([w.busy.remote() for w in self.workers])
        return {"actor_restarts": self.restarts, "self_play_rounds": self.rounds,
                "actors": [{"index": i, "node_id": p["node_id"], "positions": n,
                            "positions_per_s": round(n / b, 1) if b else None}
                           for i, (p, (b, n)) in enumerate(zip(self.places, busy))],
                "round_wait_ms": round(1e3 * self.wait_s / max(self.rounds, 1), 1)}

    def state_dict(self) -> dict:
        p = self.pending
        return {"restarts": self.restarts, "rounds": self.rounds,
                "pending": None if p is None else {"weights": p.weights, "states": p.states,
                                                    "resignation": vars(p.resignation)}}

    def load_state_dict(self, state: dict) -> None:
        self.restarts, self.rounds = state["restarts"], state["rounds"]
        p = state["pending"]
        self.pending = None if p is None else Round(p["weights"], p["states"], Resignation(**p["resignation"]))
        if p is not None and len(p["states"]) != len(self.workers):
            raise ValueError(f"the checkpoint has {len(p['states'])} self-play actors, this run {len(self.workers)}")

    def close(self) -> None:
        for w in self.workers:
            ray.kill(w)
        self.workers = []


def merge(results: list):
    """One SelfPlayGames from the rounds of several actors."""
    return SelfPlayGames(
        torch.cat([r.positions for r in results]), np.concatenate([r.winners for r in results]),
        np.concatenate([r.lengths for r in results]), np.concatenate([r.resigned for r in results]),
        [s for r in results for s in r.sgf], sum(r.played_out for r in results),
        sum(r.false_positives for r in results), [v for r in results for v in r.winner_min_values])
