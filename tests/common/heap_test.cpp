// keep_heap_for_frames: a frame's freed buffers come back without page faults.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cstddef>
#include <cstdlib>
#include <cstring>

#include "qrlandmark/common.hpp"

namespace {

long minor_faults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

void* volatile sink = nullptr;  // (keeps the compiler from eliding the allocations)

// One "frame": six 640 x 480 images made and written, then freed, as a frame's stages make and
// free theirs. Returns the minor page faults it took, or -1 if an allocation failed.
long frame() {
  constexpr std::size_t kImage = 640 * 480;
  const long before = minor_faults();
  void* images[6];
  for (void*& p : images) {
    p = std::malloc(kImage);
    if (!p) return -1;
    std::memset(p, 1, kImage);
    sink = p;
  }
  for (void* p : images) std::free(p);
  return minor_faults() - before;
}

// With glibc's default thresholds each such frame takes 420-460 faults, the first and every later
// one (each image is mapped afresh, or the heap's top, twice an image once free, is returned);
// kept, the second frame reuses the first's memory.
TEST(KeepHeapForFrames, ASecondFramesImagesAreTheFirstsMemory) {
  if (!qrl::keep_heap_for_frames()) GTEST_SKIP() << "not glibc's allocator (or under a sanitiser)";
  const long first = frame();
  const long second = frame(), third = frame();
  ASSERT_GE(first, 0);
  EXPECT_LT(second, 16) << "first frame " << first << " faults";
  EXPECT_LT(third, 16) << "first frame " << first << " faults";
}

}  // namespace
