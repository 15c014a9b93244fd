"""The command line as a user meets it: --help, bad input (one line, exit 2, no traceback), outputs."""

import json
import subprocess

import pytest

from tests.conftest import PYTHON, ROOT, run_main

RECIPES = ["mrp_values", "policy_evaluation", "policy_iteration", "value_iteration", "mc_policy_evaluation",
           "mc_control", "td0_policy_evaluation", "sarsa", "q_learning", "double_q_learning", "n_step_sarsa"]



@pytest.mark.parametrize("recipe", RECIPES)
def test_help_lists_every_option_with_its_description(recipe, monkeypatch, capsys):
    code, out, _ = run_main(recipe, ["--help"], monkeypatch, capsys)
    assert code == 0
    for flag in ["--seed", "--run-dir", "--logger", "--quiet", "--env", "--gamma"]:
        assert flag in out
    assert "wandb" in out and "offline" in out  # the logger's help says it never goes online
    assert "γ" in out


BAD = [
    ("q_learning", ["--gamma", "1.5"], "--gamma"),
    ("q_learning", ["--gamma", "-0.1"], "--gamma"),
    ("q_learning", ["--alpha", "0"], "--alpha"),
    ("q_learning", ["--alpha", "-1"], "--alpha"),
    ("sarsa", ["--epsilon-start", "1.2"], "--epsilon-start"),
    ("sarsa", ["--epsilon-end", "-0.5"], "--epsilon-end"),
    ("q_learning", ["--num-runs", "0"], "--num-runs"),
    ("q_learning", ["--num-updates", "100", "-5"], "--num-updates"),
    ("mc_control", ["--num-episodes", "0"], "--num-episodes"),
    ("mc_control", ["--epsilon", "2"], "--epsilon"),
    ("double_q_learning", ["--epsilon", "1.5"], "--epsilon"),
    ("double_q_learning", ["--alpha", "0"], "--alpha"),
    ("n_step_sarsa", ["--n", "0"], "--n"),
    ("mrp_values", ["--gammas", "0.5", "2"], "--gammas"),
    ("policy_iteration", ["--theta", "0"], "--theta"),
    ("policy_iteration", ["--eval-sweeps", "0"], "--eval-sweeps"),
    ("value_iteration", ["--seed", "-1"], "--seed"),
    ("q_learning", ["--env", "NoSuchEnv-v0"], "--env"),
    ("q_learning", ["--env", "Blackjack-v1"], "--env"),  # no model: TD recipes need one
    ("q_learning", ["--env", "service-dog-mrp"], "--env"),  # an MRP has no actions to control
    ("mrp_values", ["--env", "service-dog"], "--env"),  # an MDP where an MRP is needed
    ("value_iteration", ["--env", "FrozenLake-v1", "--env-kwargs", "map_name"], "--env-kwargs"),
    ("value_iteration", ["--env", "FrozenLake-v1", "--env-kwargs", "no_such_arg=1"], "--env-kwargs"),
    ("value_iteration", ["--env-kwargs", "map_name=8x8"], "--env-kwargs"),  # book MDPs take none
    ("td0_policy_evaluation", ["--env", "CartPole-v1"], "--env"),  # not a finite MDP
    ("td0_policy_evaluation", ["--n", "0"], "--n"),
    ("td0_policy_evaluation", ["--q", "--n", "3"], "--n"),  # n-step TD is for V only
    ("mc_policy_evaluation", ["--max-episode-steps", "0"], "--max-episode-steps"),
    ("sarsa", ["--num-runs", "-3"], "--num-runs"),
]


@pytest.mark.parametrize("recipe, argv, option", BAD, ids=[f"{r}{' '.join(a)}" for r, a, _ in BAD])
def test_bad_input_is_one_line_exit_2_naming_the_option(recipe, argv, option, monkeypatch, capsys, tmp_path):
    code, out, err = run_main(recipe, [*argv, "--run-dir", str(tmp_path / "r"), "--logger", "none"], monkeypatch,
                              capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and option in lines[0], err
    assert "Traceback" not in err
    assert not (tmp_path / "r").exists()  # validation happens before any work


TINY = {  # a few seconds at most each: the CLI path of every recipe, end to end
    "mrp_values": [], "policy_evaluation": [], "policy_iteration": [], "value_iteration": [],
    "mc_policy_evaluation": ["--num-episodes", "20", "--num-runs", "4"],
    "mc_control": ["--num-episodes", "5", "20", "--num-runs", "4"],
    "td0_policy_evaluation": ["--num-updates", "50", "--num-runs", "4", "--n", "2"],
    "sarsa": ["--num-updates", "50", "100", "--num-runs", "4"],
    "q_learning": ["--num-updates", "50", "--num-runs", "4"],
    "double_q_learning": ["--num-episodes", "10", "--num-runs", "8"],
    "n_step_sarsa": ["--num-updates", "50", "--num-runs", "4", "--n", "1", "2"],
}


@pytest.mark.parametrize("recipe", RECIPES)
def test_every_recipe_runs_from_the_cli(recipe, monkeypatch, capsys, tmp_path):
    run_dir = tmp_path / "r"
    code, out, err = run_main(recipe, [*TINY[recipe], "--run-dir", str(run_dir), "--logger", "csv"], monkeypatch,
                              capsys)
    assert code == 0, err
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["recipe"] == recipe and summary["env"] == json.loads((run_dir / "config.json").read_text())["env"]
    assert summary["values"] and all(v == v for v in summary["values"].values())  # present, no NaN
    assert "summary.json" in out and (run_dir / "metrics.csv").exists()


def test_unknown_env_message_lists_the_allowed_names(monkeypatch, capsys, tmp_path):
    code, _, err = run_main("sarsa", ["--env", "nope", "--run-dir", str(tmp_path)], monkeypatch, capsys)
    assert code == 2
    for name in ["service-dog", "student", "casino", "max-bias", "FrozenLake-v1", "Taxi-v4"]:
        assert name in err


def test_invalid_choice_is_rejected_by_the_parser(monkeypatch, capsys):
    code, _, err = run_main("mc_policy_evaluation", ["--method", "second-visit"], monkeypatch, capsys)
    assert code == 2 and "--method" in err


def test_real_cli_run_writes_run_directory(tmp_path):
    """A subprocess, as a user types it: tables on stdout, config.json and summary.json in --run-dir."""
    run_dir = tmp_path / "vi"
    proc = subprocess.run([PYTHON, "-m", "recipes.value_iteration", "--run-dir", str(run_dir), "--logger", "csv"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "6.20" in proc.stdout and "go_inside" in proc.stdout
    config = json.loads((run_dir / "config.json").read_text())
    summary = json.loads((run_dir / "summary.json").read_text())
    assert config["recipe"] == "value_iteration" and config["gamma"] == 0.9
    assert {"recipe", "env", "seed", "wall_time_s", "values", "q_values", "policy"} <= set(summary)
    assert summary["policy"] == {"room1": "go_to_room2", "room2": "go_to_room3", "room3": "search",
                                 "outside": "go_inside"}
    assert (run_dir / "metrics.csv").read_text().startswith("step,name,value")


def test_real_cli_error_has_no_traceback(tmp_path):
    proc = subprocess.run([PYTHON, "-m", "recipes.q_learning", "--gamma", "7", "--run-dir", str(tmp_path / "x")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: --gamma 7.0 is not allowed: must be in [0, 1]"


def test_quiet_prints_nothing(tmp_path):
    proc = subprocess.run([PYTHON, "-m", "recipes.policy_iteration", "--quiet", "--logger", "none",
                           "--run-dir", str(tmp_path / "q")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout == "" and proc.stderr == ""
    assert (tmp_path / "q" / "summary.json").exists()


def test_wandb_logger_writes_offline_run_in_the_run_directory(tmp_path):
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path / "home")}  # a fresh HOME: nothing may land there
    proc = subprocess.run([PYTHON, "-m", "recipes.n_step_sarsa", "--num-runs", "5", "--num-updates", "50",
                           "--run-dir", str(tmp_path / "w"), "--quiet"], cwd=ROOT, capture_output=True, text=True,
                          timeout=180, env=env)
    assert proc.returncode == 0, proc.stderr
    offline = list((tmp_path / "w" / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(offline) == 1 and offline[0].stat().st_size > 0
    assert not (tmp_path / "home").exists() or not any((tmp_path / "home").rglob("*wandb*"))
