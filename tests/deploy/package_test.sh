#!/usr/bin/env bash
# The Debian packages (cmake/EarmagPackage.cmake) as built from this tree:
# what they hold, and that what they hold runs, unpacked (dpkg-deb -x) into a
# scratch root, without installing anything on this machine (scripts/
# package-check.sh installs them with dpkg -i; CI runs it).
# Usage: package_test.sh BUILD_DIR DOMAIN_ID
set -euo pipefail
build="$1"; domain="$2"
work="$(mktemp -d "${TMPDIR:-/tmp}/earmag-deb-XXXXXX")"
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

cpack -G DEB -B "$work/out" --config "$build/CPackConfig.cmake" > "$work/cpack.log" 2>&1 \
  || { cat "$work/cpack.log"; fail "cpack"; }
version="$(sed -n 's/^set(CPACK_PACKAGE_VERSION "\(.*\)")$/\1/p' "$build/CPackConfig.cmake")"
arch="$(dpkg --print-architecture)"
deb="$work/out/earmag_${version}_${arch}.deb"; dev="$work/out/earmag-dev_${version}_${arch}.deb"
[ -f "$deb" ] && [ -f "$dev" ] || { ls "$work/out"; fail "expected earmag_${version}_${arch}.deb and earmag-dev_${version}_${arch}.deb"; }

field() { dpkg-deb -f "$1" "$2"; }
[ "$(field "$deb" Package)" = earmag ] || fail "earmag's Package field"
[ "$(field "$dev" Package)" = earmag-dev ] || fail "earmag-dev's Package field"
field "$deb" Depends | grep -q "libfastrtps2.9" || fail "earmag does not depend on Fast DDS: $(field "$deb" Depends)"
field "$dev" Depends | grep -q "earmag (= $version)" || fail "earmag-dev does not depend on this earmag"
dpkg-deb --ctrl-tarfile "$deb" | tar -xO ./conffiles | grep -qx /etc/earmag/gateway.yaml \
  || fail "/etc/earmag/gateway.yaml is not a conffile"

dpkg-deb -c "$deb" | awk '{print $6}' > "$work/deb.txt"
dpkg-deb -c "$dev" | awk '{print $6}' > "$work/dev.txt"
for f in ./usr/bin/earmag ./usr/lib/earmag/plugins/libearmag_heading.so ./usr/lib/earmag/plugins/libearmag_offset_fit.so \
         ./usr/share/earmag/profiles/udp_loopback.xml ./usr/share/earmag/profiles/shm.xml \
         ./etc/earmag/gateway.yaml ./lib/systemd/system/earmag.service; do
  grep -qx "$f" "$work/deb.txt" || fail "earmag lacks $f"
done
for f in ./usr/include/earmag/plugin.hpp ./usr/lib/cmake/earmag/earmagConfig.cmake ./usr/lib/cmake/earmag/EarmagPlugin.cmake \
         ./usr/lib/libearmag_plugin_sdk.a ./usr/lib/pkgconfig/earmag-sdk.pc; do
  grep -qx "$f" "$work/dev.txt" || fail "earmag-dev lacks $f"
done
# Each file in one package only, no test plugin, no debug info.
comm -12 <(grep -v '/$' "$work/deb.txt" | sort) <(grep -v '/$' "$work/dev.txt" | sort) > "$work/both.txt"
[ ! -s "$work/both.txt" ] || fail "in both packages: $(cat "$work/both.txt")"
! grep -qE "libearmag_(probe|throwing_configure|not_a_plugin)" "$work/deb.txt" || fail "a test plugin is packaged"

root="$work/root"
dpkg-deb -x "$deb" "$root"
readelf -S "$root/usr/bin/earmag" | grep -q "\.debug_info" && fail "usr/bin/earmag carries debug info (not stripped)"
unit="$root/lib/systemd/system/earmag.service"
grep -q "^ExecStart=/usr/bin/earmag run --config /etc/earmag/gateway.yaml$" "$unit" || fail "the unit's ExecStart: $(grep ExecStart "$unit")"
grep -q "state_dir: /var/lib/earmag/calibrations" "$root/etc/earmag/gateway.yaml" || fail "the service config keeps no calibrations"

"$root/usr/bin/earmag" --version | grep -q "$version" || fail "earmag --version"
"$root/usr/bin/earmag" plugins --json > "$work/plugins.json" || fail "earmag plugins"
python3 - "$work/plugins.json" "$root" <<'PY' || fail "the unpacked plugin listing"
import json, sys
listing, root = json.load(open(sys.argv[1])), sys.argv[2]
names = sorted(p["name"] for p in listing)
for n in ("unlock_events", "reference_checks", "offset_fit", "interference_fit", "drift_monitor", "heading", "lr_fusion"):
    assert n in names, names
assert all(p["path"].startswith(root + "/usr/lib/earmag/plugins/") for p in listing), listing
assert not any("error" in p for p in listing), listing
PY
# The service config, its state kept in the scratch root instead of /var/lib:
# the whole pipeline against a simulated user over DDS.
sed "s|/var/lib/earmag|$work/state|" "$root/etc/earmag/gateway.yaml" > "$root/etc/earmag/test.yaml"
"$root/usr/bin/earmag" demo --config "$root/etc/earmag/test.yaml" --duration 300 --rate 10 --domain "$domain" -q \
  > "$work/demo.log" 2>&1 || { cat "$work/demo.log"; fail "earmag demo with the packaged config"; }
ls "$work/state/calibrations"/*.json > /dev/null 2>&1 || fail "no calibration persisted in the service config's state_dir"
tail -3 "$work/demo.log"
echo "package_test: $(basename "$deb") ($(du -k "$deb" | cut -f1) kB), $(basename "$dev") ($(du -k "$dev" | cut -f1) kB): PASS"
