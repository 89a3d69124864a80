#!/usr/bin/env bash
# The test command: installs what is missing, builds, runs every test with CTest.
# Usage: scripts/test.sh [ctest options...]   e.g. scripts/test.sh -L unit
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
build="${EARMAG_BUILD_DIR:-$root/build}"
ctest --test-dir "$build" --output-on-failure -j "${EARMAG_JOBS:-$(nproc)}" "$@"
