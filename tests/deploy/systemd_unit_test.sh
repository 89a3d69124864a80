#!/usr/bin/env bash
# The shipped systemd unit (deploy/systemd/earmag.service), checked offline:
# `systemd-analyze verify` accepts it (ExecStart pointed at this build's
# binary, which must exist), and `systemd-analyze security` scores it at most
# 3.0 ("OK"; the unit before hardening scored 8.3 "EXPOSED").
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
