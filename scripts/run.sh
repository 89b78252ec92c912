#!/usr/bin/env bash
# One entry point for a fresh Debian 12 machine: installs what is missing, configures, builds, runs.
#   scripts/run.sh demo [ARGS...]  build (Release) and run `qrlandmark demo ARGS...` (output in out/demo/)
#   scripts/run.sh test            build Release and ASan+UBSan trees, run the whole CTest suite in both,
#                                  then each libFuzzer target for QRL_FUZZ_SECONDS (default 15; 0 skips) s
#   scripts/run.sh build           build the Release tree only
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
JOBS=$(nproc 2>/dev/null || echo 2)

what=${1:-}
[ $# -gt 0 ] && shift

bash scripts/deps.sh

configure_build() {  # dir, extra cmake args...
  local dir=$1; shift
  cmake -S "$ROOT" -B "$dir" -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
  cmake --build "$dir" -j "$JOBS"
}

case "$what" in
  build)
    configure_build build
    ;;
  demo)
    configure_build build
    exec build/apps/qrlandmark/qrlandmark demo "$@"
    ;;
  test)
    werror=OFF
    [ "${CI:-}" = "true" ] && werror=ON
    configure_build build -DQRL_WERROR=$werror
    (cd build && ctest --output-on-failure -j "$JOBS" --timeout 600)
    # The same suite under AddressSanitizer + UndefinedBehaviorSanitizer.
    configure_build build-asan -DQRL_WERROR=$werror -DQRL_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo
    (cd build-asan && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 LSAN_OPTIONS=suppressions=$ROOT/.ci/lsan.supp UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
       ctest --output-on-failure -j "$JOBS" --timeout 900 -LE no_sanitize)
    # libFuzzer targets (fuzz/, clang tree build-fuzz/), a short run each; scripts/fuzz.sh SECONDS for
    # more, QRL_FUZZ_SECONDS=0 to skip.
    if [ "${QRL_FUZZ_SECONDS:-15}" != 0 ]; then
      QRL_WERROR=$werror JOBS=$JOBS bash scripts/fuzz.sh "${QRL_FUZZ_SECONDS:-15}"
    fi
    ;;
  *)
    echo "usage: scripts/run.sh demo|test|build" >&2
    exit 2
    ;;
esac
