#!/usr/bin/env bash
# Set-up and the everyday commands. Every command first makes sure .venv holds the
# project and its pinned dependencies (created on first use, refreshed when
# pyproject.toml changes), so a fresh clone needs nothing else.
#   bash run.sh match [spl match options]   default 5v5 realtime match with the meshcat view
#   bash run.sh test [pytest options]       the default test suite (what CI runs)
#   bash run.sh test-slow                   the slow scenario and statistics suites
#   bash run.sh spl ...                     any spl command
set -euo pipefail
cd "$(dirname "$0")"

setup() {
  if [ ! -x .venv/bin/spl ] || [ ! -f .venv/.installed ] || [ pyproject.toml -nt .venv/.installed ]; then
    python3 -c 'import sys; assert sys.version_info >= (3, 11), "Python >= 3.11 is needed"'
    python3 -m venv .venv
    .venv/bin/python -m pip install --quiet --upgrade pip
    .venv/bin/python -m pip install --quiet -e '.[test]'
    touch .venv/.installed
  fi
}

command="${1:-}"
[ $# -gt 0 ] && shift
case "$command" in
  match) setup; exec .venv/bin/spl match "$@" ;;
  test) setup; exec .venv/bin/python -m pytest "$@" ;;
  test-slow) setup; exec .venv/bin/python -m pytest -m slow "$@" ;;
  spl) setup; exec .venv/bin/spl "$@" ;;
  *) echo "usage: bash run.sh match|test|test-slow|spl [args]" >&2; exit 2 ;;
esac
