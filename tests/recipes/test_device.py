"""--device: the deep recipes on a GPU. On a machine without CUDA, --device cuda is one error line naming the option
(the rest of the suite runs the default, auto, which is the CPU there). Where CUDA is present, short runs of each
family train on it: the networks' parameters live there, every evaluation finishes, and a run resumes."""

import pytest
import torch

from envs.errors import ConfigError
from recipes import actor_critic_continuous, alphazero, distributed_ppo, dqn, ppo, ppo_rnd, prioritized_dqn, reinforce
from recipes.common.device import resolve_device
from tests.conftest import run_main
from tests.recipes.test_dqn_recipes import SMOKE as DQN_SMOKE
from tests.recipes.test_pg_recipes import SMOKE as PG_SMOKE

CUDA = torch.cuda.is_available()
needs_cuda = pytest.mark.skipif(not CUDA, reason="no CUDA device on this machine: the GPU path runs where one is")


@pytest.mark.skipif(CUDA, reason="a CUDA device is here, so --device cuda is valid")
@pytest.mark.parametrize("recipe", ["dqn", "prioritized_dqn", "ppo", "ppo_rnd", "distributed_ppo", "alphazero"])
def test_device_cuda_without_a_gpu_is_one_error_line(recipe, monkeypatch, capsys, tmp_path):
    code, _, err = run_main(recipe, ["--device", "cuda", "--run-dir", str(tmp_path / "r"), "--logger", "none"],
                            monkeypatch, capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "--device" in lines[0] and "no CUDA device" in lines[0], err
    assert not (tmp_path / "r").exists()


def test_auto_is_cuda_exactly_when_torch_sees_one():
    assert resolve_device("auto").type == ("cuda" if CUDA else "cpu")
    assert resolve_device("cpu").type == "cpu"


@needs_cuda
def test_data_parallel_learners_on_the_gpu_are_refused_by_name():
    with pytest.raises(ConfigError, match="--num-learners 2"):  # they all-reduce with gloo, on the CPU, so far
        distributed_ppo.Config(num_learners=2, minibatch_size=64, device="cuda").validate()


def on_the_gpu(train, cfg) -> dict:
    """``train(cfg)``, checking that it allocated GPU memory (its networks and updates were there)."""
    torch.cuda.reset_peak_memory_stats()
    summary = train(cfg)
    assert torch.cuda.max_memory_allocated() > 0
    return summary


@needs_cuda
@pytest.mark.parametrize("mod, smoke", [(dqn, DQN_SMOKE), (prioritized_dqn, DQN_SMOKE), (reinforce, PG_SMOKE),
                                        (ppo, PG_SMOKE), (actor_critic_continuous, PG_SMOKE)],
                         ids=["dqn", "prioritized_dqn", "reinforce", "ppo", "actor_critic_continuous"])
def test_a_short_run_trains_on_the_gpu_and_resumes(mod, smoke, quiet, tmp_path):
    options = dict(smoke, device="cuda")
    if mod is actor_critic_continuous:
        options["env"] = "InvertedPendulum-v5"
    s = on_the_gpu(mod.train, mod.Config(**options, **quiet))
    assert all(r == r for _, r in s["eval_history"]) and s["frames"] == options["total_frames"]
    more = mod.train(mod.Config(**{**options, "total_frames": 2 * options["total_frames"]}, run_dir=None,
                                resume=str(tmp_path / "run"), logger="none", quiet=True))
    assert more["frames"] == 2 * options["total_frames"]


@needs_cuda
def test_ppo_rnd_trains_on_the_gpu(quiet):
    s = on_the_gpu(ppo_rnd.train, ppo_rnd.Config(size=6, num_envs=4, rollout_len=8, minibatch_size=16, total_frames=256,
                                     eval_every=128, eval_episodes=2, device="cuda", **quiet))
    assert s["frames"] == 256


@needs_cuda
def test_distributed_ppo_learner_on_the_gpu_actors_on_cpus(local_ray, tmp_path):
    s = on_the_gpu(distributed_ppo.train, distributed_ppo.Config(num_actors=2, envs_per_actor=2, rollout_len=32,
                                                     total_frames=512, eval_every=256, eval_episodes=2, hidden=(16, 16),
                                                     device="cuda", run_dir=str(tmp_path / "run"), logger="none",
                                                     quiet=True))
    assert s["frames"] == 512 and s["actor_restarts"] == 0


@needs_cuda
def test_alphazero_learner_and_self_play_on_the_gpu(local_ray, tmp_path):
    from tests.recipes.test_alphazero import SMOKE

    s = on_the_gpu(alphazero.train, alphazero.Config(**SMOKE, device="cuda", run_dir=str(tmp_path / "run")))
    assert s["frames"] >= SMOKE["total_frames"] and s["updates"] > 0
