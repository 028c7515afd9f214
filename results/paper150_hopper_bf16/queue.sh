#!/usr/bin/env bash
# Claim (b) in bf16: Hopper-v5 with 150-step episodes, 30,000 env steps, cvae_mbpo and mbpo, seeds
# 0-4, one seed a process (a run costs about 3 core-hours here, a session about 3 hours), 1 torch
# thread, a checkpoint every epoch, on a CPU that multiplies bfloat16 in hardware. SAC's five bf16
# seeds are those of ../paper150_bf16/runs/hopper/sac. From a worktree of a fixed commit:
#   git worktree add --detach ../exp_<commit> <commit> && cd ../exp_<commit> && export PYTHONPATH=$PWD
#   PY=../main/.venv/bin/python setsid bash results/paper150_hopper_bf16/queue.sh chain_a &
# Resume in a later session by running the same chain again (resume=auto). Copy the runs in with
#   bash scripts/sync_results.sh ../exp_<commit> results/paper150_hopper_bf16
set -u
PY=${PY:-../main/.venv/bin/python}
EXP=results/paper150_hopper_bf16
single() {  # $1: algorithm, then its seeds, one process each
    local algorithm=$1
    shift
    if ! $PY -c 'import sys; from torchrl_cvae.utils import cpu_multiplies_bf16 as f; sys.exit(not f())'
    then echo "this CPU emulates bfloat16: run these on one with AVX-512 BF16 or AMX" >&2; return 1; fi
    for seed in "$@"; do
        nice -n 19 $PY sota_scripts/cvae_mbpo.py task=hopper algorithm="$algorithm" seed="$seed" \
            precision=bf16 total_frames=30000 checkpoint_every_epochs=1 threads=1 progress=false \
            resume=auto 'run_dir='$EXP'/runs/${algorithm.name}/seed${seed}' \
            >> $EXP/run_"$algorithm"_"$seed".log 2>&1
    done
}
chain_a() { single cvae_mbpo 0 1 2 3 4; }  # one core
chain_b() { single mbpo 0 1 2 3 4; }       # the other
if [ "$#" -gt 0 ]; then "$@"; fi
