"""benchmarks/overhead.py runs every piece, before and now, and writes its numbers (timings are not checked)."""

import json

from benchmarks import overhead


def test_overhead_benchmark_runs_every_case(tmp_path, capsys):
    out = overhead.main(["--calls", "64", "--rounds", "1", "--num-envs", "2", "--out", str(tmp_path / "o.json")])
    assert set(out["ms"]) == {"env step", "policy call (sampling)", "PPO gradient step (64-frame minibatch)",
                              "DQN gradient step (64-transition minibatch)",
                              "evaluation (10 episodes, ms per evaluation)"}
    assert all(len(v) == 1 and v[0] > 0 for cases in out["ms"].values() for v in cases.values())
    assert json.loads((tmp_path / "o.json").read_text())["env"] == "CartPole-v1"
    printed = capsys.readouterr().out
    assert "now: VecGymEnv + transforms (make_gym_env) / before: GymWrapper + transforms" in printed
    assert "now: LeanClipPPOLoss, networks called on tensors / before: ClipPPOLoss" in printed
    assert "now: the tensor form's sample, argument checks off / before: TensorDict call, argument checks on" in printed
    assert "now: LeanDQNLoss / before: DQNLoss" in printed
    assert "now: tensor_step + the tensor form's act / before: TorchRL env steps" in printed
    assert ("now: CollectorSource's loop on tensors + PPO policy (VecGymEnv) / before: Collector + PPO policy over "
            "GymWrapper") in printed
