#!/usr/bin/env bash
# Sweeps `earmag bench gateway` over the user count and writes the table and
# the figure of docs/performance.md.
# Usage: scripts/bench-gateway.sh [DURATION_S] [USERS...]   (default: 60 s; 10 50 100 200 500)
#   60 s, not less: at 200 users a minute costs the host more than its first 20 s (the buds
#   calibrate 18-23 s in; docs/performance.md, "Results"), so shorter phases understate it.
#   EARMAG_BENCH_PROFILE=deploy/profiles/shm.xml scripts/bench-gateway.sh   (another transport)
# Each N runs the same simulated users twice (plumbing, then the pipeline) in real time, so a
# sweep takes about 2.5 x DURATION per N (12.5 min at the defaults). Figures go to build/bench-gateway/ and the table to
# stdout; docs/performance.md keeps the table between its bench-gateway markers.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${EARMAG_BUILD_DIR:-$root/build}"
duration="${1:-60}"
shift || true
users=("$@")
[ ${#users[@]} -gt 0 ] || users=(10 50 100 200 500)
out="$build/bench-gateway"
mkdir -p "$out"
rm -f "$out"/*.json
profile=()
[ -n "${EARMAG_BENCH_PROFILE:-}" ] && profile=(--profile "$EARMAG_BENCH_PROFILE")
for n in "${users[@]}"; do
  echo "bench-gateway: $n users, $duration s" >&2
  "$build/bin/earmag" bench gateway --users "$n" --duration "$duration" --json "${profile[@]}" > "$out/$n.json"
done
table="$("$build/bin/earmag" bench report "$out"/*.json --plot "$root/docs/img/bench-gateway.svg")"
echo "$table"
doc="$root/docs/performance.md"
if grep -q '<!-- bench-gateway:begin -->' "$doc"; then
  python3 - "$doc" "$table" <<'PY'
import sys
doc, table = sys.argv[1], sys.argv[2]
s = open(doc).read()
a = s.index('<!-- bench-gateway:begin -->') + len('<!-- bench-gateway:begin -->')
b = s.index('<!-- bench-gateway:end -->')
open(doc, 'w').write(s[:a] + '\n' + table + '\n' + s[b:])
PY
  echo "bench-gateway: table written into docs/performance.md" >&2
fi
