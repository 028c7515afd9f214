#!/usr/bin/env bash
# The experiment runs of the session of 2026-12-18 (second), as launched: two chains side by side,
# each a multirun of one job at a time (1 torch thread), from a worktree of 11f232d:
#   git worktree add --detach /tmp/exp 11f232d; rm -rf /tmp/exp/results
#   ln -s /work/main/results /tmp/exp/results; cd /tmp/exp; export PYTHONPATH=/tmp/exp
# Reacher: the three algorithms it lacked, 3 seeds, 6,500 env steps (the budget of seeds 1-2 of
# the others). InvertedPendulum: CVAE-MBPO with a rollout gate (beyond the paper), branches up
# to k = 10 steps from the first epoch, against the ungated k = 1 runs of the same seeds.
set -u
PY=/work/main/.venv/bin/python
RUN='run_dir=results/paper150/${task.name}/${algorithm.name}/seed${seed}'
GATED='run_dir=results/paper150/gated/${task.name}/${algorithm.name}_${gate.name}/seed${seed}'
chain_a() {
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=reacher \
        algorithm=ddpg,ampo seed=0,1,2 total_frames=6500 'keep_checkpoints_at=[5500,6000,6500]' \
        resume=auto "$RUN" hydra.sweep.dir=results/paper150/sweeps/reacher_ddpg_ampo \
        > results/paper150/sweep_reacher_ddpg_ampo.log 2>&1
    # Calibration of the Reacher AMPO seed 0 ensemble, and of a CVAE trained on its real buffer.
    $PY sota_scripts/calibrate_world_model.py results/paper150/reacher/ampo/seed0 --train-other \
        --out results/paper150/calibration --name calibration_reacher \
        > results/paper150/calibration/calibration_reacher.log 2>&1
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 \
        task=inverted_pendulum algorithm=cvae_mbpo gate=m2ac seed=0,1,2 \
        'task.rollout_schedule=[1,15,10,10]' total_frames=5000 resume=auto "$GATED" \
        hydra.sweep.dir=results/paper150/sweeps/inverted_pendulum_m2ac \
        > results/paper150/sweep_inverted_pendulum_m2ac.log 2>&1
}
chain_b() {
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=reacher \
        algorithm=cvae_no_adapt seed=0,1,2 total_frames=6500 'keep_checkpoints_at=[5500,6000,6500]' \
        resume=auto "$RUN" hydra.sweep.dir=results/paper150/sweeps/reacher_cvae_no_adapt \
        > results/paper150/sweep_reacher_cvae_no_adapt.log 2>&1
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 \
        task=inverted_pendulum algorithm=cvae_mbpo gate=macura seed=0,1,2 \
        'task.rollout_schedule=[1,15,10,10]' total_frames=5000 resume=auto "$GATED" \
        hydra.sweep.dir=results/paper150/sweeps/inverted_pendulum_macura \
        > results/paper150/sweep_inverted_pendulum_macura.log 2>&1
}
# At 05:20 chain_a was stopped (SIGTERM) during AMPO seed 0: at the machine's speed today (policy
# updates about 2.2x slower than on 2026-12-16) AMPO seeds 1-2 could not finish in the session.
# Its replacement resumes AMPO seed 0 from its 4,000-step checkpoint, calibrates its ensemble,
# then runs one gated seed:
chain_a2() {
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=reacher \
        algorithm=ampo seed=0 total_frames=6500 'keep_checkpoints_at=[5500,6000,6500]' \
        resume=auto "$RUN" hydra.sweep.dir=results/paper150/sweeps/reacher_ampo_seed0 \
        > results/paper150/sweep_reacher_ampo_seed0.log 2>&1
    $PY sota_scripts/calibrate_world_model.py results/paper150/reacher/ampo/seed0 --train-other \
        --out results/paper150/calibration --name calibration_reacher \
        > results/paper150/calibration/calibration_reacher.log 2>&1
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 \
        task=inverted_pendulum algorithm=cvae_mbpo gate=macura seed=0 \
        'task.rollout_schedule=[1,15,10,10]' total_frames=5000 resume=auto "$GATED" \
        hydra.sweep.dir=results/paper150/sweeps/inverted_pendulum_macura_seed0 \
        > results/paper150/sweep_inverted_pendulum_macura_seed0.log 2>&1
}
# At 05:25 chain_b's shell was stopped (its Reacher sweep went on) so that its gated sweep does
# not start: its seed 0 is chain_a2's. chain_b2 waits for the Reacher sweep, then gated seed 1:
chain_b2() {
    while kill -0 "$1" 2>/dev/null; do sleep 30; done  # the pid of chain_b's Reacher sweep
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 \
        task=inverted_pendulum algorithm=cvae_mbpo gate=macura seed=1 \
        'task.rollout_schedule=[1,15,10,10]' total_frames=5000 resume=auto "$GATED" \
        hydra.sweep.dir=results/paper150/sweeps/inverted_pendulum_macura_seed1 \
        > results/paper150/sweep_inverted_pendulum_macura_seed1.log 2>&1
}
# As launched: `bash queue_2026-12-18b.sh` (chain_a and chain_b side by side, at 05:08), then
# `bash queue_2026-12-18b.sh chain_a2` at 05:22 and `bash queue_2026-12-18b.sh chain_b2 6056` at
# 05:25. So chain_a's M2AC sweep and chain_b's MACURA sweep never ran. Finished: Reacher DDPG
# 0-2 (05:17), cvae_no_adapt 0-2 (06:18), AMPO 0 (06:04); the calibration (06:18); MACURA seeds
# 0 and 1 (07:10, 07:14). The aggregates afterwards:
#   python sota_scripts/aggregate.py results/paper150/reacher --out results/paper150/aggregate_reacher \
#       --steps 5500 6000 6500 7000 7500 --curves-from 5250
#   python sota_scripts/aggregate.py results/paper150/inverted_pendulum/cvae_mbpo \
#       results/paper150/gated/inverted_pendulum --out results/paper150/aggregate_gated \
#       --steps 1000 2000 3000 4000 5000 --seeds 0 1 --iqm-at 0.5 1.0
#   python sota_scripts/aggregate.py results/paper150/inverted_pendulum --out results/paper150/aggregate \
#       --steps 1000 2000 3000 4000 5000 --iqm-at 0.5 1.0   # only costs.csv is new
if [ $# -gt 0 ]; then
    "$@"
else
    chain_a &
    chain_b &
    wait
fi
