#!/usr/bin/env bash
# The node graph over a lossy link: sim and distiller on one host, learner,
# policy and coordinator on another (network namespaces on a bridge,
# scripts/test-hosts.sh; root needed), each host dropping a random PCT% of the
# UDP packets it receives (nftables `numgen random`), for each PCT given.
# Prints and writes per loss rate: the run's wall time, the learner's lockstep
# steps/s per task, packets dropped, whether R and the deployable policy
# (SHA-256, i.e. every bulk transfer intact) equal the lossless run's.
#   scripts/bench/lossy.sh [CONFIG] [OUT.json] [PCT...]
# CONFIG: a launch config without nodes/hosts (default nodes/crl/tests/configs/valid-e2e-tiny.yaml).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
config=${1:-nodes/crl/tests/configs/valid-e2e-tiny.yaml}
out=${2:-}
shift $(( $# > 2 ? 2 : $# ))
rates=("$@"); [ ${#rates[@]} -gt 0 ] || rates=(0 5 10 20 30)
. scripts/bench/hosts-lib.sh
hosts_up crllossy 2 74
f="$tmp/launch.yaml"
sed '/^nodes:/,$d' "$config" > "$f"
cat >> "$f" <<EOF
hosts:
  h1: {exec_prefix: [ip, netns, exec, $prefix-h1]}
  h2: {exec_prefix: [ip, netns, exec, $prefix-h2]}
nodes:
  - node: {pkg: crl, exec: sim_node, host: h1}
  - node: {pkg: crl, exec: distiller_node, host: h1}
  - node: {pkg: crl, exec: learner_node, host: h2}
  - node: {pkg: crl, exec: policy_node, host: h2}
  - node: {pkg: crl, exec: coordinator_node, host: h2}
EOF
rows=()
for pct in "${rates[@]}"; do
  scripts/test-hosts.sh loss "$prefix" h1 "$pct"
  scripts/test-hosts.sh loss "$prefix" h2 "$pct"
  log="$tmp/$pct.log"
  t0=$(date +%s.%N)
  RUST_LOG=info "$crl" launch "$f" --out "$tmp/out-$pct" --domain $((230 + pct)) > "$log" 2>&1 || { echo "loss $pct%: failed; log tail:" >&2; tail -20 "$log" >&2; exit 1; }
  t1=$(date +%s.%N)
  sps=$(sed 's/\x1b\[[0-9;]*m//g' "$log" | sed -n 's/.*task trained.* sps="\([0-9]*\)".*/\1/p' | paste -sd, -)
  drop=0
  for h in h1 h2; do
    d=$( { ip netns exec "$prefix-$h" nft list table inet crl_loss 2>/dev/null || true; } | sed -n 's/.*packets \([0-9]*\).*/\1/p' | head -1)
    drop=$((drop + ${d:-0}))
  done
  resent=$(sed 's/\x1b\[[0-9;]*m//g' "$log" | sed -n 's/.*LearnerStats {.*resent: \([0-9]*\).*/\1/p' | head -1)
  echo "loss $pct%: $(python3 -c "print(f'{$t1-$t0:.0f}')") s, learner steps/s [$sps], $drop packets dropped, ${resent:-?} action(s) sent again" >&2
  rows+=("$pct $t0 $t1 $sps $drop ${resent:-0}")
done
python3 - "$config" "$out" "$tmp" "$(lscpu | sed -n 's/^Model name: *//p')" "$(git rev-parse --short HEAD)" "${rows[@]}" <<'PY'
import hashlib, json, sys
config, out, tmp, cpu, commit, *rows = sys.argv[1:]
def outcome(pct):
    r = json.load(open(f"{tmp}/out-{pct}/R.json"))
    sha = hashlib.sha256(open(f"{tmp}/out-{pct}/policy.safetensors", "rb").read()).hexdigest()
    return {"R": r["R"], "online_final": r["online_final"]}, sha
res = []
base = None
for row in rows:
    pct, t0, t1, sps, drop, resent = row.split(" ")
    o, sha = outcome(pct)
    if base is None:
        base = (o, sha)
    res.append({"loss_percent_each_host": int(pct), "wall_s": float(t1) - float(t0),
                "learner_steps_per_sec_per_task": [float(x) for x in sps.split(",") if x],
                "packets_dropped": int(drop), "learner_actions_sent_again": int(resent),
                "R": o["R"], "policy_sha256": sha, "same_as_first": (o, sha) == base})
    print(f"loss {pct:>2}%: wall {res[-1]['wall_s']:6.1f} s, learner steps/s {res[-1]['learner_steps_per_sec_per_task']}, "
          f"R and policy as at {rows[0].split(' ')[0]}%: {res[-1]['same_as_first']}")
doc = {"what": "node graph across two hosts with random UDP loss on each host's input (nftables numgen)",
       "command": "scripts/bench/lossy.sh " + " ".join([config, out or '""'] + [r.split(' ')[0] for r in rows]),
       "config": config, "commit": commit, "cpu": cpu, "runs": res}
if out:
    json.dump(doc, open(out, "w"), indent=2)
    print(f"wrote {out}")
PY
