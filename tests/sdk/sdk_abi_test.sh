#!/usr/bin/env bash
# The compatibility promise of docs/plugins.md, checked on every commit: a
# plugin built against the previous commit's SDK (its plugin_sdk.cpp, its
# headers, its IDL's generated types) loads in this commit's host and
# exchanges messages with it unchanged (no rebuild). The plugin decodes the
# host's MagBatch and publishes a Heading computed from it; the test
# recomputes every value from the recording.
# Usage: sdk_abi_test.sh BUILD_DIR SOURCE_DIR
# Needs the repository's history (the previous commit); a checkout without it
# builds against its own SDK instead and says so (a warning on stderr).
set -euo pipefail
build="$(cd "$1" && pwd)"; src="$(cd "$2" && pwd)"
earmag="$build/bin/earmag"
work="$(mktemp -d "${TMPDIR:-/tmp}/earmag-abi-XXXXXX")"
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

mkdir "$work/prev"
if prev="$(git -C "$src" rev-parse --verify -q 'HEAD~1^{commit}' 2> /dev/null)"; then
  git -C "$src" archive "$prev" core/sdk idl | tar -x -C "$work/prev" || fail "git archive $prev"
  echo "sdk_abi_test: plugin built against the SDK of $(git -C "$src" log -1 --format='%h %s' "$prev" | cut -c1-80)"
else
  # A checkout without history (a tarball, a shallow clone) has no previous
  # SDK: the plugin is then built against this tree's SDK, standalone, which
  # still checks the build recipe and the boundary, but not across commits.
  mkdir -p "$work/prev/core" && cp -r "$src/core/sdk" "$work/prev/core/" && cp -r "$src/idl" "$work/prev/"
  echo "sdk_abi_test: WARNING: no previous commit in $src (no git history): built against this tree's SDK;" \
       "the cross-commit check needs a clone with history" >&2
fi

cmake -S "$src/tests/sdk/abi" -B "$work/abi" -G Ninja -DPREV_SRC="$work/prev" > "$work/cfg.log" 2>&1 ||
  { cat "$work/cfg.log"; fail "configure"; }
cmake --build "$work/abi" > "$work/build.log" 2>&1 || { cat "$work/build.log"; fail "build against the previous SDK"; }

# A commit that bumps EARMAG_PLUGIN_ABI_VERSION breaks the promise on purpose
# (docs/plugins.md, "Compatibility"): then what is checked is the other half of
# it, that this host refuses the older plugin with a message naming both ABIs.
abi_of() { sed -n 's/^#define EARMAG_PLUGIN_ABI_VERSION \([0-9]*\)u.*/\1/p' "$1/core/sdk/include/earmag/plugin_abi.h"; }
prev_abi="$(abi_of "$work/prev")"; this_abi="$(abi_of "$src")"
[ -n "$prev_abi" ] && [ -n "$this_abi" ] || fail "no EARMAG_PLUGIN_ABI_VERSION in plugin_abi.h"
if [ "$prev_abi" != "$this_abi" ]; then
  set +e; "$earmag" plugins --dir "$work/abi/plugins" > "$work/list.txt" 2>&1; rc=$?; set -e
  [ "$rc" -eq 4 ] || { cat "$work/list.txt"; fail "a plugin of ABI $prev_abi listed with exit $rc, not 4"; }
  grep -q "plugin ABI mismatch: built for ABI $prev_abi, this host speaks ABI $this_abi" "$work/list.txt" ||
    { cat "$work/list.txt"; fail "the refusal does not name both ABIs"; }
  echo "sdk_abi_test: this commit bumps the plugin ABI $prev_abi -> $this_abi: the previous SDK's plugin is refused, naming both"
  exit 0
fi

"$earmag" plugins --dir "$work/abi/plugins" --json > "$work/list.json" || { cat "$work/list.json"; fail "this host does not load it"; }

cat > "$work/host.yaml" <<YAML
host:
  id: abi
  domain_id: 0
  profile_file: $src/deploy/profiles/udp_loopback.xml
plugins:
  - plugin: $work/abi/plugins/libearmag_abi_probe.so
    params: { offset_deg: 10 }
YAML
"$earmag" sim --scenario large-angles --duration 30 --seed 3 --out "$work/in.mcap" -q > /dev/null
"$earmag" --log-level error replay "$work/in.mcap" --lockstep --config "$work/host.yaml" --out "$work/out.mcap" -q \
  > "$work/replay.log" 2>&1 || { cat "$work/replay.log"; fail "lockstep replay with the plugin"; }
"$earmag" echo raw/mag --from "$work/in.mcap" > "$work/mag.jsonl"
# The probe writes single Headings (what every SDK has), not the pipeline's HeadingBatch.
"$earmag" echo heading --type earmag::msg::Heading --from "$work/out.mcap" > "$work/heading.jsonl"
python3 - "$work/mag.jsonl" "$work/heading.jsonl" <<'PY' || fail "messages across the boundary"
import json, math, sys
mags = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
outs = [json.loads(l) for l in open(sys.argv[2]) if l.strip()]
expect = {}
for m in mags:
    if m["samples"]:
        s = m["samples"][0]
        expect[(m["device_id"], s["sample_time_ns"])] = (math.degrees(math.atan2(s["y_ut"], s["x_ut"])) + 10 + 720) % 360
assert len(outs) == len(expect) > 100, (len(outs), len(expect))
worst = 0.0
for h in outs:
    e = expect[(h["device_id"], h["sample_time_ns"])]
    worst = max(worst, abs((h["heading_deg"] - e + 180) % 360 - 180))
assert worst < 1e-3, worst
print(f"sdk_abi_test: {len(outs)} headings from the previous SDK's plugin, worst difference {worst:.2e} deg")
PY
