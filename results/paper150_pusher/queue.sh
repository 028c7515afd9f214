#!/usr/bin/env bash
# Pusher (150-step episodes, 15,000 env steps: 5,000 random, then 10,000 of learning) for Fig. 9
# and claim (a): cvae_mbpo, mbpo, sac and cvae_no_adapt, seeds 0-4 of an algorithm in one process
# (seeds=[...], fp32, 1 torch thread), a checkpoint every epoch (150 env steps). From a worktree of
# a fixed commit (checkpoints are not committed; the README says how the worktree keeps them):
#   git worktree add --detach ../exp_<commit> <commit> && cd ../exp_<commit> && export PYTHONPATH=$PWD
#   PY=../main/.venv/bin/python setsid bash results/paper150_pusher/queue.sh chain_a &
# Resume in a later session by running the same chain again (resume=auto): finished seeds are
# skipped, the others go on from their checkpoints. Copy the runs into the main checkout with
#   bash scripts/sync_results.sh ../exp_<commit> results/paper150_pusher
set -u
PY=${PY:-../main/.venv/bin/python}
EXP=results/paper150_pusher
stacked() {  # $1: algorithm, $2: comma-separated seeds
    nice -n 19 $PY sota_scripts/cvae_mbpo.py task=pusher algorithm="$1" "seeds=[$2]" \
        total_frames=15000 checkpoint_every_epochs=1 threads=1 progress=false resume=auto \
        'run_dir='$EXP'/runs/${algorithm.name}/seed${seed}' \
        >> $EXP/run_"$1"_"${2//,/_}".log 2>&1
}
chain_a() { for algorithm in cvae_mbpo mbpo sac cvae_no_adapt; do stacked $algorithm 0,1,2,3,4; done; }
# Since 2026-12-24: five model-based seeds in one process would run about 4 hours on one core, longer
# than a session, and a new machine between sessions keeps no checkpoint; so the model-based
# algorithms run one seed per process (64-105 minutes each at Reacher's cost per env step), seed
# by seed across the algorithms, and SAC keeps its five seeds in one process (under an hour).
# One chain per core: chain_b here, the other task's chain_b on the other core.
single() {  # $1: algorithm, then its seeds, one process each
    local algorithm=$1
    shift
    for seed in "$@"; do
        nice -n 19 $PY sota_scripts/cvae_mbpo.py task=pusher algorithm="$algorithm" seed="$seed" \
            total_frames=15000 checkpoint_every_epochs=1 threads=1 progress=false resume=auto \
            'run_dir='$EXP'/runs/${algorithm.name}/seed${seed}' \
            >> $EXP/run_"$algorithm"_"$seed".log 2>&1
    done
}
chain_b() {
    stacked sac 0,1,2,3,4
    for seed in 0 1 2 3 4; do
        for algorithm in cvae_mbpo mbpo cvae_no_adapt; do single $algorithm $seed; done
    done
}
if [ "$#" -gt 0 ]; then "$@"; fi
