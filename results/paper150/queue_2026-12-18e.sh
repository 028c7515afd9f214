#!/usr/bin/env bash
# The experiment runs of the session of 2026-12-18 (fifth), as launched: Reacher-v5 AMPO seeds 1
# and 2 (the last gap of the Reacher protocol), two chains side by side, one job each (1 torch
# thread), from a worktree of code 1648cc0:
#   git worktree add --detach /tmp/exp5 1648cc0; rm -rf /tmp/exp5/results
#   ln -s /work/main/results /tmp/exp5/results; cd /tmp/exp5; export PYTHONPATH=/tmp/exp5
# Machine speed at the start: 87 GFLOP/s on a 1024^2 float32 matmul with 1 thread, 128 with 2.
# Same settings as AMPO seed 0 (queue_2026-12-18b.sh): 150-step episodes, 6,500 env steps,
# checkpoints kept at 5,500, 6,000 and 6,500 for the fingertip-trajectory figure.
set -u
PY=/work/main/.venv/bin/python
RUN='run_dir=results/paper150/${task.name}/${algorithm.name}/seed${seed}'
chain_reacher_ampo() {  # $1: seed
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=reacher \
        algorithm=ampo seed="$1" total_frames=6500 'keep_checkpoints_at=[5500,6000,6500]' \
        resume=auto "$RUN" hydra.sweep.dir=results/paper150/sweeps/reacher_ampo_seed"$1" \
        >> results/paper150/sweep_reacher_ampo_seed"$1".log 2>&1
}
# Launched at 13:52:
#   chain_reacher_ampo 1 &  chain_reacher_ampo 2 &
# Then InvertedPendulum-v5 seeds 3 and 4 (5 seeds in all) of the four main algorithms, 5,000 env
# steps as seeds 0-2, one seed per chain, each chain once its AMPO chain is done ($1: the pid of
# its shell). Launched at 13:53:
#   chain_pendulum 12385 3 &  chain_pendulum 12386 4 &
chain_pendulum() {  # $1: pid to wait for, $2: seed
    while kill -0 "$1" 2>/dev/null; do sleep 30; done
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 \
        task=inverted_pendulum algorithm=cvae_mbpo,mbpo,sac,cvae_no_adapt seed="$2" \
        total_frames=5000 resume=auto "$RUN" \
        hydra.sweep.dir=results/paper150/sweeps/inverted_pendulum_seed"$2" \
        >> results/paper150/sweep_inverted_pendulum_seed"$2".log 2>&1
}
# The AMPO runs took about 20 minutes each (not the hour expected), so Reacher-v5 seeds 3 and 4
# of CVAE-MBPO and MBPO (then the ablation and SAC, if time allows) follow the pendulum chains,
# one seed per chain, with the same settings as seeds 0-2 (6,500 env steps, kept checkpoints).
# Launched at 14:07:
#   chain_reacher 12501 3 &  chain_reacher 12500 4 &
chain_reacher() {  # $1: pid to wait for, $2: seed
    while kill -0 "$1" 2>/dev/null; do sleep 30; done
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=reacher \
        algorithm=cvae_mbpo,mbpo,cvae_no_adapt,sac seed="$2" total_frames=6500 \
        'keep_checkpoints_at=[5500,6000,6500]' resume=auto "$RUN" \
        hydra.sweep.dir=results/paper150/sweeps/reacher_seed"$2" \
        >> results/paper150/sweep_reacher_seed"$2".log 2>&1
}
if [ "$#" -gt 0 ]; then "$@"; fi
