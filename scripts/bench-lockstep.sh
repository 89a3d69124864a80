#!/usr/bin/env bash
# Bench: lockstep replay of one hour of two earbuds and a phone through the
# whole gateway chain (deploy/gateway.yaml), N runs; checks that every run's
# output is byte-identical to the first.
# Usage: scripts/bench-lockstep.sh [runs] [scenario] [duration_s] [config]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${EARMAG_BUILD_DIR:-$root/build}/bin/earmag"
runs="${1:-3}"; scenario="${2:-wild-outdoor}"; duration="${3:-3600}"; config="${4:-$root/deploy/gateway.yaml}"
out="$(mktemp -d)"; trap 'rm -rf "$out"' EXIT
"$bin" sim --scenario "$scenario" --duration "$duration" --seed 1 --out "$out/in.mcap" -q > /dev/null
times=(); peak=0
for i in $(seq 1 "$runs"); do
  start=$(date +%s%N)
  /usr/bin/time -f '%M' -o "$out/rss$i" "$bin" --log-level warn replay "$out/in.mcap" --lockstep \
    --config "$config" --out "$out/out$i.mcap" -q > "$out/log$i"
  end=$(date +%s%N)
  times+=("$(( (end - start) / 1000 ))")
  rss=$(cat "$out/rss$i"); [ "$rss" -gt "$peak" ] && peak=$rss
  if [ "$i" -gt 1 ] && ! cmp -s "$out/out1.mcap" "$out/out$i.mcap"; then
    echo "bench-lockstep: run $i differs from run 1" >&2; exit 1
  fi
done
grep -m1 "lockstep" "$out/log1"
printf '%s\n' "${times[@]}" | sort -n | awk -v runs="$runs" -v sc="$scenario" -v d="$duration" \
  -v in_size="$(stat -c %s "$out/in.mcap")" -v out_size="$(stat -c %s "$out/out1.mcap")" -v peak="$peak" '
  { t[NR] = $1 / 1e6 }
  END { printf "bench-lockstep: %s, %d s of recording (%.0f MiB in, %.0f MiB out), %d runs: best %.2f s, median %.2f s, peak RSS %.0f MiB, outputs byte-identical\n",
        sc, d, in_size / 1048576, out_size / 1048576, runs, t[1], t[int((NR + 1) / 2)], peak / 1024 }'
