#!/usr/bin/env bash
# Bench: what reading a large recording costs in memory (issue 15, item 7).
# Simulates USERS users for DURATION s (wild-outdoor), runs them through the
# gateway chain in lockstep into a recording of inputs and outputs, then
# measures the peak RSS and wall time of the commands that read it whole:
# `earmag eval` of the output, `earmag replay --lockstep` of the input, and
# `earmag echo --from` of one topic of the output, each beside the file's size.
# The reader holds one chunk at a time (core/mcap/mcap_reader.h), so the
# replays stay flat; eval keeps the decoded series it scores (24-40 bytes a
# sample, docs/performance.md).
# Usage: scripts/bench-recording-memory.sh [users] [duration_s]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${EARMAG_BUILD_DIR:-$root/build}/bin/earmag"
users="${1:-50}"; duration="${2:-600}"
out="$(mktemp -d)"; trap 'rm -rf "$out"' EXIT
"$bin" sim --scenario wild-outdoor --users "$users" --duration "$duration" --seed 1 --out "$out/in.mcap" -q > /dev/null
"$bin" --log-level warn replay "$out/in.mcap" --lockstep --config "$root/deploy/gateway.yaml" \
  --out "$out/run.mcap" -q > /dev/null
measure() {  # NAME FILE COMMAND...
  local name="$1" file="$2"; shift 2
  /usr/bin/time -f '%M %e' -o "$out/time" "$@" > /dev/null
  read -r rss wall < "$out/time"
  awk -v n="$name" -v size="$(stat -c %s "$file")" -v rss="$rss" -v wall="$wall" 'BEGIN {
    printf "  %-28s %8.0f MiB file  %7.0f MiB peak RSS  (%.2f of the file)  %6.1f s\n",
           n, size / 1048576, rss / 1024, rss * 1024 / size, wall }'
}
echo "bench-recording-memory: $users users, wild-outdoor, $duration s"
measure "eval" "$out/run.mcap" "$bin" eval "$out/run.mcap"
measure "replay --lockstep" "$out/in.mcap" "$bin" --log-level warn replay "$out/in.mcap" --lockstep \
  --config "$root/deploy/gateway.yaml" --out "$out/again.mcap" --outputs-only -q
measure "echo --from (heading/fused)" "$out/run.mcap" "$bin" echo heading/fused --from "$out/run.mcap"
