#!/usr/bin/env bash
# This build against another one (a previous release, a branch) on the same
# recordings: every preset's recording is made once by this build's simulator,
# then replayed in lockstep through each build's own deploy/gateway.yaml and
# scored by each build's `earmag eval --json`. The other build must read this
# build's recordings (same IDL), e.g. the commit before a change.
# Usage: scripts/accuracy-compare.sh OTHER_BUILD_DIR [--seeds "61 62"] [--duration S] [--users N]
#                                    [--presets "wild-outdoor interference"] > table.md
#   OTHER_BUILD_DIR: a build tree (bin/earmag, plugins/*.so), e.g.
#     git worktree add ../base 46b09fa && cmake -S ../base -B ../base/build -G Ninja -DEARMAG_BUILD_TESTS=OFF \
#       && ninja -C ../base/build
# Per run: fused mean |error| (averaged over the run's users), the largest per-bud silent share,
# the fused valid share, the fused streaming / quiet mean |error| (over the users); then per
# preset the mean over the seeds and the silent shares summed.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
other="$(cd "${1:?other build dir}" && pwd)"; shift
this="${EARMAG_BUILD_DIR:-$root/build}"
seeds="61 62 63 64 65 66"; duration=600; users=1
presets="static small-angles large-angles wild-indoor wild-outdoor interference adversarial commute bad-first-unlock"
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --users) users="$2"; shift 2 ;;
    --presets) presets="$2"; shift 2 ;;
    *) echo "accuracy-compare.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
. "$root/scripts/lib/build_tree.sh"
score() {  # build_dir in.mcap out.json
  EARMAG_PLUGIN_PATH="$1/plugins" "$1/bin/earmag" --log-level error replay "$2" --lockstep \
    --config "$(gateway_config_of "$1")" --out "$work/out.mcap" -q > /dev/null
  "$1/bin/earmag" eval "$work/out.mcap" --json > "$3"
}
for sc in $presets; do
  for seed in $seeds; do
    "$this/bin/earmag" sim --scenario "$sc" --duration "$duration" --seed "$seed" --users "$users" \
      --out "$work/in.mcap" -q > /dev/null
    score "$other" "$work/in.mcap" "$work/$sc-$seed-other.json"
    score "$this" "$work/in.mcap" "$work/$sc-$seed-this.json"
  done
done
python3 - "$work" "$duration" "$users" "$seeds" $presets << 'PY'
import json, sys
work, duration, users, seeds, presets = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4].split(), sys.argv[5:]
def figures(path):
    j = json.load(open(path))
    fused = [f for f in j.get("fused", {}).values() if f.get("mean_abs_deg") is not None]
    mean = sum(f["mean_abs_deg"] for f in fused) / len(fused) if fused else float("nan")
    valid = sum(f.get("valid_fraction") or 0 for f in fused) / len(fused) if fused else 0.0
    silent = max([d.get("silent_error_fraction") or 0 for d in j.get("devices", {}).values()] + [0])
    # streaming / quiet mean |error| (issue 10's ratio): of the users' means, "–" with nothing streamed
    split = [(f["streaming"]["mean_abs_deg"], f["quiet"]["mean_abs_deg"]) for f in fused
             if (f.get("streaming") or {}).get("mean_abs_deg") and (f.get("quiet") or {}).get("mean_abs_deg")]
    ratio = sum(a for a, _ in split) / sum(b for _, b in split) if split else None
    return mean, 100 * silent, 100 * valid, ratio
print(f"{duration} s, {users} user(s) per run; other build → this build")
print()
print("| preset | seed | mean \\|e\\| | worst bud silent % | fused valid % | streaming / quiet |")
print("|---|---|---|---|---|---|")
r = lambda v: "–" if v is None else f"{v:.2f}"
summary = []
for sc in presets:
    sums = [0.0, 0.0, 0.0, 0.0]
    for seed in seeds:
        o, t = figures(f"{work}/{sc}-{seed}-other.json"), figures(f"{work}/{sc}-{seed}-this.json")
        print(f"| {sc} | {seed} | {o[0]:.2f} → {t[0]:.2f} | {o[1]:.2f} → {t[1]:.2f} | {o[2]:.1f} → {t[2]:.1f} "
              f"| {r(o[3])} → {r(t[3])} |")
        sums = [sums[0] + o[0], sums[1] + t[0], sums[2] + o[1], sums[3] + t[1]]
    summary.append((sc, sums[0] / len(seeds), sums[1] / len(seeds), sums[2], sums[3]))
print()
print("| preset | mean \\|e\\| over the seeds | worst bud silent %, summed over the seeds |")
print("|---|---|---|")
for sc, mo, mt, so, st in summary:
    print(f"| {sc} | {mo:.2f} → {mt:.2f} | {so:.2f} → {st:.2f} |")
PY
