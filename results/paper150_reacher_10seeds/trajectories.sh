#!/usr/bin/env bash
# Claim (e)'s raw data: for every finished cvae_mbpo and mbpo run of this experiment, the fingertip
# episodes at each kept checkpoint (checkpoint_<steps>.pt, 5,500 to 10,000 env steps), 5
# deterministic episodes each, 2 cm radius, in trajectories/<algorithm>_seed<k>.{json,png,pdf}.
# The checkpoints are not committed and live only in the worktree the runs ran in, so this runs
# there, from its root, as soon as a run has finished; a run that already has its JSON is skipped:
#   PY=../main/.venv/bin/python bash results/paper150_reacher_10seeds/trajectories.sh
# `torchrl-cvae-decide e results/paper150_reacher_10seeds/trajectories/*.json` reads the JSONs.
set -u
PY=${PY:-../main/.venv/bin/python}
EXP=results/paper150_reacher_10seeds
for run in "$EXP"/runs/{cvae_mbpo,mbpo}/seed*; do
    [ -f "$run/status.json" ] || continue
    grep -q '"state": "finished"' "$run/status.json" || continue
    name=$(basename "$(dirname "$run")")_$(basename "$run")
    [ -f "$EXP/trajectories/$name.json" ] && continue
    nice -n 19 $PY -m torchrl_cvae.analysis.plot_reacher_trajectories "$run" \
        --out "$EXP/trajectories" --name "$name" --episodes 5 --radius 0.02
done
