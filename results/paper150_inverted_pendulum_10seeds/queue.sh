#!/usr/bin/env bash
# InvertedPendulum-v5 (150-step episodes, 5,000 env steps) with every seed of an algorithm in one
# process (seeds=[...], the SAC updates of the seeds stacked into one batched update; fp32,
# 1 torch thread): seeds 0-4 first, the check that stacking leaves learning unchanged against the
# single-seed runs of ../paper150_inverted_pendulum/; then seeds 5-9, for the 10-seed decision
# rules of claims (a), (c) and (e). From a worktree of a fixed commit whose results/ is a plain
# folder (checkpoints are not committed):
#   git worktree add --detach ../exp_<commit> <commit> && cd ../exp_<commit> && export PYTHONPATH=$PWD
#   PY=../main/.venv/bin/python setsid bash results/paper150_inverted_pendulum_10seeds/queue.sh chain_a &
# Resume in a later session by running the same chain again (resume=auto): finished seeds are
# skipped, the others go on from their checkpoints. Copy the runs into the main checkout with
#   bash scripts/sync_results.sh ../exp_<commit> results/paper150_inverted_pendulum_10seeds
set -u
PY=${PY:-../main/.venv/bin/python}
EXP=results/paper150_inverted_pendulum_10seeds
stacked() {  # $1: algorithm, $2: comma-separated seeds
    nice -n 19 $PY sota_scripts/cvae_mbpo.py task=inverted_pendulum algorithm="$1" "seeds=[$2]" \
        total_frames=5000 checkpoint_every_epochs=1 threads=1 progress=false resume=auto \
        'run_dir='$EXP'/runs/${algorithm.name}/seed${seed}' \
        >> $EXP/run_"$1"_"${2//,/_}".log 2>&1
}
chain_a() {
    for algorithm in cvae_mbpo mbpo sac cvae_no_adapt ampo; do stacked $algorithm 0,1,2,3,4; done
    for algorithm in cvae_mbpo mbpo sac cvae_no_adapt ampo; do stacked $algorithm 5,6,7,8,9; done
}
# As run since 2026-12-22 08:09 UTC (the order of the runs issue: Reacher3D and Pusher before the
# 10-seed runs), with a checkpoint every epoch (chain_a checkpointed every 4th): chain_b, the
# learning-unchanged check's three algorithms; then Reacher3D and Pusher on this core; then
# chain_c, the rest. Run this file from the main checkout inside the worktree, so
# that the runs use its code:
#   cd ../exp_9b9074e && PY=../main/.venv/bin/python bash ../main/$EXP/queue.sh chain_b
chain_b() { for algorithm in cvae_mbpo mbpo sac; do stacked $algorithm 0,1,2,3,4; done; }
chain_c() {
    for algorithm in cvae_no_adapt ampo; do stacked $algorithm 0,1,2,3,4; done
    for algorithm in cvae_mbpo mbpo sac cvae_no_adapt ampo; do stacked $algorithm 5,6,7,8,9; done
}
# The control of the learning-unchanged check: seeds 0-4 of cvae_mbpo one per process, on this
# code and CPU (the committed single-seed runs ran on other code and an AVX-512 CPU), into
# runs_single/; run like chain_b, from the main checkout inside the worktree.
single() {  # $@: seeds of cvae_mbpo, one process each, into runs_single/
    for seed in "$@"; do
        nice -n 19 $PY sota_scripts/cvae_mbpo.py task=inverted_pendulum algorithm=cvae_mbpo \
            seed=$seed total_frames=5000 checkpoint_every_epochs=1 threads=1 progress=false \
            resume=auto 'run_dir='$EXP'/runs_single/${algorithm.name}/seed${seed}' \
            >> $EXP/run_single_cvae_mbpo_$seed.log 2>&1
    done
}
chain_single() { single 0 1 2 3 4; }
# As run since 2026-12-22 10:19 UTC, after a fourth shutdown whose restored machine kept the runs'
# text files but none of their checkpoints (mbpo seeds 0-4 at 1,000 env steps, kept in
# runs_interrupted/2026-12-22_1016/): runs that fit in one session, one chain per core, from the
# main checkout inside the worktree as above (chain_d and chain_e side by side).
chain_d() {
    stacked mbpo 0,1,2,3,4; stacked sac 0,1,2,3,4; stacked cvae_no_adapt 0,1,2,3,4
    stacked sac 5,6,7,8,9; stacked cvae_no_adapt 5,6,7,8,9; stacked ampo 0,1,2,3,4
}
chain_e() { chain_single; stacked cvae_mbpo 5,6,7,8,9; stacked mbpo 5,6,7,8,9; stacked ampo 5,6,7,8,9; }
# Queued at 2026-12-22 13:40 UTC in place of chain_e's last step, to start when its mbpo seeds 5-9 end:
# the control replicated on seeds 5-9 (the rule stated in README.md before these runs), then ampo
# seeds 5-9.
chain_f() { single 5 6 7 8 9; stacked ampo 5,6,7,8,9; }
# Queued at 14:16 UTC in place of chain_d's last step, to start when its cvae_no_adapt seeds 5-9
# end: seeds 9 and 8 of the control on the other core (chain_f skips them once they have finished),
# then ampo seeds 0-4.
chain_g() { single 9 8; stacked ampo 0,1,2,3,4; }
if [ "$#" -gt 0 ]; then "$@"; fi
