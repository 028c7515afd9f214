#!/usr/bin/env bash
# Copy the runs of this experiment from the worktree they run in (queue.sh) into this checkout:
# run folders without their checkpoints, sweep records and logs, with the worktree's absolute
# path written as the repository root (".") so that no machine path is committed. A run folder
# that is here already as another run (its first provenance line differs: the same seed started
# over) goes to runs_rerun/ instead, so that no run is overwritten. Then regenerate the index:
# python -m torchrl_cvae.analysis.results_index.
#   bash results/paper150_hopper/sync.sh ../exp_b7a4d8a
set -euo pipefail
src=$(cd "${1:?the worktree the runs are written in}" && pwd)/results/paper150_hopper
dst=$(cd "$(dirname "$0")" && pwd)
target() {  # where a file of the worktree goes here
  local file=$1 run
  case "$file" in
    runs/*/seed*/*)
      run=$(dirname "$file")
      # the start time of the first provenance line (its paths are rewritten here, below)
      if [ -f "$dst/$run/provenance.jsonl" ] &&
         [ "$(head -1 "$dst/$run/provenance.jsonl" | grep -o '"time": "[^"]*"')" != \
           "$(head -1 "$src/$run/provenance.jsonl" | grep -o '"time": "[^"]*"')" ]; then
        echo "runs_rerun/${file#runs/}"; return
      fi ;;
  esac
  echo "$file"
}
(cd "$src" && find runs sweeps sweep_*.log -type f ! -name '*.pt' ! -name '*.tmp' -print0) |
  while IFS= read -r -d '' file; do
    to=$(target "$file")
    mkdir -p "$dst/$(dirname "$to")" && cp "$src/$file" "$dst/$to"
  done
grep -rlF "$(dirname "$(dirname "$src")")" "$dst" | while read -r file; do
  sed -i "s#$(dirname "$(dirname "$src")")/##g; s#$(dirname "$(dirname "$src")")#.#g" "$file"
done
