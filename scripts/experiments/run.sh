#!/usr/bin/env bash
# Starts or continues experiments (launch_configs/experiments/<name>.yaml) in
# the background at nice 19, one spec after the other, each with --jobs
# (default: the core count). Run it again after any interruption: finished
# runs are skipped, stopped ones resume from their checkpoints.
#   scripts/experiments/run.sh fig1_ppo fig2_ppo_slice table1_hard_ppo
#   crl experiment launch_configs/experiments/fig1_ppo.yaml --status
#   tail -f ~/.cache/crl/runs/driver.log
# When they finish, each writes results/<name>/ (commit those); at any time
#   crl experiment launch_configs/experiments/<name>.yaml --aggregate
# writes what has finished so far.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
[ $# -gt 0 ] || { echo "usage: $0 EXPERIMENT... (names in launch_configs/experiments/)" >&2; exit 2; }
specs=()
for n in "$@"; do
  f="launch_configs/experiments/$n.yaml"
  [ -f "$f" ] || { echo "no experiment $f" >&2; exit 2; }
  specs+=("$f")
done
runs=${CRL_RUNS:-${XDG_CACHE_HOME:-$HOME/.cache}/crl/runs}
mkdir -p "$runs/bin"
cargo build --release --locked -p crl >&2
# The driver uses a copy of the binary: rebuilding the checkout changes nothing it runs.
bin="$runs/bin/crl-driver-$(git rev-parse --short=12 HEAD)"
cp target/release/crl "$bin.partial" && mv "$bin.partial" "$bin"
jobs=${JOBS:-$(nproc)}
# --upgrade-configs: a run started by an older binary resumes when its stored config
# lacks only fields added since (they take their defaults; recorded per run in
# provenance.json, the old file kept); any other difference still stops it.
nohup nice -n 19 bash -c 'bin=$1; jobs=$2; shift 2; for s in "$@"; do "$bin" experiment "$s" --jobs "$jobs" --upgrade-configs || echo "$s: some runs failed" >&2; done' \
  _ "$bin" "$jobs" "${specs[@]}" >> "$runs/driver.log" 2>&1 &
echo "started (driver pid $!): ${specs[*]}, $jobs at a time; log $runs/driver.log" >&2
