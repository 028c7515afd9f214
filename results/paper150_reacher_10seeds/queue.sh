#!/usr/bin/env bash
# Reacher-v5 (150-step episodes, 10,000 env steps: 5,000 random, then 5,000 of learning) at 10
# seeds for the decision rules of claims (a), (c) and (e): cvae_mbpo, mbpo, sac, cvae_no_adapt and
# ampo, seeds 0-4 and then 5-9 of an algorithm in one process (seeds=[...], fp32, 1 torch thread),
# a checkpoint every epoch (1,000 env steps) and a kept copy every 500 env steps from 5,500 on
# (claim (e)'s rule reads the evaluation episodes of those checkpoints). From a worktree of a fixed
# commit (checkpoints are not committed; the README says how the worktree keeps them):
#   git worktree add --detach ../exp_<commit> <commit> && cd ../exp_<commit> && export PYTHONPATH=$PWD
#   PY=../main/.venv/bin/python setsid bash results/paper150_reacher_10seeds/queue.sh chain_a &
# Resume in a later session by running the same chain again (resume=auto): finished seeds are
# skipped, the others go on from their checkpoints. Copy the runs into the main checkout with
#   bash scripts/sync_results.sh ../exp_<commit> results/paper150_reacher_10seeds
set -u
PY=${PY:-../main/.venv/bin/python}
EXP=results/paper150_reacher_10seeds
KEEP='keep_checkpoints_at=[5500,6000,6500,7000,7500,8000,8500,9000,9500,10000]'
stacked() {  # $1: algorithm, $2: comma-separated seeds
    nice -n 19 $PY sota_scripts/cvae_mbpo.py task=reacher algorithm="$1" "seeds=[$2]" \
        total_frames=10000 checkpoint_every_epochs=1 "$KEEP" threads=1 progress=false \
        resume=auto 'run_dir='$EXP'/runs/${algorithm.name}/seed${seed}' \
        >> $EXP/run_"$1"_"${2//,/_}".log 2>&1
}
chain_a() {
    for seeds in 0,1,2,3,4 5,6,7,8,9; do
        for algorithm in cvae_mbpo mbpo sac cvae_no_adapt ampo; do stacked $algorithm $seeds; done
    done
}
# Since 2026-12-24: a new machine between sessions keeps no checkpoint, and five model-based seeds
# in one process run 2-3 hours on one core (MBPO, AMPO and the ablation longer than a session), so
# the model-based algorithms run one seed per process (35-55 minutes each), seed by seed across
# the algorithms, and SAC keeps five seeds in one process. chain_b takes seeds 0-4, chain_c 5-9,
# one chain per core.
single() {  # $1: algorithm, then its seeds, one process each
    local algorithm=$1
    shift
    for seed in "$@"; do
        nice -n 19 $PY sota_scripts/cvae_mbpo.py task=reacher algorithm="$algorithm" seed="$seed" \
            total_frames=10000 checkpoint_every_epochs=1 "$KEEP" threads=1 progress=false \
            resume=auto 'run_dir='$EXP'/runs/${algorithm.name}/seed${seed}' \
            >> $EXP/run_"$algorithm"_"$seed".log 2>&1
    done
}
by_seed() {  # $1: SAC's comma-separated seeds, then the seeds of the model-based algorithms
    stacked sac "$1"
    shift
    for seed in "$@"; do
        for algorithm in cvae_mbpo mbpo cvae_no_adapt ampo; do single $algorithm $seed; done
    done
}
chain_b() { by_seed 0,1,2,3,4 0 1 2 3 4; }
chain_c() { by_seed 5,6,7,8,9 5 6 7 8 9; }
if [ "$#" -gt 0 ]; then "$@"; fi
