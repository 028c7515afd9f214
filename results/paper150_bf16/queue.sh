#!/usr/bin/env bash
# Do the policies learn the same with bfloat16 matmuls (precision=bf16) as in float32? On a CPU
# that multiplies bfloat16 in hardware (AVX-512 BF16 or AMX), where bf16 pays: InvertedPendulum
# (150-step episodes, 5,000 env steps), cvae_mbpo and mbpo, seeds 0-9, five seeds a process, as the
# float32 runs of ../paper150_inverted_pendulum_10seeds ran; Hopper (30,000 env steps), sac, seeds
# 0-4 in one process, against the float32 runs of ../paper150_hopper. fp32 otherwise as those runs:
# 1 torch thread, a checkpoint every epoch. From a worktree of a fixed commit:
#   git worktree add --detach ../exp_<commit> <commit> && cd ../exp_<commit> && export PYTHONPATH=$PWD
#   PY=../main/.venv/bin/python setsid bash results/paper150_bf16/queue.sh chain_a &
# Resume in a later session by running the same chain again (resume=auto). Copy the runs in with
#   bash scripts/sync_results.sh ../exp_<commit> results/paper150_bf16
set -u
PY=${PY:-../main/.venv/bin/python}
EXP=results/paper150_bf16
bf16() {  # $1: task, $2: algorithm, $3: comma-separated seeds, $4: total env steps
    if ! $PY -c 'import sys; from torchrl_cvae.utils import cpu_multiplies_bf16 as f; sys.exit(not f())'
    then echo "this CPU emulates bfloat16: run these on one with AVX-512 BF16 or AMX" >&2; return 1; fi
    nice -n 19 $PY sota_scripts/cvae_mbpo.py task="$1" algorithm="$2" "seeds=[$3]" precision=bf16 \
        total_frames="$4" checkpoint_every_epochs=1 threads=1 progress=false resume=auto \
        'run_dir='$EXP'/runs/${task.name}/${algorithm.name}/seed${seed}' \
        >> $EXP/run_"$1"_"$2"_"${3//,/_}".log 2>&1
}
chain_a() {  # one core
    bf16 inverted_pendulum cvae_mbpo 0,1,2,3,4 5000
    bf16 hopper sac 0,1,2,3,4 30000
    bf16 inverted_pendulum mbpo 0,1,2,3,4 5000
}
chain_b() {  # the other core
    bf16 inverted_pendulum cvae_mbpo 5,6,7,8,9 5000
    bf16 inverted_pendulum mbpo 5,6,7,8,9 5000
}
# The second round (README.md, "Second round: cvae_no_adapt"), one chain per core
chain_c() { bf16 inverted_pendulum cvae_no_adapt 0,1,2,3,4 5000; }
chain_d() { bf16 inverted_pendulum cvae_no_adapt 5,6,7,8,9 5000; }
# The third round (README.md, "Third round: ampo"), one chain per core
chain_e() { bf16 inverted_pendulum ampo 0,1,2,3,4 5000; }
chain_f() { bf16 inverted_pendulum ampo 5,6,7,8,9 5000; }
if [ "$#" -gt 0 ]; then "$@"; fi
