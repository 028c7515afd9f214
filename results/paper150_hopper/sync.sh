#!/usr/bin/env bash
# Copy the runs of this experiment from the worktree they run in (queue.sh) into this checkout:
# run folders without their checkpoints, sweep records and logs, with the worktree's absolute
# path written as the repository root (".") so that no machine path is committed. Then
# regenerate the index: python -m torchrl_cvae.analysis.results_index.
#   bash results/paper150_hopper/sync.sh ../exp_b7a4d8a
set -euo pipefail
src=$(cd "${1:?the worktree the runs are written in}" && pwd)/results/paper150_hopper
dst=$(cd "$(dirname "$0")" && pwd)
(cd "$src" && find runs sweeps sweep_*.log -type f ! -name '*.pt' ! -name '*.tmp' -print0) |
  while IFS= read -r -d '' file; do
    mkdir -p "$dst/$(dirname "$file")" && cp "$src/$file" "$dst/$file"
  done
grep -rlF "$(dirname "$(dirname "$src")")" "$dst" | while read -r file; do
  sed -i "s#$(dirname "$(dirname "$src")")/##g; s#$(dirname "$(dirname "$src")")#.#g" "$file"
done
