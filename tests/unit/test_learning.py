"""recipes/common/learning.py: evaluation, the NaN guard, presets, and resume refusing checkpoints it cannot use."""

import dataclasses
import json
import random
import shutil

import numpy as np
import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import EGreedyModule, QValueActor

from envs.gym_envs import make_gym_env
from modules.networks import mlp_q_net
from recipes import double_dqn, dqn
from envs.errors import ConfigError, TrainingError
from recipes.common.collector_source import evaluate
from recipes.common.learning import NonFiniteLoss, Trainer
from tests.conftest import run_main

TINY = dict(total_frames=256, learning_starts=128, frames_per_batch=64, num_envs=4, eval_every=256, eval_episodes=1,
            checkpoint_every=128, hidden=(16,))



def one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


# --- evaluate ------------------------------------------------------------------------------------------
def eps_greedy_policy(eps: float, env):
    """A random MLP Q-network acting ε-greedily whatever the exploration type (EGreedyModule only acts under
    ExplorationType.RANDOM, and evaluate() runs under DETERMINISTIC). ``env``'s batched action spec must match the
    evaluation batch: EGreedyModule raises on [num_envs, 2] vs [eval_episodes, 2]."""
    torch.manual_seed(0)
    actor = QValueActor(mlp_q_net(4, 2, (16,)), in_keys=["observation"], spec=env.action_spec)
    explore = EGreedyModule(env.action_spec, eps_init=eps, eps_end=eps)

    def policy(td):
        with set_exploration_type(ExplorationType.RANDOM):
            return explore(actor(td))

    return policy


def rng_states():
    return torch.get_rng_state(), np.random.get_state()[1].copy(), random.getstate()


def test_evaluate_is_deterministic_given_a_seed_and_leaves_global_rngs_alone():
    env = make_gym_env("CartPole-v1", num_envs=3, seed=1, train=False)
    policy = eps_greedy_policy(0.3, env)  # draws random numbers at every step
    torch.manual_seed(123)
    before = rng_states()
    first = evaluate(policy, env, 3, seed=11)
    after = rng_states()
    assert torch.equal(before[0], after[0]) and np.array_equal(before[1], after[1]) and before[2] == after[2]
    assert len(first) == 3 and all(r == r and r > 0 for r in first)  # one finished episode per env
    torch.rand(1000)  # the global stream moved on: the evaluation does not care
    np.random.rand(10)
    assert evaluate(policy, env, 3, seed=11) == first
    assert evaluate(policy, make_gym_env("CartPole-v1", num_envs=3, seed=99, train=False), 3, seed=11) == first
    assert evaluate(policy, env, 3, seed=12) != first  # the seed picks the episodes (and ε's draws)


def test_evaluate_starts_from_fresh_episodes_whatever_came_before():
    """Every evaluation must see the same observations for the same seed, from the first step on: a reset after a
    step in which some (not all) envs finished must not hand back the last step's observations, while gymnasium
    reset every env (TorchRL 0.14.1's VecGymEnvTransform did; the policy's first observation was then stale and a
    training batch got (s_old, a, r, s'_new) transitions)."""
    torch.manual_seed(0)
    env = make_gym_env("CartPole-v1", num_envs=3, seed=1, train=False)
    actor = QValueActor(mlp_q_net(4, 2, (16,)), in_keys=["observation"], spec=env.action_spec)
    seen = []

    def policy(td):
        seen.append(td["observation"].clone())
        return actor(td)

    evaluate(policy, env, 3, seed=11)  # a fresh env: its first reset is a real one
    first, seen[:] = list(seen), []
    evaluate(policy, env, 3, seed=11)  # ends with a step where only the last env still running finished
    assert len(seen) == len(first)
    assert torch.equal(seen[0], first[0]), "stale first observation after the previous evaluation"
    assert all(torch.equal(a, b) for a, b in zip(seen, first))


def test_training_envs_start_fresh_episodes_and_keep_them_through_checkpoints(tmp_path, monkeypatch):
    """The first batch starts new episodes (each env's first observation is a reset observation, not a stale one,
    see the test above); a checkpoint does not cut them: across checkpoints every env's trajectory goes on, its
    step counter and running return carried over (checkpoints used to restart every episode)."""
    from recipes.common import learning

    batches_seen = []
    batches = learning.Trainer.batches

    def spy(self, source):
        for data in batches(self, source):
            batches_seen.append(data.select("observation", ("collector", "traj_ids"), ("next", "done")).clone())
            yield data

    monkeypatch.setattr(learning.Trainer, "batches", spy)
    cfg = dqn.Config(**dict(TINY, total_frames=1024, checkpoint_every=128, frames_per_batch=128, num_envs=4),
                     run_dir=str(tmp_path / "r"), logger="none", quiet=True)
    dqn.train(cfg)
    assert len(batches_seen) == 8
    assert batches_seen[0]["observation"][:, 0].abs().max() <= 0.05  # CartPole resets uniformly in [−0.05, 0.05]
    for before, after in zip(batches_seen, batches_seen[1:]):  # a checkpoint after every batch
        ended = before["next", "done"][:, -1, 0]
        same = after["collector", "traj_ids"][:, 0] == before["collector", "traj_ids"][:, -1]
        assert torch.equal(same, ~ended), "an episode was cut at a checkpoint"


def test_evaluate_of_a_greedy_actor_is_deterministic():
    torch.manual_seed(0)
    env = make_gym_env("CartPole-v1", num_envs=2, seed=0, train=False)
    actor = QValueActor(mlp_q_net(4, 2, (16,)), in_keys=["observation"], spec=env.action_spec)
    assert evaluate(actor, env, 2, seed=5) == evaluate(actor, env, 2, seed=5)


def test_dqn_eval_epsilon_changes_how_the_evaluation_acts(tmp_path):
    """--eval-epsilon ε: the evaluation policy takes a random action with probability ε (the book evaluates with
    ε 0.01/0.05; the book presets set it). ε = 1 must act at random, unlike the greedy untrained network."""
    common = dict(TINY, total_frames=64, learning_starts=10_000, eval_every=64, eval_episodes=6, logger="none",
                  quiet=True)  # no update: both evaluate the same initial network
    greedy = dqn.train(dqn.Config(eval_epsilon=0.0, run_dir=str(tmp_path / "g"), **common))
    uniform = dqn.train(dqn.Config(eval_epsilon=1.0, run_dir=str(tmp_path / "u"), **common))
    assert greedy["eval_history"] != uniform["eval_history"], (
        "eval_epsilon had no effect: evaluate() runs under ExplorationType.DETERMINISTIC, where EGreedyModule "
        "returns the greedy action unchanged")


def test_dqn_eval_epsilon_works_with_other_eval_episodes_than_num_envs(tmp_path):
    """The ε-greedy evaluation policy acts on [eval_episodes] envs, not [num_envs]: its EGreedyModule must get the
    eval env's action spec (EGreedyModule raises "Action spec shape does not match" otherwise, once it acts)."""
    summary = dqn.train(dqn.Config(**dict(TINY, total_frames=64, eval_every=64, num_envs=4, eval_episodes=3),
                                   eval_epsilon=0.5, run_dir=str(tmp_path / "r"), logger="none", quiet=True))
    assert summary["frames"] == 64 and len(summary["eval_history"]) == 1


# --- the NaN guard -----------------------------------------------------------------------------------------
def test_check_finite_raises_non_finite_loss_naming_the_frame(quiet):
    cfg = dqn.Config(**quiet)
    with Trainer("dqn", cfg, evaluate=None) as tr:
        tr.frames, tr.updates = 1234, 56
        tr.check_finite(torch.tensor(3.0))  # finite: nothing happens
        for bad in (float("nan"), float("inf"), -float("inf")):
            with pytest.raises(NonFiniteLoss) as e:
                tr.check_finite(torch.tensor(bad))
            assert "frame 1234" in str(e.value) and "update 56" in str(e.value)
            assert "checkpoint.pt" in str(e.value)
    assert issubclass(NonFiniteLoss, TrainingError)


def test_check_finite_accepts_a_tensor_of_several_values(quiet):
    """check_finite tests ``isfinite(x).all()``, so a per-sample tensor (e.g. td_error) is allowed; its message
    must not call ``.item()`` on it (RuntimeError: a Tensor with 2 elements cannot be converted to Scalar)."""
    with Trainer("dqn", dqn.Config(**quiet), evaluate=None) as tr:
        tr.check_finite(torch.tensor([1.0, 2.0]), name="td_error")
        with pytest.raises(NonFiniteLoss, match="td_error"):
            tr.check_finite(torch.tensor([1.0, float("nan")]), name="td_error")


def nan_after(k: int):
    """A make_loss whose loss turns NaN from the (k+1)-th call on."""
    calls = [0]

    def make_loss(cfg, actor):
        loss_module = dqn.make_loss(cfg, actor)
        forward = loss_module.forward

        def poisoned(td):
            out = forward(td)
            calls[0] += 1
            if calls[0] > k:
                out.set("loss", out.get("loss") * float("nan"))
            return out

        loss_module.forward = poisoned
        return loss_module

    return make_loss


def load_ckpt(run_dir):
    return torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=False)


def all_finite(state) -> bool:
    return all(torch.isfinite(v).all() for v in state.values() if isinstance(v, torch.Tensor) and v.is_floating_point())


def test_nan_loss_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path):
    # 16 updates per batch from frame 192 on (buffer ≥ 256): update 41 is in the batch collected after frame 320
    cfg = dqn.Config(total_frames=2048, learning_starts=256, frames_per_batch=64, num_envs=4, update_every=4,
                     checkpoint_every=256, eval_every=4096, eval_episodes=1, hidden=(16,),
                     run_dir=str(tmp_path / "r"), logger="none", quiet=True)
    with pytest.raises(NonFiniteLoss) as e:
        dqn.train(cfg, make_loss=nan_after(40))
    assert "loss is nan at frame 320 (update 40)" in str(e.value)
    blob = load_ckpt(tmp_path / "r")  # the checkpoint written at frame 256 survives, intact
    assert blob["state"]["trainer"]["frames"] == 256 and blob["state"]["trainer"]["updates"] == 16
    assert all_finite(blob["state"]["loss"])
    assert not (tmp_path / "r" / "summary.json").exists()


def test_huge_learning_rate_stops_the_run_before_its_first_checkpoint_after_learning(tmp_path):
    cfg = dqn.Config(lr=1e30, max_grad_norm=None, total_frames=2048, learning_starts=256, frames_per_batch=64,
                     num_envs=4, checkpoint_every=64, eval_every=4096, eval_episodes=1, hidden=(16,),
                     run_dir=str(tmp_path / "r"), logger="none", quiet=True)
    with pytest.raises(NonFiniteLoss, match="at frame 192"):
        dqn.train(cfg)
    state = load_ckpt(tmp_path / "r")["state"]
    assert state["trainer"]["frames"] == 192 and state["trainer"]["updates"] == 0
    assert all_finite(state["loss"])  # the blown-up weights never reached the checkpoint


def test_cli_reports_a_nan_loss_in_one_line_with_exit_1(tmp_path, monkeypatch, capsys):
    argv = ["--lr", "1e30", "--max-grad-norm", "None", "--total-frames", "512", "--learning-starts", "128",
            "--frames-per-batch", "64", "--num-envs", "4", "--eval-episodes", "1", "--hidden", "16",
            "--run-dir", str(tmp_path / "r"), "--logger", "none", "--quiet"]
    code, out, err = run_main("dqn", argv, monkeypatch, capsys)
    assert code == 1
    line = one_line_error(err)
    assert "loss is" in line and "at frame" in line and "smaller learning rate" in line


# --- presets -------------------------------------------------------------------------------------------------
def test_a_preset_changes_only_options_not_passed():
    cfg = dqn.Config(lr=1e-3, hidden=(32,), env="MountainCar-v0")
    book = dqn.Config(preset="book", lr=1e-3, hidden=(32,), env="MountainCar-v0")
    assert book.lr == 1e-3 and book.hidden == (32,) and book.env == "MountainCar-v0"  # given: kept
    assert book.batch_size == 32 and book.target_update_every == 200 and book.total_frames == 1_000_000
    assert book.max_grad_norm is None and book.eval_epsilon == 0.01
    assert cfg.batch_size == 64 and cfg.lr == 1e-3  # without the preset: the defaults
    assert dqn.Config(preset="cpu") == dqn.Config()
    # passed from code, a value equal to the default is still given: the preset leaves it alone
    assert dqn.Config(preset="book", batch_size=64).batch_size == 64
    assert dataclasses.replace(book, seed=3).batch_size == 32  # replace keeps the effective values


# --- resume refusals -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dqn_run(tmp_path_factory):
    """A finished tiny dqn run directory (copy it before use: a test may damage it)."""
    run_dir = tmp_path_factory.mktemp("dqn_run") / "run"
    dqn.train(dqn.Config(run_dir=str(run_dir), logger="none", quiet=True, **TINY))
    return run_dir


@pytest.fixture
def run_copy(dqn_run, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(dqn_run, dst)
    return dst


def resume(run_dir, mod=dqn, **changes):
    cfg = mod.Config(**{**TINY, **changes}, resume=str(run_dir), logger="none", quiet=True)
    return mod.train(cfg)


def test_resume_of_a_finished_run_with_the_same_options_works(run_copy, dqn_run):
    summary = resume(run_copy)
    before = json.loads((dqn_run / "summary.json").read_text())
    assert summary["frames"] == before["frames"] == 256
    assert [list(x) for x in summary["eval_history"]] == before["eval_history"]


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty"])
def test_resume_refuses_a_corrupt_checkpoint(run_copy, damage):
    path = run_copy / "checkpoint.pt"
    data = path.read_bytes()
    path.write_bytes({"garbage": b"\x00not a checkpoint\xff" * 100, "truncated": data[: len(data) // 2],
                      "empty": b""}[damage])
    with pytest.raises(ConfigError) as e:
        resume(run_copy)
    assert "--resume" in str(e.value) and "corrupt" in str(e.value)


def test_resume_refuses_a_pickle_that_is_not_a_checkpoint(run_copy):
    torch.save({"weights": torch.zeros(3)}, run_copy / "checkpoint.pt")
    with pytest.raises(ConfigError, match="not a checkpoint written by this project"):
        resume(run_copy)


def test_resume_refuses_another_recipe(run_copy):
    with pytest.raises(ConfigError) as e:
        resume(run_copy, double_dqn)
    assert "recipe='dqn'" in str(e.value) and "recipe='double_dqn'" in str(e.value)


def test_resume_refuses_another_env(run_copy):
    with pytest.raises(ConfigError) as e:
        resume(run_copy, env="Acrobot-v1")
    assert "env='CartPole-v1'" in str(e.value) and "Acrobot-v1" in str(e.value)


@pytest.mark.parametrize("changes, flag", [
    (dict(lr=1e-3), "--lr"),
    (dict(target_update_every=7), "--target-update-every"),
    (dict(seed=5), "--seed"),
    (dict(replay=False), "--replay"),
    (dict(hidden=(32,)), "--hidden"),
])
def test_resume_refuses_other_hyperparameters_naming_them(run_copy, changes, flag):
    with pytest.raises(ConfigError) as e:
        resume(run_copy, **changes)
    assert "other options" in str(e.value) and flag in str(e.value)


def _drop_saved_option(run_dir, name):
    """The checkpoint as an older version wrote it, before option ``name`` existed."""
    path = run_dir / "checkpoint.pt"
    blob = torch.load(path, map_location="cpu", weights_only=False)
    del blob["meta"]["config"][name]
    torch.save(blob, path)


def test_resume_of_a_run_from_before_an_option_existed_takes_the_option_at_its_default(run_copy):
    _drop_saved_option(run_copy, "max_grad_norm")
    assert resume(run_copy, total_frames=320)["frames"] == 320  # the old run did without it: as the default
    _drop_saved_option(run_copy, "max_grad_norm")  # (the resumed run saved it again)
    with pytest.raises(ConfigError, match="--max-grad-norm 10.0"):
        resume(run_copy, max_grad_norm=1.0)  # a value other than the default is another run's


def test_resume_allows_more_frames_and_other_run_control_options(run_copy):
    summary = resume(run_copy, total_frames=320, eval_every=256)
    assert summary["frames"] == 320


def test_summary_stamps_each_evaluation_with_the_wall_time_resumes_included(run_copy):
    before = json.loads((run_copy / "summary.json").read_text())
    assert len(before["eval_wall_s"]) == len(before["eval_history"]) >= 1
    assert 0 < before["eval_wall_s"][-1] <= before["wall_time_s"]
    after = resume(run_copy, total_frames=512)  # one more evaluation (at 512), after the resume
    assert after["eval_wall_s"][:len(before["eval_wall_s"])] == before["eval_wall_s"]
    assert len(after["eval_wall_s"]) == len(after["eval_history"])
    assert after["eval_wall_s"] == sorted(after["eval_wall_s"]) and after["frames"] == 512


def test_refused_resume_leaves_the_run_directory_as_it_was(run_copy):
    """A refused --resume must not rewrite the run it refused: config.json still describes the checkpoint."""
    before = (run_copy / "config.json").read_text()
    with pytest.raises(ConfigError):
        resume(run_copy, double_dqn, lr=1e-3)
    assert (run_copy / "config.json").read_text() == before


def test_resume_without_checkpoint_is_a_config_error(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError) as e:
        resume(tmp_path / "empty")
    assert "--resume" in str(e.value) and "checkpoint.pt" in str(e.value)
    with pytest.raises(ConfigError, match="checkpoint.pt"):
        resume(tmp_path / "does-not-exist")


def test_cli_resume_errors_are_one_line_exit_2(tmp_path, run_copy, monkeypatch, capsys):
    (tmp_path / "empty").mkdir()
    code, _, err = run_main("dqn", ["--resume", str(tmp_path / "empty"), "--logger", "none"], monkeypatch, capsys)
    assert code == 2 and "checkpoint.pt" in one_line_error(err)
    (run_copy / "checkpoint.pt").write_bytes(b"junk")
    argv = ["--resume", str(run_copy), "--logger", "none", "--quiet"] + [
        a for k, v in TINY.items() for a in (f"--{k.replace('_', '-')}", *map(str, v if isinstance(v, tuple) else [v]))]
    code, _, err = run_main("dqn", argv, monkeypatch, capsys)
    assert code == 2 and "corrupt" in one_line_error(err)
