#!/usr/bin/env bash
# Claim (b), Hopper-v5 with 150-step episodes: cvae_mbpo, sac and mbpo, 5 seeds, 30,000 env steps.
# Two chains side by side, one job each (1 torch thread), niced so that interactive work keeps
# priority, from a worktree of a fixed commit whose results/ is a plain folder outside the main
# checkout (checkpoints are not committed, and a re-laid checkout would lose them):
#   git worktree add --detach ../exp_b7a4d8a b7a4d8a && cd ../exp_b7a4d8a && export PYTHONPATH=$PWD
# Resume in a later session by running the same chains again (resume=auto); finished runs are
# skipped. The run directories are copied into the main checkout without their checkpoints.
set -u
PY=${PY:-../main/.venv/bin/python}
RUN='run_dir=results/paper150_hopper/runs/${algorithm.name}/seed${seed}'
hopper() {  # $1: algorithm, $2: comma-separated seeds
    nice -n 19 $PY sota_scripts/cvae_mbpo.py -m hydra/launcher=local hydra.launcher.n_jobs=1 \
        task=hopper algorithm="$1" seed="$2" total_frames=30000 checkpoint_every_epochs=1 \
        resume=auto "$RUN" hydra.sweep.dir=results/paper150_hopper/sweeps/"$1"_"${2//,/_}" \
        >> results/paper150_hopper/sweep_"$1"_"${2//,/_}".log 2>&1
}
chain_a() { hopper sac 0,1,2,3,4; hopper cvae_mbpo 1,3; }
chain_b() { hopper cvae_mbpo 0,2,4; }
# MBPO: its 5 seeds in one process (seeds=[...], 1 torch thread), from a worktree of a later
# commit than b7a4d8a, so that its ensemble trains by MBPO's own stopping rule (the first epoch
# always kept; 2130612 on: the look into MBPO's Reacher seed 4); the other changes since add
# options (stacked seeds, precision, start-state sources) or refactor. Run from the main checkout inside that worktree, on the second core:
#   cd ../exp_77d87c8 && PY=../main/.venv/bin/python bash ../main/results/paper150_hopper/queue.sh chain_c
chain_c() {
    nice -n 19 $PY sota_scripts/cvae_mbpo.py task=hopper algorithm=mbpo 'seeds=[0,1,2,3,4]' \
        total_frames=30000 checkpoint_every_epochs=1 threads=1 progress=false resume=auto "$RUN" \
        >> results/paper150_hopper/run_mbpo_0_1_2_3_4.log 2>&1
}
# After the second shutdown (sac seeds 0-3 finished and copied; the rest lost their checkpoints):
# sac seed 4 again, then chain_b; cvae_mbpo seeds 1 and 3 follow with `hopper cvae_mbpo 1,3`.
chain_d() { hopper sac 4; chain_b; }
if [ "$#" -gt 0 ]; then "$@"; fi
