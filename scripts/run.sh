#!/usr/bin/env bash
# The main job on its default configuration, from a fresh Debian 12 machine:
# the demonstration experiment launch_configs/experiments/demo.yaml (~12 min on
# 2 cores): PPO learns sweep-into, then push-wall, by fine-tuning and by R&D,
# both in parallel; prints the contrast (success per task) and writes
# results/demo/ (summary.md, aggregate.json, curves and plots). It trains even
# where results/demo/runs/ already records the runs (--rerun-recorded: a machine
# without their checkpoints runs them again and says whether each reproduces its
# committed record bit for bit); running it again on the same machine reuses the
# finished runs (in ~/.cache/crl/runs/demo) and only re-aggregates.
# Another argument runs that instead:
#   scripts/run.sh launch_configs/experiments/fig1_ppo.yaml   # an experiment spec
#   scripts/run.sh launch_configs/quickstart.yaml             # the ROS 2 node graph over DDS (crl run)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh
cargo build --release --locked -p crl
if [ $# -eq 0 ]; then
  exec target/release/crl experiment launch_configs/experiments/demo.yaml --rerun-recorded
fi
target=$1
case "$target" in
  */experiments/*) target/release/crl experiment "$target" "${@:2}" ;;
  *) target/release/crl run "$@" ;;
esac
