#!/usr/bin/env bash
# Copy the runs of an experiment (a folder of results/) from the worktree they run in (its queue.sh)
# into this checkout: run folders (runs/ and runs_*/) without their checkpoints, sweep records,
# what was read from the checkpoints there (trajectories/: the checkpoints are not committed) and
# logs, with the worktree's absolute path written as the repository root (".") so that no machine
# path is committed. A run folder that is here already as another run (its first provenance line
# differs: the same seed started over) goes to runs_rerun/ instead, so that no run is overwritten.
# The worktree's README and queue are not copied. Then regenerate the index: python -m
# torchrl_cvae.analysis.results_index.
#   bash scripts/sync_results.sh ../exp_b7a4d8a results/paper150_hopper
set -euo pipefail
experiment=${2:?the experiment folder, e.g. results/paper150_hopper}
worktree=$(cd "${1:?the worktree the runs are written in}" && pwd)
src=$worktree/$experiment
dst=$(cd "$(dirname "$0")/.." && pwd)/$experiment
[ -d "$src" ] || { echo "error: $src does not exist" >&2; exit 2; }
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
written() {  # what the runs wrote: their folders, sweep records, trajectories and logs
  # runs_*: a control's, or runs kept aside (interrupted); trajectories: read from the checkpoints
  for dir in runs runs_* sweeps trajectories; do
    if [ -d "$dir" ]; then find "$dir" -type f ! -name '*.pt' ! -name '*.tmp' -print0; fi
  done
  find . -maxdepth 1 -type f -name '*.log' -printf '%P\0'
}
(cd "$src" && written) | while IFS= read -r -d '' file; do
  to=$(target "$file")
  mkdir -p "$dst/$(dirname "$to")" && cp "$src/$file" "$dst/$to"
done
{ grep -rlF "$worktree" "$dst" || true; } | while read -r file; do  # none: nothing to rewrite
  sed -i "s#$worktree/##g; s#$worktree#.#g" "$file"
done
