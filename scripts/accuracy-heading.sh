#!/usr/bin/env bash
# The heading slot side by side (docs/accuracy.md, "Orientation filter"): the
# same recordings through deploy/gateway.yaml (BROAD: deploy/broad.yaml) with
# `heading` (the orientation filter) and with `compass_heading` (the per-sample
# compass, deploy/variants/*-compass_heading.yaml), scored by `earmag eval --json`.
# Usage: scripts/accuracy-heading.sh [duration_s] [seeds] > table.md
#   seeds: space-separated, default "1 2 3"; BROAD trials when ../shared/data/broad exists.
# Columns: oracle = the filter with the true calibration, compass oracle = the
# compass with it, gain = their ratio; pipeline = earmag's own calibration.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${EARMAG_BUILD_DIR:-$root/build}/bin/earmag"
duration="${1:-1200}"; seeds="${2:-1 2 3}"
broad="${EARMAG_BROAD_DIR:-$root/../shared/data/broad}"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT

pair() {  # label base(gateway|broad) in.mcap entities(fused|both)
  "$bin" --log-level error replay "$3" --lockstep --config "$root/deploy/$2.yaml" --out "$work/f.mcap" -q > /dev/null
  "$bin" --log-level error replay "$3" --lockstep --config "$root/deploy/variants/$2-compass_heading.yaml" \
    --out "$work/c.mcap" -q > /dev/null
  "$bin" eval "$work/f.mcap" --json > "$work/f.json" 2>/dev/null || true
  "$bin" eval "$work/c.mcap" --json > "$work/c.json" 2>/dev/null || true
  python3 - "$1" "$4" "$work/f.json" "$work/c.json" <<'PY'
import json, sys
label, which, fp, cp = sys.argv[1:]
f, c = json.load(open(fp)), json.load(open(cp))
def v(m, k, fmt="%.2f", scale=1.0):
    x = m.get(k) if m else None
    return "–" if x is None else fmt % (x * scale)
groups = [("fused", f["fused"], c["fused"])]
if which == "both":
    groups.append(("device", f["devices"], c["devices"]))
for kind, fe, ce in groups:
    for name in sorted(fe):
        a, b = fe[name], ce.get(name, {})
        print(f"| {label} | {name} | {v(a, 'oracle_rmse_deg')} | {v(a, 'compass_oracle_rmse_deg')} | "
              f"{v(a, 'filter_gain')} | {v(a, 'rmse_deg')} | {v(b, 'rmse_deg')} | "
              f"{v(a, 'silent_error_fraction', '%.2f', 100)} / {v(b, 'silent_error_fraction', '%.2f', 100)} | "
              f"{v(a, 'valid_fraction', '%.0f', 100)} / {v(b, 'valid_fraction', '%.0f', 100)} |")
PY
}

echo "| run | entity | oracle rmse | compass oracle rmse | gain | pipeline rmse, heading | pipeline rmse, compass_heading | silent % (heading / compass) | valid % (heading / compass) |"
echo "|---|---|---|---|---|---|---|---|---|"
for sc in wild-indoor wild-outdoor commute; do
  for s in $seeds; do
    "$bin" sim --scenario "$sc" --duration "$duration" --seed "$s" --out "$work/in.mcap" -q > /dev/null
    pair "sim $sc ${duration}s seed $s" gateway "$work/in.mcap" fused
  done
done
[ -d "$broad" ] || { echo "(no BROAD trials at $broad: set EARMAG_BROAD_DIR)" >&2; exit 0; }
for csv in "$broad"/*.csv; do
  trial="$(basename "$csv" .csv)"
  "$bin" import broad "$csv" --out "$work/in.mcap" > /dev/null
  pair "BROAD ${trial%%_*}" broad "$work/in.mcap" both
done
