"""Chapter 12, distributed PPO on Ray: a local instance started and stopped here, a two-node cluster on this
machine, an actor killed with SIGKILL mid-run, an exact resume, the merged observation statistics, and the
command line's errors."""

import json
import socket
import subprocess

import pytest
import torch

ray = pytest.importorskip("ray")

from envs.errors import ConfigError  # noqa: E402
from envs.running_stats import RunningMeanStd  # noqa: E402
from recipes import distributed_ppo  # noqa: E402
from recipes.common import ray_rollouts  # noqa: E402
from recipes.common.ray_cluster import check_address  # noqa: E402
from tests.conftest import PYTHON, ROOT, kill_actor_mid_run, run_main  # noqa: E402

SMOKE = dict(num_actors=2, envs_per_actor=2, rollout_len=32, total_frames=1024, eval_every=512, eval_episodes=2,
             hidden=(16, 16), checkpoint_every=512, logger="none", quiet=True)


def test_merged_statistics_equal_those_of_all_observations():
    x = torch.randn(1000, 3, dtype=torch.float64) * 3 + 1
    whole, merged = RunningMeanStd((3,)), RunningMeanStd((3,))
    whole.update(x)
    for part in x.split([100, 400, 500]):  # what three actors saw, merged by the learner
        seen = RunningMeanStd((3,))
        seen.update(part)
        merged.merge_from(seen)
    assert torch.allclose(merged.mean, whole.mean, atol=1e-6) and torch.allclose(merged.var, whole.var, atol=1e-5)
    assert torch.allclose(whole.mean, x.mean(0)) and torch.allclose(whole.var, x.var(0, unbiased=False), rtol=1e-3)


def test_options_are_checked():
    with pytest.raises(ConfigError, match="--num-envs"):
        distributed_ppo.Config(num_actors=2, envs_per_actor=4, num_envs=3).validate()
    with pytest.raises(ConfigError, match="--num-actors"):
        distributed_ppo.Config(num_actors=0).validate()
    assert distributed_ppo.Config(num_actors=3, envs_per_actor=2).num_envs == 6
    book = distributed_ppo.Config(env="Ant-v5", preset="book", num_actors=8)
    assert (book.total_frames, book.envs_per_actor, book.rollout_len) == (32_000_000, 1, 2048)  # 4M per actor
    with pytest.raises(ConfigError, match="--ray-address"):
        check_address("no-port-here")
    with pytest.raises(ConfigError, match="--minibatch-size"):
        distributed_ppo.Config(num_learners=3, minibatch_size=64).validate()


def test_a_dead_cluster_address_is_one_line_and_exit_2(monkeypatch, capsys):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code, _, err = run_main("distributed_ppo", ["--ray-address", f"127.0.0.1:{port}", "--logger", "none"],
                            monkeypatch, capsys)
    assert code == 2
    assert err.startswith("error: --ray-address") and "ray start --head" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow  # Ray actors start in seconds to minutes on a loaded 2-core machine
def test_a_run_on_a_local_instance_writes_what_every_recipe_writes(local_ray, tmp_path):
    """With two data-parallel learners (this process and a Ray actor) beside the two rollout actors."""
    s = distributed_ppo.train(distributed_ppo.Config(**SMOKE, num_learners=2, run_dir=str(tmp_path / "run")))
    assert s["frames"] == 1024 and s["frames_per_actor"] == [512, 512]
    assert [f for f, _ in s["eval_history"]] == [512, 1024] and s["actor_restarts"] == 0
    assert len(s["actors"]) == 2 and all(a["collect_sps"] > 0 for a in s["actors"])
    assert s["broadcast_put_ms"] > 0 and s["broadcast_fetch_ms"] >= 0
    # the actors' collection, the learner's loss and evaluation all on the fast path (--fast-path auto)
    assert s["paths"] == {part: {"fast": True} for part in ("collection", "loss", "evaluation")}
    for name in ("summary.json", "config.json", "checkpoint.pt", "best.pt"):
        assert (tmp_path / "run" / name).is_file(), name
    from recipes.common.load_policy import load_policy
    policy, env, cfg = load_policy(tmp_path / "run")
    assert cfg.num_actors == 2 and policy(env.reset())["action"].shape[0] == cfg.eval_episodes


@pytest.mark.slow  # Ray actors start in seconds to minutes on a loaded 2-core machine
def test_observation_statistics_are_merged_from_every_actor(local_ray, tmp_path):
    """InvertedPendulum: the learner's statistics count every observation all actors saw (each actor's
    resets and steps), and each actor normalised with them."""
    s = distributed_ppo.train(distributed_ppo.Config(**{**SMOKE, "total_frames": 512, "eval_every": 512},
                                                     env="InvertedPendulum-v5", run_dir=str(tmp_path / "run")))
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)["state"]
    count = float(state["obs_norm"]["stats.count"])
    # 512 steps plus the first observation of every env and of every episode that restarted
    assert 512 + 4 <= count < 512 + 4 + 512 and s["frames"] == 512


class Crash(Exception):
    pass


@pytest.mark.slow  # Ray actors start in seconds to minutes on a loaded 2-core machine
def test_crash_then_resume_equals_the_uninterrupted_run(local_ray, tmp_path):
    """Actors' envs, their RNGs and the learner are checkpointed: a resumed run ends bit-identical."""
    calls = [0]

    def crashing_update(*args, **kwargs):
        calls[0] += 1
        if calls[0] == 7:  # in the 7th of 8 iterations, after the checkpoint at 768 frames
            raise Crash
        return distributed_ppo.ppo.update(*args, **kwargs)

    opts = dict(SMOKE, checkpoint_every=256)
    a = distributed_ppo.train(distributed_ppo.Config(**opts, run_dir=str(tmp_path / "a")))
    with pytest.raises(Crash):
        distributed_ppo.train(distributed_ppo.Config(**opts, run_dir=str(tmp_path / "b")), update=crashing_update)
    b = distributed_ppo.train(distributed_ppo.Config(**opts, resume=str(tmp_path / "b")))
    for key in ("frames", "updates", "eval_history", "final_train_return", "frames_per_actor"):
        assert a[key] == b[key], key
    sa, sb = (torch.load(tmp_path / d / "checkpoint.pt", weights_only=False)["state"] for d in "ab")
    for k in sa["loss"]:
        assert torch.equal(sa["loss"][k], sb["loss"][k]), k


@pytest.mark.slow  # Ray actors start in seconds to minutes on a loaded 2-core machine
def test_an_actor_killed_with_sigkill_is_restarted_and_the_run_keeps_its_budget(local_ray, tmp_path, monkeypatch):
    killer = kill_actor_mid_run(monkeypatch, ray_rollouts.RaySource, lambda source: source.timing["iterations"] >= 2)
    s = distributed_ppo.train(distributed_ppo.Config(**{**SMOKE, "total_frames": 2048, "eval_every": 1024},
                                                     run_dir=str(tmp_path / "run")))
    killer.join(timeout=5)
    assert s["actor_restarts"] >= 1
    assert s["frames"] == 2048 and sum(s["frames_per_actor"]) == 2048
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["actor_restarts"] == s["actor_restarts"]


@pytest.mark.slow  # Ray actors start in seconds to minutes on a loaded 2-core machine
def test_two_data_parallel_learners_step_as_one_learner_on_the_whole_batch(local_ray):
    """Book 12.3: k = 2 learners, each on half of every minibatch, gradients all-reduced, end one update with the
    parameters of one learner on the whole batch (to 1e-6), and with each other's."""
    from functools import partial

    from recipes.common.collector_source import CollectorSource
    from recipes.common.ray_cluster import actor_options
    from recipes.common.ray_learners import LearnerGroup, sharded_update

    cfg = distributed_ppo.Config(**{**SMOKE, "num_learners": 2})
    parts = []
    for _ in range(2):  # the same seed: the same initial networks
        torch.manual_seed(0)
        parts.append(distributed_ppo.learner_parts(cfg))
    (_, actor, _, one, one_optim), (_, _, _, two, two_optim) = parts
    initial = {k: v.clone() for k, v in one.state_dict().items()}
    data = CollectorSource(distributed_ppo.make_actor_env(cfg, 0), actor, frames_per_batch=256, seed=0).next()
    group = LearnerGroup(cfg, partial(distributed_ppo.replica_parts), two, two_optim, actor_options=actor_options(1))
    try:
        torch.manual_seed(7)
        group.update(distributed_ppo.ppo.update, data.clone(), 0)
        replica = ray.get(group.replicas[0].state.remote())
    finally:
        group.close()
    torch.manual_seed(7)
    seed = int(torch.randint(2**31 - 1, ()))  # the minibatch seed the group drew
    sharded_update(cfg, distributed_ppo.ppo.update, data.clone(), one, one_optim, 0, seed=seed, rank=0, world=1)
    a, b = one.state_dict(), two.state_dict()
    assert any(not torch.equal(a[k], initial[k]) for k in a)  # the update moved θ
    for k in a:
        assert torch.allclose(a[k], b[k], atol=1e-6, rtol=0), k
        assert torch.allclose(b[k], replica[k], atol=1e-6, rtol=0), k


@pytest.mark.slow  # Ray actors start in seconds to minutes on a loaded 2-core machine
def test_ppo_rnd_learns_on_the_same_actors(local_ray, tmp_path):
    """Chapter 13 on chapter 12's machinery: actors collect DeepSea rollouts, the learner adds r_int and updates."""
    from recipes import ppo_rnd

    cfg = ppo_rnd.Config(num_actors=2, envs_per_actor=2, size=6, rollout_len=8, minibatch_size=16, total_frames=256,
                         eval_every=128, eval_episodes=2, checkpoint_every=128, logger="none", quiet=True,
                         run_dir=str(tmp_path / "run"))
    summary = ppo_rnd.train(cfg)
    assert summary["recipe"] == "ppo_rnd" and summary["frames"] == 256 and len(summary["actors"]) == 2
    assert summary["updates"] == 8 * 4 * 2  # 8 batches of 2 × 2 × 8 frames, 4 epochs of 2 minibatches
    assert summary["paths"]["collection"] == {"fast": True}
    assert summary["paths"]["loss"] == {"fast": False, "why": "RNDPPOLoss has no fast path (it runs as it is)"}
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)["state"]
    assert state["loss"]["rnd.obs_stats.count"] > 256  # the learner's RND saw every actor's observations


@pytest.mark.slow  # Ray actors start in seconds to minutes on a loaded 2-core machine
def test_the_command_line_joins_a_two_node_cluster_and_runs_actors_on_both_nodes(tmp_path):
    """A real cluster on this machine: a head node and a second node, one CPU each (Ray's own test utility);
    `python -m recipes.distributed_ppo --ray-address <head>` joins it and places one actor on each node."""
    from ray.cluster_utils import Cluster

    if ray.is_initialized():  # the recipe's own process joins the cluster (this test is the file's last: the
        ray.shutdown()  # module's local instance is done with)
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        run_dir = tmp_path / "run"
        cmd = [PYTHON, "-m", "recipes.distributed_ppo", "--ray-address", cluster.address, "--num-actors", "2",
               "--envs-per-actor", "2", "--total-frames", "512", "--eval-every", "512", "--eval-episodes", "2",
               "--hidden", "16", "16", "--logger", "none", "--quiet", "--run-dir", str(run_dir)]
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        s = json.loads((run_dir / "summary.json").read_text())
        assert s["frames"] == 512
        assert len({a["node_id"] for a in s["actors"]}) == 2  # one actor on each node
    finally:
        cluster.shutdown()
