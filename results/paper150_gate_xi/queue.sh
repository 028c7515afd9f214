#!/usr/bin/env bash
# MACURA's gate threshold ξ (beyond the paper): cvae_mbpo gated by its default signal with
# ξ = 0.3, 3 and 30 (ζ = 95), against ungated runs of the same k, on Hopper-v5 (15,000 env steps)
# and Reacher-v5 (10,000), seeds 0-2 of a variant in one process (seeds=[...], fp32, 1 torch
# thread), a checkpoint every epoch (1,000 env steps). Branches run up to k = 10 steps from the
# first epoch, gated or not ('task.rollout_schedule=[1,15,10,10]'), so the gate is the only
# difference. From a worktree of a fixed commit (checkpoints are not committed; the README says
# how the worktree keeps them):
#   git worktree add --detach ../exp_<commit> <commit> && cd ../exp_<commit> && export PYTHONPATH=$PWD
#   PY=../main/.venv/bin/python setsid bash results/paper150_gate_xi/queue.sh chain_a &
# Resume in a later session by running the same chain again (resume=auto): finished seeds are
# skipped, the others go on from their checkpoints. Copy the runs into the main checkout with
#   bash scripts/sync_results.sh ../exp_<commit> results/paper150_gate_xi
set -u
PY=${PY:-../main/.venv/bin/python}
EXP=results/paper150_gate_xi
variant() {  # $1: task, $2: total env steps, $3: variant name, then its overrides
    local task=$1 frames=$2 name=$3
    shift 3
    nice -n 19 $PY sota_scripts/cvae_mbpo.py task="$task" algorithm=cvae_mbpo 'seeds=[0,1,2]' \
        total_frames="$frames" 'task.rollout_schedule=[1,15,10,10]' variant="$name" "$@" \
        checkpoint_every_epochs=1 threads=1 progress=false resume=auto \
        'run_dir='$EXP'/runs/${task.name}/${algorithm.name}_${variant}/seed${seed}' \
        >> $EXP/run_"$task"_"$name".log 2>&1
}
sweep() {  # $1: task, $2: total env steps
    variant "$1" "$2" ungated
    for xi in 0.3 3 30; do variant "$1" "$2" xi$xi gate=macura gate.xi=$xi; done
}
chain_a() { sweep reacher 10000; sweep hopper 15000; }
# Since 2026-12-25, before any run here: three Hopper seeds cost about 6.9 core-hours as single
# runs (../BUDGET.md), so one process of all three would outlast a session even at twice the
# throughput, and a new machine between sessions keeps no checkpoint; so
# each run is one seed a process (about 2.3 hours on Hopper, 0.5-1.6 on Reacher, by
# ../BUDGET.md), seed by seed across the variants, so that a seed's four variants finish together.
# One chain per core: chain_b (Reacher) on one, chain_c (Hopper) on the other, each started early
# in a session.
single() {  # $1: task, $2: total env steps, $3: seed
    local task=$1 frames=$2 seed=$3 name xi
    for name in ungated xi0.3 xi3 xi30; do
        xi=${name#xi}
        [ "$name" = ungated ] && set -- || set -- gate=macura gate.xi="$xi"
        nice -n 19 $PY sota_scripts/cvae_mbpo.py task="$task" algorithm=cvae_mbpo seed="$seed" \
            total_frames="$frames" 'task.rollout_schedule=[1,15,10,10]' variant="$name" "$@" \
            checkpoint_every_epochs=1 threads=1 progress=false resume=auto \
            'run_dir='$EXP'/runs/${task.name}/${algorithm.name}_${variant}/seed${seed}' \
            >> $EXP/run_"$task"_"$name"_"$seed".log 2>&1
    done
}
chain_b() { for seed in 0 1 2; do single reacher 10000 "$seed"; done; }
chain_c() { for seed in 0 1 2; do single hopper 15000 "$seed"; done; }
if [ "$#" -gt 0 ]; then "$@"; fi
