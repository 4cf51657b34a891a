#!/usr/bin/env bash
# The main job on its default configuration, from a fresh Debian 12 machine.
# For now (until the training graph lands): the environment benchmark of the
# Hard sequence against Python Meta-World, and the scripted experts' success.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh all
cargo build --release --locked -p crl
crl=target/release/crl
$crl env bench --steps 3000
for task in $($crl env tasks); do
  $crl env scripted --task "$task" --goals 50
done
