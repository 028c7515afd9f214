#!/usr/bin/env bash
# The rule of README.md applied to the finished runs, from the repository root: one folder of
# decisions/ per comparison (same_learning.md and .json), and the curves and IQM of both sides
# (aggregate_*/). A comparison whose runs have not all finished stops with their folders named.
#   bash results/paper150_bf16/decide.sh [comparison ...]   (names: $known below; none: all)
set -euo pipefail
PY=${PY:-python}
EXP=results/paper150_bf16
pendulum() {  # $1: algorithm
    local bf16=$EXP/runs/inverted_pendulum/$1 fp32=results/paper150_inverted_pendulum_10seeds/runs/$1
    $PY -m torchrl_cvae.analysis.same_learning "$bf16" --against "$fp32" --steps-to 140 \
        --mean-from 500 --labels bf16 fp32 --out $EXP/decisions/inverted_pendulum_$1
    $PY -m torchrl_cvae.analysis.aggregate "$bf16" "$fp32" --label "$bf16=bf16" --label "$fp32=fp32" \
        --steps 1000 2000 3000 4000 5000 --iqm-at 0.5 1.0 --out $EXP/aggregate_inverted_pendulum_$1
}
inverted_pendulum_cvae_mbpo() { pendulum cvae_mbpo; }
inverted_pendulum_mbpo() { pendulum mbpo; }
inverted_pendulum_cvae_no_adapt() { pendulum cvae_no_adapt; }
inverted_pendulum_ampo() { pendulum ampo; }
hopper_sac() {
    local bf16=$EXP/runs/hopper/sac fp32=results/paper150_hopper/runs/sac
    $PY -m torchrl_cvae.analysis.same_learning "$bf16" --against "$fp32" --mean-return-from 5250 \
        --labels bf16 fp32 --out $EXP/decisions/hopper_sac
    $PY -m torchrl_cvae.analysis.aggregate "$bf16" "$fp32" --label "$bf16=bf16" --label "$fp32=fp32" \
        --steps 5000 10000 20000 30000 --iqm-at 0.5 1.0 --out $EXP/aggregate_hopper_sac
}
known=(inverted_pendulum_cvae_mbpo inverted_pendulum_mbpo hopper_sac
    inverted_pendulum_cvae_no_adapt inverted_pendulum_ampo)
comparisons=("$@")
[ ${#comparisons[@]} -gt 0 ] || comparisons=("${known[@]}")
for comparison in "${comparisons[@]}"; do
    if [[ " ${known[*]} " == *" $comparison "* ]]; then $comparison
    else echo "error: no comparison $comparison (known: ${known[*]})" >&2; exit 2; fi
done
