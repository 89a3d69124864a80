#!/usr/bin/env bash
# The "First unlock" table of docs/accuracy.md: every preset through
# deploy/gateway.yaml in lockstep with this build and with a previous
# release's, on the same seeds, fused, side by side.
# Usage: scripts/accuracy-first-unlock.sh PREVIOUS_BUILD_DIR [seeds] [duration_s] > table.md
#   PREVIOUS_BUILD_DIR: a build of the previous release (its bin/earmag and plugins/*.so),
#   e.g. git worktree add ../prev 01b7534 && cmake -S ../prev -B ../prev/build -G Ninja && ninja -C ../prev/build
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
prev="$(cd "${1:?previous build dir}" && pwd)"; seeds="${2:-7 8 9}"; duration="${3:-600}"
new="${EARMAG_BUILD_DIR:-$root/build}"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
presets="static small-angles large-angles wild-indoor wild-outdoor interference adversarial commute bad-first-unlock"
. "$root/scripts/lib/build_tree.sh"
run() {  # build_dir scenario seed out.json; its own sim, replay and eval (each release reads its own IDL)
  local bin="$1/bin/earmag"
  EARMAG_PLUGIN_PATH="$1/plugins" "$bin" sim --scenario "$2" --duration "$duration" --seed "$3" --out "$work/in.mcap" -q \
    > /dev/null 2>&1 || { echo '{}' > "$4"; return; }
  EARMAG_PLUGIN_PATH="$1/plugins" "$bin" --log-level error replay "$work/in.mcap" --lockstep \
    --config "$(gateway_config_of "$1")" --out "$work/out.mcap" -q > /dev/null
  "$bin" eval "$work/out.mcap" --json > "$4" 2> /dev/null || true
}
echo "| scenario | seed | previous: refs to first commit | previous: first commit (s) | previous after 5 | whole run mean \\|e\\| | + 0.3° bound met | silent % | refs to first valid | first valid (s) | refs to first commit | first commit (s) | after 5 |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
for seed in $seeds; do
  for sc in $presets; do
    run "$prev" "$sc" "$seed" "$work/prev.json"
    run "$new" "$sc" "$seed" "$work/new.json"
    python3 - "$sc" "$seed" "$work/prev.json" "$work/new.json" <<'PY'
import json, sys
sc, seed, prev, new = sys.argv[1:]
def fused(p):
    try: return json.load(open(p)).get("fused", {}).get("u0") or {}
    except Exception: return {}
b, n = fused(prev), fused(new)
def f(v, fmt="%.2f"): return "–" if v is None else fmt % v
def i(v): return "–" if v is None else str(v)
ba5, mean = (b.get("after_k") or {}).get("5"), n.get("mean_abs_deg")
ok = "–" if ba5 is None or mean is None else ("yes" if mean <= ba5 + 0.3 else "**no**")
sil = n.get("silent_error_fraction")
print(f"| {sc} | {seed} | {i(b.get('refs_to_first'))} | {f(b.get('first_commit_s'), '%.0f')} | {f(ba5)} | {f(mean)} | {ok} | "
      f"{f(None if sil is None else 100 * sil)} | {i(n.get('refs_to_first_valid'))} | {f(n.get('first_valid_s'), '%.0f')} | "
      f"{i(n.get('refs_to_first'))} | {f(n.get('first_commit_s'), '%.0f')} | {f((n.get('after_k') or {}).get('5'))} |")
PY
  done
done
