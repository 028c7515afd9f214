#!/usr/bin/env bash
# The experiment runs of the session of 2026-12-18 (fourth), as launched: two chains side by side,
# each a multirun of one job at a time (1 torch thread), from a worktree of code 4ba5028:
#   git worktree add --detach /tmp/exp 4ba5028; rm -rf /tmp/exp/results
#   ln -s /work/main/results /tmp/exp/results; cd /tmp/exp; export PYTHONPATH=/tmp/exp
# The machine was slower than on any earlier day: 89 GFLOP/s on a 1024^2 matmul with 2 threads
# (75 with 1), against 123 in the sessions before and about 300 nominal.
set -u
PY=/work/main/.venv/bin/python
RUN='run_dir=results/paper150/${task.name}/${algorithm.name}/seed${seed}'
# Swimmer-v5, 150-step episodes (the paper's adaptation claim, Fig. 11a): CVAE-MBPO against the
# CVAE without adaptation, seeds 0-2, one algorithm per chain. Stage 1: 4,000 env steps (2,000 of
# them uniform-random, AMPO's), G = 20 (AMPO's swimmer config). Later stages extend the finished
# runs with a larger total_frames ($2), resume=auto.
chain_swimmer() {  # $1: algorithm, $2: total_frames, $3: seeds
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=swimmer \
        algorithm="$1" seed="$3" total_frames="$2" resume=auto "$RUN" \
        hydra.sweep.dir=results/paper150/sweeps/swimmer_"$1" \
        >> results/paper150/sweep_swimmer_"$1".log 2>&1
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
