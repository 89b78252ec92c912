// Steady-state heap for a frame loop (common.hpp: keep_heap_for_frames).
#include <cstddef>

#include "qrlandmark/common.hpp"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace qrl {

bool keep_heap_for_frames() {
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
  // glibc maps every block of 128 KB or more afresh (M_MMAP_THRESHOLD, raised dynamically as such
  // blocks are freed) and hands the heap's top back to the system once more than twice that is free
  // (M_TRIM_THRESHOLD). A frame's image-sized buffers (0.3 MB at 640 x 480) then come back as fresh
  // pages: 140-270 page faults a landmark frame. Fixed thresholds well above a frame's working set
  // keep it: the memory a frame frees stays with the process for the next.
  constexpr int kMmapThreshold = 32 << 20;  // blocks below this come from the heap (glibc's maximum)
  constexpr int kTrimThreshold = 64 << 20;  // free memory above this at the heap's top is returned
  return mallopt(M_MMAP_THRESHOLD, kMmapThreshold) == 1 && mallopt(M_TRIM_THRESHOLD, kTrimThreshold) == 1;
#else
  return false;  // (another allocator: its own policy stands)
#endif
}

}  // namespace qrl
