"""Chapter 6 (linear Q-learning, linear MC control) and 7.3 (neural policy evaluation) through train(Config(...)).

Smoke runs use tiny budgets; the learning checks (some marked slow) use the recipes' own settings, with
tolerances set above what the measured seeds showed (the comments say how).
"""

import json
from pathlib import Path

import pytest
import torch

from recipes import linear_mc, linear_q, nn_policy_evaluation
from tests.conftest import run_main

V_STAR = {"room1": 6.2, "room2": 8.0, "room3": 10.0, "outside": 7.2}
V_RANDOM = {"room1": -2.662, "room2": -1.847, "room3": 3.169, "outside": -3.329}


def max_error(values: dict, want: dict) -> float:
    return max(abs(values[k] - v) for k, v in want.items())


def run_files(run_dir: str) -> set[str]:
    return {p.name for p in Path(run_dir).iterdir()}


# --- linear Q-learning ----------------------------------------------------------------------------
TINY_Q = dict(total_frames=640, eval_every=320, eval_episodes=2, checkpoint_every=320)


def test_linear_q_smoke(quiet):
    s = linear_q.train(linear_q.Config(**TINY_Q, **quiet))
    assert s["recipe"] == "linear_q" and s["frames"] >= 640 and len(s["eval_history"]) == 2
    assert s["updates"] == s["frames"] // 32  # one SGD step per batch of 32 transitions, from the first batch
    assert {"summary.json", "config.json", "checkpoint.pt", "learning_curve.png"} <= run_files(quiet["run_dir"])
    config = json.loads((Path(quiet["run_dir"]) / "config.json").read_text())
    assert config["replay"] is False and config["target_network"] is False and config["num_tilings"] == 8


def test_linear_q_sgd_step_is_the_books_update():
    """lr = α·B/2 on DQNLoss's mean δ²: one step adds α Σ_b δ_b to the active weights of each (s_b, a_b)."""
    cfg = linear_q.Config(lr=0.01, frames_per_batch=4, num_envs=4)
    optim = linear_q.make_optimizer(cfg, [torch.nn.Parameter(torch.zeros(1))])
    assert optim.param_groups[0]["lr"] == pytest.approx(0.01 * 4 / 2)
    assert isinstance(optim, torch.optim.SGD)
    assert linear_q.make_optimizer(linear_q.Config(replay=True, batch_size=64), [torch.nn.Parameter(torch.zeros(1))]
                                   ).param_groups[0]["lr"] == pytest.approx(0.01 * 64 / 2)


def test_linear_q_book_preset_smoke(quiet):
    s = linear_q.train(linear_q.Config(preset="book", total_frames=100, eval_every=50, eval_episodes=2, **quiet))
    config = json.loads((Path(quiet["run_dir"]) / "config.json").read_text())
    assert config["num_envs"] == 1 and config["frames_per_batch"] == 1 and config["lr"] == 0.0025
    assert config["epsilon_decay_frames"] == 100_000 and s["updates"] == 100  # an update after every step


def test_linear_q_on_a_bounded_env(quiet):
    s = linear_q.train(linear_q.Config(env="MountainCar-v0", **TINY_Q, **quiet))
    assert s["final_eval_return"] == -200.0  # far too short to reach the flag; the point is that it runs


# --- linear MC control ------------------------------------------------------------------------------
def test_linear_mc_cartpole_smoke(quiet):
    s = linear_mc.train(linear_mc.Config(total_frames=1280, eval_every=640, eval_episodes=2, **quiet))
    assert s["recipe"] == "linear_mc" and s["frames"] >= 1280 and len(s["eval_history"]) == 2
    assert s["updates"] > 0 and s["final_train_return"] > 0  # some episodes ended and were learned from
    assert {"summary.json", "checkpoint.pt", "learning_curve.png"} <= run_files(quiet["run_dir"])


def _episode(T: int, truncated: bool, terminated: bool):
    from tensordict import TensorDict
    last = torch.zeros(T, 1, dtype=torch.bool)
    last[-1] = True
    return TensorDict({"next": {"reward": torch.ones(T, 1), "observation": torch.zeros(T, 4),
                                "truncated": last & truncated, "terminated": last & terminated}}, [T])


def test_linear_mc_returns_of_an_episode_cut_by_the_time_limit_carry_the_tail():
    """G_t of a truncated episode ends with γ V(S_T); a terminated one, or the book's rule, ends at the cut."""
    V = lambda s: torch.tensor(8.0)  # noqa: E731
    cut = _episode(3, truncated=True, terminated=False)
    # G_2 = 1 + 0.5·8, G_1 = 1 + 0.5 G_2, G_0 = 1 + 0.5 G_1
    assert linear_mc.episode_returns(cut, 0.5, V).tolist() == [2.75, 3.5, 5.0]
    assert linear_mc.episode_returns(cut, 0.5).tolist() == [1.75, 1.5, 1.0]  # --no-bootstrap-truncated
    fell = _episode(3, truncated=False, terminated=True)
    assert linear_mc.episode_returns(fell, 0.5, V).tolist() == [1.75, 1.5, 1.0]  # the pole fell: nothing follows
    assert linear_mc.Config(preset="book").bootstrap_truncated is False


def test_linear_mc_resume_continues_exactly(tmp_path):
    """A run stopped at a checkpoint and resumed ends with the same weights as one run straight through (with a
    constant α: an annealed one decays toward the budget, which the resumed run extends)."""
    kw = dict(lr_anneal=False, eval_every=640, eval_episodes=2, checkpoint_every=640, logger="none", quiet=True)
    whole = linear_mc.train(linear_mc.Config(total_frames=1920, run_dir=str(tmp_path / "a"), **kw))
    linear_mc.train(linear_mc.Config(total_frames=640, run_dir=str(tmp_path / "b"), **kw))
    resumed = linear_mc.train(linear_mc.Config(total_frames=1920, resume=str(tmp_path / "b"), **kw))
    assert resumed["eval_history"] == whole["eval_history"] and resumed["updates"] == whole["updates"]
    w = [torch.load(tmp_path / d / "checkpoint.pt", weights_only=False)["state"]["q"]["w"] for d in "ab"]
    assert torch.equal(w[0], w[1])


def test_linear_mc_service_dog_smoke(quiet):
    s = linear_mc.train(linear_mc.Config(env="service-dog", num_episodes=(10, 50), num_runs=3, **quiet))
    assert set(s["per_budget"]) == {"10", "50"} and set(s["values"]) >= set(V_STAR)
    config = json.loads((Path(quiet["run_dir"]) / "config.json").read_text())
    assert config["gamma"] == 0.9 and config["lr"] == 0.01 and config["epsilon_decay_frames"] == 5000  # book dog


@pytest.mark.slow
def test_linear_mc_service_dog_reaches_v_star(quiet):
    # V at 10000 episodes (mean of 10 runs), book features one-hot(s) ⊕ one-hot(a): ε stays 0.05, so the values
    # are those of the ε-greedy policy, a little below V* (most of all outside), as the book's procedure re-run
    # ends too; the bar is above the largest gap seen on seeds 0-2.
    s = linear_mc.train(linear_mc.Config(env="service-dog", **quiet))
    assert max_error(s["values"], V_STAR) < 0.5
    assert s["policy"] == {"room1": "go_to_room2", "room2": "go_to_room3", "room3": "search", "outside": "go_inside"}
    assert s["per_budget"]["100"]["values"]["room1"] < 3.0  # after 100 episodes it is still far off


# --- neural policy evaluation -----------------------------------------------------------------------
def test_nn_policy_evaluation_smoke(quiet):
    s = nn_policy_evaluation.train(nn_policy_evaluation.Config(num_episodes=200, num_updates=50, **quiet))
    assert set(s["values"]) == set(V_RANDOM) and s["episodes"] == 200 and s["pairs"] > 1000
    assert (Path(quiet["run_dir"]) / "loss.png").is_file()


def test_nn_policy_evaluation_gymnasium_smoke(quiet):
    s = nn_policy_evaluation.train(nn_policy_evaluation.Config(env="CartPole-v1", num_episodes=50,
                                                               max_episode_steps=200, num_updates=200, **quiet))
    assert s["heldout_pairs"] > 0 and s["heldout_mse"] > 0 and s["heldout_var"] > 0
    assert s["heldout_r2"] == pytest.approx(1 - s["heldout_mse"] / s["heldout_var"])


@pytest.mark.slow
def test_nn_policy_evaluation_matches_exact_v_pi(quiet):
    # max_s |V(s; θ) − V_π(s)| with the defaults (10000 episodes, 3000 updates) is Monte Carlo noise of the
    # sample: the bar is about twice the largest seen on seeds 0-4.
    s = nn_policy_evaluation.train(nn_policy_evaluation.Config(**quiet))
    assert max_error(s["values"], V_RANDOM) < 0.3
    assert max_error(s["exact"], V_RANDOM) < 1e-3


# --- the command line ----------------------------------------------------------------------------
RECIPES = ["linear_q", "linear_mc", "nn_policy_evaluation"]



@pytest.mark.parametrize("recipe", RECIPES)
def test_help(recipe, monkeypatch, capsys):
    code, out, _ = run_main(recipe, ["--help"], monkeypatch, capsys)
    assert code == 0 and "--env" in out and "--gamma" in out and "γ" in out


BAD = [
    ("linear_q", ["--lr", "0"], "--lr"),
    ("linear_q", ["--max-grad-norm", "10"], "--max-grad-norm"),
    ("linear_q", ["--num-tiles", "0"], "--num-tiles"),
    ("linear_q", ["--env", "Acrobot-v1"], "--num-tiles"),  # 8 · 17⁶ tiles: too many for a dense index
    ("linear_q", ["--env", "Pendulum-v1"], "--env"),  # continuous actions
    ("linear_q", ["--env", "NoSuchEnv-v0"], "--env"),
    ("linear_mc", ["--gamma", "1.5"], "--gamma"),
    ("linear_mc", ["--epsilon-end", "-0.1"], "--epsilon-end"),
    ("linear_mc", ["--frames-per-batch", "60"], "--frames-per-batch"),  # not a multiple of 8 envs
    ("linear_mc", ["--env", "service-dog", "--num-episodes", "0"], "--num-episodes"),
    ("linear_mc", ["--env", "service-dog-mrp"], "--env"),  # an MRP has no actions
    ("linear_mc", ["--features", "state-action"], "--features"),  # only for finite MDPs
    ("nn_policy_evaluation", ["--holdout", "1"], "--holdout"),
    ("nn_policy_evaluation", ["--num-episodes", "0"], "--num-episodes"),
    ("nn_policy_evaluation", ["--env", "NoSuchEnv-v0"], "--env"),
]


@pytest.mark.parametrize("recipe, argv, option", BAD, ids=[f"{r}{' '.join(a)}" for r, a, _ in BAD])
def test_bad_input_is_one_line_exit_2(recipe, argv, option, monkeypatch, capsys, tmp_path):
    code, _, err = run_main(recipe, [*argv, "--run-dir", str(tmp_path / "r"), "--logger", "none"], monkeypatch, capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: ") and option in lines[0], err
    assert not (tmp_path / "r").exists()
