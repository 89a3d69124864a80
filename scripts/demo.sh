#!/usr/bin/env bash
# The main job: installs what is missing, builds, runs `earmag demo` (a
# simulated user with two earbuds, a host over DDS, headings and their error).
# Usage: scripts/demo.sh [earmag demo options...]   e.g. scripts/demo.sh --duration 60
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
build="${EARMAG_BUILD_DIR:-$root/build}"
exec "$build/bin/earmag" demo "$@"
