#!/usr/bin/env bash
# Copies the small results of an experiment's runs (R matrices, summaries,
# evaluation logs, curves, configs; never checkpoints) from the runs directory
# into results/<experiment>/<run>/, with the machine it ran on.
#   scripts/experiments/collect.sh fig1      # -> results/fig1_ppo/
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
exp=${1:?usage: collect.sh EXPERIMENT (fig1)}
runs=${CRL_RUNS:-${XDG_CACHE_HOME:-$HOME/.cache}/crl/runs}/$exp
case "$exp" in fig1) dest="$root/results/fig1_ppo" ;; *) dest="$root/results/$exp" ;; esac
mkdir -p "$dest"
for d in "$runs"/*/; do
  name=$(basename "$d")
  [ "$name" = bin ] && continue
  mkdir -p "$dest/$name"
  for f in R.json R.csv summary.json summary.md eval.jsonl config.json run.json success_curves.png R.png; do
    [ -f "$d/$f" ] && cp "$d/$f" "$dest/$name/"
  done
  [ -f "$d/checkpoint/runner.json" ] && python3 -c "
import json,sys; s=json.load(open(sys.argv[1]))
t=s.get('in_task') or {}
print(json.dumps({'tasks_completed': s['completed'], 'global_step': s['global_step'], 'in_task': t.get('index'), 'elapsed_secs': round(s['elapsed_secs'])}))" "$d/checkpoint/runner.json" > "$dest/$name/progress.json"
done
{ echo "collected $(date -u +%FT%TZ) from $runs"; echo "machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores"; echo "commit: $(git -C "$root" rev-parse --short HEAD)"; } > "$dest/COLLECTED.txt"
echo "-> $dest" >&2
