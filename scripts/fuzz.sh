#!/usr/bin/env bash
# libFuzzer on every parser of outside input (issue 15, item 5): builds
# tests/fuzz's targets with clang, ASan and UBSan in their own build directory
# (EARMAG_FUZZ_BUILD_DIR, default build-fuzz), replays each target's
# regression inputs (tests/fuzz/regressions/<target>/, every past finding),
# then fuzzes each for SECONDS from its committed seed corpus
# (tests/fuzz/corpus/<target>/). A crash, a leak, undefined behaviour, an
# allocation over 2 GB or an input taking over 10 s fails, with the input
# saved and its path printed. CI runs it (.ci/run) with 30 s per target.
# Usage: scripts/fuzz.sh [SECONDS] [TARGET...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${EARMAG_FUZZ_BUILD_DIR:-$root/build-fuzz}"
seconds="${1:-30}"; shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(fuzz_host_config fuzz_scenario_yaml fuzz_mcap_reader fuzz_cdr fuzz_cof fuzz_broad_csv)
command -v clang++ > /dev/null || { echo "fuzz: clang++ not found (scripts/deps.txt: clang, libclang-rt-14-dev)" >&2; exit 2; }

if [ ! -f "$build/build.ninja" ]; then
  CC=clang CXX=clang++ cmake -S "$root" -B "$build" -G Ninja -DEARMAG_FUZZ=ON -DEARMAG_BUILD_TESTS=OFF \
    -DEARMAG_BUILD_BENCHMARKS=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo > "$build.configure.log" 2>&1 \
    || { cat "$build.configure.log"; exit 1; }
fi
ninja -C "$build" earmag_fuzz_targets > "$build/fuzz-build.log" 2>&1 || { tail -40 "$build/fuzz-build.log"; exit 1; }

work="$(mktemp -d "${TMPDIR:-/tmp}/earmag-fuzz-XXXXXX")"
trap 'rm -rf "$work"' EXIT
findings="$root/build-fuzz-findings"
export ASAN_OPTIONS="detect_leaks=1:allocator_may_return_null=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
failed=0
for t in "${targets[@]}"; do
  bin="$build/fuzz/$t"
  [ -x "$bin" ] || { echo "fuzz: no target $t" >&2; exit 2; }
  regressions="$root/tests/fuzz/regressions/$t"
  if [ -d "$regressions" ] && [ -n "$(ls -A "$regressions")" ]; then
    if ! "$bin" -rss_limit_mb=2048 -timeout=10 "$regressions"/* > "$work/$t.regressions.log" 2>&1; then
      tail -30 "$work/$t.regressions.log"; echo "fuzz: $t: a regression input fails again" >&2; failed=1; continue
    fi
  fi
  mkdir -p "$work/$t" "$findings"
  if "$bin" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
       -artifact_prefix="$findings/$t-" "$work/$t" "$root/tests/fuzz/corpus/$t" > "$work/$t.log" 2>&1; then
    runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/$t.log")"
    cov="$(grep -oE 'cov: [0-9]+' "$work/$t.log" | tail -1)"
    echo "fuzz: $t: ${runs:-?} inputs in ${seconds} s, ${cov:-cov ?}, no finding"
  else
    tail -40 "$work/$t.log"
    echo "fuzz: $t: FINDING, input saved as $(ls -t "$findings/$t-"* 2>/dev/null | head -1)" >&2
    echo "      fix it, then add the input to tests/fuzz/regressions/$t/" >&2
    failed=1
  fi
done
exit "$failed"
