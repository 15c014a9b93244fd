"""The book's toy MDPs and MRPs (chapters 2-5), with the book's state and action names.

Each is written as the book writes its ``dynamics`` table: ``{state: {action: (reward, [(p, next_state)])}}``.
One deliberate difference: the book's ``step()`` picks the next state uniformly and ignores the
listed probabilities (harmless for the deterministic service dog, but it makes the student MDP's
``pub`` uniform); here sampling follows the listed probabilities, as the DP model does.
"""

from __future__ import annotations

import torch

from envs.finite_mdp import FiniteMDP

Dynamics = dict[str, dict[str, tuple[float, list[tuple[float, str]]]]]


def from_dynamics(
    name: str,
    dynamics: Dynamics,
    *,
    start: str,
    terminal: tuple[str, ...],
    actions: list[str] | None = None,
    reward_std: dict[tuple[str, str], float] | None = None,
) -> FiniteMDP:
    """Builds a :class:`FiniteMDP` from a book-style dynamics table (terminal states may be omitted)."""
    states = list(dynamics) + [t for t in terminal if t not in dynamics]
    actions = actions or list(dict.fromkeys(a for row in dynamics.values() for a in row))
    S, A = len(states), len(actions)
    si, ai = {s: i for i, s in enumerate(states)}, {a: i for i, a in enumerate(actions)}
    P = torch.zeros(S, A, S, dtype=torch.float64)
    reward = torch.zeros(S, A, S, dtype=torch.float64)
    std = torch.zeros(S, A, dtype=torch.float64)
    legal = torch.zeros(S, A, dtype=torch.bool)
    for s, row in dynamics.items():
        for a, (r, outcomes) in row.items():
            legal[si[s], ai[a]] = True
            for p, s_next in outcomes:
                P[si[s], ai[a], si[s_next]] += p
                reward[si[s], ai[a], si[s_next]] = r
    for (s, a), sd in (reward_std or {}).items():
        std[si[s], ai[a]] = sd
    term = torch.zeros(S, dtype=torch.bool)
    for t in terminal:
        term[si[t]] = True
        legal[si[t]] = False  # nothing to do in a terminal state
        P[si[t]] = 0.0
    initial = torch.zeros(S, dtype=torch.float64)
    initial[si[start]] = 1.0
    return FiniteMDP(name, states, actions, P, reward, std, legal, term, initial)


def service_dog() -> FiniteMDP:
    """Service-dog MDP (book ch 3, figure 3.x): find the item in room 3. V* = {6.2, 8, 10, 7.2} at γ=0.9."""
    return from_dynamics(
        "service-dog",
        {
            "room1": {"go_to_room2": (-1, [(1, "room2")])},
            "room2": {
                "go_to_room1": (-2, [(1, "room1")]),
                "go_to_room3": (-1, [(1, "room3")]),
                "go_outside": (0, [(1, "outside")]),
            },
            "room3": {"go_to_room2": (-2, [(1, "room2")]), "search": (10, [(1, "found_item")])},
            "outside": {"go_outside": (-2, [(1, "outside")]), "go_inside": (0, [(1, "room2")])},
        },
        start="room1",
        terminal=("found_item",),
        actions=["go_to_room1", "go_to_room2", "go_to_room3", "go_outside", "go_inside", "search"],
    )


def mrp(name: str, rewards: dict[str, float], chain: dict[str, list[tuple[float, str]]], start: str, terminal: str):
    """A Markov reward process: R(s) is paid when s is left; one action, ``next``."""
    dyn = {s: {"next": (rewards[s], chain[s])} for s in chain}
    return from_dynamics(name, dyn, start=start, terminal=(terminal,))


def service_dog_mrp() -> FiniteMDP:
    """Service-dog MRP (book ch 2-3): the chain the dog follows under a fixed behaviour."""
    return mrp(
        "service-dog-mrp",
        {"room1": -1, "room2": -1, "room3": -1, "outside": 1, "found_item": 10},
        {
            "room1": [(0.2, "room1"), (0.8, "room2")],
            "room2": [(0.2, "room1"), (0.4, "room3"), (0.4, "outside")],
            "room3": [(0.2, "room2"), (0.8, "found_item")],
            "outside": [(0.2, "room2"), (0.8, "outside")],
            "found_item": [(1.0, "end")],
        },
        start="room1",
        terminal="end",
    )


def student_mrp() -> FiniteMDP:
    """Student MRP (David Silver's lecture 2, used by the book): V at γ=1 is class1 -12.54 … passed 10."""
    return mrp(
        "student-mrp",
        {"class1": -2, "class2": -2, "class3": -2, "pub": 1, "passed": 10, "facebook": -1},
        {
            "class1": [(0.5, "class2"), (0.5, "facebook")],
            "class2": [(0.8, "class3"), (0.2, "sleep")],
            "class3": [(0.4, "pub"), (0.6, "passed")],
            "pub": [(0.2, "class1"), (0.4, "class2"), (0.4, "class3")],
            "passed": [(1.0, "sleep")],
            "facebook": [(0.1, "class1"), (0.9, "facebook")],
        },
        start="class1",
        terminal="sleep",
    )


def student() -> FiniteMDP:
    """Student MDP (start class1): V* = {facebook 6, class1 6, class2 8, class3 10} at γ=1."""
    return from_dynamics(
        "student",
        {
            "facebook": {"facebook": (-1, [(1, "facebook")]), "quit": (0, [(1, "class1")])},
            "class1": {"facebook": (-1, [(1, "facebook")]), "study": (-2, [(1, "class2")])},
            "class2": {"study": (-2, [(1, "class3")]), "sleep": (0, [(1, "sleep")])},
            "class3": {"study": (10, [(1, "sleep")]), "pub": (1, [(0.2, "class1"), (0.4, "class2"), (0.4, "class3")])},
        },
        start="class1",
        terminal=("sleep",),
        actions=["facebook", "quit", "study", "sleep", "pub"],
    )


PLAYS = [f"play_{c}" for c in "abcdefghijk"]  # the 11 slot machines / actions of state B


def casino() -> FiniteMDP:
    """Casino MDP (book ch 5, fig 5.8): the right hall pays N(-1, 5²), the left N(0, 0.1²)."""
    return from_dynamics(
        "casino",
        {
            "center_hall": {"go_left": (0, [(1, "left")]), "go_right": (0, [(1, "right")])},
            "left": {p: (0.0, [(1, "end")]) for p in PLAYS},
            "right": {p: (-1.0, [(1, "end")]) for p in PLAYS},
        },
        start="center_hall",
        terminal=("end",),
        actions=["go_left", "go_right", *PLAYS],
        reward_std={**{("left", p): 0.1 for p in PLAYS}, **{("right", p): 5.0 for p in PLAYS}},
    )


def max_bias() -> FiniteMDP:
    """Maximisation-bias MDP (Sutton & Barto fig 6.5): from b every action pays N(-0.1, 1)."""
    return from_dynamics(
        "max-bias",
        {
            "a": {"go_left": (0, [(1, "b")]), "go_right": (0, [(1, "end")])},
            "b": {p: (-0.1, [(1, "end")]) for p in PLAYS},
        },
        start="a",
        terminal=("end",),
        actions=["go_left", "go_right", *PLAYS],
        reward_std={("b", p): 1.0 for p in PLAYS},
    )


BOOK_MDPS = {
    "service-dog": service_dog,
    "service-dog-mrp": service_dog_mrp,
    "student": student,
    "student-mrp": student_mrp,
    "casino": casino,
    "max-bias": max_bias,
}
