#!/usr/bin/env bash
# The rest of queue.sh's runs in two chains side by side (queue.sh ran them one after another
# until reacher/cvae seed 1; its loop was stopped there and that run went on alone).
#   bash results/planning_mpc/queue2.sh chain_a <pid of reacher/cvae seed 1> &
#   bash results/planning_mpc/queue2.sh chain_b &
set -u
PY=${PY:-../main/.venv/bin/python}
plan() {  # $1 task, $2 model, $3 seed
  out=results/planning_mpc/runs/$1/$2/seed$3.json
  [ -f "$out" ] && return
  OMP_NUM_THREADS=1 nice -n 19 $PY examples/planning_mpc.py --task $1 --model $2 --seed $3 \
    --out "$out" > "${out%.json}.log" 2>&1
}
chain_a() { while kill -0 "$1" 2>/dev/null; do sleep 10; done; plan reacher cvae 2; }
chain_b() { plan reacher ensemble 1; plan reacher ensemble 2; }
"$@"
