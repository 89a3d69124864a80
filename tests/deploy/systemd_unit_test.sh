#!/usr/bin/env bash
# The shipped systemd unit (deploy/systemd/earmag.service), checked offline:
# `systemd-analyze verify` accepts it (ExecStart pointed at this build's
# binary, which must exist), and `systemd-analyze security` scores it at most
# 3.0 ("OK"; the unit before hardening scored 8.3 "EXPOSED"); the same with
# the DDS Security drop-in (earmag.service.d/security.conf) merged in.
# Usage: systemd_unit_test.sh UNIT_FILE EARMAG_BINARY
set -euo pipefail
unit="$1"; earmag="$2"
work="$(mktemp -d "${TMPDIR:-/tmp}/earmag-unit-XXXXXX")"
trap 'rm -rf "$work"' EXIT
sed "s|/opt/earmag/bin/earmag|$earmag|" "$unit" > "$work/earmag.service"
systemd-analyze verify "$work/earmag.service"
# --threshold is the exposure in tenths: above 30 (3.0) fails.
systemd-analyze security --offline=true --threshold=30 "$work/earmag.service" > "$work/security.txt" \
  || { cat "$work/security.txt"; echo "FAIL: the unit's exposure is above 3.0" >&2; exit 1; }
tail -1 "$work/security.txt"
# The secured variant: the drop-in's [Service] lines merged into the unit.
dropin="$(dirname "$unit")/earmag.service.d/security.conf"
cat "$work/earmag.service" "$dropin" > "$work/earmag-secured.service"
# verify only warns about an unknown key (a misspelt LoadCredential): any word from it fails.
out="$(systemd-analyze verify "$work/earmag-secured.service" 2>&1)"
[ -z "$out" ] || { echo "$out"; echo "FAIL: systemd-analyze verify complained about the secured unit" >&2; exit 1; }
systemd-analyze security --offline=true --threshold=30 "$work/earmag-secured.service" > "$work/security-secured.txt" \
  || { cat "$work/security-secured.txt"; echo "FAIL: the secured unit's exposure is above 3.0" >&2; exit 1; }
echo "with the security drop-in: $(tail -1 "$work/security-secured.txt")"
