// numpy's summation order, shared by the compiled kernels (bridge/tracking/_shape_kernel.cpp,
// bridge/labeling/_view_kernel.cpp) so that their sums are numpy's to the last bit.
#pragma once

#include <cstddef>

namespace numpy_sum {

// numpy's pairwise sum of a[0..n) (DOUBLE_pairwise_sum): add.reduce over a contiguous row,
// ndarray.sum of a 1-d array
inline double pairwise(const double* a, std::size_t n) {
  if (n < 8) {
    double res = 0.0;
    for (std::size_t i = 0; i < n; ++i) res += a[i];
    return res;
  }
  if (n <= 128) {
    double r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j];
    std::size_t i = 8;
    for (; i < n - (n % 8); i += 8)
      for (int j = 0; j < 8; ++j) r[j] += a[i + j];
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += a[i];
    return res;
  }
  const std::size_t half = (n / 2) - (n / 2) % 8;
  return pairwise(a, half) + pairwise(a + half, n - half);
}

// numpy's sum of a[0..n): its identity 0.0 plus the pairwise sum (so -0.0 terms sum to 0.0)
inline double sum(const double* a, std::size_t n) { return 0.0 + pairwise(a, n); }

}  // namespace numpy_sum
