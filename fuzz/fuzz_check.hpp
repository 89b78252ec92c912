// Shared by the fuzz targets: a property violation is a crash that libFuzzer records with its input.
#pragma once

#include <cstdio>
#include <cstdlib>

#define QRL_FUZZ_CHECK(cond, what)                                                     \
  do {                                                                                 \
    if (!(cond)) {                                                                     \
      std::fprintf(stderr, "fuzz property violated: %s (%s:%d)\n", what, __FILE__, __LINE__); \
      std::abort();                                                                    \
    }                                                                                  \
  } while (0)
