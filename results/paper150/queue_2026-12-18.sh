#!/usr/bin/env bash
# The experiment runs of 2026-12-18, as launched; each sweep runs 2 jobs side by side (1 torch
# thread each).
# Part 1, from the main checkout at cb5585d. Its ampo seed 2 job started after the tree had
# gained a config key its already-imported code did not know, and was refused (config error).
cd /work/main
source .venv/bin/activate
python sota_scripts/cvae_mbpo.py -m hydra/launcher=local seed=0,1,2 task=inverted_pendulum \
    algorithm=ampo,ddpg total_frames=5000 resume=auto \
    'run_dir=results/paper150/${task.name}/${algorithm.name}/seed${seed}' \
    hydra.sweep.dir=results/paper150/sweeps/inverted_pendulum_ampo_ddpg \
    > results/paper150/sweep_inverted_pendulum_ampo_ddpg.log 2>&1
# Part 2, from a worktree of addd8b7 (git worktree add --detach /tmp/exp addd8b7; results/
# linked to the main checkout's; PYTHONPATH=/tmp/exp), the two sweeps side by side:
python sota_scripts/cvae_mbpo.py -m hydra/launcher=local seed=2 task=inverted_pendulum \
    algorithm=ampo total_frames=5000 resume=auto \
    'run_dir=results/paper150/${task.name}/${algorithm.name}/seed${seed}' \
    hydra.sweep.dir=results/paper150/sweeps/inverted_pendulum_ampo_seed2 \
    > results/paper150/sweep_inverted_pendulum_ampo_seed2.log 2>&1 &  # in the background
python sota_scripts/cvae_mbpo.py -m hydra/launcher=local algorithm=mbpo,cvae_mbpo,sac \
    seed=1,2 task=reacher total_frames=7500 'keep_checkpoints_at=[5500,6000,6500,7000,7500]' \
    resume=auto 'run_dir=results/paper150/${task.name}/${algorithm.name}/seed${seed}' \
    hydra.sweep.dir=results/paper150/sweeps/reacher_seeds12 \
    > results/paper150/sweep_reacher_seeds12.log 2>&1
# Part 3: at 02:01 the Reacher sweep above was stopped (kill -9), its MBPO runs at 6,000 env steps:
# at that pace the six runs could not finish within the session. The budget of seeds 1 and 2
# became 6,500 env steps; the MBPO runs resumed exactly from their kept checkpoint_6000.pt,
# copied to checkpoint.pt (their last regular checkpoint was at 4,000), the others started anew:
for s in 1 2; do
    cp results/paper150/reacher/mbpo/seed$s/checkpoint_6000.pt results/paper150/reacher/mbpo/seed$s/checkpoint.pt
done
python sota_scripts/cvae_mbpo.py -m hydra/launcher=local algorithm=mbpo,cvae_mbpo,sac \
    seed=1,2 task=reacher total_frames=6500 'keep_checkpoints_at=[5500,6000,6500]' \
    resume=auto 'run_dir=results/paper150/${task.name}/${algorithm.name}/seed${seed}' \
    hydra.sweep.dir=results/paper150/sweeps/reacher_seeds12_6500 \
    > results/paper150/sweep_reacher_seeds12_6500.log 2>&1
