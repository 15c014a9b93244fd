#!/usr/bin/env bash
# Sets up .venv (if needed) and runs a recipe. With no arguments: value iteration on the book's
# service-dog MDP, which prints V*, Q* and pi* of Chapter 3.
#   ./run.sh                                   # the service-dog results
#   ./run.sh q_learning --num-runs 100         # any recipe, any flags (see ./run.sh <recipe> --help)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bash "$root/scripts/setup.sh"
cd "$root"
recipe="${1:-value_iteration}"
[ $# -gt 0 ] && shift
exec .venv/bin/python -m "recipes.${recipe}" "$@"
