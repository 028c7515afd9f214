#!/usr/bin/env bash
# One command: set up .venv and run the tests.
#   bash scripts/test.sh            the fast tier: unit tests, doctests, one smoke run (minutes)
#   bash scripts/test.sh --all      both tiers (every algorithm end to end, resume, sweeps), the
#                                   strict docs build and a fresh install outside the checkout
#                                   (scripts/check_install.sh): what CI runs
#   bash scripts/test.sh -m slow    the slow tier alone; other arguments go to pytest
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
if [ "${1:-}" = "--all" ]; then
  shift
  .venv/bin/python -m pytest -m "slow or not slow" "$@"
  bash scripts/docs.sh
  exec bash scripts/check_install.sh
fi
exec .venv/bin/python -m pytest "$@"
