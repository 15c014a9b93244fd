#!/usr/bin/env bash
# Sets up .venv (if needed) and runs a recipe. With no arguments: value iteration on the book's
# service-dog MDP, which prints V*, Q* and pi* of Chapter 3.
#   ./run.sh                                   # the service-dog results
#   ./run.sh --list                            # the recipes by chapter (also -h, --help)
#   ./run.sh q_learning --num-runs 100         # any recipe, any flags (see ./run.sh <recipe> --help)
# python -m recipes checks the name (unknown: one line on stderr, exit 2) and runs recipes.<name>.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"
export RECIPES_PROG=./run.sh  # the name the list and the errors tell the user to type
case "${1:-}" in
  -h|--help|--list)  # the list needs only the standard library: no install first
    py=.venv/bin/python
    [ -x "$py" ] || py="$(command -v python3.11 || command -v python3)"
    exec "$py" -m recipes "$@" ;;
esac
bash "$root/scripts/setup.sh"
[ $# -gt 0 ] || set -- value_iteration
exec .venv/bin/python -m recipes "$@"
