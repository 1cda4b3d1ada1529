// LargeAllocator: big blocks are mapped (huge pages requested) and kept for reuse at the same
// size; small ones come from std::allocator. Values are whatever the vector was given.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <numeric>

#include "gbuf/large_alloc.h"
#include "gbuf/raster.h"

TEST(LargeAlloc, BigBlocksAreAlignedFilledAndReusedAtTheSameSize) {
  const size_t n = (size_t{3} << 20) / sizeof(double);  // 3 MiB: mapped
  const double* first = nullptr;
  {
    gbuf::LargeVector<double> v(n, 7.5);
    first = v.data();
    // 2 MiB-aligned (a huge page boundary) and filled with the value given.
    EXPECT_EQ(reinterpret_cast<uintptr_t>(first) % (uintptr_t{2} << 20), 0u);
    EXPECT_EQ(std::count(v.begin(), v.end(), 7.5), static_cast<std::ptrdiff_t>(n));
  }
  {
    // The freed block comes back for a request of the same size, and holds the new fill.
    gbuf::LargeVector<double> w(n, -1.0);
    EXPECT_EQ(w.data(), first);
    EXPECT_EQ(std::count(w.begin(), w.end(), -1.0), static_cast<std::ptrdiff_t>(n));
    // A different size does not take it (sizes must match for the mapping to go back whole).
    gbuf::LargeVector<double> other(n + (size_t{4} << 20) / sizeof(double), 0.0);
    EXPECT_NE(other.data(), first);
  }
  // Small blocks and growth behave as std::vector.
  gbuf::LargeVector<int32_t> s;
  for (int k = 0; k < 1000000; ++k) s.push_back(k);  // grows from small to mapped blocks
  EXPECT_EQ(std::accumulate(s.begin(), s.end(), int64_t{0}), int64_t{999999} * 1000000 / 2);
}

TEST(LargeAlloc, RasterPlanesLiveInLargeBlocks) {
  const gbuf::Grid g{0, 0, 0.01, 1000, 700};  // 700 000 doubles
  gbuf::Raster<double> r(g, 2.25);
  r.at(999, 699) = -3;
  EXPECT_EQ(r.values().size(), 700000u);
  EXPECT_EQ(r.at(0, 0), 2.25);
  EXPECT_EQ(r.at(999, 699), -3);
  const gbuf::Raster<double> c = r.Clone();
  EXPECT_EQ(c.at(999, 699), -3);
  EXPECT_NE(c.values().data(), r.values().data());
}
