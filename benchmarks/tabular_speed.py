"""Speed of the batched tabular methods against a plain per-run Python loop (book Tables 4.3 and 5.1-5.4).

    cd /work/main && .venv/bin/python -m benchmarks.tabular_speed             # baseline on 5 of the 100 runs
    .venv/bin/python -m benchmarks.tabular_speed --full                      # baseline on all 100 runs (slow)
    .venv/bin/python -m benchmarks.tabular_speed --quick                     # smoke check, tiny budgets

Each experiment is run twice, back to back, on the service-dog MDP (γ 0.9):

* ours: the library functions (modules/tabular/mc.py ``mc_control``; modules/tabular/td.py ``td0_evaluation``,
  ``sarsa``, ``q_learning``, ``n_step_sarsa``), all 100 runs of all budgets in one batched call;
* baseline: the same algorithm written the way the book's code is written: one run at a time, one step at a
  time, a dict-based environment, ε-greedy with ``np.random.rand() < ε`` and a greedy action taken by an argmax
  over the legal actions through a NumPy masked array with random tie-breaking (``np.argwhere`` +
  ``np.random.choice``). Like the book, Table 4.3 runs a separate MC run for every budget.

The runs are independent, so the baseline's cost is linear in the number of runs: it is timed on
``--baseline-runs`` of the 100 runs of every budget and extrapolated to 100 runs (``--full`` times all 100).
Both sides are checked to give the same table, V(s) = max_a mean-over-runs Q(s, a), within sampling noise.
Times are wall-clock seconds; the last column is the speed-up in process CPU seconds, which other jobs on
the machine disturb less. torch uses one thread. ``--repeats R`` keeps the fastest of R alternating timings.
Results: a table on stdout and ``docs/results/tabular_speed.json``.
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from benchmarks.common import command_line, default_out, write_results
from envs.book_mdps import service_dog
from modules.tabular import mc, td
from modules.tabular.policies import v_from_q
from recipes.common.tabular import budgets_tensor, mean_over_runs

GAMMA = 0.9
ALPHA = 0.01
EPS_START, EPS_END = 1.0, 0.01  # SARSA, Q-learning, n-step SARSA: linear decay over each budget
NUM_RUNS = 100  # runs per budget, as in the book; our side always runs all of them
MAX_EPISODE_STEPS = 1000  # MC: episodes are cut here (the recipe's default guard)
BOOK_TABLE_5_3_S = 707.0  # the book's own code for Table 5.3 on this machine: 11 min 47 s

MC_EPISODES = (10, 100, 1000, 10000)
TD_UPDATES = (100, 1000, 10000, 20000, 50000)
N_STEPS = (1, 2, 3, 5)
N_STEP_UPDATES = 1000
QUICK_MC_EPISODES = (2, 5, 10)
QUICK_TD_UPDATES = (10, 50, 100)
QUICK_N_STEP_UPDATES = 50
QUICK_BASELINE_RUNS = 2



# =====================================================================================================
# The baseline: the service dog and the algorithms, one run at a time, in plain Python + NumPy
# =====================================================================================================
ROOM1, ROOM2, ROOM3, OUTSIDE, FOUND_ITEM = range(5)
GO_TO_ROOM1, GO_TO_ROOM2, GO_TO_ROOM3, GO_OUTSIDE, GO_INSIDE, SEARCH = range(6)
STATE_NAMES = ["room1", "room2", "room3", "outside", "found_item"]


class DogEnv:
    """The service-dog MDP as a dict: ``dynamics[state][action] = (reward, next_state)``."""

    def __init__(self) -> None:
        self.dynamics = {
            ROOM1: {GO_TO_ROOM2: (-1, ROOM2)},
            ROOM2: {GO_TO_ROOM1: (-2, ROOM1), GO_TO_ROOM3: (-1, ROOM3), GO_OUTSIDE: (0, OUTSIDE)},
            ROOM3: {GO_TO_ROOM2: (-2, ROOM2), SEARCH: (10, FOUND_ITEM)},
            OUTSIDE: {GO_OUTSIDE: (-2, OUTSIDE), GO_INSIDE: (0, ROOM2)},
        }
        self.num_states, self.num_actions = 5, 6
        self.terminal_states = [FOUND_ITEM]
        self.state = ROOM1

    def reset(self) -> int:
        self.state = ROOM1
        return self.state

    def legal_actions(self, state: int) -> list[int]:
        return list(self.dynamics[state].keys()) if state in self.dynamics else []

    def step(self, action: int) -> tuple[int, float, bool]:
        if action not in self.dynamics[self.state]:
            raise ValueError(f"illegal action {action} in state {STATE_NAMES[self.state]}")
        reward, next_state = self.dynamics[self.state][action]
        self.state = next_state
        return next_state, reward, next_state in self.terminal_states


def argmax_over_legal_actions(q: np.ndarray, legal_actions: list[int]) -> int:
    """argmax of q over the legal actions, ties broken at random, through a masked array (as the book does)."""
    mask = np.ones(q.shape, dtype=bool)
    mask[legal_actions] = False  # masked = illegal
    q_legal = np.ma.masked_array(q, mask=mask)
    best = np.argwhere(q_legal == q_legal.max()).flatten()  # masked entries never count as maximal
    return int(np.random.choice(best))


def epsilon_greedy(q: np.ndarray, legal_actions: list[int], epsilon: float) -> int:
    if np.random.rand() < epsilon:
        return int(np.random.choice(legal_actions))
    return argmax_over_legal_actions(q, legal_actions)


def linear_epsilon(t: int, num_updates: int, eps_start: float = EPS_START, eps_end: float = EPS_END) -> float:
    return eps_start + (eps_end - eps_start) * min(t / num_updates, 1.0)


def baseline_td0(env: DogEnv, num_updates: int, gamma: float = GAMMA, alpha: float = ALPHA) -> np.ndarray:
    """TD(0) evaluation of the uniform random policy; V [S]."""
    V = np.zeros(env.num_states)
    s = env.reset()
    for _ in range(num_updates):
        a = int(np.random.choice(env.legal_actions(s)))
        s_next, r, done = env.step(a)
        target = r if done else r + gamma * V[s_next]
        V[s] += alpha * (target - V[s])
        s = env.reset() if done else s_next
    return V


def baseline_sarsa(env: DogEnv, num_updates: int, gamma: float = GAMMA, alpha: float = ALPHA) -> np.ndarray:
    """SARSA with ε linear from 1 to 0.01 over the budget; Q [S, A]."""
    Q = np.zeros((env.num_states, env.num_actions))
    s = env.reset()
    a = epsilon_greedy(Q[s], env.legal_actions(s), linear_epsilon(0, num_updates))
    for t in range(num_updates):
        epsilon = linear_epsilon(t, num_updates)
        s_next, r, done = env.step(a)
        if done:
            target = r
        else:
            a_next = epsilon_greedy(Q[s_next], env.legal_actions(s_next), epsilon)
            target = r + gamma * Q[s_next, a_next]
        Q[s, a] += alpha * (target - Q[s, a])
        if done:
            s = env.reset()
            a = epsilon_greedy(Q[s], env.legal_actions(s), linear_epsilon(t + 1, num_updates))
        else:
            s, a = s_next, a_next
    return Q


def baseline_q_learning(env: DogEnv, num_updates: int, gamma: float = GAMMA, alpha: float = ALPHA) -> np.ndarray:
    """Q-learning with ε linear from 1 to 0.01 over the budget; Q [S, A]."""
    Q = np.zeros((env.num_states, env.num_actions))
    s = env.reset()
    for t in range(num_updates):
        epsilon = linear_epsilon(t, num_updates)
        a = epsilon_greedy(Q[s], env.legal_actions(s), epsilon)
        s_next, r, done = env.step(a)
        target = r if done else r + gamma * np.max(Q[s_next, env.legal_actions(s_next)])
        Q[s, a] += alpha * (target - Q[s, a])
        s = env.reset() if done else s_next
    return Q


def baseline_n_step_sarsa(env: DogEnv, n: int, num_updates: int, gamma: float = GAMMA,
                          alpha: float = ALPHA) -> np.ndarray:
    """n-step SARSA, ε linear from 1 to 0.01; the last n transitions wait in a list. Q [S, A]."""
    Q = np.zeros((env.num_states, env.num_actions))
    s = env.reset()
    a = epsilon_greedy(Q[s], env.legal_actions(s), linear_epsilon(0, num_updates))
    waiting = []  # (S_t, A_t, R_{t+1}) not yet updated, oldest first
    for t in range(num_updates):
        epsilon = linear_epsilon(t, num_updates)
        s_next, r, done = env.step(a)
        waiting.append((s, a, r))
        if done:  # the episode ended: every waiting transition gets its plain return
            while waiting:
                G = sum(gamma ** i * r_i for i, (_, _, r_i) in enumerate(waiting))
                s0, a0, _ = waiting.pop(0)
                Q[s0, a0] += alpha * (G - Q[s0, a0])
            s = env.reset()
            a = epsilon_greedy(Q[s], env.legal_actions(s), linear_epsilon(t + 1, num_updates))
            continue
        a_next = epsilon_greedy(Q[s_next], env.legal_actions(s_next), epsilon)
        if len(waiting) == n:  # G_{t:t+n} = R_{t+1} + … + γ^{n−1} R_{t+n} + γ^n Q(S_{t+n}, A_{t+n})
            G = sum(gamma ** i * r_i for i, (_, _, r_i) in enumerate(waiting)) + gamma ** n * Q[s_next, a_next]
            s0, a0, _ = waiting.pop(0)
            Q[s0, a0] += alpha * (G - Q[s0, a0])
        s, a = s_next, a_next
    return Q


def baseline_mc_control(env: DogEnv, num_episodes: int, gamma: float = GAMMA, epsilon: float = 1.0,
                        max_steps: int = MAX_EPISODE_STEPS) -> np.ndarray:
    """On-policy first-visit MC control, ε-soft policy, GLIE ε = 1/i; Q [S, A]."""
    S, A = env.num_states, env.num_actions
    pi = np.zeros((S, A))
    for s in range(S):
        legal = env.legal_actions(s)
        if legal:
            pi[s, legal] = 1.0 / len(legal)
    Q = np.zeros((S, A))
    N = np.zeros((S, A))
    for i in range(1, num_episodes + 1):
        # 1. an episode with π
        episode = []
        s = env.reset()
        for _ in range(max_steps):
            a = int(np.random.choice(A, p=pi[s]))
            s_next, r, done = env.step(a)
            episode.append((s, a, r))
            if done:
                break
            s = s_next
        # 2. evaluation: Q(S_t, A_t) ← Q + (G_t − Q) / N at the first visit of each (s, a)
        first = {}
        for t, (s, a, _) in enumerate(episode):
            first.setdefault((s, a), t)
        G = 0.0
        for t in reversed(range(len(episode))):
            s, a, r = episode[t]
            G = r + gamma * G
            if first[(s, a)] == t:
                N[s, a] += 1
                Q[s, a] += (G - Q[s, a]) / N[s, a]
        # 3. improvement of the visited states: ε-soft greedy in Q
        for s in {s for s, _, _ in episode}:
            legal = env.legal_actions(s)
            best = argmax_over_legal_actions(Q[s], legal)
            pi[s] = 0.0
            pi[s, legal] = epsilon / len(legal)
            pi[s, best] += 1.0 - epsilon
        epsilon = 1.0 / i  # GLIE
    return Q


# =====================================================================================================
# The experiments: each side returns {row label: per-run tables [runs, S] or [runs, S, A]}
# =====================================================================================================
def run_baseline(one_run: Callable[[DogEnv, int], np.ndarray], keys: list, k: int, seed: int,
                 per_key_s: dict) -> dict:
    """k independent runs of ``one_run(env, key)`` for every key (budget or n), one after another."""
    np.random.seed(seed)
    out = {}
    for key in keys:
        t0 = time.perf_counter()
        env = DogEnv()
        out[key] = np.stack([one_run(env, key) for _ in range(k)])
        per_key_s[str(key)] = time.perf_counter() - t0
    return out


def ours_mc(budgets: tuple[int, ...], seed: int) -> dict:
    env = service_dog()
    g = torch.Generator().manual_seed(seed)
    res = mc.mc_control(env, GAMMA, list(budgets), NUM_RUNS, epsilon=1.0, first_visit=True,
                        max_steps=MAX_EPISODE_STEPS, generator=g)
    return {b: res[b][0].numpy() for b in budgets}


def ours_td(algorithm: str, budgets: tuple[int, ...], seed: int) -> dict:
    mdp = service_dog()
    g = torch.Generator().manual_seed(seed)
    runs = td.Runs(mdp, budgets_tensor(budgets, NUM_RUNS), eps_start=EPS_START, eps_end=EPS_END, generator=g)
    if algorithm == "td0":
        table = td.td0_evaluation(mdp, mdp.random_policy(), GAMMA, ALPHA, runs)
    elif algorithm == "sarsa":
        table = td.sarsa(mdp, GAMMA, ALPHA, runs)
    else:
        table = td.q_learning(mdp, GAMMA, ALPHA, runs)
    mean_over_runs(table, len(budgets), NUM_RUNS)  # what the recipe reports (the check recomputes it)
    per_run = table.view(len(budgets), NUM_RUNS, *table.shape[1:])
    return {b: per_run[i].numpy() for i, b in enumerate(budgets)}


def ours_n_step(ns: tuple[int, ...], num_updates: int, seed: int) -> dict:
    mdp = service_dog()
    g = torch.Generator().manual_seed(seed)
    out = {}
    for n in ns:
        runs = td.Runs(mdp, budgets_tensor((num_updates,), NUM_RUNS), eps_start=EPS_START, eps_end=EPS_END,
                       generator=g)
        out[n] = td.n_step_sarsa(mdp, GAMMA, ALPHA, n, runs).numpy()
    return out


def experiments(quick: bool) -> list[dict]:
    mc_b = QUICK_MC_EPISODES if quick else MC_EPISODES
    td_b = QUICK_TD_UPDATES if quick else TD_UPDATES
    nsu = QUICK_N_STEP_UPDATES if quick else N_STEP_UPDATES
    td_desc = f"{'/'.join(map(str, td_b))} updates"
    return [
        dict(name="Table 4.3 MC control (GLIE)", short="4.3 MC", keys=list(mc_b), check_keys=[max(mc_b)],
             desc=f"{'/'.join(map(str, mc_b))} episodes; baseline: a separate run per budget "
                  f"({sum(mc_b)} episodes per run), ours: the budgets are prefixes of one {max(mc_b)}-episode run",
             baseline=lambda env, b: baseline_mc_control(env, b), ours=lambda seed: ours_mc(mc_b, seed)),
        dict(name="Table 5.1 TD(0) evaluation", short="5.1 TD(0)", keys=list(td_b), check_keys=[max(td_b)],
             desc=td_desc, baseline=lambda env, b: baseline_td0(env, b), ours=lambda seed: ours_td("td0", td_b, seed)),
        dict(name="Table 5.2 SARSA", short="5.2 SARSA", keys=list(td_b), check_keys=[max(td_b)], desc=td_desc,
             baseline=lambda env, b: baseline_sarsa(env, b), ours=lambda seed: ours_td("sarsa", td_b, seed)),
        dict(name="Table 5.3 Q-learning", short="5.3 Q-learning", keys=list(td_b), check_keys=[max(td_b)],
             desc=td_desc, baseline=lambda env, b: baseline_q_learning(env, b),
             ours=lambda seed: ours_td("q_learning", td_b, seed)),
        dict(name="Table 5.4 n-step SARSA", short="5.4 n-step SARSA", keys=list(N_STEPS), check_keys=list(N_STEPS),
             desc=f"n = {'/'.join(map(str, N_STEPS))}, {nsu} updates",
             baseline=lambda env, n: baseline_n_step_sarsa(env, n, nsu),
             ours=lambda seed: ours_n_step(N_STEPS, nsu, seed)),
    ]


# =====================================================================================================
# The sanity check: V(s) = max_a (mean over runs of Q)(s, a) at the largest budget, both sides
# =====================================================================================================
LEGAL = np.zeros((5, 6), dtype=bool)
for _s, _row in DogEnv().dynamics.items():
    LEGAL[_s, list(_row)] = True
NONTERMINAL = [ROOM1, ROOM2, ROOM3, OUTSIDE]


def table_values(per_run: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """V(s) of the mean table and its standard error (from the per-run values of the maximising action)."""
    runs = per_run.shape[0]
    mean = per_run.mean(0)
    if per_run.ndim == 2:  # a V table
        per_state = per_run
        V = mean
    else:
        V = v_from_q(torch.from_numpy(mean), torch.from_numpy(LEGAL)).numpy()
        a_best = np.where(LEGAL, mean, -np.inf).argmax(-1)
        per_state = per_run[:, np.arange(per_run.shape[1]), a_best]
    se = per_state.std(0, ddof=1) / math.sqrt(runs) if runs > 1 else np.full(V.shape, np.nan)
    return V[NONTERMINAL], se[NONTERMINAL]


def compare(ours: np.ndarray, base: np.ndarray) -> dict:
    v_o, se_o = table_values(ours)
    v_b, se_b = table_values(base)
    diff = np.abs(v_o - v_b)
    se = np.sqrt(se_o ** 2 + se_b ** 2)
    z = diff / np.sqrt(se ** 2 + 0.01 ** 2)  # the floor keeps converged states (SE ≈ 0, Δ ≈ 0) from blowing up
    agree = bool(np.all(diff <= 4 * np.nan_to_num(se, nan=0.0) + 0.05)) if not np.isnan(se).any() else None
    names = [STATE_NAMES[s] for s in NONTERMINAL]
    return dict(ours=dict(zip(names, map(float, v_o))), baseline=dict(zip(names, map(float, v_b))),
                max_abs_diff=float(diff.max()), max_z=None if np.isnan(z).any() else float(z.max()), agree=agree)


# =====================================================================================================
# Main
# =====================================================================================================
def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.tabular_speed", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--baseline-runs", type=int, default=5, metavar="K",
                   help="runs (of the 100 per budget) the baseline is timed on; its time is scaled by 100/K "
                        "(default 5)")
    p.add_argument("--full", action="store_true", help="time the baseline on all 100 runs (many minutes)")
    p.add_argument("--quick", action="store_true",
                   help=f"smoke check: tiny budgets, baseline on {QUICK_BASELINE_RUNS} runs, < 30 s; "
                        "the numbers mean nothing")
    p.add_argument("--only", nargs="+", metavar="TABLE", choices=["4.3", "5.1", "5.2", "5.3", "5.4"],
                   help="run only these tables, e.g. --only 5.3 5.4 (default: all)")
    p.add_argument("--repeats", type=int, default=1, metavar="R",
                   help="time each side R times, alternating which goes first, and keep the fastest (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of both sides (default 0)")
    p.add_argument("--out", type=Path, default=None,
                   help="JSON file to write (default docs/results/tabular_speed.json; --quick: benchmarks/out/)")
    args = p.parse_args(argv)
    if args.out is None:
        args.out = default_out("tabular_speed.json", args.quick)
    if args.full:
        args.baseline_runs = NUM_RUNS
    elif args.quick and "--baseline-runs" not in (argv if argv is not None else sys.argv[1:]):
        args.baseline_runs = QUICK_BASELINE_RUNS
    if args.repeats < 1:
        p.error(f"--repeats must be at least 1, got {args.repeats}")
    if not 1 <= args.baseline_runs <= NUM_RUNS:
        p.error(f"--baseline-runs must be in 1..{NUM_RUNS}, got {args.baseline_runs}")
    return args


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def fmt_s(x: float) -> str:
    return f"{x:.3f}" if x < 1 else f"{x:.2f}" if x < 100 else f"{x:.0f}"


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    torch.set_num_threads(1)
    k = args.baseline_runs
    exps = [e for e in experiments(args.quick) if not args.only or e["short"].split()[0] in args.only]
    results = []
    for i, e in enumerate(exps):
        log(f"[{e['name']}] {e['desc']}")
        # the two sides back to back; which goes first alternates (between experiments and repeats), so
        # drifts in the machine's load (other jobs) do not always hit the same side
        timing = {"baseline": [], "ours": []}
        tables, per_key_s = {}, {}
        for rep in range(args.repeats):
            sides = ("baseline", "ours") if (i + rep) % 2 == 0 else ("ours", "baseline")
            for side in sides:
                keys_s = {}
                w0, c0 = time.perf_counter(), time.process_time()
                if side == "ours":
                    tables[side] = e["ours"](args.seed)
                else:
                    tables[side] = run_baseline(e["baseline"], e["keys"], k, args.seed, keys_s)
                wall, cpu = time.perf_counter() - w0, time.process_time() - c0
                timing[side].append((wall, cpu))
                if side == "baseline" and (not per_key_s or wall <= min(w for w, _ in timing[side])):
                    per_key_s = keys_s
                log(f"    {side:8s} {NUM_RUNS if side == 'ours' else k:3d} runs: {wall:8.2f} s wall, {cpu:8.2f} s CPU")
        scale = NUM_RUNS / k
        (bw, bc), (ow, oc) = ((min(w for w, _ in timing[s]), min(c for _, c in timing[s]))
                              for s in ("baseline", "ours"))
        checks = {str(key): compare(tables["ours"][key], tables["baseline"][key]) for key in e["check_keys"]}
        results.append(dict(
            experiment=e["name"], settings=e["desc"], keys=[str(x) for x in e["keys"]], baseline_runs=k,
            baseline_s=bw, baseline_cpu_s=bc, baseline_s_per_key=per_key_s,
            baseline_s_100_runs=bw * scale, baseline_cpu_s_100_runs=bc * scale,
            ours_runs=NUM_RUNS, ours_s=ow, ours_cpu_s=oc, repeats=args.repeats,
            all_times_s={s: [dict(wall=w, cpu=c) for w, c in v] for s, v in timing.items()},
            speedup=bw * scale / ow, speedup_cpu=bc * scale / oc, check=checks))

    # ---- the table ----
    extrap = "measured" if k == NUM_RUNS else "extrapolated"
    print()
    print(f"Tabular speed: batched (ours) vs a plain per-run Python + NumPy loop (baseline), service dog, "
          f"γ {GAMMA}, α {ALPHA}{', --quick budgets' if args.quick else ''}")
    head = (f"{'experiment':30s} {f'baseline s ({k} runs)':>22s} {f'baseline s (100, {extrap})':>28s} "
            f"{'ours s (100 runs)':>18s} {'speed-up':>9s} {'speed-up CPU':>13s}")
    print(head)
    print("-" * len(head))
    for r in results:
        print(f"{r['experiment']:30s} {fmt_s(r['baseline_s']):>22s} {fmt_s(r['baseline_s_100_runs']):>28s} "
              f"{fmt_s(r['ours_s']):>18s} {r['speedup']:>8.1f}× {r['speedup_cpu']:>12.1f}×")
    book = None
    q = next((r for r in results if r["experiment"].startswith("Table 5.3")), None)
    if q is not None:
        if args.quick:
            print("Table 5.3 vs the book's code (707 s): skipped, --quick budgets are not the book's")
        else:
            book = dict(book_s=BOOK_TABLE_5_3_S, ours_s=q["ours_s"], speedup=BOOK_TABLE_5_3_S / q["ours_s"],
                        goal=20.0, aim=50.0)
            book["book_vs_baseline"] = BOOK_TABLE_5_3_S / q["baseline_s_100_runs"]
            book["ours_cpu_s"], book["speedup_cpu"] = q["ours_cpu_s"], BOOK_TABLE_5_3_S / q["ours_cpu_s"]
            print(f"Table 5.3 vs the book's code: {BOOK_TABLE_5_3_S:.0f} s (11 min 47 s) / {q['ours_s']:.2f} s = "
                  f"{book['speedup']:.1f}× (goal ≥ 20×, aim 50×; against ours' {q['ours_cpu_s']:.2f} CPU s: "
                  f"{book['speedup_cpu']:.1f}×); the book's code is "
                  f"{book['book_vs_baseline']:.1f}× slower than the baseline here ({q['baseline_s_100_runs']:.0f} s)")
    m = next((r for r in results if r["experiment"].startswith("Table 4.3")), None)
    if m is not None:
        last = m["keys"][-1]
        m["baseline_s_100_runs_largest_budget_only"] = m["baseline_s_per_key"][last] * NUM_RUNS / k
        m["speedup_largest_budget_only"] = m["baseline_s_100_runs_largest_budget_only"] / m["ours_s"]
        print(f"Table 4.3: the baseline runs every budget separately, as the book does; ours reads all budgets off "
              f"one {last}-episode run. The baseline's {last}-episode runs alone: "
              f"{fmt_s(m['baseline_s_100_runs_largest_budget_only'])} s for 100 runs, "
              f"{m['speedup_largest_budget_only']:.1f}× ours.")

    # ---- the sanity check ----
    print()
    print(f"Sanity check: V(s) = max_a mean Q(s, a) (Table 5.1: mean V) at the largest budget, ours over "
          f"{NUM_RUNS} runs, baseline over {k}; agree = |Δ| ≤ 4 SE + 0.05 in every state, "
          f"z = |Δ| / √(SE² + 0.01²)")
    names = [STATE_NAMES[s] for s in NONTERMINAL]
    head = f"{'experiment':30s} {'row':>8s} {'side':>9s} " + " ".join(f"{n:>8s}" for n in names) + \
        f" {'max|Δ|':>8s} {'max z':>6s} {'agree':>6s}"
    print(head)
    print("-" * len(head))
    for r in results:
        for key, c in r["check"].items():
            row = f"n={key}" if r["experiment"].startswith("Table 5.4") else key
            print(f"{r['experiment']:30s} {row:>8s} {'ours':>9s} " + " ".join(f"{c['ours'][n]:8.2f}" for n in names))
            z = "-" if c["max_z"] is None else f"{c['max_z']:.1f}"
            agree = "-" if c["agree"] is None else ("yes" if c["agree"] else "NO")
            print(f"{'':30s} {'':>8s} {'baseline':>9s} " + " ".join(f"{c['baseline'][n]:8.2f}" for n in names) +
                  f" {c['max_abs_diff']:8.2f} {z:>6s} {agree:>6s}")

    out = dict(
        settings=dict(gamma=GAMMA, alpha=ALPHA, epsilon_start=EPS_START, epsilon_end=EPS_END, runs=NUM_RUNS,
                      baseline_runs=k, full=args.full, quick=args.quick, seed=args.seed,
                      torch_threads=torch.get_num_threads(), torch=torch.__version__, numpy=np.__version__,
                      python=platform.python_version(), machine=platform.machine(), time_unit="seconds, wall clock"),
        experiments=results, table_5_3_vs_book=book)
    write_results(args.out, out, command_line("benchmarks.tabular_speed", argv))
    return out


if __name__ == "__main__":
    main()
