#!/usr/bin/env bash
# SAC's and PPO's gradient updates on a GPU (issue 17): builds rl with
# --features cuda, runs the candle updates' parity tests on the GPU against
# the fused CPU kernels (crates/rl/tests/candle.rs and candle_ppo.rs with
# CRL_TEST_DEVICE), then `rl-bench --compare-device` (SAC's parity after
# 1-200 updates, then SAC updates/s per batch and the PPO epoch on the fused
# CPU kernels and on the GPU in the same run). Needs the CUDA toolkit (nvcc: candle compiles its kernels with it)
# and a GPU; rl has no MuJoCo or DDS dependency, so nothing else is needed.
# A few minutes, most of it compiling.
#   scripts/bench/gpu.sh [DEVICE] [OUT]     defaults: cuda:0, results/bench/gpu
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
dev=${1:-cuda:0}
out=${2:-results/bench/gpu}
mkdir -p "$out"
command -v nvcc > /dev/null || { echo "gpu.sh: nvcc not found (install the CUDA toolkit; candle's kernels compile with it)" >&2; exit 2; }
{
  echo "date: $(date -u +%FT%TZ)"
  echo "commit: $(git rev-parse HEAD)$(git diff --quiet || echo ' (modified)')"
  echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //') ($(nproc) cores)"
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | sed 's/^/gpu: /'
  nvcc --version | tail -1 | sed 's/^/nvcc: /'
} | tee "$out/machine.txt"
cargo build --release --locked -p rl --features cuda --bins --tests 2>&1 | tail -3
CRL_TEST_DEVICE=$dev cargo test --release --locked -p rl --features cuda --test candle --test candle_ppo 2>&1 | tee "$out/parity.txt"
target/release/rl-bench --compare-device "$dev" --batches 64,256,1024,4096 --seconds 3 2>&1 | tee "$out/bench.txt"
echo "gpu.sh: wrote $out/{machine,parity,bench}.txt" >&2
