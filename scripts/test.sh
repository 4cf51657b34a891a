#!/usr/bin/env bash
# All tests, from a fresh Debian 12 machine: installs what they need (apt
# packages, Meta-World assets, the Python reference venv), then runs the
# workspace tests in release mode (the RL and physics tests are too slow
# unoptimised), then the DDS Security tests (a build with that feature).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh all
cargo test --workspace --release --locked "$@"
# DDS Security is an opt-in build feature (transport's `security`): its tests.
cargo test --release --locked -p transport --features security --test security "$@"
# ... and the whole graph secured, end to end (crl built with it).
cargo test --release --locked -p crl --features security --test secure_graph "$@"
