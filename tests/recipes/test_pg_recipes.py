"""Chapters 9-11 end to end on tiny budgets: every policy-gradient recipe runs and writes its outputs on
CartPole, HalfCheetah and Pong; the command line (errors, --help, --preset book); crash + resume equals an
uninterrupted run; a NaN loss stops the run naming the step."""

import json

import pytest
import torch

from recipes import actor_critic, actor_critic_continuous, ppo, reinforce, reinforce_baseline
from recipes.common import on_policy
from recipes.common.learning import NonFiniteLoss
from tests.conftest import run_main
from tests.recipes.test_dqn_recipes import check_outputs, config_of, one_line_error

SMOKE = dict(total_frames=1024, eval_every=512, eval_episodes=2, num_envs=4, rollout_len=32, hidden=(16, 16),
             checkpoint_every=512)
MODULES = {"reinforce": reinforce, "reinforce_baseline": reinforce_baseline, "actor_critic": actor_critic,
           "ppo": ppo}
RECIPES = [*MODULES, "actor_critic_continuous"]


@pytest.mark.parametrize("name", list(MODULES))
def test_smoke_on_cartpole(name, quiet, tmp_path):
    mod = MODULES[name]
    summary = mod.train(mod.Config(**SMOKE, **quiet))
    on_disk, state = check_outputs(tmp_path / "run", summary, recipe=name, env="CartPole-v1", frames=1024,
                                   evals=[512, 1024])
    assert on_disk["updates"] > 0 and "optim" in state and "loss" in state
    if name == "ppo":  # 8 batches × 4 epochs × (128 frames / 64 per minibatch)
        assert on_disk["updates"] == 8 * 4 * 2
    if name == "actor_critic":
        assert on_disk["updates"] == 8


@pytest.mark.parametrize("mod", [actor_critic, actor_critic_continuous, ppo],
                         ids=["actor_critic", "actor_critic_continuous", "ppo"])
def test_smoke_on_halfcheetah(mod, quiet, tmp_path):
    summary = mod.train(mod.Config(**dict(SMOKE, eval_episodes=1), env="HalfCheetah-v5", **quiet))
    assert summary["frames"] == 1024 and summary["final_eval_return"] == summary["final_eval_return"]
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)["state"]
    assert state["obs_norm"]  # observation statistics are part of the checkpoint
    assert config_of(tmp_path / "run")["obs_norm"] == "auto"


@pytest.mark.parametrize("mod", [actor_critic, ppo], ids=["actor_critic", "ppo"])
def test_smoke_on_pong(mod, quiet, tmp_path):
    summary = mod.train(mod.Config(env="ALE/Pong-v5", total_frames=64, eval_every=64, eval_episodes=1, num_envs=2,
                                   rollout_len=16, minibatch_size=16, **quiet))
    assert summary["frames"] == 64 and -21 <= summary["final_eval_return"] <= 21


def test_eval_sample_evaluates_a_sampled_policy(quiet, tmp_path):
    """Same seed and training: --eval-sample changes only how evaluation acts (a ~ π rather than the mode)."""
    options = dict(SMOKE, total_frames=512, eval_every=512, eval_episodes=4)
    greedy = ppo.train(ppo.Config(**options, **dict(quiet, run_dir=str(tmp_path / "g"))))
    sampled = ppo.train(ppo.Config(**options, eval_sample=True, **dict(quiet, run_dir=str(tmp_path / "s"))))
    assert greedy["updates"] == sampled["updates"] and greedy["final_train_return"] == sampled["final_train_return"]
    assert greedy["final_eval_return"] != sampled["final_eval_return"]


def test_save_video_on_mujoco(quiet, tmp_path):
    ppo.train(ppo.Config(env="InvertedPendulum-v5", total_frames=256, eval_every=256, eval_episodes=1, num_envs=2,
                         rollout_len=64, save_video=True, **quiet))
    videos = list((tmp_path / "run" / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_nan_loss_stops_the_run_naming_the_step(quiet, monkeypatch):
    def nan_advantage(cfg, data, loss):
        ppo.estimate(cfg, data, loss)
        data["advantage"] = torch.full_like(data["advantage"], float("nan"))

    with pytest.raises(NonFiniteLoss, match=r"loss is nan at frame 0 \(update 0\)"):
        on_policy.train(ppo.Config(**SMOKE, **quiet), recipe="ppo", make_loss=ppo.make_loss, estimate=nan_advantage)


# --- command line ------------------------------------------------------------------------------------
@pytest.mark.parametrize("recipe", RECIPES)
def test_help_explains_the_options(recipe, monkeypatch, capsys):
    code, out, _ = run_main(recipe, ["--help"], monkeypatch, capsys)
    assert code == 0
    for flag in ("--total-frames", "--resume", "--env", "--preset", "--gamma", "--entropy-coef", "--eval-sample",
                 "--obs-norm", "--save-video"):
        assert flag in out, flag
    if recipe == "ppo":
        assert "--clip-epsilon" in out and "--clip-epsilon-end" in out and "--gae-lambda" in out


def test_continuous_recipe_refuses_discrete_actions_in_one_line(monkeypatch, capsys, tmp_path):
    code, _, err = run_main("actor_critic_continuous", ["--env", "CartPole-v1", "--run-dir", str(tmp_path / "r"),
                                                        "--logger", "none"], monkeypatch, capsys)
    assert code == 2
    line = one_line_error(err)
    assert "--env" in line and "CartPole-v1" in line and "continuous actions" in line
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("argv, flag", [
    (["--clip-epsilon", "0"], "--clip-epsilon"),
    (["--gae-lambda", "1.5"], "--gae-lambda"),
    (["--entropy-coef", "-1"], "--entropy-coef"),
    (["--rollout-len", "0"], "--rollout-len"),
    (["--env", "NoSuchEnv-v9"], "--env"),
])
def test_bad_options_are_refused_in_one_line(argv, flag, monkeypatch, capsys, tmp_path):
    code, _, err = run_main("ppo", [*argv, "--run-dir", str(tmp_path / "r"), "--logger", "none"], monkeypatch, capsys)
    assert code == 2 and flag in one_line_error(err)
    assert not (tmp_path / "r").exists()


def test_invalid_choice_names_the_option_and_its_values(monkeypatch, capsys, tmp_path):
    code, _, err = run_main("ppo", ["--obs-norm", "maybe", "--run-dir", str(tmp_path / "r")], monkeypatch, capsys)
    flat = " ".join(err.split())  # the message is wrapped in a box
    assert code == 2 and "--obs-norm" in flat and "'auto', 'on', 'off'" in flat and "Traceback" not in err
    assert not (tmp_path / "r").exists()


class Stop(Exception):
    pass


def stop_at_collector(*args, **kwargs):
    raise Stop


@pytest.mark.parametrize("recipe, env, expected", [
    ("reinforce", "CartPole-v1", dict(num_envs=1, lr=2e-4, hidden=[64, 64], total_frames=1_000_000)),
    ("reinforce_baseline", "CartPole-v1", dict(num_envs=1, lr=2e-4, value_lr=5e-4)),
    ("actor_critic", "CartPole-v1", dict(num_envs=1, lr=2e-4, value_lr=5e-4, rollout_len=64, gae_lambda=1.0,
                                         entropy_coef=0.0)),
    ("actor_critic", "ALE/Pong-v5", dict(lr=2.5e-4, entropy_coef=0.025, value_coef=0.5, rollout_len=128,
                                         total_frames=7_500_000)),
    ("actor_critic_continuous", "Ant-v5", dict(lr=2e-4, value_lr=3e-4, gae_lambda=0.95, entropy_coef=0.1,
                                               rollout_len=2048, total_frames=4_000_000, eval_sample=True)),
    ("ppo", "CartPole-v1", dict(shared=True, hidden=[64, 64, 64], lr=2.5e-4, entropy_coef=0.01, rollout_len=64,
                                minibatch_size=64, epochs=4, clip_epsilon=0.12, clip_epsilon_end=0.02)),
    ("ppo", "ALE/Pong-v5", dict(entropy_coef=0.0025, rollout_len=128, minibatch_size=64, clip_epsilon=0.12)),
    ("ppo", "Ant-v5", dict(lr=2e-4, value_lr=3e-4, entropy_coef=0.1, rollout_len=2048, minibatch_size=1024,
                           total_frames=4_000_000)),
])
def test_preset_book(recipe, env, expected, monkeypatch, capsys, tmp_path):
    """The resolved book settings, as config.json records them (the run stops where the collector would start)."""
    monkeypatch.setattr(on_policy, "CollectorSource", stop_at_collector)
    run_dir = tmp_path / "r"
    with pytest.raises(Stop):
        run_main(recipe, ["--env", env, "--preset", "book", "--eval-episodes", "1", "--run-dir", str(run_dir),
                          "--logger", "none", "--quiet"], monkeypatch, capsys)
    cfg = config_of(run_dir)
    assert cfg["eval_episodes"] == 1  # given on the command line: kept
    assert {k: cfg[k] for k in expected} == expected


def test_ppo_cpu_settings_for_mujoco(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(on_policy, "CollectorSource", stop_at_collector)
    with pytest.raises(Stop):
        run_main("ppo", ["--env", "HalfCheetah-v5", "--epochs", "3", "--total-frames", "200000", "--no-shared",
                         "--run-dir", str(tmp_path / "r"), "--logger", "none", "--quiet"], monkeypatch, capsys)
    cfg = config_of(tmp_path / "r")
    assert cfg["epochs"] == 3 and cfg["rollout_len"] == ppo.CPU_MUJOCO["rollout_len"]
    assert cfg["total_frames"] == 200_000  # given, though equal to the default: kept
    assert cfg["eval_every"] == ppo.CPU_MUJOCO["eval_every"]


# --- resume ------------------------------------------------------------------------------------------
class Crash(Exception):
    pass


def crash_in_batch(k: int, then=None):
    count = [0]

    def before_update(cfg, loss, frames):
        if then is not None:
            then(cfg, loss, frames)
        count[0] += 1
        if count[0] == k:
            raise Crash

    return before_update


RESUME = {
    "reinforce": (reinforce, dict(episodes=True, critic=False), None, {}),
    "ppo_mujoco": (ppo, {}, ppo.set_clip, dict(env="InvertedPendulum-v5", epochs=2, minibatch_size=32,
                                                        reward_norm=True, lr_anneal=True)),
}


@pytest.mark.parametrize("name", list(RESUME))
def test_crash_then_resume_equals_the_uninterrupted_run(name, tmp_path):
    """REINFORCE: unfinished episodes are dropped at a checkpoint. PPO on MuJoCo: the observation statistics."""
    mod, kw, then, extra = RESUME[name]
    recipe = "ppo" if mod is ppo else name
    options = dict(SMOKE, total_frames=1536, checkpoint_every=384, eval_every=768, **extra)
    a_dir, b_dir = tmp_path / "a", tmp_path / "b"

    def run(run_dir=None, resume=None, before_update=then):
        cfg = mod.Config(**options, run_dir=None if resume else str(run_dir), resume=resume, logger="none",
                         quiet=True)
        return on_policy.train(cfg, recipe=recipe, make_loss=mod.make_loss, estimate=mod.estimate,
                               before_update=before_update, **kw)

    run(a_dir)
    with pytest.raises(Crash):
        run(b_dir, before_update=crash_in_batch(8, then))  # batch 8 of 12 (128 frames each)
    run(resume=str(b_dir))
    a, b = (json.loads((d / "summary.json").read_text()) for d in (a_dir, b_dir))
    for key in ("frames", "updates", "eval_history", "final_train_return"):
        assert a[key] == b[key], key
    sa, sb = (torch.load(d / "checkpoint.pt", weights_only=False)["state"] for d in (a_dir, b_dir))
    for k in sa["loss"]:
        assert torch.equal(sa["loss"][k], sb["loss"][k]), k
    assert sa["trainer"]["train_returns"] == sb["trainer"]["train_returns"]
    if "obs_norm" in sa:  # running mean, var and count of the observations
        assert sa["obs_norm"].keys() == sb["obs_norm"].keys() and "stats.mean" in sa["obs_norm"]
        for k in sa["obs_norm"]:
            assert torch.equal(sa["obs_norm"][k], sb["obs_norm"][k]), k
    if "reward_norm" in sa:  # the statistics of the running returns, and each env's running return
        for k in ("stats.mean", "stats.var", "stats.count"):
            assert torch.equal(sa["reward_norm"][k], sb["reward_norm"][k]), k
        assert torch.equal(sa["reward_norm"]["_extra_state"]["g"], sb["reward_norm"]["_extra_state"]["g"])


def test_recompute_advantage_reestimates_before_every_epoch(quiet):
    calls = []

    def counting_estimate(cfg, data, loss):
        calls.append(data.numel())
        ppo.estimate(cfg, data, loss)

    options = dict(SMOKE, total_frames=512, eval_every=512, epochs=3)
    ppo.train(ppo.Config(**options, **quiet), estimate=counting_estimate)
    assert len(calls) == 4  # 4 batches of 128 frames, once each
    calls.clear()
    ppo.train(ppo.Config(**options, recompute_advantage=True, **dict(quiet, run_dir=quiet["run_dir"] + "2")),
              estimate=counting_estimate)
    assert len(calls) == 4 * 3


@pytest.mark.parametrize("value_loss, torchrl_name", [("l2", "l2"), ("huber", "smooth_l1")])
def test_value_loss_option_reaches_every_loss_with_a_critic(value_loss, torchrl_name):
    from recipes.common.on_policy import make_env, make_networks

    for mod in (actor_critic, ppo, reinforce_baseline):
        cfg = mod.Config(value_loss=value_loss, num_envs=2, eval_episodes=2)
        actor, critic = make_networks(cfg, make_env(cfg, train=False))
        assert mod.make_loss(cfg, actor, critic).loss_critic_type == torchrl_name, mod.__name__
