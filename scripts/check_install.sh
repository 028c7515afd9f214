#!/usr/bin/env bash
# The package as a user gets it: a fresh virtual environment outside the checkout, a regular
# (not editable) `pip install "<checkout>[pipeline,analysis]"`, then, from a folder that is not
# the checkout, a smoke training run, a two-run sweep with the joblib launcher and the aggregate
# command on its output. Part of `bash scripts/test.sh --all` (what CI runs).
set -euo pipefail
checkout=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -m venv "$work/venv"
pip=("$work/venv/bin/python" -m pip install --quiet -c "$checkout/requirements/constraints.txt")
"${pip[@]}" "torch==2.13.0"
"${pip[@]}" "$checkout[pipeline,analysis]"
bin="$work/venv/bin"
mkdir "$work/user" && cd "$work/user"
export MUJOCO_GL=${MUJOCO_GL:-egl}
"$bin/torchrl-cvae-train" preset=smoke algorithm=sac run_dir=runs/smoke progress=false
"$bin/python" -m torchrl_cvae.pipeline -m hydra/launcher=local preset=smoke \
    algorithm=sac,cvae_mbpo total_frames=200 'run_dir=runs/sweep/${algorithm.name}/seed${seed}' \
    hydra.sweep.dir=sweep
"$bin/torchrl-cvae-aggregate" runs/sweep --out aggregate --reps 200
test -s aggregate/summary.md && test -s runs/sweep/cvae_mbpo/seed0/metrics.csv
echo "check_install: the installed package trains, sweeps and aggregates outside the checkout"
