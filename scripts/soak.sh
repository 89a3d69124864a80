#!/usr/bin/env bash
# Soak: the gateway (deploy/gateway.yaml, `earmag run`) fed by simulated users
# over DDS (`earmag sim --live`) for a long simulated time; the host's RSS
# sampled every 10 s of wall time. Prints the samples' summary: RSS after the
# warm-up (the first fifth of the run) and at the end, their ratio, the slope
# after the warm-up (least squares, kB per minute), and what the host said it
# lost when it stopped. Exits 1 if the end is more than 5 % above the
# after-warm-up value or the host lost data (packet gaps of the simulated
# bridges are reported, not counted: they are the simulator's own).
# Usage: scripts/soak.sh [--users N] [--rate R] [--duration SIM_S] [--domain D] [--scenario S] [--csv FILE] > soak.txt
#   --csv: also write the RSS samples (wall_s,rss_kb) to FILE
#   defaults: 100 users at 10x for 3600 simulated seconds (issue 15's soak); on a machine
#   that cannot carry that (earmag bench gateway says what it can), pass a smaller load.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${EARMAG_BUILD_DIR:-$root/build}/bin/earmag"
users=100; rate=10; duration=3600; domain=97; scenario=wild-outdoor; csv=""
while [ $# -gt 0 ]; do
  case "$1" in
    --users) users="$2"; shift 2 ;;
    --rate) rate="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --scenario) scenario="$2"; shift 2 ;;
    --csv) csv="$2"; shift 2 ;;
    *) echo "soak.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
work="$(mktemp -d)"
host_pid=""; sim_pid=""
cleanup() {
  # Only the processes this script started, by their PIDs.
  for p in $sim_pid $host_pid; do kill "$p" 2> /dev/null || true; done
  for p in $sim_pid $host_pid; do wait "$p" 2> /dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT

devices=$(( users * 2 + 16 ))
# Faster than real time, the samples' clock runs ahead of the host's: by up to
# the whole simulated duration. The host-wide limits: block lets it (otherwise
# every sample past max_clock_skew_s, 600 s, is refused as implausible).
sed -e "s|profile_file: profiles/|profile_file: $root/deploy/profiles/|" "$root/deploy/gateway.yaml" > "$work/gateway.yaml"
echo "limits: { max_clock_skew_s: $(( ${duration%.*} + 600 )) }" >> "$work/gateway.yaml"
"$bin" --log-level warn run --config "$work/gateway.yaml" --domain "$domain" \
  --capacity-devices "$devices" --capacity-users "$(( users + 8 ))" > "$work/host.out" 2> "$work/host.err" &
host_pid=$!
"$bin" sim --live --scenario "$scenario" --users "$users" --rate "$rate" --duration "$duration" --wait-for 1 \
  --domain "$domain" --capacity-users "$(( users + 8 ))" -q > "$work/sim.out" 2> "$work/sim.err" &
sim_pid=$!

start=$(date +%s)
echo "wall_s,rss_kb" > "$work/rss.csv"
while kill -0 "$sim_pid" 2> /dev/null; do
  kill -0 "$host_pid" 2> /dev/null || { cat "$work/host.err" >&2; echo "soak.sh: the host died" >&2; exit 1; }
  rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$host_pid/status")
  echo "$(( $(date +%s) - start )),$rss" >> "$work/rss.csv"
  sleep 10
done
wait "$sim_pid" || { cat "$work/sim.err" >&2; echo "soak.sh: the simulator failed" >&2; exit 1; }
sim_pid=""
sleep 3  # the last samples through the pipeline
kill -TERM "$host_pid"
wait "$host_pid" || true
host_pid=""

[ -z "$csv" ] || cp "$work/rss.csv" "$csv"
python3 - "$work/rss.csv" "$work/host.err" "$users" "$rate" "$duration" "$scenario" <<'PY'
import csv, sys
path, host_err, users, rate, duration, scenario = sys.argv[1:]
rows = [(float(r["wall_s"]), float(r["rss_kb"])) for r in csv.DictReader(open(path))]
if len(rows) < 10:
    print(f"soak: only {len(rows)} samples; run longer"); sys.exit(1)
warm = rows[len(rows) // 5:]
n = len(warm)
mx = sum(t for t, _ in warm) / n
my = sum(v for _, v in warm) / n
slope = sum((t - mx) * (v - my) for t, v in warm) / sum((t - mx) ** 2 for t, _ in warm)  # kB/s
after_warm, end, peak = warm[0][1], rows[-1][1], max(v for _, v in rows)
ratio = end / after_warm
# What the host lost (DDS loss and rejections, ids over capacity, inputs its
# plugins dropped) fails the soak; packet gaps are reported beside it: the
# simulated bridges drop packets on purpose (docs/simulation.md).
report = [l.split(" ", 2)[-1].strip() for l in open(host_err) if l.strip()]
lost_words = ("lost in DDS", "rejected by DDS", "over capacity", "inputs dropped")
loss = [l for l in report if any(w in l for w in lost_words)]
gaps = [l for l in report if "missing packets" in l and not any(w in l for w in lost_words)]
print(f"soak: {users} users, {scenario}, {duration} simulated s at {rate}x, {rows[-1][0]:.0f} s wall, {len(rows)} RSS samples every 10 s")
print(f"  RSS after warm-up {after_warm / 1024:.1f} MB, at the end {end / 1024:.1f} MB ({100 * (ratio - 1):+.1f} %), peak {peak / 1024:.1f} MB")
print(f"  slope after warm-up {slope * 60:+.1f} kB/min")
print("  lost by the host (DDS, capacity, plugin queues): " + ("; ".join(loss) if loss else "nothing"))
print("  packet gaps of the simulated bridges: " + ("; ".join(gaps) if gaps else "none"))
ok = ratio <= 1.05 and not loss
print("soak: " + ("PASS" if ok else "FAIL") + " (end within 5 % of after warm-up, nothing reported lost)")
sys.exit(0 if ok else 1)
PY
