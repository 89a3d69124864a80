#!/usr/bin/env bash
# Bench: how long `earmag sim --scenario wild-outdoor --duration 600 --out FILE`
# takes (10 minutes of two earbuds and a phone to MCAP), best and median of N runs.
# Usage: scripts/bench-sim.sh [runs] [scenario] [duration_s]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${EARMAG_BUILD_DIR:-$root/build}/bin/earmag"
runs="${1:-5}"; scenario="${2:-wild-outdoor}"; duration="${3:-600}"
out="$(mktemp -d)"; trap 'rm -rf "$out"' EXIT
times=()
for i in $(seq 1 "$runs"); do
  start=$(date +%s%N)
  "$bin" sim --scenario "$scenario" --duration "$duration" --seed "$i" --out "$out/run$i.mcap" -q > /dev/null
  end=$(date +%s%N)
  times+=("$(( (end - start) / 1000 ))")  # µs
done
size=$(stat -c %s "$out/run1.mcap")
printf '%s\n' "${times[@]}" | sort -n | awk -v runs="$runs" -v sc="$scenario" -v d="$duration" -v size="$size" '
  { t[NR] = $1 / 1e6 }
  END { printf "bench-sim: %s, %d s simulated, %d runs: best %.3f s, median %.3f s, file %.1f MiB\n",
        sc, d, runs, t[1], t[int((NR + 1) / 2)], size / 1048576 }'
