#!/usr/bin/env bash
# Builds the .deb packages and installs them on this machine as an operator
# would (dpkg -i), then checks the installed service: `earmag --version`,
# `earmag plugins`, the unit with `systemd-analyze verify`, and the whole
# pipeline of /etc/earmag/gateway.yaml against a simulated user over DDS
# (`earmag demo --config /etc/earmag/gateway.yaml`). Removes them again
# (dpkg --purge) and the state the run left in /var/lib/earmag. CI runs it
# (.ci/run); it changes the machine, so it needs root and --yes.
# Usage: scripts/package-check.sh --yes [--domain N]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${EARMAG_BUILD_DIR:-$root/build}"
yes=0; domain=230
while [ $# -gt 0 ]; do
  case "$1" in
    --yes) yes=1 ;;
    --domain) domain="$2"; shift ;;
    *) echo "usage: $0 --yes [--domain N]" >&2; exit 2 ;;
  esac
  shift
done
[ "$yes" = 1 ] || { echo "package-check: installs earmag system-wide with dpkg -i; pass --yes" >&2; exit 2; }
[ "$(id -u)" -eq 0 ] || { echo "package-check: needs root (dpkg -i)" >&2; exit 2; }
out="$(mktemp -d "${TMPDIR:-/tmp}/earmag-pkg-XXXXXX")"
state_existed=0; [ -e /var/lib/earmag ] && state_existed=1
cleanup() {
  dpkg --purge earmag-dev earmag > /dev/null 2>&1 || true
  [ "$state_existed" = 1 ] || rm -rf /var/lib/earmag
  rm -rf "$out"
}
trap cleanup EXIT
fail() { echo "package-check: FAIL: $*" >&2; exit 1; }

cpack -G DEB -B "$out" --config "$build/CPackConfig.cmake" > "$out/cpack.log" 2>&1 || { cat "$out/cpack.log"; fail "cpack"; }
dpkg -i "$out"/earmag_*.deb "$out"/earmag-dev_*.deb || fail "dpkg -i"
dpkg -s earmag earmag-dev | grep -E "^(Package|Status|Version):"
command -v earmag | grep -qx /usr/bin/earmag || fail "earmag is not /usr/bin/earmag"
earmag --version
plugins="$(earmag plugins)" || fail "earmag plugins"
echo "$plugins" | head -3
grep -q "heading" <<< "$plugins" || fail "earmag plugins lists no heading plugin"
systemd-analyze verify /lib/systemd/system/earmag.service || fail "systemd-analyze verify of the installed unit"
earmag demo --config /etc/earmag/gateway.yaml --duration 300 --rate 10 --domain "$domain" -q || fail "the installed config"
ls /var/lib/earmag/calibrations/*.json > /dev/null 2>&1 || fail "the installed config persisted no calibration"
echo "package-check: PASS"
