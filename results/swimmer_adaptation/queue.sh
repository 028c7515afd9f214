#!/usr/bin/env bash
# The Swimmer runs of this experiment, as launched in the session of 2026-12-18 (fourth): two
# chains side by side, each a multirun of one job at a time (1 torch thread), from a worktree of
# code 4ba5028 whose results/ was a link to the main checkout's results/, with PYTHONPATH set to
# the worktree and the main checkout's .venv:
#   git worktree add --detach ../exp 4ba5028; rm -rf ../exp/results
#   ln -s "$PWD/results" ../exp/results; cd ../exp; export PYTHONPATH=$PWD
# Only the paths differ from the script as launched: the runs went to
# results/paper150/swimmer/<algorithm>/seed<k>, the sweep folders and logs to results/paper150/;
# they are now in this folder (runs/, sweeps/, sweep_*.log). The original file:
#   git show b7a4d8a:results/paper150/queue_2026-12-18d.sh
# The machine (host "vm", 2 cores) was slower than on any earlier day: 89 GFLOP/s on a 1024^2
# matmul with 2 threads (75 with 1), against 123 in the sessions before and about 300 nominal.
set -u
PY=${PY:-python}  # as launched: the main checkout's .venv/bin/python
RUN='run_dir=results/swimmer_adaptation/runs/${algorithm.name}/seed${seed}'
# Swimmer-v5, 150-step episodes (the paper's adaptation claim, Fig. 11a): CVAE-MBPO against the
# CVAE without adaptation, seeds 0-2, one algorithm per chain. Stage 1: 4,000 env steps (2,000 of
# them uniform-random, AMPO's), G = 20 (AMPO's swimmer config). Later stages extend the finished
# runs with a larger total_frames ($2), resume=auto.
chain_swimmer() {  # $1: algorithm, $2: total_frames, $3: seeds
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=swimmer \
        algorithm="$1" seed="$3" total_frames="$2" resume=auto "$RUN" \
        hydra.sweep.dir=results/swimmer_adaptation/sweeps/swimmer_"$1" \
        >> results/swimmer_adaptation/sweep_swimmer_"$1".log 2>&1
}
# Launched at 11:18:
#   chain_swimmer cvae_mbpo 4000 0,1,2 &  chain_swimmer cvae_no_adapt 4000 0,1,2 &
# Stage 2: each chain, once its stage 1 is done ($1: the pid of its shell), extends its three
# runs. Launched at 11:34 for 7,500 env steps; at 11:57, when a 4,000-step run had taken about
# 17 minutes, the waiting shells were stopped and relaunched for 6,500, so that all three seeds
# fit the session:
#   chain_extend 2485 cvae_mbpo 6500 0,1,2 &  chain_extend 2487 cvae_no_adapt 6500 0,1,2 &
chain_extend() {
    while kill -0 "$1" 2>/dev/null; do sleep 30; done
    chain_swimmer "$2" "$3" "$4"
}
if [ "$#" -gt 0 ]; then "$@"; fi
