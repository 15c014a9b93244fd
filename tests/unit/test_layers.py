"""The lint and the import-layer contracts of pyproject.toml ([tool.ruff], [tool.importlinter]) hold, so that
./test.sh checks what .ci/run checks: envs -> modules -> recipes.common -> recipes -> benchmarks, tests import no
benchmark but from tests/benchmarks."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT


def executable(name: str) -> str | None:
    """The venv's own (beside this interpreter), else one on PATH."""
    here = Path(sys.executable).parent / name
    return str(here) if here.is_file() else shutil.which(name)


@pytest.mark.parametrize("name, args", [("ruff", ["check", "."]), ("lint-imports", [])])
def test_the_check_passes(name, args):
    exe = executable(name)
    if exe is None:
        pytest.skip(f"{name} is not installed (the test extras of pyproject.toml; scripts/setup.sh installs them)")
    proc = subprocess.run([exe, *args], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"{name} {' '.join(args)} failed:\n{proc.stdout[-6000:]}\n{proc.stderr[-3000:]}"
