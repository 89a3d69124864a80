#!/usr/bin/env bash
# A partner's path, end to end (issue 13): install earmag into a prefix, build
# examples/plugin-template out of tree against it with only find_package(earmag),
# run its unit test, list it with the installed `earmag plugins`, run it in an
# installed host behind the calibration pipeline over DDS and see its output.
# Also the install's hygiene: no test plugin installed, no build tree searched.
# Usage: sdk_install_test.sh BUILD_DIR SOURCE_DIR DOMAIN_ID
set -euo pipefail
build="$1"; src="$2"; domain="$3"
work="$(mktemp -d "${TMPDIR:-/tmp}/earmag-sdk-XXXXXX")"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2> /dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2> /dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
prefix="$work/prefix"

cmake --install "$build" --prefix "$prefix" > "$work/install.log" || { cat "$work/install.log"; fail "install"; }
# The packages' /etc config and unit (install component "service") are not part of a plain install.
! grep -qE "/etc/earmag|systemd/system" "$work/install.log" || fail "a plain install wrote outside its prefix"

# Hygiene: what is installed, and what the installed binary searches.
for p in probe throwing_configure not_a_plugin; do
  [ ! -e "$prefix/lib/earmag/plugins/libearmag_$p.so" ] || fail "test plugin $p installed"
done
for f in include/earmag/plugin.hpp include/earmag/msg/calibration.h include/earmag/testing/stage_harness.hpp \
         include/earmag/domain/orientation_filter.h include/earmag/domain/expected_field.h include/earmag/domain/host_settings.h include/earmag/wmm/wmm.h include/earmag/wmm/site_params.h \
         include/earmag/util/result.h lib/cmake/earmag/earmagConfig.cmake \
         lib/cmake/earmag/earmagConfigVersion.cmake lib/cmake/earmag/EarmagPlugin.cmake lib/pkgconfig/earmag-sdk.pc; do
  [ -f "$prefix/$f" ] || fail "$f not installed"
done
"$prefix/bin/earmag" plugins --json > "$work/installed.json" || fail "installed earmag plugins"
python3 - "$work/installed.json" "$prefix" <<'PY' || fail "installed plugin listing"
import json, sys
listing, prefix = json.load(open(sys.argv[1])), sys.argv[2]
names = [p.get("name") for p in listing]
assert "heading" in names and "offset_fit" in names, names
assert len(names) == len(set(names)), f"listed twice: {names}"
outside = [p["path"] for p in listing if not p["path"].startswith(prefix + "/")]
assert not outside, f"an installed binary looked outside its prefix: {outside}"
assert not any("error" in p for p in listing), listing
PY

# The template, out of tree: its own configure, build and test.
tpl="$work/template"
cmake -S "$src/examples/plugin-template" -B "$tpl" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_PREFIX_PATH="$prefix" > "$work/configure.log" 2>&1 || { cat "$work/configure.log"; fail "template configure"; }
cmake --build "$tpl" > "$work/build.log" 2>&1 || { cat "$work/build.log"; fail "template build"; }
ctest --test-dir "$tpl" --output-on-failure > "$work/ctest.log" 2>&1 || { cat "$work/ctest.log"; fail "template test"; }
grep -q "100% tests passed" "$work/ctest.log" || fail "template tests did not all pass"

# Loadable as a host loads it, and visible as a partner checks it.
"$prefix/bin/earmag" plugins --dir "$tpl/plugins" --json > "$work/template.json" || fail "earmag plugins --dir"
python3 -c 'import json,sys; p=json.load(open(sys.argv[1])); assert [x["name"] for x in p] == ["heading_smoother"], p' \
  "$work/template.json" || fail "template plugin listing"
# And --dir with a plugin that does not load exits non-zero.
mkdir "$work/broken" && echo "not a library" > "$work/broken/libearmag_broken.so"
set +e; "$prefix/bin/earmag" plugins --dir "$work/broken" > /dev/null 2>&1; rc=$?; set -e
[ "$rc" -eq 4 ] || fail "earmag plugins --dir on an unloadable plugin exited $rc, not 4"

# Over DDS: the installed host runs the pipeline and the template's stage from
# the configured host.yaml; a simulated user feeds it; echo sees the output.
"$prefix/bin/earmag" --log-level warn run --config "$tpl/host.yaml" --domain "$domain" --duration 120 \
  > "$work/host.log" 2>&1 &
pids+=($!)
"$prefix/bin/earmag" echo heading/smoothed --type earmag::msg::HeadingBatch --domain "$domain" --profile "$prefix/share/earmag/profiles/udp_loopback.xml" \
  --timeout 12 > "$work/echo.jsonl" 2> "$work/echo.err" &
echo_pid=$!
pids+=($echo_pid)
"$prefix/bin/earmag" sim --live --scenario large-angles --duration 120 --rate 10 --wait-for 1 -q \
  --domain "$domain" --profile "$prefix/share/earmag/profiles/udp_loopback.xml" > "$work/sim.log" 2>&1 &
pids+=($!)
wait "$echo_pid" || { cat "$work/host.log" "$work/echo.err" "$work/sim.log"; fail "no output on heading/smoothed"; }
python3 - "$work/echo.jsonl" <<'PY' || fail "heading/smoothed output"
import json, sys
batches = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
assert all(b["headings"] and all(h["device_id"] == b["device_id"] for h in b["headings"]) for b in batches), batches[0]
rows = [h for b in batches for h in b["headings"]]
assert len(rows) >= 400, len(rows)  # 10 s of a 50 Hz pair at 10x, less the start
assert all(r["device_id"].startswith("u0/") for r in rows), rows[0]
valid = [r for r in rows if r["valid"]]
# The pipeline commits from the sim's unlocks; the stage smooths what is valid.
assert valid, "no valid smoothed heading: the pipeline never calibrated"
assert all(0 <= r["heading_deg"] < 360 for r in valid), valid[0]
print(f"heading/smoothed: {len(batches)} batches, {len(rows)} samples, {len(valid)} valid")
PY
# An installed service config (/etc/earmag/gateway.yaml in deploy/systemd/earmag.service) names
# its profile relatively, as the tree's deploy/gateway.yaml does: the install's profiles serve it.
mkdir -p "$work/etc"
cp "$src/deploy/gateway.yaml" "$work/etc/gateway.yaml"
"$prefix/bin/earmag" plugins --config "$work/etc/gateway.yaml" > "$work/etc.log" 2>&1 \
  || { cat "$work/etc.log"; fail "an installed config with a relative profile_file"; }
echo "sdk_install_test: installed, template built and tested, loaded, ran over DDS (domain $domain)"
