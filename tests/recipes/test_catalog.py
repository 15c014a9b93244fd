"""``python -m recipes`` / ``./run.sh``: the recipe list by chapter, unknown names, and dispatch to a recipe."""

import os
import re
import shutil
import subprocess
import sys

import pytest

from tests.conftest import PYTHON, ROOT

ENV = {**os.environ, "OMP_NUM_THREADS": "1"}
ENV.pop("RECIPES_PROG", None)


def run(args, cwd=ROOT, env=ENV, timeout=60):
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def recipe_modules(directory=ROOT / "recipes"):
    """Found independently of the catalog: public top-level modules with a main block → their chapter line."""
    found = {}
    for path in directory.glob("*.py"):
        text = path.read_text(encoding="utf-8")
        if not path.stem.startswith("_") and re.search(r"^if __name__ == ['\"]__main__['\"]:", text, re.M):
            m = re.match(r'\s*"""\s*Chapters?\s+(\d+)', text)
            found[path.stem] = f"Chapter {m[1]}:" if m else "Other:"
    return found


def parse_list(out):
    """{heading: [recipe names]} from the listing: headings end with ':', recipe lines are indented."""
    groups, heading = {}, None
    for line in out.splitlines():
        if re.fullmatch(r"(Chapter \d+|Other):", line):
            heading = line
            groups.setdefault(heading, [])
        elif heading and line.startswith("  ") and line.strip():
            groups[heading].append(line.split()[0])
        elif not line.strip():
            continue
        else:
            heading = None
    return groups


def test_list_has_every_recipe_once_under_its_chapter_without_importing_torch():
    code = ("import sys; from recipes.__main__ import main; code = main(['--list']); "
            "assert 'torch' not in sys.modules and 'tyro' not in sys.modules, 'the list imported torch'; "
            "sys.exit(code)")
    proc = run([PYTHON, "-c", code])
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    groups = parse_list(proc.stdout)
    listed = [name for names in groups.values() for name in names]
    expected = recipe_modules()
    assert sorted(listed) == sorted(expected)  # each recipe exactly once, nothing else (common, __init__, ...)
    for heading, names in groups.items():
        assert all(expected[n] == heading for n in names), (heading, names)
    chapters = [int(h.split()[1][:-1]) for h in groups if h != "Other:"]
    assert chapters == sorted(chapters)  # in book order
    assert "value_iteration" in groups["Chapter 3:"] and "ppo" in groups["Chapter 11:"]
    assert "<recipe> --help" in proc.stdout and "./run.sh" in proc.stdout.splitlines()[-1]


def test_each_line_is_name_and_the_docstring_summary():
    proc = run([PYTHON, "-m", "recipes", "--list"])
    lines = {line.split()[0]: line for line in proc.stdout.splitlines() if line.startswith("  ")}
    assert "Double DQN: a' is chosen by the online network θ" in lines["double_dqn"]
    assert lines["double_dqn"].endswith("(§8.1)") and lines["mrp_values"].endswith("(chapters 2-3)")
    assert "Chapter" not in lines["value_iteration"] and "value iteration, V(s) ←" in lines["value_iteration"]


@pytest.mark.parametrize("args", [[], ["--help"], ["-h"], ["--list"]], ids=["none", "--help", "-h", "--list"])
def test_python_entry_prints_the_list(args):
    proc = run([PYTHON, "-m", "recipes", *args])
    assert proc.returncode == 0 and proc.stderr == ""
    assert sorted(n for ns in parse_list(proc.stdout).values() for n in ns) == sorted(recipe_modules())
    assert "python -m recipes <recipe> --help" in proc.stdout


@pytest.mark.skipif(not (ROOT / ".venv" / ".installed").exists(), reason=".venv not set up: run.sh would install")
@pytest.mark.parametrize("flag", ["--help", "-h", "--list"])
def test_run_sh_help_lists_the_recipes(flag):
    proc = run(["bash", str(ROOT / "run.sh"), flag])
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert sorted(n for ns in parse_list(proc.stdout).values() for n in ns) == sorted(recipe_modules())
    assert "./run.sh <recipe> --help" in proc.stdout and "Default command:" in proc.stdout


@pytest.mark.parametrize("name, suggestion", [("dqm", "dqn"), ("double-dqn", "double_dqn"), ("qlearning", "q_learning"),
                                              ("nonexistent", None), ("common", None), ("__init__", None)])
def test_unknown_recipe_is_one_line_exit_2_with_the_closest_names(name, suggestion):
    proc = run([PYTHON, "-m", "recipes", name, "--seed", "1"])
    assert proc.returncode == 2 and proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: unknown recipe '{name}'"), proc.stderr
    assert "--list" in lines[0] and "Traceback" not in proc.stderr
    if suggestion:
        assert f"did you mean {suggestion}" in lines[0]


def test_option_before_the_recipe_is_an_error():
    proc = run([PYTHON, "-m", "recipes", "--quiet"])
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.startswith("error: unknown option '--quiet'") and len(proc.stderr.strip().splitlines()) == 1


def test_run_sh_reports_unknown_recipe_with_its_own_name():
    if not (ROOT / ".venv" / ".installed").exists():  # run.sh would install first; the message is the same
        proc = run([PYTHON, "-m", "recipes", "dqm"], env={**ENV, "RECIPES_PROG": "./run.sh"})
    else:
        proc = run(["bash", str(ROOT / "run.sh"), "dqm"])
    assert proc.returncode == 2
    assert proc.stderr == "error: unknown recipe 'dqm' (did you mean dqn?); run ./run.sh --list to see the recipes\n"


PROBE = '''"""A probe recipe: reports what it sees, optionally through a spawned process, and exits with argv[-1]."""
import multiprocessing as mp
import sys


def square(x):
    return x * x


if __name__ == "__main__":
    print("argv", sys.argv[1:], "argv0", sys.argv[0].endswith("probe.py"), "spec", __spec__.name)
    if "--spawn" in sys.argv:
        with mp.get_context("spawn").Pool(1) as pool:
            print("spawned", pool.map(square, [1, 2, 3]))
    print("to stderr", file=sys.stderr)
    sys.exit(int(sys.argv[-1]) if sys.argv[-1].isdigit() else 0)
'''


@pytest.fixture
def probe_package(tmp_path):
    """A copy of the dispatcher and catalog with a torch-free probe recipe, a no-chapter one and non-recipes."""
    pkg = tmp_path / "recipes"
    (pkg / "common").mkdir(parents=True)
    for rel in ["__init__.py", "__main__.py", "common/__init__.py", "common/catalog.py"]:
        shutil.copy(ROOT / "recipes" / rel, pkg / rel)
    (pkg / "probe.py").write_text(PROBE)
    (pkg / "plain.py").write_text('"""A recipe whose docstring names no chapter."""\n'
                                  'if __name__ == "__main__":\n    pass\n')
    (pkg / "helper.py").write_text('"""Chapter 1: a module without a main block is no recipe."""\n')
    (pkg / "_private.py").write_text('"""Chapter 1: private."""\nif __name__ == "__main__":\n    pass\n')
    (pkg / "common" / "tool.py").write_text('"""Chapter 1: shared."""\nif __name__ == "__main__":\n    pass\n')
    env = {k: v for k, v in ENV.items() if k != "PYTHONPATH"}
    return tmp_path, env


def test_catalog_groups_a_recipe_without_chapter_under_other(probe_package):
    cwd, env = probe_package
    proc = run([PYTHON, "-m", "recipes", "--list"], cwd=cwd, env=env)
    assert proc.returncode == 0
    assert parse_list(proc.stdout) == {"Other:": ["plain", "probe"]}  # not helper, _private, common/tool


@pytest.mark.parametrize("args", [["--spawn", "0"], ["--flag", "3"]], ids=["spawn-exit-0", "exit-3"])
def test_dispatch_is_the_same_as_running_the_module(probe_package, args):
    """argv, __spec__, stdout, stderr, exit status and multiprocessing spawn: as ``python -m recipes.probe``."""
    cwd, env = probe_package
    direct = run([PYTHON, "-m", "recipes.probe", *args], cwd=cwd, env=env)
    dispatched = run([PYTHON, "-m", "recipes", "probe", *args], cwd=cwd, env=env)
    assert (dispatched.returncode, dispatched.stdout, dispatched.stderr) == (
        direct.returncode, direct.stdout, direct.stderr)
    assert direct.returncode == int(args[-1])
    assert f"argv {args!r} argv0 True spec recipes.probe" in direct.stdout
    if "--spawn" in args:
        assert "spawned [1, 4, 9]" in dispatched.stdout


def test_dispatch_runs_a_real_recipe(tmp_path, monkeypatch, capsys):
    """``python -m recipes value_iteration --quiet`` in-process (torch is loaded already: a subprocess would
    spend most of its time importing it; the probe tests above cover the process itself)."""
    from recipes.__main__ import main

    monkeypatch.setattr("sys.argv", ["recipes"])
    # runpy warns on stderr when the module was imported before (another test in this process may have)
    monkeypatch.delitem(sys.modules, "recipes.value_iteration", raising=False)
    code = main(["value_iteration", "--quiet", "--logger", "none", "--run-dir", str(tmp_path / "vi")])
    out = capsys.readouterr()
    assert code == 0 and out.out == "" and out.err == ""
    assert (tmp_path / "vi" / "summary.json").exists()
