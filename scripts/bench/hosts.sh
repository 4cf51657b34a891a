#!/usr/bin/env bash
# Lockstep training steps/s of the node graph across hosts vs on one host,
# measured in the same run (root needed: the hosts are network namespaces
# joined by a bridge, scripts/test-hosts.sh). Each repeat runs the same launch
# file twice, alternating: every node on this host, then sim / learner /
# distiller+policy / coordinator on four hosts. The learner's own steps/s per
# task (its "task trained ... sps" log line) are compared.
#   scripts/bench/hosts.sh [CONFIG] [REPEATS] [OUT.json]
# CONFIG: a launch config without a nodes section (default launch_configs/quickstart.yaml).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
config=${1:-launch_configs/quickstart.yaml}
repeats=${2:-2}
out=${3:-}
. scripts/bench/hosts-lib.sh
hosts_up crlbench 4 76
nodes='sim_node:h1 learner_node:h2 distiller_node:h3 policy_node:h3 coordinator_node:h4'
method=$(sed -n 's/^method: *//p' "$config")
write() { # $1: with hosts (1) or not (0)
  local f="$tmp/launch-$1.yaml"
  sed '/^nodes:/,$d' "$config" > "$f"
  if [ "$1" = 1 ]; then
    echo "hosts:" >> "$f"
    for i in 1 2 3 4; do echo "  h$i: {exec_prefix: [ip, netns, exec, $prefix-h$i]}" >> "$f"; done
  fi
  echo "nodes:" >> "$f"
  for nh in $nodes; do
    n=${nh%%:*}; h=${nh##*:}
    [ "$n" = distiller_node ] && [ "$method" != rnd ] && continue
    if [ "$1" = 1 ]; then echo "  - node: {pkg: crl, exec: $n, host: $h}" >> "$f"; else echo "  - node: {pkg: crl, exec: $n}" >> "$f"; fi
  done
  echo "$f"
}
one=$(write 0); four=$(write 1)
results=()
for r in $(seq 1 "$repeats"); do
  for v in one four; do
    f=$one; [ $v = four ] && f=$four
    log="$tmp/$v-$r.log"
    t0=$(date +%s.%N)
    RUST_LOG=info "$crl" launch "$f" --out "$tmp/out-$v-$r" --domain $((200 + r)) > "$log" 2>&1 || { echo "$v repeat $r failed; log:" >&2; tail -20 "$log" >&2; exit 1; }
    t1=$(date +%s.%N)
    sps=$(sed 's/\x1b\[[0-9;]*m//g' "$log" | sed -n 's/.*task trained.* sps="\([0-9]*\)".*/\1/p' | paste -sd, -)
    echo "repeat $r, $v host(s): learner sps per task [$sps], wall $(python3 -c "print(f'{$t1-$t0:.1f}')") s" >&2
    results+=("$v $r $sps $t0 $t1")
  done
done
python3 - "$config" "$out" "$(lscpu | sed -n 's/^Model name: *//p')" "$(git rev-parse --short HEAD)" "${results[@]}" <<'PY'
import json, sys, statistics
config, out, cpu, commit, *rows = sys.argv[1:]
runs = {"one": [], "four": []}
for row in rows:
    v, r, sps, t0, t1 = row.split(" ")
    s = [float(x) for x in sps.split(",") if x]
    runs[v].append({"repeat": int(r), "learner_sps_per_task": s, "mean_sps": statistics.mean(s), "wall_s": float(t1) - float(t0)})
one = statistics.median(x["mean_sps"] for x in runs["one"])
four = statistics.median(x["mean_sps"] for x in runs["four"])
res = {
    "what": "lockstep training steps/s (learner's own count per task): four hosts (network namespaces on a bridge) vs one host, same run",
    "command": f"scripts/bench/hosts.sh {config} {len(runs['one'])}",
    "config": config, "commit": commit, "cpu": cpu,
    "one_host": runs["one"], "four_hosts": runs["four"],
    "median_sps_one_host": one, "median_sps_four_hosts": four, "ratio_four_over_one": four / one,
}
print(f"ratio four hosts / one host: {four / one:.3f} (median learner steps/s {four:.0f} vs {one:.0f})")
if out:
    json.dump(res, open(out, "w"), indent=2)
    print(f"wrote {out}")
PY
