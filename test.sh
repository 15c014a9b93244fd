#!/usr/bin/env bash
# Sets up .venv (if needed) and runs the whole test suite on both cores. Extra arguments go to pytest,
# e.g. ./test.sh -m "not slow" for the quick tests only.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bash "$root/scripts/setup.sh"
cd "$root"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 WANDB_MODE=offline WANDB_SILENT=true
exec .venv/bin/python -m pytest -n 2 -m "not benchmark" --durations=25 "$@"
