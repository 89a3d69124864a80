#!/usr/bin/env bash
# The fused heading on small-angles, large-angles (600 s) and wild-outdoor
# (1200 s) at places other than the default Cambridge: the simulator's field
# and the gateway's World Magnetic Model both at the place (deploy/gateway.yaml
# with its latitude and longitude replaced), lockstep replay, `earmag eval`.
# Usage: scripts/accuracy-places.sh [seed] > rows.md   (needs python3)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${EARMAG_BUILD_DIR:-$root/build}/bin/earmag"
seed="${1:-1}"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
places="Singapore:1.35:103.82 Sydney:-33.87:151.21 Cape-Town:-33.92:18.42 Denver:39.74:-104.99 Reykjavik:64.15:-21.94"
echo "| place | lat, lon | scenario | rmse | mean abs | p95 | silent % | valid % | uncal rmse | oracle rmse |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for p in $places; do
  IFS=: read -r name lat lon <<< "$p"
  sed -e "s|latitude_deg: 52.2|latitude_deg: $lat|g" -e "s|longitude_deg: 0.12|longitude_deg: $lon|g" \
      -e "s|profile_file: profiles/|profile_file: $root/deploy/profiles/|" "$root/deploy/gateway.yaml" > "$work/gateway.yaml"
  for sc in small-angles:600 large-angles:600 wild-outdoor:1200; do
    "$bin" sim --scenario "${sc%%:*}" --duration "${sc#*:}" --seed "$seed" --lat "$lat" --lon "$lon" --out "$work/in.mcap" -q > /dev/null
    "$bin" --log-level error replay "$work/in.mcap" --lockstep --config "$work/gateway.yaml" --out "$work/out.mcap" -q > /dev/null
    "$bin" eval "$work/out.mcap" --json > "$work/e.json" 2>/dev/null || true
    python3 - "$name" "$lat, $lon" "${sc%%:*} ${sc#*:}s" "$work/e.json" <<'PY'
import json, sys
name, where, run, path = sys.argv[1:]
try:
    m = json.load(open(path))["fused"]["u0"]
except Exception:
    print(f"| {name} | {where} | {run} | never calibrated | | | | | | |"); sys.exit()
f = lambda v, fmt="%.2f": "–" if v is None else fmt % v
print(f"| {name} | {where} | {run} | {f(m['rmse_deg'])} | {f(m['mean_abs_deg'])} | {f(m['p95_deg'])} | "
      f"{f(100*m['silent_error_fraction'])} | {f(100*m['valid_fraction'], '%.0f')} | "
      f"{f(m.get('uncalibrated_rmse_deg'), '%.1f')} | {f(m.get('oracle_rmse_deg'))} |")
PY
  done
done
