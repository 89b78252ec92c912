// The benchmarks' main: Google Benchmark's, with the heap kept from frame to frame as the
// `qrlandmark` command keeps it (qrl::keep_heap_for_frames; it applies to every detector in this
// process, ours and AprilTag alike). --qrl_default_heap leaves glibc's defaults.
#include <benchmark/benchmark.h>

#include <cstring>

#include "qrlandmark/common.hpp"

int main(int argc, char** argv) {
  bool keep = true;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--qrl_default_heap") == 0) {
      keep = false;
      for (int j = i; j + 1 < argc; ++j) argv[j] = argv[j + 1];
      argv[--argc] = nullptr;
      break;
    }
  }
  if (keep) qrl::keep_heap_for_frames();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
