#!/usr/bin/env bash
# Swimmer-v5 (150-step episodes, 10,000 env steps: 2,000 random, AMPO's, then 8,000 of learning)
# for claim (c) and Fig. 11a: cvae_mbpo against cvae_no_adapt at 10 seeds, mbpo and sac at 5; the
# seeds of an algorithm in one process (seeds=[...], bf16, 1 torch thread), a checkpoint every
# epoch (1,000 env steps). From a worktree of a fixed commit (checkpoints are not committed; the
# README says how the worktree keeps them):
#   git worktree add --detach ../exp_<commit> <commit> && cd ../exp_<commit> && export PYTHONPATH=$PWD
#   PY=../main/.venv/bin/python setsid bash results/paper150_swimmer_10seeds/queue.sh chain_a &
# Resume in a later session by running the same chain again (resume=auto): finished seeds are
# skipped, the others go on from their checkpoints. Copy the runs into the main checkout with
#   bash scripts/sync_results.sh ../exp_<commit> results/paper150_swimmer_10seeds
set -u
PY=${PY:-../main/.venv/bin/python}
EXP=results/paper150_swimmer_10seeds
stacked() {  # $1: algorithm, $2: comma-separated seeds
    if ! $PY -c 'import sys; from torchrl_cvae.utils import cpu_multiplies_bf16 as f; sys.exit(not f())'
    then echo "this CPU emulates bfloat16: run these on one with AVX-512 BF16 or AMX" >&2; return 1; fi
    nice -n 19 $PY sota_scripts/cvae_mbpo.py task=swimmer algorithm="$1" "seeds=[$2]" precision=bf16 \
        total_frames=10000 checkpoint_every_epochs=1 threads=1 progress=false resume=auto \
        'run_dir='$EXP'/runs/${algorithm.name}/seed${seed}' \
        >> $EXP/run_"$1"_"${2//,/_}".log 2>&1
}
chain_a() {
    for seeds in 0,1,2,3,4 5,6,7,8,9; do
        for algorithm in cvae_mbpo cvae_no_adapt; do stacked $algorithm $seeds; done
    done
    for algorithm in mbpo sac; do stacked $algorithm 0,1,2,3,4; done
}
if [ "$#" -gt 0 ]; then "$@"; fi
