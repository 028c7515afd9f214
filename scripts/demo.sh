#!/usr/bin/env bash
# One command: set up .venv and run the main job.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python sota_scripts/world_model_demo.py "$@"
