"""Monte Carlo tree search over a batch of games, as array code (book 14.2-14.3; the book's mcts_v2 constants).

Trees are arrays whose first dimension is the game and second the node; the children statistics of node s are
rows (s, ·) of (B, S, A) arrays: N(s,a) visits, W(s,a) the summed value of a for the player to move at s, P(s,a)
the prior, and the child index (−1: not expanded). The game states of the nodes sit in one pool of B·S games
(``BatchedBoard.take``/``put``), so the leaves of all games are expanded with one ``step`` and evaluated with one
call of the injected evaluation function:

    evaluate(states) -> (priors (L, A), values (L,))   # values for the player to move at each state, in [−1, 1]

One simulation: descend from the root by PUCT (below) until an action with no child; expand it (one game step);
evaluate the new state (the network, or random rollouts for plain MCTS, 14.2); back up v, negated at every level
(two players alternate, pass included). ``leaves_per_round`` descents per game run before one batched evaluation,
each one pushed away from the others by a virtual loss (N + 1, W − 1 on its path, undone at backup).

    U(s,a) = c(s) · P(s,a) · √N(s) / (1 + N(s,a)),   c(s) = log((1 + N(s) + c_base) / c_base) + c_init
    a* = argmax_a Q(s,a) + U(s,a),   Q = W / N (0 before the first visit)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from envs.board.base import BatchedBoard

C_BASE, C_INIT = 19652.0, 1.25  # the book's pb_c_base and pb_c_init
DIRICHLET_EPSILON, DIRICHLET_ALPHA = 0.25, 0.03  # root noise in self-play
PENDING = -2  # a child being expanded in this round: a second descent reaching it is a collision


@dataclass
class Tree:
    states: BatchedBoard  # B·S games: node s of game b at b·S + s
    visits: np.ndarray  # (B, S, A) int32, N(s, a)
    value_sum: np.ndarray  # (B, S, A) float32, W(s, a) for the player to move at s
    prior: np.ndarray  # (B, S, A) float32, P(s, a); 0 for illegal actions
    legal: np.ndarray  # (B, S, A) bool
    children: np.ndarray  # (B, S, A) int32, child node, −1 if none
    expanded: np.ndarray  # (B, S) bool: prior and legal are set
    terminal: np.ndarray  # (B, S) bool: the game is over at this node
    terminal_value: np.ndarray  # (B, S) float32: its outcome for the player to move there
    num_nodes: np.ndarray  # (B,) int32
    node_value: np.ndarray | None = None  # (B, S) float32: v̂(s), the evaluation of node s when it was expanded
    pass_after: int = 0  # Go: the search considers passing from this move on only (unless nothing else is legal)
    settle: bool = False  # Go: search only Go.settling_moves (no own-eye fills, a pass only when forced or winning)

    @property
    def num_games(self) -> int:
        return self.visits.shape[0]

    @property
    def capacity(self) -> int:
        return self.visits.shape[1]

    def root_visits(self) -> np.ndarray:
        """(B, A) N(root, a); the root is node 0."""
        return self.visits[:, 0]

    def root_value(self) -> np.ndarray:
        """(B,) the mean value of the search at the root for the player to move there."""
        n = self.visits[:, 0].sum(-1)
        return np.where(n > 0, self.value_sum[:, 0].sum(-1) / np.maximum(n, 1), 0.0)


def new_tree(roots: BatchedBoard, capacity: int, pass_after: int = 0, settle: bool = False) -> Tree:
    """A tree per game of ``roots`` (copied), each a single unexpanded root; room for ``capacity`` nodes.
    ``pass_after`` (Go): no pass is searched before that move while another move is legal (0: any time).
    ``settle`` (Go): only ``Go.settling_moves`` are searched, so that games end on a settled board."""
    B, S, A = roots.num_games, int(capacity), roots.num_actions
    pool = roots.take(np.repeat(np.arange(B), S))  # every slot starts as a copy of its root; overwritten on use
    z = lambda dtype: np.zeros((B, S, A), dtype)  # noqa: E731
    return Tree(pool, z(np.int32), z(np.float32), z(np.float32), z(bool), np.full((B, S, A), -1, np.int32),
                np.zeros((B, S), bool), roots.done.repeat(S).reshape(B, S).copy(), np.zeros((B, S), np.float32),
                np.ones(B, np.int32), np.zeros((B, S), np.float32), int(pass_after), bool(settle))


def _expand(tree: Tree, b: np.ndarray, s: np.ndarray, evaluate, states: BatchedBoard | None = None) -> np.ndarray:
    """Evaluates nodes (b, s) not terminal (their ``states``, if at hand); sets their prior and legal actions;
    returns their values."""
    S, A = tree.capacity, tree.prior.shape[2]
    states = tree.states.take(b * S + s) if states is None else states
    legal = states.legal_mask()
    if tree.pass_after and hasattr(states, "pass_action"):  # an early pass is not searched (a weak net's
        early = (states.move_count < tree.pass_after) & legal[:, :-1].any(-1)  # self-play learns to pass)
        legal[early, states.pass_action] = False
    if tree.settle and hasattr(states, "settling_moves"):
        legal = states.settling_moves(legal)
    priors, values = evaluate(states)
    priors = np.where(legal, priors, 0.0).astype(np.float32)
    total = priors.sum(-1, keepdims=True)
    priors = np.where(total > 0, priors / np.maximum(total, 1e-12), legal / np.maximum(legal.sum(-1, keepdims=True), 1))
    row = b * S + s
    tree.prior.reshape(-1, A)[row], tree.legal.reshape(-1, A)[row] = priors, legal
    tree.expanded.reshape(-1)[row] = True
    values = np.asarray(values, np.float32)
    tree.node_value.reshape(-1)[row] = values
    return values


def add_dirichlet_noise(tree: Tree, rng: np.random.Generator, epsilon=DIRICHLET_EPSILON, alpha=DIRICHLET_ALPHA,
                        games=None) -> None:
    """P(root, ·) ← (1 − ε) P + ε Dir(α) over the legal actions (self-play exploration, book 14.3)."""
    games = np.arange(tree.num_games) if games is None else np.asarray(games)
    for b in games:
        legal = np.flatnonzero(tree.legal[b, 0])
        if len(legal) > 0:
            tree.prior[b, 0, legal] = (1 - epsilon) * tree.prior[b, 0, legal] + epsilon * rng.dirichlet(
                np.full(len(legal), alpha))


def puct(c_base: float = C_BASE, c_init: float = C_INIT, fpu: float = 0.0):
    """The book's selection rule: Q + U with U = c(s) P √N(s) / (1 + N(s,a)); ``fpu`` is Q before a first visit
    (0 as the book; a uniform prior then never tries the moves of a node whose tried moves look good)."""

    def score(n, w, p, v=None):
        n = n.astype(np.float32)
        n_parent = n.sum(-1, keepdims=True)
        c = np.log((1 + n_parent + c_base) / c_base) + c_init
        u = (c * np.sqrt(np.maximum(n_parent, 1))) * p / (1 + n)
        return np.where(n > 0, w / np.maximum(n, 1), np.float32(fpu)) + u

    return score


def ucb1(c: float = np.sqrt(2.0)):
    """UCT's rule for plain MCTS (14.2): Q + c √(ln N(s) / N(s,a)); every move is tried once first."""

    def score(n, w, p, v=None):
        n_parent = np.maximum(n.sum(-1, keepdims=True), 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(n > 0, w / np.maximum(n, 1) + c * np.sqrt(np.log(n_parent) / np.maximum(n, 1)), np.inf)

    return score


def _descend(tree: Tree, games: np.ndarray, select, root_actions: np.ndarray | None = None):
    """One descent per game from the root by the selection rule (at the root ``root_actions`` instead, if given),
    with a virtual loss on its path. Returns the path (nodes, actions, lengths) and where it ended: the child index
    (−1 new, PENDING collision, or an expanded terminal node)."""
    G = len(games)
    node = np.zeros(G, np.int64)
    nodes, actions = [], []
    active = np.ones(G, bool)
    end = np.full(G, -1, np.int64)
    length = np.zeros(G, np.int64)
    S, A = tree.capacity, tree.visits.shape[2]
    visits, value_sum = tree.visits.reshape(-1, A), tree.value_sum.reshape(-1, A)  # rows: node b·S + s
    prior, legal, children = tree.prior.reshape(-1, A), tree.legal.reshape(-1, A), tree.children.reshape(-1, A)
    terminal, node_value = tree.terminal.reshape(-1), tree.node_value.reshape(-1)
    while active.any():
        b, s = games[active], node[active]
        row = b * S + s
        if root_actions is not None and not nodes:
            a = np.asarray(root_actions, np.int64)
        else:
            score = select(visits[row], value_sum[row], prior[row], node_value[row])
            a = np.where(legal[row], score, -np.inf).argmax(-1)
        step_nodes = np.full(G, -1, np.int64)
        step_actions = np.full(G, -1, np.int64)
        step_nodes[active], step_actions[active] = s, a
        nodes.append(step_nodes)
        actions.append(step_actions)
        visits[row, a] += 1  # virtual loss
        value_sum[row, a] -= 1.0
        child = children[row, a].astype(np.int64)
        length[active] += 1
        stop = (child < 0) | terminal[b * S + np.maximum(child, 0)]
        idx = np.flatnonzero(active)
        end[idx[stop]] = child[stop]
        node[idx[~stop]] = child[~stop]
        active[idx[stop]] = False
    return np.stack(nodes, 1), np.stack(actions, 1), length, end


def _backup(tree: Tree, games, nodes, actions, length, value, ok) -> None:
    """Adds each path's value (for the player at its leaf) to its edges, negated per level, and removes the
    virtual loss; paths with ``ok`` False (collisions) only remove the virtual loss."""
    D = nodes.shape[1]
    depth = np.arange(D)[None, :]
    on_path = depth < length[:, None]
    sign = np.where((length[:, None] - depth) % 2 == 1, -1.0, 1.0)  # the edge at depth d sees (−1)^(L−d) v
    delta = np.where(ok[:, None], 1.0 + sign * value[:, None], 1.0)  # +1 undoes the virtual loss
    dn = np.where(ok[:, None], 0, -1)
    S, A = tree.capacity, tree.visits.shape[2]
    edge = ((games[:, None] * S + nodes) * A + actions)[on_path]  # flat index of (b, s, a)
    np.add.at(tree.value_sum.reshape(-1), edge, delta[on_path].astype(np.float32))
    if (~ok).any():
        np.add.at(tree.visits.reshape(-1), edge, np.broadcast_to(dn, nodes.shape)[on_path])


def expand_roots(tree: Tree, games: np.ndarray, evaluate) -> None:
    """Evaluates the roots of ``games`` not expanded yet (their prior, legal actions and v̂)."""
    fresh = games[~tree.expanded[games, 0]]
    if len(fresh):
        _expand(tree, fresh, np.zeros(len(fresh), np.int64), evaluate)


def search(tree: Tree, evaluate, num_simulations, *, leaves_per_round: int = 8, select=None,
           dirichlet: tuple[float, float] | None = None, rng: np.random.Generator | None = None,
           noise_games=None, root_rule=None) -> Tree:
    """Runs ``num_simulations`` simulations (one count, or one per game) in each game whose root is not over (the
    tree keeps earlier ones: tree reuse); ``select(N, W, P, v̂)`` is the selection rule (default ``puct()``, the
    book's); ``dirichlet=(ε, α)`` adds root noise first, to the games of ``noise_games`` (a (B,) mask; default all).
    ``root_rule``, if given, picks the root action of each descent instead of ``select`` (Gumbel's Sequential
    Halving, modules/gumbel.py): ``root_rule(tree, games, simulation, pending)`` with each game's index of that
    simulation and the (G, A) root visits of this round not backed up yet (their virtual loss is in N and W), and
    ``root_rule.round_limit(games, done)``, the most descents the next round may take (a round must not run past a
    point where the root rule waits for values). Returns the tree (changed in place)."""
    rng = np.random.default_rng() if rng is None else rng
    select = puct() if select is None else select
    S = tree.capacity
    budget = np.broadcast_to(np.asarray(num_simulations, np.int64), (tree.num_games,))
    live = np.flatnonzero(~tree.terminal[:, 0] & (budget > 0))
    expand_roots(tree, live, evaluate)
    if dirichlet is not None and len(live):
        noisy = live if noise_games is None else live[np.asarray(noise_games, bool)[live]]
        add_dirichlet_noise(tree, rng, *dirichlet, games=noisy)
    done = np.zeros(tree.num_games, np.int64)
    while len(live):
        k = int(min(leaves_per_round, (budget[live] - done[live]).min()))
        if root_rule is not None:
            k = max(1, min(k, root_rule.round_limit(live, done[live])))
            pending = np.zeros((len(live), tree.visits.shape[2]), np.int64)
        if np.any(tree.num_nodes[live] + k > S):
            raise RuntimeError(f"MCTS tree full ({S} nodes): give new_tree a capacity of at least the number of "
                               "simulations + 1 (+ the nodes kept by tree reuse)")
        paths = []
        for j in range(k):  # claim each new leaf at once, so a later descent reaching it is a collision
            root_actions = None if root_rule is None else root_rule(tree, live, done[live] + j, pending)
            nodes, actions, length, end = path = _descend(tree, live, select, root_actions)
            if root_rule is not None:
                pending[np.arange(len(live)), actions[:, 0]] += 1
            rows = np.arange(len(live))
            new = end == -1
            tree.children[live[new], nodes[rows, length - 1][new], actions[rows, length - 1][new]] = PENDING
            paths.append(path)
        # expand the new leaves of all k descents of all games with one step and one evaluation call
        values = [np.zeros(len(live), np.float32) for _ in paths]
        oks = [np.zeros(len(live), bool) for _ in paths]
        picked = []  # (path j, rows, games, parents, actions, slots)
        rows = np.arange(len(live))
        for j, (nodes, actions, length, end) in enumerate(paths):
            owner = end == -1  # PENDING instead: a collision, which only gives back its virtual loss
            b = live[owner]
            slot = tree.num_nodes[b].astype(np.int64)
            tree.num_nodes[b] += 1
            picked.append((j, rows[owner], b, nodes[rows, length - 1][owner], actions[rows, length - 1][owner], slot))
            hit = end >= 0  # an expanded terminal node: its outcome again
            values[j][hit] = tree.terminal_value[live[hit], end[hit]]
            oks[j][hit] = True
        b, par, act, slot = (np.concatenate([p[k] for p in picked]) for k in (2, 3, 4, 5))
        if len(b):
            child_states = tree.states.take(b * S + par)
            reward = child_states.step(act, check=False)
            tree.states.put(b * S + slot, child_states)
            tree.children[b, par, act] = slot
            tree.terminal[b, slot] = child_states.done
            tree.terminal_value[b, slot] = -reward  # the mover's reward, seen by the player to move next
            v = -reward.astype(np.float32)
            go_on = ~child_states.done
            if go_on.any():
                v[go_on] = _expand(tree, b[go_on], slot[go_on], evaluate,
                                   child_states if go_on.all() else child_states.take(go_on))
            start = 0
            for j, r, *_ in picked:
                values[j][r], oks[j][r] = v[start:start + len(r)], True
                start += len(r)
        values_all = list(zip(values, oks))
        for (nodes, actions, length, end), (value, ok) in zip(paths, values_all):
            _backup(tree, live, nodes, actions, length, value, ok)
            done[live] += ok
        live = live[done[live] < budget[live]]
    return tree


def action_probabilities(tree: Tree, temperature=1.0) -> np.ndarray:
    """(B, A) π(a) ∝ N(root, a)^(1/τ); τ = 0 puts all mass on the most visited actions. ``temperature`` is one
    τ or one per game (see ``temperature_schedule``)."""
    n = tree.root_visits().astype(np.float64)
    tau = np.broadcast_to(np.asarray(temperature, np.float64), (tree.num_games,))[:, None]
    greedy = ((n == n.max(-1, keepdims=True)) & (n > 0)).astype(np.float64)
    with np.errstate(divide="ignore", over="ignore"):
        scaled = n / np.maximum(n.max(-1, keepdims=True), 1)  # N / max N keeps N^(1/τ) finite for small τ
        soft = np.where(n > 0, scaled ** (1.0 / np.where(tau > 0, tau, 1.0)), 0.0)
    pi = np.where(tau > 0, soft, greedy)
    total = pi.sum(-1, keepdims=True)
    return np.where(total > 0, pi / np.maximum(total, 1e-300), 0.0)


def temperature_schedule(move_number, opening_moves: int = 16, late: float = 0.0) -> np.ndarray:
    """τ per game: 1 for the first ``opening_moves`` moves (the book: 16), then ``late`` (0: the most visited)."""
    return np.where(np.asarray(move_number) < opening_moves, 1.0, late)


def select_actions(tree: Tree, temperature, rng: np.random.Generator) -> np.ndarray:
    """(B,) an action per game drawn from π (τ = 0: the most visited, ties broken at random)."""
    pi = action_probabilities(tree, temperature)
    u = rng.random((tree.num_games, 1))
    a = (pi.cumsum(-1) < u).sum(-1)
    return np.minimum(a, pi.shape[1] - 1)


def advance(tree: Tree, actions, next_states: BatchedBoard) -> Tree:
    """Tree reuse: the child of each root reached by ``actions[b]`` becomes game b's root, keeping its subtree;
    games whose child was never expanded start again from ``next_states`` (the games after the moves)."""
    B, S = tree.num_games, tree.capacity
    actions = np.asarray(actions)
    for b in range(B):
        child = int(tree.children[b, 0, actions[b]]) if 0 <= actions[b] < tree.children.shape[2] else -1
        if child < 0:
            reset_game(tree, b, next_states.take([b]))
            continue
        order, frontier = [child], np.array([child])
        while len(frontier):  # breadth first: every node of the subtree
            kids = tree.children[b, frontier]
            frontier = kids[kids >= 0]
            order.extend(frontier.tolist())
        order = np.asarray(order)
        remap = np.full(S, -1, np.int32)
        remap[order] = np.arange(len(order))
        n = len(order)
        for name in ("visits", "value_sum", "prior", "legal"):
            arr = getattr(tree, name)
            arr[b, :n] = arr[b, order]
            arr[b, n:] = 0
        kids = tree.children[b, order]
        tree.children[b, :n] = np.where(kids >= 0, remap[np.maximum(kids, 0)], -1)
        tree.children[b, n:] = -1
        for name in ("expanded", "terminal", "terminal_value", "node_value"):
            arr = getattr(tree, name)
            arr[b, :n] = arr[b, order]
            arr[b, n:] = 0
        tree.states.put(b * S + np.arange(n), tree.states.take(b * S + order))
        tree.num_nodes[b] = n
    return tree


def reset_game(tree: Tree, b: int, state: BatchedBoard) -> None:
    """Empties game ``b``'s tree and makes ``state`` (a batch of one) its root: the next move is searched afresh."""
    S = tree.capacity
    for name in ("visits", "value_sum", "prior", "legal", "expanded", "terminal_value", "node_value"):
        getattr(tree, name)[b] = 0
    tree.children[b] = -1
    tree.terminal[b] = False
    tree.terminal[b, 0] = bool(state.done[0])
    tree.states.put(np.array([b * S]), state)
    tree.num_nodes[b] = 1


# --- evaluation functions --------------------------------------------------------------------------------------
def uniform_evaluator(states: BatchedBoard):
    """A uniform prior over legal actions and value 0: the search alone (the GTP engine without a network)."""
    legal = states.legal_mask().astype(np.float32)
    return legal / np.maximum(legal.sum(-1, keepdims=True), 1), np.zeros(states.num_games, np.float32)


def rollout_evaluator(rng: np.random.Generator, num_rollouts: int = 1):
    """Plain MCTS (14.2): the value of a state is the mean outcome of random games played to the end from it."""

    def evaluate(states: BatchedBoard):
        values = np.zeros(states.num_games, np.float32)
        for _ in range(num_rollouts):
            values += random_playout(states, rng)
        return uniform_evaluator(states)[0], values / num_rollouts

    return evaluate


def random_playout(states: BatchedBoard, rng: np.random.Generator) -> np.ndarray:
    """Plays uniformly random legal moves in copies of ``states`` to the end; returns each game's outcome for the
    player to move in ``states`` (+1 win, −1 loss, 0 draw). Gomoku plays all of it in one shot
    (``Gomoku.random_outcome``); Go move by move."""
    if hasattr(states, "random_outcome"):
        return (states.random_outcome(rng) * states.to_play).astype(np.float32)
    game = states.take(np.arange(states.num_games))
    player = game.to_play.copy()
    while not game.done.all():
        # Go passes only when nothing else is legal: random Go games then end by the move limit
        game.step(game.random_actions(rng), where=~game.done, check=False)
    return (game.winner * player).astype(np.float32)
