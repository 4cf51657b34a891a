# Sourced by the multi-host benchmarks (scripts/bench/hosts.sh, lossy.sh):
#   hosts_up NAME N SUBNET
# builds target/release/crl if missing (sets $crl), makes N test hosts
# $prefix-h1..hN (scripts/test-hosts.sh) and a scratch folder $tmp, and
# removes both when the script exits.
hosts_up() {
  crl=target/release/crl
  [ -x "$crl" ] || cargo build --release --locked -p crl >&2
  prefix=$1$$
  tmp=$(mktemp -d)
  trap 'scripts/test-hosts.sh down "$prefix"; rm -rf "$tmp"' EXIT
  scripts/test-hosts.sh up "$prefix" "$2" "$3"
}
