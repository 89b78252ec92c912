// A helper the detector's tests share.
#pragma once

#include <algorithm>
#include <vector>

namespace qrl::test {

// The median of an even number of values.
inline double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

}  // namespace qrl::test
