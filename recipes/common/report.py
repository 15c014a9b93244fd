"""Book-style output: value tables for the terminal and {state name: value} dicts for summary.json."""

from __future__ import annotations

import torch

from modules.tabular.policies import greedy, v_from_q


def format_table(headers: list[str], rows: list[list], digits: int = 2) -> str:
    """A plain text table; floats are shown with ``digits`` decimals."""
    def cell(x):
        return f"{x:.{digits}f}" if isinstance(x, float) else str(x)

    body = [[cell(x) for x in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in body)) if body else len(h) for i, h in enumerate(headers)]
    line = lambda r: "  ".join(c.rjust(w) for c, w in zip(r, widths))  # noqa: E731
    return "\n".join([line(headers), line(["-" * w for w in widths]), *map(line, body)])


def tabular_results(env, V: torch.Tensor | None = None, Q: torch.Tensor | None = None,
                    states: torch.Tensor | None = None) -> dict:
    """``values`` {s: V(s)}, ``q_values`` {s: {a: Q(s,a)}} (legal actions) and ``policy`` {s: greedy a}.

    ``states`` (bool [S]) limits the dicts to some states, e.g. those visited in a model-free env.
    """
    names, actions, legal = env.state_names, env.action_names, env.legal
    keep = torch.ones(len(names), dtype=torch.bool) if states is None else states
    if V is None and Q is not None:
        V = v_from_q(Q, legal)
    out = {}
    if V is not None:
        out["values"] = {names[s]: float(V[s]) for s in range(len(names)) if keep[s]}
    if Q is not None:
        out["q_values"] = {
            names[s]: {actions[a]: float(Q[s, a]) for a in range(len(actions)) if legal[s, a]}
            for s in range(len(names)) if keep[s] and legal[s].any()
        }
        pi = greedy(Q, legal)
        out["policy"] = {names[s]: actions[int(pi[s])] for s in range(len(names)) if keep[s] and pi[s] >= 0}
    return out


def values_table(env, per_row: dict[str, torch.Tensor], row_label: str, max_states: int = 12) -> str:
    """Rows of V over states, e.g. one row per budget or per γ (the book's table layout)."""
    states = [i for i, t in enumerate(env.terminal.tolist()) if not t][:max_states]
    headers = [row_label] + [env.state_names[i] for i in states]
    rows = [[label] + [float(V[i]) for i in states] for label, V in per_row.items()]
    return format_table(headers, rows)


def q_table(env, Q: torch.Tensor) -> str:
    """Q(s, a) of each legal action, one row per state (book table 3.x layout)."""
    rows = []
    for s, name in enumerate(env.state_names):
        acts = [f"{env.action_names[a]} {float(Q[s, a]):.2f}" for a in range(env.num_actions) if env.legal[s, a]]
        if acts:
            rows.append([name, ", ".join(acts)])
    return format_table(["state", "Q(s, a)"], rows)


def policy_line(env, Q: torch.Tensor) -> str:
    pi = greedy(Q, env.legal)
    return "π = {" + ", ".join(f"{env.state_names[s]}: {env.action_names[int(a)]}"
                              for s, a in enumerate(pi.tolist()) if a >= 0) + "}"
