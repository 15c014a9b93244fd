#!/usr/bin/env bash
# Creates .venv at the repository root if it is missing and installs the pinned versions of
# requirements.lock into it; does nothing when .venv already matches the lock (idempotent).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
# GNU Go (chapter 14's reference opponent, Debian package gnugo): installed as root when apt-get is there;
# otherwise the tests that need it are skipped and say why.
if ! command -v gnugo >/dev/null 2>&1 && [ ! -x /usr/games/gnugo ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing GNU Go (apt-get install -y gnugo) ..." >&2
    (apt-get install -y -qq gnugo >/dev/null 2>&1 || (apt-get update -qq && apt-get install -y -qq gnugo >/dev/null 2>&1)) \
      || echo "setup: could not install gnugo; the GNU Go tests will be skipped" >&2
  else
    echo "setup: GNU Go is missing (as root: apt-get install -y gnugo); the GNU Go tests will be skipped" >&2
  fi
fi
stamp=".venv/.installed"
want="$(cat requirements.lock pyproject.toml | sha256sum | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
echo "setup: installing pinned packages into .venv (first run takes a few minutes) ..." >&2
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -r requirements.lock
.venv/bin/python -m pip install --quiet --no-deps -e .
echo "$want" > "$stamp"
echo "setup: done" >&2
