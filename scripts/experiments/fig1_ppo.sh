#!/usr/bin/env bash
# Figure 1 of the paper, PPO: sweep-into -> push-wall -> window-close, fine-tuning
# and R&D (whose reset online learners also give each task's from-scratch curve),
# 3M env steps per task, seeds 0-2 (override with SEEDS="0 1 2 3").
#
# Starts every run that is not finished, or continues it from its last checkpoint
# (one at every evaluation, i.e. every 150k env steps), in the background at
# nice 19, at most JOBS at a time (default: the core count). Run it again after
# any interruption: finished runs return at once, interrupted ones continue.
# Runs live outside the work tree in $CRL_RUNS/fig1 (default ~/.cache/crl/runs);
# `scripts/experiments/collect.sh fig1` copies their small results to results/fig1_ppo/.
#
#   scripts/experiments/fig1_ppo.sh          # start / continue, returns at once
#   tail -f ~/.cache/crl/runs/fig1/*.log     # progress
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
runs=${CRL_RUNS:-${XDG_CACHE_HOME:-$HOME/.cache}/crl/runs}/fig1
seeds=${SEEDS:-"0 1 2"}
jobs=${JOBS:-$(nproc)}
mkdir -p "$runs/bin"
cargo build --release --locked -p crl >&2
# The runs use a copy of the binary, so rebuilding the checkout never changes a running run.
bin="$runs/bin/crl-$(git rev-parse --short HEAD)"
cp target/release/crl "$bin"
list=()
for seed in $seeds; do
  for m in rnd finetune; do list+=("$m $seed"); done
done
printf '%s\n' "${list[@]}" > "$runs/queue.txt"
nohup nice -n 19 bash -c '
  xargs -P "$1" -L 1 bash -c "out=$2/\$0_ppo_s\$1; mkdir -p \$out; \"$3\" sequence launch_configs/fig1_\$0_ppo.yaml --out \$out --seed \$1 >> \$out.log 2>&1 || echo \"\$0 s\$1 failed: see \$out.log\" >&2" < "$2/queue.txt"
' _ "$jobs" "$runs" "$bin" >> "$runs/driver.log" 2>&1 &
echo "fig1: ${#list[@]} runs (seeds: $seeds), $jobs at a time, in $runs (driver pid $!)" >&2
