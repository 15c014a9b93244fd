"""FiniteMDP and FiniteMDPEnv: TorchRL specs, batched sampling, the book's MDPs, episodes, seeding."""

import logging

import pytest
import torch
from torchrl.envs import ActionMask, TransformedEnv
from torchrl.envs.utils import check_env_specs

from envs.book_mdps import BOOK_MDPS, casino, max_bias, service_dog, student, student_mrp
from envs.factory import make_finite_env

logging.getLogger("torchrl").setLevel(logging.WARNING)  # check_env_specs logs every success

ALL_ENVS = [*BOOK_MDPS, "FrozenLake-v1"]
_MDPS = {}


def mdp_of(name):
    """Builds each MDP once per session (FrozenLake goes through gymnasium)."""
    if name not in _MDPS:
        _MDPS[name] = make_finite_env(name)
    return _MDPS[name]


def gen(seed=0):
    return torch.Generator().manual_seed(seed)


def idx(mdp, *, state=None, action=None):
    return mdp.state_names.index(state) if state is not None else mdp.action_names.index(action)


def full(n, value):
    return torch.full((n,), value, dtype=torch.int64)


def legal_pairs(mdp, n, generator):
    """n random (s, a) pairs with s non-terminal and a legal in s."""
    live = (~mdp.terminal).nonzero().flatten()
    s = live[torch.randint(len(live), (n,), generator=generator)]
    a = torch.multinomial(mdp.random_policy()[s], 1, generator=generator).squeeze(-1)
    return s, a


def masked_env(name, batch_size, seed=0):
    return TransformedEnv(mdp_of(name).to_env(batch_size=batch_size, seed=seed), ActionMask())


BATCHES = [pytest.param((), id="unbatched"), pytest.param((8,), id="batch8")]

# --- TorchRL specs --------------------------------------------------------------------------------
def _spec_cases():
    for name in ALL_ENVS:
        for bs in BATCHES:
            yield pytest.param(name, bs.values[0], id=f"{name}-{bs.id}")


@pytest.mark.parametrize("name,batch_size", list(_spec_cases()))
def test_check_env_specs(name, batch_size):
    env = masked_env(name, batch_size)
    # Several seeds, so that rollouts which can reach a terminal state within 3 steps do reach one.
    for seed in range(40):
        try:
            check_env_specs(env, seed=seed)
        except RuntimeError as e:  # re-raised from here: formatting torchrl's deep traceback is slow
            raise RuntimeError(f"seed {seed}: {e}") from None


def test_rand_action_after_a_terminal_step():
    """A terminal state's action mask must not leave rand_action with an empty choice."""
    mdp = mdp_of("service-dog")
    env = masked_env("service-dog", ())
    td = env.reset()
    for a in ("go_to_room2", "go_to_room3", "search"):
        td["action"] = torch.tensor(idx(mdp, action=a))
        td = env.step(td)["next"]
    assert bool(td["done"]) and mdp.state_names[int(td["observation"])] == "found_item"
    assert bool(td["action_mask"].any())
    td = env.rand_action(td)
    assert env.action_spec.is_in(td["action"])
    with pytest.raises(ValueError, match="found_item"):  # the mask is permissive, stepping is not
        env.step(td)


@pytest.mark.parametrize("batch_size", [b.values[0] for b in BATCHES], ids=[b.id for b in BATCHES])
@pytest.mark.parametrize("name", ALL_ENVS)
def test_masked_random_rollout_respects_the_model(name, batch_size):
    """A long auto-resetting rollout with ActionMask: legal actions only, specs hold, transitions are in P."""
    mdp, env = mdp_of(name), masked_env(name, batch_size)
    env.set_seed(0)
    torch.manual_seed(0)
    rollout = env.rollout(60, break_when_any_done=False)
    assert env.full_observation_spec.is_in(rollout[..., -1].select(*env.full_observation_spec.keys()))
    r = rollout.reshape(-1)
    s, a, s_next = r["observation"], r["action"], r["next", "observation"]
    assert bool(mdp.legal[s, a].all())
    assert torch.equal(r["action_mask"], mdp.legal[s])
    assert bool((mdp.P[s, a, s_next] > 0).all())
    assert torch.equal(r["next", "done"].flatten(), mdp.terminal[s_next])
    assert r["next", "reward"].dtype == torch.float64 and r["next", "reward"].shape[-1] == 1
    if not mdp._noisy:
        assert torch.equal(r["next", "reward"].flatten(), mdp.reward[s, a, s_next])
    # after a done the next root observation is a fresh start
    if batch_size == ():
        after_done = r["next", "done"].flatten()[:-1]
        assert bool((mdp.initial[s[1:][after_done]] > 0).all())


def test_env_illegal_action_raises():
    mdp = mdp_of("service-dog")
    env = mdp.to_env()
    td = env.reset()
    td["action"] = torch.tensor(idx(mdp, action="search"))
    with pytest.raises(ValueError, match="'search'.*'room1'"):
        env.step(td)


def test_env_partial_reset_only_resets_the_done_copies():
    mdp = mdp_of("service-dog")
    env = mdp.to_env(batch_size=(3,))
    env.reset()
    act = torch.tensor([idx(mdp, action="go_to_room2")] * 3)
    td = env.step(env.reset().set("action", act))["next"]
    assert td["observation"].tolist() == [idx(mdp, state="room2")] * 3
    reset = torch.tensor([[True], [False], [False]])
    out = env.reset(td.clone().set("_reset", reset))  # TorchRL wants the current data alongside _reset
    assert env.state.tolist() == out["observation"].tolist()
    assert out["observation"].tolist() == [idx(mdp, state="room1")] + [idx(mdp, state="room2")] * 2


# --- batched vs unbatched stepping ------------------------------------------------------------------
def test_batched_step_equals_one_by_one_exactly_in_the_service_dog():
    mdp = mdp_of("service-dog")
    s, a = legal_pairs(mdp, 500, gen(1))
    s_next, r, term = mdp.step(s, a, gen(2))
    single = [mdp.step(s[i : i + 1], a[i : i + 1], gen(3 + i)) for i in range(len(s))]
    assert torch.equal(s_next, torch.cat([x[0] for x in single]))
    assert torch.equal(r, torch.cat([x[1] for x in single]))
    assert torch.equal(term, torch.cat([x[2] for x in single]))
    # and both agree with the deterministic table
    assert torch.equal(mdp.P[s, a].argmax(-1), s_next) and torch.equal(r, mdp.reward[s, a, s_next])


def test_batched_env_equals_unbatched_envs_exactly_in_the_service_dog():
    mdp = mdp_of("service-dog")
    n, steps = 4, 12
    batched = mdp.to_env(batch_size=(n,))
    singles = [mdp.to_env() for _ in range(n)]
    tb, ts = batched.reset(), [e.reset() for e in singles]
    g = gen(5)
    for _ in range(steps):
        s = tb["observation"]
        a = torch.multinomial(mdp.random_policy()[s], 1, generator=g).squeeze(-1)
        nb = batched.step(tb.set("action", a))["next"]
        ns = [e.step(t.set("action", a[i]))["next"] for i, (e, t) in enumerate(zip(singles, ts))]
        for key in ("observation", "reward", "done", "action_mask"):
            assert torch.equal(nb[key], torch.stack([x[key] for x in ns])), key
        # restart the finished copies in both
        done = nb["done"].flatten()
        tb = batched.reset(nb.set("_reset", nb["done"].clone())) if done.any() else nb
        ts = [e.reset() if bool(done[i]) else x for i, (e, x) in enumerate(zip(singles, ns))]


def _stochastic_sample(name, state, action, n, batched, seed):
    """n samples of (s', r) from one (s, a) pair, as one batch or one call per sample."""
    mdp = mdp_of(name)
    s, a = full(n, idx(mdp, state=state)), full(n, idx(mdp, action=action))
    g = gen(seed)
    if batched:
        s_next, r, _ = mdp.step(s, a, g)
        return s_next, r
    out = [mdp.step(s[:1], a[:1], g) for _ in range(n)]
    return torch.cat([o[0] for o in out]), torch.cat([o[1] for o in out])


@pytest.mark.parametrize(
    "name,state,action",
    [("student", "class3", "pub"), ("casino", "right", "play_c"), ("student-mrp", "class1", "next")],
)
def test_batched_step_equals_one_by_one_in_distribution(name, state, action):
    nb, ns = 100_000, 10_000
    mdp = mdp_of(name)
    sb, rb = _stochastic_sample(name, state, action, nb, True, 11)
    ss, rs = _stochastic_sample(name, state, action, ns, False, 12)
    fb = torch.bincount(sb, minlength=mdp.num_states).double() / nb
    fs = torch.bincount(ss, minlength=mdp.num_states).double() / ns
    p = mdp.P[idx(mdp, state=state), idx(mdp, action=action)]
    se = (p * (1 - p) * (1 / nb + 1 / ns)).sqrt()
    assert bool(((fb - fs).abs() <= 5 * se + 1e-12).all()), (fb, fs)
    sd = float(mdp.reward_std[idx(mdp, state=state), idx(mdp, action=action)])
    if sd > 0:
        assert abs(float(rb.mean() - rs.mean())) < 5 * sd * (1 / nb + 1 / ns) ** 0.5
        assert abs(float(rb.std() - rs.std())) < 5 * sd * (1 / (2 * nb) + 1 / (2 * ns)) ** 0.5


# --- statistics of the stochastic MDPs -----------------------------------------------------------
N = 200_000


def test_student_pub_frequencies():
    mdp = student()
    s_next, r, term = mdp.step(full(N, idx(mdp, state="class3")), full(N, idx(mdp, action="pub")), gen(21))
    freq = torch.bincount(s_next, minlength=mdp.num_states).double() / N
    want = torch.zeros(mdp.num_states, dtype=torch.float64)
    for st, p in (("class1", 0.2), ("class2", 0.4), ("class3", 0.4)):
        want[idx(mdp, state=st)] = p
    se = (want * (1 - want) / N).sqrt()
    assert bool(((freq - want).abs() <= 5 * se).all()), freq
    assert bool((r == 1.0).all()) and not bool(term.any())


@pytest.mark.parametrize(
    "factory,state,mean,std",
    [(casino, "right", -1.0, 5.0), (casino, "left", 0.0, 0.1), (max_bias, "b", -0.1, 1.0)],
)
def test_gaussian_rewards_have_the_book_mean_and_std(factory, state, mean, std):
    mdp = factory()
    plays = torch.tensor([idx(mdp, action=p) for p in mdp.action_names if p.startswith("play_")])
    a = plays[torch.arange(N) % len(plays)]  # every machine, equally often
    s_next, r, term = mdp.step(full(N, idx(mdp, state=state)), a, gen(31))
    assert bool(term.all()) and bool((s_next == idx(mdp, state="end")).all())
    assert abs(float(r.mean()) - mean) < 5 * std / N**0.5
    assert abs(float(r.std()) - std) < 5 * std / (2 * N) ** 0.5
    # Gaussian, not just the right two moments: P(|z| < 1) = 0.6827
    inside = float(((r - mean).abs() < std).double().mean())
    assert abs(inside - 0.682689) < 5 * (0.682689 * 0.317311 / N) ** 0.5
    # each machine on its own has the same mean
    n_each = N // len(plays)
    for p in plays:
        assert abs(float(r[a == p].mean()) - mean) < 5 * std / n_each**0.5


@pytest.mark.parametrize("name", ["casino", "max-bias", "service-dog", "student"])
def test_moves_without_noise_pay_exactly_the_table(name):
    mdp = mdp_of(name)
    noiseless = mdp.legal & (mdp.reward_std == 0)
    s, a = noiseless.nonzero().unbind(-1)
    s_next, r, _ = mdp.step(s.repeat(50), a.repeat(50), gen(41))
    assert torch.equal(r, mdp.reward[s.repeat(50), a.repeat(50), s_next])


# --- illegal actions -------------------------------------------------------------------------------
@pytest.mark.parametrize("action", ["go_to_room1", "go_to_room3", "go_outside", "go_inside", "search"])
def test_illegal_action_in_room1_raises_naming_action_and_state(action):
    mdp = service_dog()
    with pytest.raises(ValueError, match=rf"'{action}'.*'room1'"):
        mdp.step(full(1, idx(mdp, state="room1")), full(1, idx(mdp, action=action)))


def test_illegal_action_in_a_batch_names_the_offending_pair():
    mdp = service_dog()
    s = torch.tensor([idx(mdp, state=x) for x in ("room2", "room3", "outside")])
    a = torch.tensor([idx(mdp, action=x) for x in ("go_to_room1", "search", "search")])
    with pytest.raises(ValueError, match=r"'search'.*'outside'"):
        mdp.step(s, a, gen())


def test_no_action_is_legal_in_a_terminal_state():
    mdp = service_dog()
    with pytest.raises(ValueError, match="found_item"):
        mdp.step(full(1, idx(mdp, state="found_item")), full(1, idx(mdp, action="search")))


# --- the book's MDPs ---------------------------------------------------------------------------------
SERVICE_DOG = {  # (state, action): (reward, next state), book chapter 3
    ("room1", "go_to_room2"): (-1, "room2"),
    ("room2", "go_to_room1"): (-2, "room1"),
    ("room2", "go_to_room3"): (-1, "room3"),
    ("room2", "go_outside"): (0, "outside"),
    ("room3", "go_to_room2"): (-2, "room2"),
    ("room3", "search"): (10, "found_item"),
    ("outside", "go_outside"): (-2, "outside"),
    ("outside", "go_inside"): (0, "room2"),
}
STUDENT = {
    ("facebook", "facebook"): (-1, "facebook"),
    ("facebook", "quit"): (0, "class1"),
    ("class1", "facebook"): (-1, "facebook"),
    ("class1", "study"): (-2, "class2"),
    ("class2", "study"): (-2, "class3"),
    ("class2", "sleep"): (0, "sleep"),
    ("class3", "study"): (10, "sleep"),
}
NAMES = {
    "service-dog": (
        ["room1", "room2", "room3", "outside", "found_item"],
        ["go_to_room1", "go_to_room2", "go_to_room3", "go_outside", "go_inside", "search"],
        "room1",
        ["found_item"],
    ),
    "student": (["facebook", "class1", "class2", "class3", "sleep"], ["facebook", "quit", "study", "sleep", "pub"],
                "class1", ["sleep"]),
    "casino": (["center_hall", "left", "right", "end"], ["go_left", "go_right", *[f"play_{c}" for c in "abcdefghijk"]],
               "center_hall", ["end"]),
    "max-bias": (["a", "b", "end"], ["go_left", "go_right", *[f"play_{c}" for c in "abcdefghijk"]], "a", ["end"]),
    "student-mrp": (["class1", "class2", "class3", "pub", "passed", "facebook", "sleep"], ["next"], "class1",
                    ["sleep"]),
    "service-dog-mrp": (["room1", "room2", "room3", "outside", "found_item", "end"], ["next"], "room1", ["end"]),
}


@pytest.mark.parametrize("name", list(NAMES))
def test_book_names_start_and_terminal(name):
    mdp = BOOK_MDPS[name]()
    states, actions, start, terminal = NAMES[name]
    assert mdp.state_names == states and mdp.action_names == actions
    assert mdp.initial.tolist() == [1.0 if s == start else 0.0 for s in states]
    assert [s for s, t in zip(states, mdp.terminal.tolist()) if t] == terminal
    assert not bool(mdp.legal[mdp.terminal].any()) and not bool(mdp.P[mdp.terminal].any())
    assert mdp.is_mrp == (actions == ["next"])


@pytest.mark.parametrize("name,table", [("service-dog", SERVICE_DOG), ("student", STUDENT)])
def test_deterministic_book_tables(name, table):
    mdp = BOOK_MDPS[name]()
    want_legal = torch.zeros_like(mdp.legal)
    for (s, a), (r, s_next) in table.items():
        i, j, k = idx(mdp, state=s), idx(mdp, action=a), idx(mdp, state=s_next)
        want_legal[i, j] = True
        assert float(mdp.P[i, j, k]) == 1.0, (s, a)
        assert float(mdp.reward[i, j, k]) == r and float(mdp.R[i, j]) == r, (s, a)
    if name == "student":  # the one stochastic action
        want_legal[idx(mdp, state="class3"), idx(mdp, action="pub")] = True
    assert torch.equal(mdp.legal, want_legal)
    assert not bool(mdp.reward_std.any())


def test_service_dog_room2_legal_actions():
    mdp = service_dog()
    legal = [a for a, ok in zip(mdp.action_names, mdp.legal[idx(mdp, state="room2")].tolist()) if ok]
    assert legal == ["go_to_room1", "go_to_room3", "go_outside"]


def _value_iteration(mdp, gamma, sweeps=500):
    V = torch.zeros(mdp.num_states, dtype=torch.float64)
    for _ in range(sweeps):
        q = mdp.R + gamma * mdp.P @ V
        V = torch.where(mdp.legal, q, -torch.inf).max(-1).values.where(~mdp.terminal, 0.0)
    return dict(zip(mdp.state_names, V.tolist()))


@pytest.mark.parametrize(
    "factory,gamma,want",
    [
        (service_dog, 0.9, {"room1": 6.2, "room2": 8.0, "room3": 10.0, "outside": 7.2, "found_item": 0.0}),
        (student, 1.0, {"facebook": 6.0, "class1": 6.0, "class2": 8.0, "class3": 10.0, "sleep": 0.0}),
    ],
)
def test_book_optimal_values(factory, gamma, want):
    assert _value_iteration(factory(), gamma) == pytest.approx(want, abs=1e-9)


def test_student_mrp_values_are_the_lectures():
    mdp = student_mrp()
    live = ~mdp.terminal
    V = torch.linalg.solve(torch.eye(int(live.sum()), dtype=torch.float64) - mdp.P[live][:, 0][:, live], mdp.R[live, 0])
    got = dict(zip([s for s, ok in zip(mdp.state_names, live.tolist()) if ok], V.tolist()))
    # David Silver's lecture 2 (gamma = 1), to the figure's rounding; class1 is -12.54 exactly
    want = {"class1": -13, "class2": 1.5, "class3": 4.3, "pub": 0.8, "passed": 10, "facebook": -23}
    assert got == pytest.approx(want, abs=0.5)
    assert got["class1"] == pytest.approx(-12.5432, abs=1e-4)
    assert got["class2"] == pytest.approx(1.5, abs=0.05) and got["class3"] == pytest.approx(4.3, abs=0.05)
    assert got["pub"] == pytest.approx(0.8, abs=0.05)


# --- episodes ----------------------------------------------------------------------------------------
def policy_act(mdp, table, generator=None):
    """act(s) for a deterministic {state: action} table; uniform random over legal actions elsewhere."""
    pi = mdp.random_policy().clone()
    for s, a in table.items():
        pi[idx(mdp, state=s)] = 0.0
        pi[idx(mdp, state=s), idx(mdp, action=a)] = 1.0
    return lambda s: torch.multinomial(pi[s], 1, generator=generator).squeeze(-1)


def check_padding(ep):
    m = ep.mask
    assert m.dtype == torch.bool and bool(m[:, 0].all())
    assert bool((m[:, 1:] <= m[:, :-1]).all()), "mask must be a prefix per row"
    assert bool((ep.rewards[~m] == 0).all()), "rewards must be 0 on padding"
    assert ep.states.dtype == ep.actions.dtype == torch.int64 and ep.rewards.dtype == torch.float64
    assert ep.states.shape == ep.actions.shape == ep.rewards.shape == m.shape


@pytest.mark.parametrize("name", ALL_ENVS)
def test_random_episodes_are_padded_and_follow_the_model(name):
    mdp, g = mdp_of(name), gen(51)
    ep = mdp.episodes(policy_act(mdp, {}, g), n=256, max_steps=40, generator=g)
    check_padding(ep)
    m, s, a = ep.mask, ep.states, ep.actions
    assert bool((mdp.initial[s[:, 0]] > 0).all())
    assert not bool(mdp.terminal[s[m]].any()) and bool(mdp.legal[s[m], a[m]].all())
    # consecutive real steps are transitions of the model
    both = m[:, 1:]
    assert bool((mdp.P[s[:, :-1][both], a[:, :-1][both], s[:, 1:][both]] > 0).all())
    if not mdp._noisy:
        assert torch.equal(ep.rewards[:, :-1][both], mdp.reward[s[:, :-1][both], a[:, :-1][both], s[:, 1:][both]])
    # an episode shorter than the padding ended in a terminal state: its last step can reach one
    length = m.sum(1)
    short = length < m.shape[1]
    last_s, last_a = s[short, length[short] - 1], a[short, length[short] - 1]
    assert bool((mdp.P[last_s, last_a][:, mdp.terminal].sum(-1) > 0).all())


OPTIMAL_DOG = {"room1": "go_to_room2", "room2": "go_to_room3", "room3": "search"}


def test_service_dog_optimal_episode():
    mdp = service_dog()
    ep = mdp.episodes(policy_act(mdp, OPTIMAL_DOG), n=5, max_steps=50, generator=gen())
    check_padding(ep)
    assert ep.mask.shape == (5, 3) and bool(ep.mask.all())
    assert ep.states.tolist() == [[idx(mdp, state=s) for s in ("room1", "room2", "room3")]] * 5
    assert ep.actions.tolist() == [[idx(mdp, action=OPTIMAL_DOG[s]) for s in ("room1", "room2", "room3")]] * 5
    assert ep.rewards.tolist() == [[-1.0, -1.0, 10.0]] * 5


def test_episodes_of_different_lengths_are_padded_with_zero_reward():
    """Row 0 goes straight for the item (3 steps); row 1 detours outside first (5 steps)."""
    mdp = service_dog()
    t = {"n": 0}
    detour = ["go_to_room2", "go_outside", "go_inside", "go_to_room3", "search"]
    straight = ["go_to_room2", "go_to_room3", "search"]

    def act(s):
        i = t["n"]
        t["n"] += 1
        plan = [straight[min(i, 2)], detour[min(i, 4)]]
        return torch.tensor([idx(mdp, action=x) for x in plan])

    ep = mdp.episodes(act, n=2, max_steps=50, generator=gen())
    check_padding(ep)
    assert ep.mask.tolist() == [[True] * 3 + [False] * 2, [True] * 5]
    assert ep.rewards.tolist() == [[-1.0, -1.0, 10.0, 0.0, 0.0], [-1.0, 0.0, 0.0, -1.0, 10.0]]


def test_max_steps_truncates():
    mdp = service_dog()
    loop = {"room1": "go_to_room2", "room2": "go_outside", "outside": "go_outside"}  # never finds the item
    ep = mdp.episodes(policy_act(mdp, loop), n=3, max_steps=7, generator=gen())
    check_padding(ep)
    assert ep.mask.shape == (3, 7) and bool(ep.mask.all())
    assert ep.rewards.tolist() == [[-1.0, 0.0, -2.0, -2.0, -2.0, -2.0, -2.0]] * 3
    rand = mdp.episodes(policy_act(mdp, {}, gen(1)), n=100, max_steps=4, generator=gen(2))
    assert rand.mask.shape[1] <= 4


@pytest.mark.parametrize("name", ["student", "casino", "max-bias"])
def test_mean_random_return_matches_policy_evaluation(name):
    mdp, g, n = mdp_of(name), gen(61), 20_000
    ep = mdp.episodes(policy_act(mdp, {}, g), n=n, max_steps=300, generator=g)
    assert ep.mask.shape[1] < 300, "no episode should need truncation here"
    G = ep.rewards.sum(1)
    pi, live = mdp.random_policy(), ~mdp.terminal
    M = (pi.unsqueeze(-1) * mdp.P).sum(1)[live][:, live]
    V = torch.linalg.solve(torch.eye(int(live.sum()), dtype=torch.float64) - M, (pi * mdp.R).sum(1)[live])
    v0 = float(mdp.initial[live] @ V)
    assert abs(float(G.mean()) - v0) < 5 * float(G.std()) / n**0.5


# --- seeding -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["casino", "student", "FrozenLake-v1", "max-bias"])
def test_same_seed_same_samples_bit_for_bit(name):
    mdp = mdp_of(name)

    def draw(seed):
        g = gen(seed)
        s, a = legal_pairs(mdp, 1000, g)
        step = mdp.step(s, a, g)
        ep = mdp.episodes(policy_act(mdp, {}, g), n=64, max_steps=30, generator=g)
        return [*step, ep.states, ep.actions, ep.rewards, ep.mask]

    state = torch.get_rng_state()
    a, b, c = draw(7), draw(7), draw(8)
    assert torch.equal(torch.get_rng_state(), state), "sampling with a generator must not touch the global RNG"
    assert all(torch.equal(x, y) for x, y in zip(a, b))
    assert not all(x.shape == y.shape and torch.equal(x, y) for x, y in zip(a, c))


@pytest.mark.parametrize("batch_size", [(), (8,)])
def test_env_same_seed_same_rollout(batch_size):
    mdp = mdp_of("casino")

    def roll(seed):
        env = mdp.to_env(batch_size=batch_size, seed=seed)
        td, out = env.reset(), []
        for a in ("go_right", "play_a"):
            td = env.step(td.set("action", torch.full(batch_size, idx(mdp, action=a))))["next"]
            out.append(td["reward"].clone())
        return torch.stack(out)

    assert torch.equal(roll(3), roll(3))
    assert not torch.equal(roll(3), roll(4))
    env = mdp.to_env(batch_size=batch_size, seed=99)
    env.set_seed(3)  # set_seed reseeds like the constructor
    td = env.reset()
    td = env.step(td.set("action", torch.full(batch_size, idx(mdp, action="go_right"))))["next"]
    td = env.step(td.set("action", torch.full(batch_size, idx(mdp, action="play_a"))))["next"]
    assert torch.equal(td["reward"], roll(3)[1])
