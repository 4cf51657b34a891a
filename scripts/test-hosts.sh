#!/usr/bin/env bash
# Test hosts on this machine: N network namespaces joined by one bridge (a
# switch in its own namespace), for the multi-host tests (root needed).
#   scripts/test-hosts.sh up PREFIX N [SUBNET]   hosts PREFIX-h1..hN, 10.SUBNET.0.1..N/24 (SUBNET default 77)
#   scripts/test-hosts.sh down PREFIX            removes them (and their veths)
#   scripts/test-hosts.sh loss PREFIX HOST PCT   host HOST (e.g. h2) drops a random PCT% of the
#                                                UDP packets it receives (nftables `numgen random`;
#                                                0 removes the rule; counted: `ip netns exec
#                                                PREFIX-HOST nft list table inet crl_loss`)
# Each host has lo and eth0 (its address) with a route for multicast on eth0,
# so DDS discovery by multicast works across them; nothing touches the
# machine's own namespace. Run a command on a host with
#   ip netns exec PREFIX-h1 COMMAND
set -euo pipefail
cmd=${1:-}; prefix=${2:-}
[ -n "$cmd" ] && [ -n "$prefix" ] || { echo "usage: $0 up PREFIX N [SUBNET] | down PREFIX | loss PREFIX HOST PCT" >&2; exit 2; }
case "$prefix" in *[!a-zA-Z0-9-]*) echo "PREFIX: letters, digits and '-' only" >&2; exit 2 ;; esac

down() {
  for ns in $(ip netns list | awk '{print $1}' | grep -E "^${prefix}-(h[0-9]+|sw)$" || true); do
    ip netns del "$ns"
  done
}

case "$cmd" in
  up)
    n=${3:?N hosts}; subnet=${4:-77}
    down
    sw="$prefix-sw"
    ip netns add "$sw"
    ip -n "$sw" link add br0 type bridge
    # No IGMP querier on this switch: flood multicast rather than snoop it.
    ip -n "$sw" link set br0 type bridge mcast_snooping 0
    ip -n "$sw" link set br0 up
    for i in $(seq 1 "$n"); do
      h="$prefix-h$i"
      ip netns add "$h"
      ip -n "$h" link add eth0 type veth peer name "p$i" netns "$sw"
      ip -n "$h" addr add "10.$subnet.0.$i/24" dev eth0
      ip -n "$h" link set lo up
      ip -n "$h" link set eth0 up
      ip -n "$h" route add 224.0.0.0/4 dev eth0
      ip -n "$sw" link set "p$i" master br0
      ip -n "$sw" link set "p$i" up
    done
    ;;
  down) down ;;
  loss)
    host=${3:?HOST}; pct=${4:?PCT}
    case "$pct" in ''|*[!0-9]*) echo "PCT: 0..100" >&2; exit 2 ;; esac
    [ "$pct" -le 100 ] || { echo "PCT: 0..100" >&2; exit 2; }
    ns="$prefix-$host"
    ip netns exec "$ns" nft delete table inet crl_loss 2>/dev/null || true
    if [ "$pct" -gt 0 ]; then
      ip netns exec "$ns" nft -f - <<EOF
table inet crl_loss {
  chain input {
    type filter hook input priority 0; policy accept;
    meta l4proto udp numgen random mod 100 < $pct counter drop
  }
}
EOF
    fi
    ;;
  *) echo "usage: $0 up PREFIX N [SUBNET] | down PREFIX | loss PREFIX HOST PCT" >&2; exit 2 ;;
esac
