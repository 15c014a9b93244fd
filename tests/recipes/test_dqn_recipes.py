"""Chapters 7-8 end to end on tiny budgets: every DQN variant runs and writes its outputs; Atari, memmap replay,
video, the command line (errors, --help, --preset book)."""

import json

import pytest
import torch

from recipes import double_dqn, dqn, dueling_dqn, prioritized_dqn
from tests.conftest import run_main

# 24 batches of 64 frames; D is ready after 4 batches (256 transitions), then 64 / 4 = 16 updates per batch
SMOKE = dict(total_frames=1536, learning_starts=256, eval_every=768, eval_episodes=2, frames_per_batch=64,
             num_envs=4, update_every=4, hidden=(32, 32), checkpoint_every=768)
REPLAY_UPDATES = (24 - 3) * 16
ONLINE_UPDATES = 24 - 4  # no replay: one update on each batch collected after learning_starts frames

VARIANTS = {
    "dqn": (dqn, {}, REPLAY_UPDATES),
    "naive": (dqn, dict(replay=False, target_network=False), ONLINE_UPDATES),  # book 7.4
    "replay_only": (dqn, dict(target_network=False), REPLAY_UPDATES),  # 7.5
    "target_only": (dqn, dict(replay=False), ONLINE_UPDATES),  # 7.6 without D
    "double_dqn": (double_dqn, {}, REPLAY_UPDATES),
    "dueling_dqn": (dueling_dqn, {}, REPLAY_UPDATES),
    "prioritized_dqn": (prioritized_dqn, {}, REPLAY_UPDATES),
}



def check_outputs(run_dir, summary, *, recipe, env, frames, evals):
    on_disk = json.loads((run_dir / "summary.json").read_text())
    assert on_disk["recipe"] == recipe and on_disk["env"] == env
    assert on_disk["frames"] == summary["frames"] == frames
    for key in ("frames", "wall_time_s", "sps", "final_eval_return", "best_eval_return", "eval_history", "updates"):
        assert key in on_disk, key
    history = on_disk["eval_history"]
    assert [f for f, _ in history] == evals
    returns = [r for _, r in history]
    assert all(r == r for r in returns)  # no NaN: every evaluation episode finished
    assert on_disk["final_eval_return"] == returns[-1] and on_disk["best_eval_return"] == max(returns)
    assert on_disk["wall_time_s"] > 0 and on_disk["sps"] > 0
    assert (run_dir / "learning_curve.png").stat().st_size > 1000
    assert json.loads((run_dir / "config.json").read_text())["recipe"] == recipe
    blob = torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=False)
    assert blob["meta"]["recipe"] == recipe and blob["state"]["trainer"]["frames"] == frames
    return on_disk, blob["state"]


@pytest.mark.parametrize("name", list(VARIANTS))
def test_variant_smoke_on_cartpole(name, quiet, tmp_path):
    mod, options, updates = VARIANTS[name]
    summary = mod.train(mod.Config(**SMOKE, **options, **quiet))
    recipe = mod.__name__.rsplit(".", 1)[-1]
    on_disk, state = check_outputs(tmp_path / "run", summary, recipe=recipe, env="CartPole-v1", frames=1536,
                                   evals=[768, 1536])
    assert on_disk["updates"] == updates
    assert ("buffer" in state) == options.get("replay", True)
    assert ("target_sync" in state) == options.get("target_network", True)
    has_target = any(k.startswith("target_") for k in state["loss"])
    assert has_target == options.get("target_network", True)
    assert 0 < state["explore"]["eps"].item() < 1  # ε decayed from 1 once learning started


def test_mountain_car_smoke(quiet, tmp_path):
    summary = dqn.train(dqn.Config(env="MountainCar-v0", **SMOKE, **quiet))
    on_disk, _ = check_outputs(tmp_path / "run", summary, recipe="dqn", env="MountainCar-v0", frames=1536,
                               evals=[768, 1536])
    assert on_disk["final_eval_return"] == -200.0  # a tiny budget never reaches the flag within 200 steps


@pytest.mark.parametrize("mod", [dqn, prioritized_dqn], ids=["dqn", "prioritized_dqn"])
def test_memmap_replay_writes_its_files_under_the_run_directory(mod, quiet, tmp_path):
    summary = mod.train(mod.Config(**dict(SMOKE, total_frames=512, eval_every=512), buffer_storage="memmap", **quiet))
    assert summary["frames"] == 512 and summary["updates"] == (8 - 3) * 16
    files = [p for p in (tmp_path / "run" / "replay").rglob("*") if p.is_file()]
    assert files and any(p.stat().st_size > 0 for p in files)


def test_save_video_writes_an_mp4_of_each_evaluation(quiet, tmp_path):
    import imageio.v2 as imageio

    dqn.train(dqn.Config(**dict(SMOKE, total_frames=512, eval_every=256, eval_episodes=1), save_video=True, **quiet))
    videos = sorted((tmp_path / "run" / "videos").glob("*.mp4"))
    assert [v.name for v in videos] == ["eval_000000256.mp4", "eval_000000512.mp4"]
    reader = imageio.get_reader(videos[-1])
    frame = reader.get_data(0)
    n = sum(1 for _ in reader)
    reader.close()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0  # a real CartPole picture
    assert n >= 8  # one frame per step of the evaluated episode (CartPole lasts at least ~8 steps)


# --- Atari -----------------------------------------------------------------------------------------
ATARI = dict(env="ALE/Pong-v5", num_envs=2, total_frames=200, learning_starts=100, buffer_size=1000, batch_size=8,
             frames_per_batch=20, update_every=4, eval_episodes=1, eval_every=1000)


def test_atari_life_lost_has_the_shape_of_terminated():
    """DQN learns with terminated = life_lost on Atari; TorchRL's TD(0) needs reward, done and terminated flags of
    one shape ([num_envs, 1] per step)."""
    from envs.gym_envs import make_gym_env

    env = make_gym_env("ALE/Pong-v5", num_envs=2, seed=0)
    td = env.rollout(3, break_when_any_done=False)
    assert td["next", "life_lost"].shape == td["next", "terminated"].shape == (2, 3, 1)
    assert td["next", "life_lost"].dtype == torch.bool


def test_atari_pong_smoke(quiet, tmp_path):
    """One real ALE run: book preprocessing, Nature CNN, frame-stack replay, learning from life losses."""
    pytest.importorskip("modules.frame_replay")
    summary = dqn.train(dqn.Config(**ATARI, **quiet))
    on_disk, state = check_outputs(tmp_path / "run", summary, recipe="dqn", env="ALE/Pong-v5", frames=200,
                                   evals=[200])
    assert on_disk["updates"] == (10 - 4) * 5  # D ready after 5 batches of 20 (the 5th included), 20 / 4 per batch
    assert -21 <= on_disk["final_eval_return"] <= 21  # a whole game's raw score, not a clipped life


@pytest.mark.slow
@pytest.mark.parametrize("mod", [double_dqn, dueling_dqn, prioritized_dqn], ids=["double", "dueling", "per"])
def test_atari_variants_smoke(mod, quiet, tmp_path):
    pytest.importorskip("modules.frame_replay")
    summary = mod.train(mod.Config(**ATARI, **quiet))
    assert summary["frames"] == 200 and summary["updates"] == 30
    assert -21 <= summary["final_eval_return"] <= 21


# --- command line ------------------------------------------------------------------------------------
RECIPES = ["dqn", "double_dqn", "dueling_dqn", "prioritized_dqn"]


@pytest.mark.parametrize("recipe", RECIPES)
def test_help_mentions_budget_and_resume(recipe, monkeypatch, capsys):
    code, out, _ = run_main(recipe, ["--help"], monkeypatch, capsys)
    assert code == 0
    for flag in ("--total-frames", "--resume", "--env", "--preset", "--seed", "--eval-every", "--save-video"):
        assert flag in out, flag
    if recipe == "dqn":
        assert "--no-replay" in out and "--no-target-network" in out
    if recipe == "prioritized_dqn":
        assert "--alpha" in out and "--beta-start" in out


def one_line_error(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("recipe", RECIPES)
def test_continuous_action_env_is_refused_in_one_line(recipe, monkeypatch, capsys, tmp_path):
    code, _, err = run_main(recipe, ["--env", "Pendulum-v1", "--run-dir", str(tmp_path / "r"), "--logger", "none"],
                            monkeypatch, capsys)
    assert code == 2
    line = one_line_error(err)
    assert "--env" in line and "Pendulum-v1" in line and "discrete action space" in line
    assert not (tmp_path / "r").exists()  # refused before any work


def test_unknown_env_is_refused_in_one_line(monkeypatch, capsys, tmp_path):
    code, _, err = run_main("dqn", ["--env", "NoSuchEnv-v9", "--run-dir", str(tmp_path / "r"), "--logger", "none"],
                            monkeypatch, capsys)
    assert code == 2
    line = one_line_error(err)
    assert "--env" in line and "NoSuchEnv-v9" in line and "CartPole-v1" in line
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("argv, flag", [
    (["--frames-per-batch", "30"], "--frames-per-batch"),  # not a multiple of --update-every 4 / --num-envs 8
    (["--epsilon-end", "0.5", "--epsilon-start", "0.2"], "--epsilon-end"),
    (["--lr", "0"], "--lr"),
    (["--gamma", "1.5"], "--gamma"),
    (["--total-frames", "0"], "--total-frames"),
])
def test_bad_options_are_refused_in_one_line(argv, flag, monkeypatch, capsys, tmp_path):
    code, _, err = run_main("dqn", [*argv, "--run-dir", str(tmp_path / "r"), "--logger", "none"], monkeypatch, capsys)
    assert code == 2 and flag in one_line_error(err)
    assert not (tmp_path / "r").exists()


def config_of(run_dir):
    return json.loads((run_dir / "config.json").read_text())


def test_preset_book_resolves_to_the_books_classic_settings(monkeypatch, capsys, tmp_path):
    run_dir = tmp_path / "r"
    code, _, err = run_main("dqn", ["--preset", "book", "--total-frames", "6", "--eval-episodes", "2",
                                    "--run-dir", str(run_dir), "--logger", "none", "--quiet"], monkeypatch, capsys)
    assert code == 0, err
    cfg = config_of(run_dir)
    assert cfg["total_frames"] == 6 and cfg["eval_episodes"] == 2  # given on the command line: kept
    assert (cfg["lr"], cfg["batch_size"], cfg["target_update_every"], cfg["hidden"]) == (2.5e-4, 32, 200, [64, 64])
    assert (cfg["num_envs"], cfg["frames_per_batch"], cfg["update_every"]) == (1, 2, 2)
    assert (cfg["learning_starts"], cfg["buffer_size"], cfg["epsilon_end"]) == (10_000, 100_000, 0.01)
    assert cfg["max_grad_norm"] is None and cfg["eval_epsilon"] == 0.01
    assert json.loads((run_dir / "summary.json").read_text())["frames"] == 6


def test_preset_book_of_the_naive_variants_evaluates_with_epsilon_0_05(monkeypatch, capsys, tmp_path):
    run_dir = tmp_path / "r"
    code, _, err = run_main("dqn", ["--preset", "book", "--no-replay", "--total-frames", "4", "--eval-episodes", "1",
                                    "--run-dir", str(run_dir), "--logger", "none", "--quiet"], monkeypatch, capsys)
    assert code == 0, err
    assert config_of(run_dir)["eval_epsilon"] == 0.05 and config_of(run_dir)["lr"] == 2.5e-4


class Stop(Exception):
    pass


def stop_at_collector(*args, **kwargs):
    raise Stop


@pytest.mark.parametrize("recipe, target_update_every, epsilon_end", [
    ("dqn", 2_500, 0.1),  # chapter 7 Atari
    ("double_dqn", 5_000, 0.01),  # chapter 8
    ("prioritized_dqn", 5_000, 0.01),
])
def test_preset_book_on_atari(recipe, target_update_every, epsilon_end, monkeypatch, capsys, tmp_path):
    """Resolved Atari presets, as config.json records them; the run stops where the collector would start (an
    Atari book run is 12.5M agent steps with a 1M-transition memmap replay)."""
    pytest.importorskip("modules.frame_replay")
    monkeypatch.setattr(dqn, "CollectorSource", stop_at_collector)
    run_dir = tmp_path / "r"
    with pytest.raises(Stop):
        run_main(recipe, ["--env", "ALE/Pong-v5", "--preset", "book", "--buffer-size", "1000", "--eval-episodes", "1",
                          "--run-dir", str(run_dir), "--logger", "none", "--quiet"], monkeypatch, capsys)
    cfg = config_of(run_dir)
    assert cfg["recipe"] == recipe and cfg["buffer_size"] == 1000  # given: kept
    assert cfg["target_update_every"] == target_update_every and cfg["epsilon_end"] == epsilon_end
    assert (cfg["lr"], cfg["batch_size"], cfg["update_every"], cfg["num_envs"]) == (2.5e-4, 32, 4, 1)
    assert cfg["total_frames"] == 12_500_000 and cfg["learning_starts"] == 50_000
    assert cfg["buffer_storage"] == "memmap" and cfg["checkpoint_buffer"] is False and cfg["eval_epsilon"] == 0.01
