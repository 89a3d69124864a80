#!/usr/bin/env bash
# What serving one shard costs (docs/deployment.md): the gateway's pipeline
# (deploy/gateway.yaml, `earmag run`) fed by `earmag sim --live` in real time,
# three runs one after the other: a host with host.shard { index: 0, count: 2 }
# sent all USERS users, an unsplit host sent the users of one shard's size
# (USERS / 2), and an unsplit host sent all of them. Prints one table row per
# run: host CPU % of one core (user + system time from /proc/PID/stat over the
# simulator's run), peak RSS (VmHWM), and what the host's raw/mag reader
# admitted, received and lost in DDS (earmag status).
# Usage: scripts/bench-shard.sh [--users N] [--duration SIM_S] [--domain D] [--scenario S]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${EARMAG_BUILD_DIR:-$root/build}/bin/earmag"
users=100; duration=60; domain=98; scenario=wild-outdoor
while [ $# -gt 0 ]; do
  case "$1" in
    --users) users="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --scenario) scenario="$2"; shift 2 ;;
    *) echo "bench-shard.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
work="$(mktemp -d)"
host_pid=""
cleanup() {
  [ -n "$host_pid" ] && kill "$host_pid" 2> /dev/null || true
  wait 2> /dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
ticks=$(getconf CLK_TCK)

# run NAME USERS SHARD(none|INDEX)
run() {
  local name="$1" n="$2" shard="$3" cfg="$work/$1.yaml"
  sed -e "s|profile_file: profiles/udp_loopback.xml|profile_file: $root/deploy/profiles/udp_loopback.xml|" \
      -e "s|domain_id: 0|domain_id: $domain|" "$root/deploy/gateway.yaml" > "$cfg"
  if [ "$shard" != none ]; then
    sed -i "s|^  namespace: earmag$|  namespace: earmag\n  shard: { index: $shard, count: 2 }|" "$cfg"
    grep -q "shard:" "$cfg" || { echo "bench-shard.sh: could not set host.shard in $cfg" >&2; exit 1; }
  fi
  "$bin" run --config "$cfg" > "$work/$name.out" 2> "$work/$name.err" &
  host_pid=$!
  for _ in $(seq 100); do grep -q "running" "$work/$name.err" && break; sleep 0.1; done
  local t0 t1 s0 s1
  t0=$(awk '{print $14 + $15}' "/proc/$host_pid/stat"); s0=$(date +%s.%N)
  "$bin" sim --live --users "$n" --scenario "$scenario" --duration "$duration" --rate 1 --domain "$domain" \
    --wait-for 1 -q > "$work/$name.sim" 2>&1
  t1=$(awk '{print $14 + $15}' "/proc/$host_pid/stat"); s1=$(date +%s.%N)
  local rss
  rss=$(awk '/VmHWM/ {print $2}' "/proc/$host_pid/status")
  "$bin" status --domain "$domain" --wait 3 --json > "$work/$name.json"
  kill -INT "$host_pid"; wait "$host_pid" || true
  host_pid=""
  python3 - "$name" "$n" "$t0" "$t1" "$s0" "$s1" "$rss" "$work/$name.json" "$ticks" << 'PY'
import json, sys
name, n, t0, t1, s0, s1, rss, status, hz = sys.argv[1:]
cpu = (float(t1) - float(t0)) / float(hz) / (float(s1) - float(s0)) * 100
mag = [e for e in json.load(open(status))["ingress"] if e["topic"].endswith("/raw/mag")][0]
print(f"| {name} | {n} | {mag['admitted'] // 2} | {cpu:.1f} | {int(rss) / 1024:.1f} MB | "
      f"{mag['received']} | {mag['dds_lost']} |")
PY
}

echo "bench-shard: $scenario, $duration s in real time, pipeline of deploy/gateway.yaml"
echo "| host | users sent | users served | host CPU % of a core | peak RSS | raw/mag received | lost in DDS |"
echo "|---|---:|---:|---:|---:|---:|---:|"
run "shard 0 of 2" "$users" 0
run "not split" $(( users / 2 )) none
run "not split" "$users" none
