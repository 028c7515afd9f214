#!/usr/bin/env bash
# The experiment runs of the session of 2026-12-18 (third), as launched: chains side by side, each
# a multirun of one job at a time (1 torch thread), from worktrees:
#   git worktree add --detach /tmp/exp <commit>; rm -rf /tmp/exp/results
#   ln -s /work/main/results /tmp/exp/results; cd /tmp/exp; export PYTHONPATH=/tmp/exp
set -u
PY=/work/main/.venv/bin/python
RUN='run_dir=results/paper150/${task.name}/${algorithm.name}/seed${seed}'
GATED='run_dir=results/paper150/gated/${task.name}/${algorithm.name}_${gate.name}/seed${seed}'
# Hopper (code 49f4d55), the budget this CPU allows: 5,000 random steps (MBPO's) + 2,000 learning
# steps. CVAE-MBPO ungated (MBPO's schedule: k = 1 before epoch 20), its calibration against an
# ensemble trained on the same real buffer, then the same seed with MACURA's gate (k <= 10).
chain_hopper() {
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=hopper \
        algorithm=cvae_mbpo seed=0 total_frames=7000 resume=auto "$RUN" \
        hydra.sweep.dir=results/paper150/sweeps/hopper_cvae_mbpo \
        > results/paper150/sweep_hopper_cvae_mbpo.log 2>&1
    $PY sota_scripts/calibrate_world_model.py results/paper150/hopper/cvae_mbpo/seed0 --train-other \
        --out results/paper150/calibration --name calibration_hopper \
        > results/paper150/calibration/calibration_hopper.log 2>&1
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=hopper \
        algorithm=cvae_mbpo gate=macura seed=0 'task.rollout_schedule=[1,15,10,10]' \
        total_frames=7000 resume=auto "$GATED" \
        hydra.sweep.dir=results/paper150/sweeps/hopper_macura \
        > results/paper150/sweep_hopper_macura.log 2>&1
}
# InvertedPendulum (code 4a640f6): the ungated control of the gated runs of 2026-12-18 (second):
# the same branch length, k = 10 from the first epoch, and no gate, seeds 0-1.
K10='run_dir=results/paper150/k10/${task.name}/${algorithm.name}/seed${seed}'
chain_k10() {
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 \
        task=inverted_pendulum algorithm=cvae_mbpo seed=0,1 variant=k10 \
        'task.rollout_schedule=[1,15,10,10]' total_frames=5000 resume=auto "$K10" \
        hydra.sweep.dir=results/paper150/sweeps/inverted_pendulum_k10 \
        > results/paper150/sweep_inverted_pendulum_k10.log 2>&1
}
# InvertedPendulum (code 0525c1e): MACURA's gate on the CVAE's decoder variance (the CVAE signal
# that flagged the worst errors best in calibration), k <= 10, seeds 0-1, after chain_k10 ($1: the
# pid of its shell).
GATED_DV='run_dir=results/paper150/gated/${task.name}/${algorithm.name}_${gate.name}_${gate.signal}/seed${seed}'
chain_dv() {
    while kill -0 "$1" 2>/dev/null; do sleep 30; done
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 \
        task=inverted_pendulum algorithm=cvae_mbpo gate=macura gate.signal=decoder_variance \
        seed=0,1 'task.rollout_schedule=[1,15,10,10]' total_frames=5000 resume=auto "$GATED_DV" \
        hydra.sweep.dir=results/paper150/sweeps/inverted_pendulum_macura_dv \
        > results/paper150/sweep_inverted_pendulum_macura_dv.log 2>&1
}
# Reacher (code 1a31861: rollouts in chunks, a gate computes only its signal): MACURA's gate on
# the decoder variance, k <= 10, seed 0, 6,500 env steps, after chain_hopper ($1: its shell's pid).
chain_reacher() {
    while kill -0 "$1" 2>/dev/null; do sleep 30; done
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=reacher \
        algorithm=cvae_mbpo gate=macura gate.signal=decoder_variance seed=0 \
        'task.rollout_schedule=[1,15,10,10]' total_frames=6500 resume=auto "$GATED_DV" \
        hydra.sweep.dir=results/paper150/sweeps/reacher_macura_dv \
        > results/paper150/sweep_reacher_macura_dv.log 2>&1
}
# At 08:45 chain_hopper's and chain_reacher's shells were stopped while the Hopper calibration ran
# (it went on), so that Reacher runs before Hopper's gated run. chain_after_calibration waits for
# the calibration ($1: its pid), then runs, from code b9a152e (rollouts and gated rollouts in
# chunks, a gate computes only its signal), the Reacher run of chain_reacher, then the Hopper run
# of chain_hopper:
chain_after_calibration() {
    while kill -0 "$1" 2>/dev/null; do sleep 30; done
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=reacher \
        algorithm=cvae_mbpo gate=macura gate.signal=decoder_variance seed=0 \
        'task.rollout_schedule=[1,15,10,10]' total_frames=6500 resume=auto "$GATED_DV" \
        hydra.sweep.dir=results/paper150/sweeps/reacher_macura_dv \
        > results/paper150/sweep_reacher_macura_dv.log 2>&1
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=hopper \
        algorithm=cvae_mbpo gate=macura seed=0 'task.rollout_schedule=[1,15,10,10]' \
        total_frames=7000 resume=auto "$GATED" \
        hydra.sweep.dir=results/paper150/sweeps/hopper_macura \
        > results/paper150/sweep_hopper_macura.log 2>&1
}
# At 09:20 the Hopper calibration had found the CVAE's decoder variance its best signal by far
# (AUROC 0.89-0.96), and the CVAE's default gate signal became decoder_variance (code 1055889). The
# waiting shells of chain_dv and chain_after_calibration were stopped (the Reacher run went on),
# so that Hopper's gated run uses that signal and comes before InvertedPendulum's:
chain_hopper_dv() {  # $1: the pid of chain_k10's shell
    while kill -0 "$1" 2>/dev/null; do sleep 30; done
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 task=hopper \
        algorithm=cvae_mbpo gate=macura gate.signal=decoder_variance seed=0 \
        'task.rollout_schedule=[1,15,10,10]' total_frames=7000 resume=auto "$GATED_DV" \
        hydra.sweep.dir=results/paper150/sweeps/hopper_macura_dv \
        > results/paper150/sweep_hopper_macura_dv.log 2>&1
}
chain_ip_dv() {  # $1: the pid of the Reacher run
    while kill -0 "$1" 2>/dev/null; do sleep 30; done
    $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 \
        task=inverted_pendulum algorithm=cvae_mbpo gate=macura gate.signal=decoder_variance \
        seed=0,1 'task.rollout_schedule=[1,15,10,10]' total_frames=5000 resume=auto "$GATED_DV" \
        hydra.sweep.dir=results/paper150/sweeps/inverted_pendulum_macura_dv \
        > results/paper150/sweep_inverted_pendulum_macura_dv.log 2>&1
}
# As launched: chain_hopper at 08:00, chain_k10 at 08:03, chain_dv at 08:08, chain_reacher at 08:27
# (both stopped at 08:45 before their runs began), chain_after_calibration at 08:45 (its shell
# stopped at 09:20, after its Reacher run had begun), chain_hopper_dv and chain_ip_dv at 09:21.
# Finished: Hopper ungated (08:42), the Hopper calibration (09:07), k = 10 seeds 0 (08:47) and 1
# (09:23), Reacher gated (09:42), Hopper gated (09:58), InvertedPendulum gated seed 0 (10:13).
# chain_ip_dv's seed 1 was stopped (SIGTERM) at 10:14, at 0 env steps, and its folder removed:
# it is for the next session. The aggregates afterwards: the README's "Gated rollouts against
# ungated ones".
if [ $# -gt 0 ]; then
    "$@"
fi
