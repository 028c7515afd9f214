#!/usr/bin/env bash
# The planning runs of docs/pipelines.md: CEM on each world model, 1,500 real steps, 3 seeds,
# one torch thread, from a worktree of a fixed commit; a run whose report exists is skipped.
set -u
PY=${PY:-../main/.venv/bin/python}
for task in inverted_pendulum reacher; do
  for model in cvae ensemble; do
    for seed in 0 1 2; do
      out=results/planning_mpc/runs/$task/$model/seed$seed.json
      [ -f "$out" ] && continue
      OMP_NUM_THREADS=1 nice -n 19 $PY examples/planning_mpc.py --task $task --model $model \
        --seed $seed --out "$out" > "${out%.json}.log" 2>&1
    done
  done
done
