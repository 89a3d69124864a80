#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the whole chain end
# to end over DDS in three processes: `earmag sim --live` (a simulated user with
# two earbuds and a phone), a host running deploy/gateway.yaml, and `earmag demo`
# printing the calibrated and fused headings against ground truth.
# Usage: scripts/demo.sh [earmag demo options...]
#   e.g. scripts/demo.sh --scenario wild-outdoor --duration 1200 --rate 20
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
build="${EARMAG_BUILD_DIR:-$root/build}"
exec "$build/bin/earmag" demo --config "$root/deploy/gateway.yaml" "$@"
