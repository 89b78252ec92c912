#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/, clang, ASan + UBSan) in build-fuzz/ and runs each for SECONDS.
#   scripts/fuzz.sh [SECONDS] [TARGET...]     default 60 s, every target in fuzz/fuzz_*.cpp
# Seeds come from fuzz/corpus/TARGET/ (read only); the growing corpus is build-fuzz/corpus/TARGET/,
# crash inputs and logs are in build-fuzz/findings/. Prints one line per target (executions, coverage,
# crashes) and exits 1 if any target found a crash, a leak, an out-of-memory or a timeout (20 s per
# input); inputs slower than 10 s are kept and reported but do not fail.
# Environment: JOBS (build parallelism, default nproc), FUZZ_BUILD (tree, default build-fuzz),
# FUZZ_NO_BUILD=1 (run the targets as built).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
SECONDS_PER_TARGET=${1:-60}
[ $# -gt 0 ] && shift
JOBS=${JOBS:-$(nproc 2>/dev/null || echo 2)}
BUILD=${FUZZ_BUILD:-$ROOT/build-fuzz}

targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  for f in fuzz/fuzz_*.cpp; do t=$(basename "$f" .cpp); targets+=("${t#fuzz_}"); done
fi

if [ "${FUZZ_NO_BUILD:-0}" != 1 ]; then
  launcher=()
  command -v ccache >/dev/null 2>&1 && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
  # -O1 -g with assertions on (no NDEBUG): what libFuzzer recommends, and quicker to build than -O3.
  CC=clang CXX=clang++ cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" -DQRL_FUZZ=ON \
    -DQRL_BUILD_TESTS=OFF -DQRL_BUILD_BENCH=OFF -DQRL_WERROR="${QRL_WERROR:-OFF}" "${launcher[@]}" >/dev/null
  build_targets=()
  for t in "${targets[@]}"; do build_targets+=(--target "fuzz_$t"); done
  cmake --build "$BUILD" -j "$JOBS" "${build_targets[@]}"
fi

mkdir -p "$BUILD/findings"
status=0
printf '%-14s %12s %10s %8s %8s  %s\n' target executions exec/s cov crashes result
for t in "${targets[@]}"; do
  corpus=$BUILD/corpus/$t
  mkdir -p "$corpus"
  log=$BUILD/findings/$t.log
  rm -f "$BUILD/findings/$t-"*
  rc=0
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ASAN_OPTIONS=detect_leaks=1 \
    "$BUILD/fuzz/fuzz_$t" -max_total_time="$SECONDS_PER_TARGET" -timeout=20 -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="$BUILD/findings/$t-" "$corpus" "$ROOT/fuzz/corpus/$t" \
      >"$log" 2>&1 || rc=$?
  # (a crash on the first input leaves no statistics: `|| true` keeps set -e from ending the script)
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1 || true)
  speed=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1 || true)
  cov=$( (grep -o 'cov: [0-9]*' "$log" || true) | tail -1 | cut -d' ' -f2)
  crashes=$(find "$BUILD/findings" -type f \( -name "$t-crash-*" -o -name "$t-leak-*" -o -name "$t-timeout-*" \
    -o -name "$t-oom-*" \) | wc -l)
  slow=$(find "$BUILD/findings" -type f -name "$t-slow-unit-*" | wc -l)  # over 10 s: reported, not failed
  result=ok
  [ "$slow" -ne 0 ] && result="ok ($slow input(s) slower than 10 s kept in build-fuzz/findings/)"
  if [ "$rc" -ne 0 ] || [ "$crashes" -ne 0 ]; then
    result="FAILED (exit $rc; log $log)"
    status=1
  fi
  printf '%-14s %12s %10s %8s %8s  %s\n' "$t" "${runs:-?}" "${speed:-?}" "${cov:-?}" "$crashes" "$result"
done
exit $status
