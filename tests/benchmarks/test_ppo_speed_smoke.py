"""Smoke test of benchmarks/ppo_speed.py: --quick runs in-process (both envs, both sides) and prints the tables
with finite numbers."""

import json
import math
import re

import gymnasium as gym
import pytest

from benchmarks import ppo_speed
from envs import gym_envs
from recipes import ppo
from recipes.common import learning, on_policy

ENV_IDS = {"cartpole": "CartPole-v1", "halfcheetah": "HalfCheetah-v5"}


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def table_after(lines: list[str], title: str, header: str) -> list[list[str]]:
    """The rows of the first table starting with ``header`` after the line starting with ``title``."""
    start = next(i for i, line in enumerate(lines) if line.startswith(title))
    head = next(i for i in range(start, len(lines)) if lines[i].startswith(header))
    rows = []
    for line in lines[head + 2:]:
        if not line.startswith("|"):
            break
        rows.append(cells(line))
    return rows


def number(cell: str) -> float:
    return float(cell.split()[0].rstrip("×"))


def test_quick_prints_tables_with_finite_numbers(tmp_path, capsys):
    step = gym.vector.SyncVectorEnv.step
    out = tmp_path / "ppo_speed.json"
    result = ppo_speed.main(["--quick", "--out", str(out)])
    printed = capsys.readouterr().out
    assert json.loads(out.read_text()) == json.loads(json.dumps(result, default=str))
    assert gym.vector.SyncVectorEnv.step is step and not learning._listeners  # the timers are removed again
    assert result["command"] == "python -m benchmarks.ppo_speed --quick --out " + str(out)
    assert result["machine"]["cores"] and result["commit"] and result["date"]

    lines = printed.splitlines()
    labels = [result["labels"][s] for s in ppo_speed.SIDES]
    for key, env_id in ENV_IDS.items():
        rows = table_after(lines, f"### PPO on {env_id}", "| implementation | SPS")
        assert [r[0] for r in rows] == [*labels, "ratio ours / plain"]
        for r in rows[:2]:
            sps, sps_excl_eval, wall = (number(r[i]) for i in (1, 2, 3))
            assert 0 < sps <= sps_excl_eval and wall > 0
            final_eval = number(r[7] if key == "cartpole" else r[4])
            assert math.isfinite(final_eval)
        assert all(number(c) > 0 for c in rows[2][1:4])  # the SPS, SPS excl. eval and wall ratios
        split = table_after(lines, f"Where the wall time goes on {env_id}", "| implementation | collect")
        assert [r[0] for r in split] == labels
        for r in split:
            vals = [number(c) for c in r[1:]]
            assert all(math.isfinite(v) and v >= 0 for v in vals) and vals[-1] > 0

        cfg = ppo_speed.configs(ppo_speed.parse_args(["--quick"]))[key]
        assert result["settings"]["configs"][key]["total_frames"] == cfg.total_frames == 2 * cfg.frames_per_batch
        for side in ppo_speed.SIDES:
            runs = result["runs"][key][side]
            assert len(runs) == 1
            run = runs[0]
            assert run["frames"] == cfg.total_frames and run["updates"] > 0
            assert run["eval_history"] and run["eval_history"][-1][0] == run["frames"]
            assert all(math.isfinite(r) for _, r in run["eval_history"])
            assert math.isfinite(run["sps"]) and run["sps"] > 0
            assert all(t >= 0 for t in run["timers"].values())
            assert all(run["timers"][k] > 0 for k in ("collect", "env_step", "gae", "update", "eval")), run["timers"]
            parts = sum(v for k, v in run["timers"].items() if k != "env_step")
            assert parts <= run["wall_s"] * 1.05 and run["timers"]["env_step"] <= run["timers"]["collect"]
            s = result["summary"][key][side]
            assert math.isfinite(s["sps"]) and math.isfinite(s["final_eval_return"])
        assert math.isfinite(result["ratios"][key]["sps"])
    # the sides got the recipe's hyperparameters (only the budget differs)
    hc = result["settings"]["configs"]["halfcheetah"]
    for name, value in ppo.CPU_MUJOCO.items():
        if name not in ("total_frames", "eval_every"):
            assert hc[name] == value, name
    assert re.search(r"loadavg at start [\d.]+ [\d.]+ [\d.]+, at end", printed)


def test_budget_equal_to_a_config_default_is_kept():
    """A HalfCheetah budget equal to the Config default (100k) is given, so the CPU MuJoCo preset leaves it alone
    (it used to be replaced by the preset's, and the benchmark had to refuse it)."""
    assert ppo_speed.recipe_config("HalfCheetah-v5", total_frames=ppo.Config().total_frames).total_frames == 100_000
    assert ppo_speed.recipe_config("HalfCheetah-v5", total_frames=200_000).total_frames == 200_000
    assert ppo_speed.recipe_config("HalfCheetah-v5").total_frames == ppo.CPU_MUJOCO["total_frames"]


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit):
        ppo_speed.parse_args(["--help"])
    text = capsys.readouterr().out
    for option in ("--envs", "--seeds", "--halfcheetah-seeds", "--first-seed", "--cartpole-frames",
                   "--halfcheetah-frames", "--target", "--quick", "--out"):
        assert option in text


def test_a_budget_equal_to_the_default_is_accepted():
    ppo_speed.parse_args(["--envs", "halfcheetah", "--halfcheetah-frames", str(ppo.Config().total_frames)])


@pytest.mark.parametrize("env_id", ["CartPole-v1", "HalfCheetah-v5"])
def test_plain_gae_loss_and_gradients_equal_the_recipe_on_one_batch(env_id):
    """Same weights, same collected batch: the plain GAE, PPO loss and gradients are TorchRL's (GAE, ClipPPOLoss),
    also after Adam steps (ratio ≠ 1, the clip acting)."""
    import torch
    from torchrl.collectors import Collector

    from modules.policies import make_actor_critic

    torch.manual_seed(0)
    cfg = ppo_speed.recipe_config(env_id, total_frames=100_352)
    continuous = env_id.startswith("HalfCheetah")
    env = gym_envs.make_gym_env(env_id, num_envs=cfg.num_envs, seed=0, obs_norm=on_policy.uses_obs_norm(cfg))
    actor, value = make_actor_critic(env, hidden=cfg.hidden, activation=cfg.activation)
    loss_module = ppo.make_loss(cfg, actor, value)
    obs_dim, action_dim = env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
    pa = ppo_speed.PlainActor(obs_dim, action_dim, continuous, cfg.hidden, cfg.activation)
    pc = ppo_speed.plain_mlp(obs_dim, cfg.hidden, cfg.activation, 1)
    seq = actor.module[0].module  # Sequential(MLP torso, head)
    with torch.no_grad():
        for i in (0, 2):
            pa.torso[i].weight.copy_(seq[0][i].weight)
            pa.torso[i].bias.copy_(seq[0][i].bias)
        head = seq[1].mu if continuous else seq[1]
        pa.head.weight.copy_(head.weight)
        pa.head.bias.copy_(head.bias)
        if continuous:
            pa.log_std.copy_(seq[1].log_std)
    pc.load_state_dict(value.module.state_dict())
    collector = Collector(env, actor, frames_per_batch=cfg.frames_per_batch, total_frames=-1,
                          auto_register_policy_transforms=False)
    data = next(iter(collector))
    collector.shutdown()
    with torch.no_grad():
        ppo.estimate(cfg, data, loss_module)
        def t(x):  # [N, T, (1)] → [T, N]
            return (x.squeeze(-1) if x.shape[-1] == 1 else x).transpose(0, 1)
        v, nv = pc(t(data["observation"])).squeeze(-1), pc(t(data["next", "observation"])).squeeze(-1)
        adv = ppo_speed.gae(cfg, t(data["next", "reward"]), v, nv, t(data["next", "terminated"]).float(),
                            t(data["next", "done"]).float())
        assert torch.allclose(adv, t(data["advantage"]), atol=1e-5)
        assert torch.allclose(adv + v, t(data["value_target"]), atol=1e-5)
        data["advantage"] = on_policy.normalize(data["advantage"])
    flat = data.reshape(-1)
    ours_opt = on_policy.make_optimizer(cfg, None, actor, value)
    plain_opt = on_policy.make_optimizer(cfg, None, pa, pc)
    ours_params = [p for g in ours_opt.param_groups for p in g["params"]]
    plain_params = {id(p): p for g in plain_opt.param_groups for p in g["params"]}
    eps = 0.002  # small, so that the clip acts after the first Adam step
    loss_module.clip_epsilon.fill_(eps)
    for _ in range(3):
        mb = flat[torch.randperm(flat.shape[0])[:cfg.minibatch_size]]
        losses = loss_module(mb)
        ours_loss = sum(x for k, x in losses.items() if k.startswith("loss_"))
        act = mb["action"] if continuous else mb["action"].long().argmax(-1)
        dist = pa.dist(mb["observation"])
        ratio = (pa.log_prob(dist, act) - mb["action_log_prob"]).exp()
        a = mb["advantage"].squeeze(-1)
        plain_loss = -torch.min(ratio * a, ratio.clamp(1 - eps, 1 + eps) * a).mean() + cfg.value_coef * (
            pc(mb["observation"]).squeeze(-1) - mb["value_target"].squeeze(-1)).pow(2).mean()
        if cfg.entropy_coef > 0:
            plain_loss = plain_loss - cfg.entropy_coef * pa.entropy(dist).mean()
        assert torch.allclose(ours_loss, plain_loss, rtol=1e-5, atol=1e-6)
        for opt, loss in ((ours_opt, ours_loss), (plain_opt, plain_loss)):
            opt.zero_grad()
            loss.backward()
        ours_grads = [p.grad for p in ours_params]
        plain_grads = [p.grad for p in (*pa.torso.parameters(), *([pa.log_std] if continuous else []),
                                        *pa.head.parameters(), *pc.parameters())]
        assert len(plain_grads) == len(plain_params) == len(ours_grads)
        for g_ours, g_plain in zip(ours_grads, plain_grads):
            assert torch.allclose(g_ours, g_plain, rtol=1e-4, atol=1e-6)
        ours_opt.step()
        plain_opt.step()
    assert (ratio.detach().sub(1).abs() > eps).any()  # the last minibatch was off-policy, some ratios clipped
