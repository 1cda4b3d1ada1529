// Raster<T>: one plane of values over a Grid.
//
// Moves are cheap; copies are explicit (Clone) so a multi-megabyte plane is never copied by
// accident. Bounds are checked when GBUF_DEBUG_CHECKS is on. Each plane documents its "empty"
// value (see gbuffer.h); Raster itself only fills with the value it is given.
#pragma once

#include <algorithm>
#include <vector>

#include "gbuf/base/check.h"
#include "gbuf/grid.h"
#include "gbuf/large_alloc.h"

namespace gbuf {

template <class T>
class Raster {
 public:
  Raster() = default;
  Raster(const Grid& g, T fill) : grid_(g), data_(static_cast<size_t>(g.size()), fill) {}
  // Values left unset (a trivial T is not initialized): for a producer that writes every value
  // itself, in parallel where it first touches them.
  struct NoFill {};
  Raster(const Grid& g, NoFill) : grid_(g), data_(static_cast<size_t>(g.size())) {}

  Raster(Raster&&) noexcept = default;
  Raster& operator=(Raster&&) noexcept = default;
  Raster(const Raster&) = delete;
  Raster& operator=(const Raster&) = delete;
  Raster Clone() const {
    Raster r;
    r.grid_ = grid_;
    r.data_ = data_;
    return r;
  }

  const Grid& grid() const { return grid_; }
  int nx() const { return grid_.nx; }
  int ny() const { return grid_.ny; }
  bool empty() const { return data_.empty(); }

  T& at(int i, int j) {
    GBUF_DCHECK(grid_.contains(i, j));
    return data_[static_cast<size_t>(grid_.index(i, j))];
  }
  const T& at(int i, int j) const {
    GBUF_DCHECK(grid_.contains(i, j));
    return data_[static_cast<size_t>(grid_.index(i, j))];
  }
  T* row(int j) { return data_.data() + grid_.index(0, j); }
  const T* row(int j) const { return data_.data() + grid_.index(0, j); }

  // Row-major values (big planes live in huge-page mappings: large_alloc.h).
  LargeVector<T>& values() { return data_; }
  const LargeVector<T>& values() const { return data_; }
  void Fill(T v) { std::fill(data_.begin(), data_.end(), v); }

 private:
  Grid grid_;
  LargeVector<T> data_;
};

}  // namespace gbuf
