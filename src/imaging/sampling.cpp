// Correlated multi-jittered sampling: A. Kensler, "Correlated Multi-Jittered Sampling", Pixar
// Technical Memo 13-01, 2013 (permute() and randfloat() are his hash-based constructions).
#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include "internal.hpp"

namespace qrl::imaging::detail {
namespace {

std::uint32_t permute(std::uint32_t i, std::uint32_t l, std::uint32_t p) {
  std::uint32_t w = l - 1;
  w |= w >> 1;
  w |= w >> 2;
  w |= w >> 4;
  w |= w >> 8;
  w |= w >> 16;
  do {
    i ^= p;
    i *= 0xe170893d;
    i ^= p >> 16;
    i ^= (i & w) >> 4;
    i ^= p >> 8;
    i *= 0x0929eb3f;
    i ^= p >> 23;
    i ^= (i & w) >> 1;
    i *= 1 | p >> 27;
    i *= 0x6935fa69;
    i ^= (i & w) >> 11;
    i *= 0x74dcb303;
    i ^= (i & w) >> 2;
    i *= 0x9e501cc3;
    i ^= (i & w) >> 2;
    i *= 0xc860a3df;
    i &= w;
    i ^= i >> 5;
  } while (i >= l);
  return (i + p) % l;
}

float randfloat(std::uint32_t i, std::uint32_t p) {
  i ^= p;
  i ^= i >> 17;
  i ^= i >> 10;
  i *= 0xb36534e5;
  i ^= i >> 12;
  i ^= i >> 21;
  i *= 0x93fc4795;
  i ^= 0xdf6e307f;
  i ^= i >> 17;
  i *= 1 | p >> 18;
  return static_cast<float>(i * (1.0 / 4294967808.0));
}

std::vector<Eigen::Vector2f> make_pattern(int s, int variant) {
  const auto n = static_cast<std::uint32_t>(s);
  const auto p = static_cast<std::uint32_t>(mix(static_cast<std::uint64_t>(variant) + 0x51ed27u));
  std::vector<Eigen::Vector2f> pts(static_cast<std::size_t>(s) * s);
  for (std::uint32_t k = 0; k < n * n; ++k) {
    const std::uint32_t i = k % n, j = k / n;
    const std::uint32_t sx = permute(i, n, p * 0xa511e9b3);
    const std::uint32_t sy = permute(j, n, p * 0x63d83595);
    const float jx = randfloat(k, p * 0xa399d265), jy = randfloat(k, p * 0x711ad6a5);
    pts[k] = {(static_cast<float>(i) + (static_cast<float>(sy) + jx) / s) / s,
              (static_cast<float>(j) + (static_cast<float>(sx) + jy) / s) / s};
  }
  return pts;
}

}  // namespace

std::uint64_t mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

std::span<const Eigen::Vector2f> cmj_pattern(int s, int variant) {
  static std::mutex mutex;
  static std::map<std::pair<int, int>, std::unique_ptr<std::vector<Eigen::Vector2f>>> cache;
  const std::lock_guard lock(mutex);
  auto& slot = cache[{s, variant}];
  if (!slot) slot = std::make_unique<std::vector<Eigen::Vector2f>>(make_pattern(s, variant));
  return *slot;
}

}  // namespace qrl::imaging::detail
