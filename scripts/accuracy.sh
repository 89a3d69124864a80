#!/usr/bin/env bash
# Regenerates the tables of docs/accuracy.md: every simulation scenario and
# every BROAD trial (when ../shared/data/broad is present) through lockstep
# replay with each fitter, scored by `earmag eval --json`.
# Usage: scripts/accuracy.sh [duration_s] [seed] > tables.md   (needs python3 for the table)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${EARMAG_BUILD_DIR:-$root/build}/bin/earmag"
duration="${1:-600}"; seed="${2:-1}"
broad="${EARMAG_BROAD_DIR:-$root/../shared/data/broad}"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
fitters="offset_fit paper_fit sphere_fit fixed_heading_fit"
config() {  # base fitter
  if [ "$2" = offset_fit ]; then echo "$root/deploy/$1.yaml"; else echo "$root/deploy/variants/$1-$2.yaml"; fi
}
row() {  # label fitter out.mcap
  "$bin" eval "$3" --json > "$work/e.json" 2>/dev/null || true
  python3 - "$1" "$2" "$work/e.json" <<'PY'
import json, sys
label, fitter, path = sys.argv[1:]
try:
    j = json.load(open(path))
except Exception:
    print(f"| {label} | {fitter} | (eval failed) |"); sys.exit()
def f(v, fmt="%.2f"):
    return "–" if v is None else fmt % v
def stream(m):  # valid % and mean |e| while streaming, mean |e| while quiet
    st, q = m.get("streaming") or {}, m.get("quiet") or {}
    if not st.get("samples"):
        return "– | – | " + f(q.get("mean_abs_deg"))
    return f"{f(100 * st['valid_fraction'], '%.0f')} | {f(st.get('mean_abs_deg'))} | {f(q.get('mean_abs_deg'))}"
for kind, entries in (("fused", j.get("fused", {})), ("device", j.get("devices", {}))):
    for name, m in sorted(entries.items()):
        if kind == "device" and label.startswith("sim"): continue  # sims: the fused row; devices in eval's own table
        if not m.get("calibrated"):
            print(f"| {label} | {fitter} | {name} | never calibrated | | | | | | | | | | | | | |"); continue
        ak = m.get("after_k") or {}
        print(f"| {label} | {fitter} | {name} | {f(m['rmse_deg'])} | {f(m['mean_abs_deg'])} | {f(m['p95_deg'])} | "
              f"{f(100*m['silent_error_fraction'])} | {f(100*m['valid_fraction'], '%.0f')} | "
              f"{'–' if m.get('refs_to_first_valid') is None else m['refs_to_first_valid']} | {f(m.get('first_valid_s'), '%.0f')} | "
              f"{'–' if m['refs_to_first'] is None else m['refs_to_first']} | "
              f"{f(ak.get('5'))} | {f(m.get('uncalibrated_rmse_deg'), '%.1f')} | {f(m.get('oracle_rmse_deg'))} | "
              f"{stream(m)} |")
PY
}
echo "| run | fitter | entity | rmse | mean abs | p95 | silent % | valid % | refs to first valid | first valid (s) | refs to first commit | after 5 | uncal rmse | oracle rmse | streaming valid % | streaming mean abs | quiet mean abs |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
for sc in static small-angles large-angles wild-indoor wild-outdoor interference adversarial bad-first-unlock; do
  "$bin" sim --scenario "$sc" --duration "$duration" --seed "$seed" --out "$work/in.mcap" -q > /dev/null
  for fit in $fitters; do
    "$bin" --log-level error replay "$work/in.mcap" --lockstep --config "$(config gateway "$fit")" --out "$work/out.mcap" -q > /dev/null
    row "sim $sc ${duration}s seed $seed" "$fit" "$work/out.mcap"
  done
done
# Music keeps most unlocks of these two out, so the first commit can come
# late in a run of `duration`: twice as long, three seeds, offset_fit.
long=$(python3 -c "print(int(2 * float('$duration')))")
for sc in wild-outdoor adversarial; do
  for s in "$seed" $((seed + 1)) $((seed + 2)); do
    "$bin" sim --scenario "$sc" --duration "$long" --seed "$s" --out "$work/in.mcap" -q > /dev/null
    "$bin" --log-level error replay "$work/in.mcap" --lockstep --config "$(config gateway offset_fit)" --out "$work/out.mcap" -q > /dev/null
    row "sim $sc ${long}s seed $s" offset_fit "$work/out.mcap"
  done
done
[ -d "$broad" ] || { echo "(no BROAD trials at $broad: set EARMAG_BROAD_DIR)" >&2; exit 0; }
for csv in "$broad"/*.csv; do
  trial="$(basename "$csv" .csv)"
  for variant in "default:" "soft:--soft" "gt-tilt:--gt-tilt" "soft gt-tilt:--soft --gt-tilt"; do
    name="${variant%%:*}"; opts="${variant#*:}"
    # shellcheck disable=SC2086
    "$bin" import broad "$csv" --out "$work/in.mcap" --seed "$seed" $opts > /dev/null
    for fit in $fitters; do
      "$bin" --log-level error replay "$work/in.mcap" --lockstep --config "$(config broad "$fit")" --out "$work/out.mcap" -q > /dev/null
      row "BROAD ${trial%%_*} $name" "$fit" "$work/out.mcap"
    done
  done
done
