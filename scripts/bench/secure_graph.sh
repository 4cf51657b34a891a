#!/usr/bin/env bash
# The whole node graph secured with DDS Security (every node and the launcher
# authenticated, access-controlled; `crl security create-keystore --graph`),
# N times, alternating with the same graph unsecured: how many runs end, how
# many hang (no end within TIMEOUT seconds), the wall time and the learner's
# steps/s of each, and R against the unsecured run's. A hung run leaves a
# stack dump of every thread (gdb) in its log directory, so the lock cycle
# can be read off it.
#   scripts/bench/secure_graph.sh [CONFIG] [N] [OUT.json] [TIMEOUT]
# Both modes run the security build (cargo build --release -p crl --features
# security, done here; the next plain build of crl relinks it without), so
# the comparison is of the configuration only.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
config=${1:-nodes/crl/tests/configs/valid-e2e-tiny.yaml}
n=${2:-5}
out=${3:-}
timeout_s=${4:-240}
tmp=$(mktemp -d)
cargo build --release --locked -p crl --features security
cp target/release/crl "$tmp/crl"
crl="$tmp/crl"
"$crl" security create-keystore "$tmp/keys" --graph > /dev/null
rows=()
for i in $(seq 1 "$n"); do
  for mode in unsecured secured; do
    dir="$tmp/$mode-$i"
    env=()
    if [ "$mode" = secured ]; then
      env=(ROS_SECURITY_ENABLE=true ROS_SECURITY_KEYSTORE="$tmp/keys" ROS_SECURITY_STRATEGY=Enforce)
    fi
    t0=$(date +%s.%N)
    set +e
    env "${env[@]}" RUST_LOG=info timeout -s KILL "$timeout_s" "$crl" launch "$config" --out "$dir" --domain 201 > "$tmp/$mode-$i.log" 2>&1 &
    pid=$!
    # A run still going near its deadline: dump every thread of every crl process first.
    ( sleep $((timeout_s - 20)); for p in $(pgrep -f "$dir" || true); do
        gdb -p "$p" -batch -ex "thread apply all bt 8" > "$tmp/$mode-$i.stacks.$p.txt" 2>&1 || true
      done ) &
    dumper=$!
    wait "$pid"; rc=$?
    kill "$dumper" 2> /dev/null; wait "$dumper" 2> /dev/null
    set -e
    pkill -KILL -f "$dir" 2> /dev/null || true
    t1=$(date +%s.%N)
    ended=false; [ "$rc" = 0 ] && [ -f "$dir/R.json" ] && ended=true
    sps=null; r=null
    if $ended; then
      sps=$(python3 -c "import json,sys; print(json.dumps([t['train_steps_per_sec'] for t in json.load(open(sys.argv[1]))['task_reports']]))" "$dir/R.json")
      r=$(python3 -c "import json,sys; print(json.dumps(json.load(open(sys.argv[1]))['R']))" "$dir/R.json")
    fi
    wall=$(python3 -c "print(round($t1 - $t0, 1))")
    echo "run $i $mode: exit $rc, ended $ended, ${wall} s, learner steps/s $sps"
    rows+=("{\"run\": $i, \"mode\": \"$mode\", \"exit\": $rc, \"ended\": $ended, \"wall_s\": $wall, \"train_steps_per_sec\": $sps, \"R\": $r}")
  done
done
json=$(printf '%s,\n' "${rows[@]}" | sed '$ s/,$//')
report="{\"command\": \"$0 $*\", \"config\": \"$config\", \"timeout_s\": $timeout_s, \"host\": {\"cpu\": \"$(lscpu | sed -n 's/^Model name: *//p')\", \"cpus\": $(nproc)}, \"logs\": \"$tmp\", \"runs\": [$json]}"
echo "logs and stack dumps: $tmp"
if [ -n "$out" ]; then
  mkdir -p "$(dirname "$out")"
  python3 -c "import json,sys; json.dump(json.loads(sys.argv[1]), open(sys.argv[2], 'w'), indent=1)" "$report" "$out"
  echo "wrote $out"
fi
