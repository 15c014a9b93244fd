"""Gymnasium toy-text environments as FiniteMDPs, Blackjack episodes, and the env factory's errors."""

from collections import Counter

import gymnasium as gym
import numpy as np
import pytest
import torch

from envs import toy_text
from envs.book_mdps import BOOK_MDPS
from envs.factory import TOY_TEXT, make_finite_env, parse_env_kwargs
from envs.toy_text import GymEpisodes, mdp_from_gymnasium
from envs.errors import ConfigError

MODELS = [
    pytest.param("FrozenLake-v1", {}, id="FrozenLake"),
    pytest.param("FrozenLake-v1", {"map_name": "8x8", "is_slippery": False}, id="FrozenLake8x8-det"),
    pytest.param("CliffWalking-v1", {}, id="CliffWalking"),
    pytest.param("Taxi-v4", {}, id="Taxi"),
]
_CACHE = {}


def model(env_id, kwargs):
    key = (env_id, tuple(sorted(kwargs.items())))
    if key not in _CACHE:
        _CACHE[key] = mdp_from_gymnasium(env_id, **kwargs)
    return _CACHE[key]


def gym_tables(env_id, kwargs):
    """gymnasium's P aggregated: P[s,a,s'], E[r | s,a,s'], and the states some transition ends the episode in."""
    env = gym.make(env_id, **kwargs)
    core = env.unwrapped
    S, A = env.observation_space.n, env.action_space.n
    P, PR = np.zeros((S, A, S)), np.zeros((S, A, S))
    ends_in = set()
    for s in range(S):
        for a in range(A):
            for p, s2, r, term in core.P[s][a]:
                P[s, a, s2] += p
                PR[s, a, s2] += p * r
                if term and p > 0:
                    ends_in.add(s2)
    initial = np.asarray(core.initial_state_distrib, dtype=np.float64)
    env.close()
    R = np.divide(PR, P, out=np.zeros_like(P), where=P > 0)
    return P, R, ends_in, initial


@pytest.mark.parametrize("env_id,kwargs", MODELS)
def test_model_aggregates_gymnasium_P(env_id, kwargs):
    mdp = model(env_id, kwargs)
    P, R, ends_in, initial = gym_tables(env_id, kwargs)
    term = mdp.terminal.numpy()
    assert set(np.flatnonzero(term).tolist()) == ends_in
    live = ~term
    np.testing.assert_allclose(mdp.P.numpy()[live], P[live], rtol=0, atol=1e-12)
    np.testing.assert_allclose(mdp.reward.numpy()[live], R[live], rtol=0, atol=1e-12)
    np.testing.assert_allclose(mdp.R.numpy()[live], (P * R).sum(-1)[live], rtol=0, atol=1e-12)
    assert not mdp.P[mdp.terminal].any() and not mdp.legal[mdp.terminal].any() and mdp.legal[~mdp.terminal].all()
    assert np.array_equal(mdp.initial.numpy(), initial)
    assert mdp.state_names == [str(s) for s in range(len(term))]
    assert not mdp.reward_std.any()


@pytest.mark.parametrize(
    "env_id,kwargs,terminal",
    [
        ("FrozenLake-v1", {}, {5, 7, 11, 12, 15}),
        ("CliffWalking-v1", {}, {47}),
        # Taxi: a successful drop-off leaves the taxi and passenger at the destination (R, G, Y, B)
        ("Taxi-v4", {}, {((0 * 5 + 0) * 5 + 0) * 4 + 0, ((0 * 5 + 4) * 5 + 1) * 4 + 1,
                         ((4 * 5 + 0) * 5 + 2) * 4 + 2, ((4 * 5 + 3) * 5 + 3) * 4 + 3}),
    ],
)
def test_terminal_states(env_id, kwargs, terminal):
    assert set(model(env_id, kwargs).terminal.nonzero().flatten().tolist()) == terminal


def test_frozen_lake_8x8_terminal_states_are_the_holes_and_the_goal():
    mdp = model("FrozenLake-v1", {"map_name": "8x8", "is_slippery": False})
    desc = gym.make("FrozenLake-v1", map_name="8x8").unwrapped.desc.flatten()
    assert mdp.terminal.tolist() == [c in (b"H", b"G") for c in desc]
    assert bool(((mdp.P == 0) | (mdp.P == 1)).all())  # not slippery: deterministic
    assert mdp.action_names == ["left", "down", "right", "up"]


@pytest.mark.parametrize("env_id,kwargs", MODELS)
def test_gymnasium_transitions_are_in_the_model(env_id, kwargs):
    mdp = model(env_id, kwargs)
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(0)
    s, _ = env.reset(seed=0)
    seen, starts = 0, [s]
    for _ in range(3000):
        a = env.action_space.sample()
        s2, r, term, trunc, _ = env.step(a)
        assert mdp.P[s, a, s2] > 0, (s, a, s2)
        assert float(mdp.reward[s, a, s2]) == pytest.approx(r, abs=1e-12), (s, a, s2)
        assert bool(mdp.terminal[s2]) == term, (s, a, s2)
        seen += 1
        if term or trunc:
            s, _ = env.reset()
            starts.append(s)
        else:
            s = s2
    env.close()
    assert seen == 3000 and all(mdp.initial[x] > 0 for x in starts)


@pytest.mark.parametrize("action", [1, 2])
def test_slippery_frozen_lake_frequencies_from_the_start(action):
    mdp = model("FrozenLake-v1", {})
    env = gym.make("FrozenLake-v1")
    n = 12_000
    counts = Counter()
    env.reset(seed=1)
    for _ in range(n):
        s, _ = env.reset()
        counts[env.step(action)[0]] += 1
    env.close()
    p = mdp.P[s, action].numpy()
    freq = np.array([counts[i] for i in range(mdp.num_states)]) / n
    se = np.sqrt(p * (1 - p) / n)
    assert np.all(np.abs(freq - p) <= 5 * se + 1e-12), (freq, p)
    assert (p > 0).sum() == 3  # one third each: intended, and the two perpendicular moves


# --- Blackjack, model-free ----------------------------------------------------------------------
def stick_at_17(s):
    """Sticks (0) on a player sum of 17 or more, hits (1) below; s encodes (sum, dealer card, usable ace)."""
    return (s // 22 < 17).long()


def blackjack(n=64, seed=0, **kwargs):
    src = make_finite_env("Blackjack-v1", kwargs, need_model=False, n_envs=n, seed=seed)
    assert isinstance(src, GymEpisodes)
    return src


def test_blackjack_state_names_decode_to_observations():
    src = blackjack(n=1)
    space = src.envs[0].observation_space
    assert src.num_states == 32 * 11 * 2 and src.action_names == ["stick", "hit"]
    assert src.state_names[13 * 22 + 2 * 2 + 0] == "13,2,0"
    for i, name in enumerate(src.state_names):
        obs = tuple(int(v) for v in name.split(","))
        assert space.contains(obs) and src._flatten(obs) == i


def test_blackjack_episodes_record_gymnasium_observations(monkeypatch):
    """Every recorded state is the observation gymnasium returned before that step."""
    logs = []

    class Recorder(gym.Wrapper):
        def __init__(self, env):
            super().__init__(env)
            self.log = []
            logs.append(self.log)

        def reset(self, **kw):
            obs, info = self.env.reset(**kw)
            self.log.append([obs])
            return obs, info

        def step(self, a):
            out = self.env.step(a)
            self.log[-1].append(out[0])
            return out

    real_make = gym.make
    monkeypatch.setattr(toy_text.gym, "make", lambda *a, **k: Recorder(real_make(*a, **k)))
    src = blackjack(n=16, seed=3)
    logs[:] = logs[-16:]  # the factory's has_model probe made one more
    for _ in range(2):
        ep = src.episodes(stick_at_17, n=16, max_steps=30)
        for i, log in enumerate(logs):
            obs = log[-1]
            length = int(ep.mask[i].sum())
            assert length == len(obs) - 1  # reset obs + one per step; the last one is terminal
            assert [src.state_names[int(s)] for s in ep.states[i, :length]] == [
                ",".join(str(int(v)) for v in o) for o in obs[:-1]
            ]


def test_blackjack_episodes_are_short_padded_and_pay_win_draw_or_loss():
    src = blackjack(n=256, seed=0)
    ep = src.episodes(stick_at_17, n=256, max_steps=30)
    m = ep.mask
    assert bool(m[:, 0].all()) and bool((m[:, 1:] <= m[:, :-1]).all())
    assert bool((ep.rewards[~m] == 0).all())
    assert m.shape[1] <= 10  # sticking at 17 takes a handful of cards
    length = m.sum(1)
    last = ep.rewards[torch.arange(256), length - 1]
    assert set(last.tolist()) <= {-1.0, 0.0, 1.0} and {-1.0, 1.0} <= set(last.tolist())
    # only the final step pays
    before_last = m & (torch.arange(m.shape[1]) < (length - 1).unsqueeze(1))
    assert bool((ep.rewards[before_last] == 0).all())
    # the policy was followed, and hands start at a player sum of 4..21
    assert torch.equal(ep.actions[m], stick_at_17(ep.states[m]))
    assert bool(((ep.states[:, 0] // 22 >= 4) & (ep.states[:, 0] // 22 <= 21)).all())


def test_blackjack_same_seed_same_episodes():
    a, b, c = blackjack(n=32, seed=5), blackjack(n=32, seed=5), blackjack(n=32, seed=6)
    for _ in range(2):  # the first call seeds, later calls continue the same streams
        ea, eb, ec = (x.episodes(stick_at_17, n=32, max_steps=30) for x in (a, b, c))
        for f in ("states", "actions", "rewards", "mask"):
            assert torch.equal(getattr(ea, f), getattr(eb, f)), f
        assert ea.states.shape != ec.states.shape or not torch.equal(ea.states, ec.states)


# --- factory errors and env_kwargs ------------------------------------------------------------------
def test_blackjack_with_a_model_recipe_is_a_config_error():
    with pytest.raises(ConfigError) as e:
        make_finite_env("Blackjack-v1")
    assert e.value.option == "env" and "needs the environment's model" in str(e.value)
    assert str(e.value).startswith("--env 'Blackjack-v1'")


@pytest.mark.parametrize("name", ["NoSuchEnv-v0", "service_dog", "frozenlake"])
def test_unknown_env_lists_the_allowed_names(name):
    with pytest.raises(ConfigError) as e:
        make_finite_env(name)
    assert e.value.option == "env" and repr(name) in str(e.value)
    for allowed in [*BOOK_MDPS, *TOY_TEXT]:
        assert allowed in str(e.value)


@pytest.mark.parametrize(
    "name,kwargs",
    [
        pytest.param("FrozenLake-v1", {"foo": 1}, id="unknown-keyword"),
        pytest.param("service-dog", {"foo": 1}, id="book-mdp-takes-none"),
        pytest.param("FrozenLake-v1", {"map_name": "9x9"}, id="bad-value"),
    ],
)
def test_bad_env_kwargs_name_env_kwargs(name, kwargs):
    with pytest.raises(ConfigError) as e:
        make_finite_env(name, kwargs)
    assert e.value.option == "env_kwargs"
    assert str(e.value).startswith("--env-kwargs") and list(kwargs)[0] in str(e.value)


@pytest.mark.parametrize(
    "pair,value",
    [
        ("is_slippery=false", False),
        ("is_slippery=True", True),
        ("is_slippery=TRUE", True),
        ("n=3", 3),
        ("n=-2", -2),
        ("x=0.5", 0.5),
        ("x=1e3", 1000.0),
        ("map_name=8x8", "8x8"),
        ("map_name=4x4", "4x4"),
        ("render_mode=ansi", "ansi"),
        ("q='quoted'", "quoted"),
        ("x=None", None),
        ("a=b=c", "b=c"),
    ],
)
def test_parse_env_kwargs_values(pair, value):
    key = pair.partition("=")[0]
    got = parse_env_kwargs([pair])
    assert got == {key: value} and type(got[key]) is type(value)


def test_parse_env_kwargs_many_and_into_make_finite_env():
    kw = parse_env_kwargs(("map_name=8x8", "is_slippery=false"))
    assert kw == {"map_name": "8x8", "is_slippery": False}
    mdp = make_finite_env("FrozenLake-v1", kw)
    assert mdp.num_states == 64 and bool(((mdp.P == 0) | (mdp.P == 1)).all())
    assert parse_env_kwargs([]) == {}


@pytest.mark.parametrize("pair", ["novalue", "=1", ""])
def test_parse_env_kwargs_rejects_non_pairs(pair):
    with pytest.raises(ConfigError) as e:
        parse_env_kwargs([pair])
    assert e.value.option == "env_kwargs" and "key=value" in str(e.value)


@pytest.mark.parametrize("raw", ["{[]: 1}", "{1, []}", "nan", "1 +", "os.sep"])
def test_parse_env_kwargs_keeps_odd_literals_as_strings(raw):
    assert parse_env_kwargs([f"x={raw}"]) == {"x": raw}
