#!/usr/bin/env bash
# The main job on its default configuration, from a fresh Debian 12 machine:
# `crl run` = launch_configs/quickstart.yaml, a short R&D sequence through the
# whole ROS 2 node graph over DDS, writing results/quickstart/ (R.json, R.csv,
# summary.md, plots). Pass another launch config to run it instead, e.g.
#   scripts/run.sh launch_configs/easy_rnd_sac.yaml
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh
cargo build --release --locked -p crl
target/release/crl run "$@"
cat results/quickstart/summary.md 2>/dev/null || true
