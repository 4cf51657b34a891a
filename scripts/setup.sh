#!/usr/bin/env bash
# One-stop, idempotent set-up on Debian 12. Each step is skipped when already done.
#   scripts/setup.sh            everything the main job needs (deps, assets)
#   scripts/setup.sh all        that plus what the tests use: the Python reference
#                               venv, and iproute2, nftables, Slurm + munge (testbed)
#   scripts/setup.sh deps|assets|ref|testbed   one step
# Paths (override with environment variables):
#   CRL_METAWORLD_ASSETS  Meta-World assets   (default ~/.cache/crl/metaworld-3.1.1/assets)
#   CRL_REF_VENV          reference venv      (default ~/.cache/crl/ref-venv)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cache=${XDG_CACHE_HOME:-$HOME/.cache}/crl
assets=${CRL_METAWORLD_ASSETS:-$cache/metaworld-3.1.1/assets}
venv=${CRL_REF_VENV:-$cache/ref-venv}
log() { echo "[setup] $*" >&2; }

need_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

deps() {
  # cyclonedds-tools: ddsperf, the reference `crl bench act` measures alongside.
  # libegl-dev, libegl-mesa0, libgl1-mesa-dri: offscreen MuJoCo rendering without a window
  # (crates/render; Mesa's software GL without a GPU); ffmpeg: its videos.
  local pkgs=(libmujoco-dev pkg-config python3-venv python3-pip ca-certificates fonts-dejavu-core cyclonedds-tools
    libegl-dev libegl-mesa0 libgl1-mesa-dri ffmpeg)
  local missing=()
  for p in "${pkgs[@]}"; do dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p"); done
  if [ ${#missing[@]} -gt 0 ]; then
    log "apt-get install ${missing[*]}"
    need_root apt-get update -qq
    DEBIAN_FRONTEND=noninteractive need_root apt-get install -y -qq "${missing[@]}" >/dev/null
  fi
  if ! command -v cargo >/dev/null; then
    log "cargo not found: install the Rust toolchain (rustup) first"; exit 1
  fi
  log "deps ok (libmujoco $(dpkg-query -W -f='${Version}' libmujoco-dev))"
}

fetch_assets() {
  if [ -f "$assets/.complete" ]; then log "assets ok ($assets)"; return; fi
  log "fetching Meta-World assets from the metaworld==3.1.1 wheel into $assets"
  local tmp; tmp=$(mktemp -d)
  python3 -m pip download --quiet --no-deps --only-binary=:all: -d "$tmp" metaworld==3.1.1
  python3 - "$tmp"/metaworld-3.1.1-*.whl "$assets" <<'PY'
import os, sys, zipfile, shutil
wheel, dest = sys.argv[1], sys.argv[2]
tmp = dest + ".partial"
shutil.rmtree(tmp, ignore_errors=True)
with zipfile.ZipFile(wheel) as z:
    names = [n for n in z.namelist() if n.startswith("metaworld/assets/") and not n.endswith("/")]
    for n in names:
        out = os.path.join(tmp, n[len("metaworld/assets/"):])
        os.makedirs(os.path.dirname(out), exist_ok=True)
        with z.open(n) as src, open(out, "wb") as dst:
            shutil.copyfileobj(src, dst)
xmls = [f for f in os.listdir(os.path.join(tmp, "sawyer_xyz")) if f.endswith(".xml")]
assert len(xmls) == 44, f"expected 44 sawyer_xyz models, found {len(xmls)}"
shutil.rmtree(dest, ignore_errors=True)
os.makedirs(os.path.dirname(dest), exist_ok=True)
os.rename(tmp, dest)
open(os.path.join(dest, ".complete"), "w").write(f"{len(names)} files from {os.path.basename(wheel)}\n")
print(f"[setup] {len(names)} asset files -> {dest}", file=sys.stderr)
PY
  rm -rf "$tmp"
}

testbed() {
  # What the multi-host and cluster tests use (they need root): iproute2 for
  # network namespaces, nftables for lossy links (nodes/crl/tests/multihost.rs,
  # scripts/test-hosts.sh), a single-node Slurm cluster (nodes/crl/tests/slurm.rs
  # starts its own munged, slurmctld and slurmd; nothing here starts a service),
  # openssl + libssl-dev for DDS Security (the `security` feature's build and
  # the keystores `crl security` makes).
  local pkgs=(iproute2 nftables slurmctld slurmd slurm-client munge openssl libssl-dev)
  local missing=()
  for p in "${pkgs[@]}"; do dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p"); done
  if [ ${#missing[@]} -gt 0 ]; then
    log "apt-get install ${missing[*]}"
    need_root apt-get update -qq
    DEBIAN_FRONTEND=noninteractive need_root apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  fi
  log "testbed ok (slurm $(dpkg-query -W -f='${Version}' slurmctld), nftables $(dpkg-query -W -f='${Version}' nftables))"
}

ref_venv() {
  local req="$root/tests/python/requirements.txt"
  local stamp="$venv/.requirements"
  if [ -f "$stamp" ] && cmp -s "$req" "$stamp"; then log "reference venv ok ($venv)"; return; fi
  log "creating the reference venv at $venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --upgrade pip
  "$venv/bin/pip" install --quiet -r "$req"
  cp "$req" "$stamp"
}

case "${1:-main}" in
  main) deps; fetch_assets ;;
  all) deps; fetch_assets; ref_venv; testbed ;;
  deps) deps ;;
  assets) fetch_assets ;;
  ref) ref_venv ;;
  testbed) testbed ;;
  *) echo "usage: $0 [main|all|deps|assets|ref|testbed]" >&2; exit 2 ;;
esac
