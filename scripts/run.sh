#!/usr/bin/env bash
# One command: set up .venv and run the main job, CVAE-MBPO on InvertedPendulum-v5 (150-step
# episodes). Extra arguments are Hydra overrides, e.g. `bash scripts/run.sh seed=1 task=hopper`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python sota_scripts/cvae_mbpo.py "$@"
