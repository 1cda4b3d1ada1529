// Binning for the exact inverse offset (private): parallel counting sorts over fixed chunks,
// each keeping its items' order (the same result as the serial sort whatever the threads), and
// the lists of items per band of grid rows.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <utility>
#include <vector>

#include "context.h"

namespace cam::exact {

// A counting sort in parallel: item i (of n) files the values each(i, emit) emits, emit(key, value),
// under their keys (< nkeys); returns the start of every key's run in `out` (CSR). Items are cut
// into a fixed number of chunks, each counted and scattered by one task, so the order within a
// key is the items' order whatever the threads: the same result as the serial sort.
template <class T, class Each>
Vec<int32_t> ParallelBuckets(size_t n, size_t nkeys, Vec<T>& out, Each each) {
  const size_t nc = std::clamp<size_t>(n / 16384, 1, 8);
  Vec<int32_t> cnt(nc * nkeys), start(nkeys + 1);
  tbb::parallel_for(size_t{0}, nc, [&](size_t c) {
    int32_t* C = cnt.data() + c * nkeys;
    std::fill(C, C + nkeys, 0);
    for (size_t i = c * n / nc, e = (c + 1) * n / nc; i < e; ++i) each(i, [&](size_t key, const T&) { ++C[key]; });
  });
  // Totals per key, then each chunk's first slot per key.
  start[0] = 0;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nkeys, 8192), [&](const tbb::blocked_range<size_t>& rg) {
    for (size_t k = rg.begin(); k < rg.end(); ++k) {
      int32_t t = 0;
      for (size_t c = 0; c < nc; ++c) t += cnt[c * nkeys + k];
      start[k + 1] = t;
    }
  });
  for (size_t k = 1; k <= nkeys; ++k) start[k] += start[k - 1];
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nkeys, 8192), [&](const tbb::blocked_range<size_t>& rg) {
    for (size_t k = rg.begin(); k < rg.end(); ++k) {
      int32_t run = start[k];
      for (size_t c = 0; c < nc; ++c) {
        const int32_t t = cnt[c * nkeys + k];
        cnt[c * nkeys + k] = run;
        run += t;
      }
    }
  });
  out.resize(static_cast<size_t>(start[nkeys]));
  tbb::parallel_for(size_t{0}, nc, [&](size_t c) {
    int32_t* C = cnt.data() + c * nkeys;
    for (size_t i = c * n / nc, e = (c + 1) * n / nc; i < e; ++i)
      each(i, [&](size_t key, const T& v) { out[static_cast<size_t>(C[key]++)] = v; });
  });
  return start;
}

// Indices i < n in two lists, in index order: cls(i) = 1 files i in `a`, 2 in `b`, 0 in neither.
// Fixed chunks, each classified (once per item) and written by one task.
template <class Cls>
void ParallelSplit(size_t n, Cls cls, Vec<int32_t>& a, Vec<int32_t>& b) {
  const size_t nc = std::clamp<size_t>(n / 8192, 1, 16);
  Vec<char> c(n);
  std::vector<std::array<size_t, 2>> cnt(nc + 1, {0, 0});
  tbb::parallel_for(size_t{0}, nc, [&](size_t k) {
    size_t na = 0, nb = 0;
    for (size_t i = k * n / nc, e = (k + 1) * n / nc; i < e; ++i) {
      const char x = static_cast<char>(cls(i));
      c[i] = x;
      na += x == 1;
      nb += x == 2;
    }
    cnt[k + 1] = {na, nb};
  });
  for (size_t k = 1; k <= nc; ++k) cnt[k] = {cnt[k][0] + cnt[k - 1][0], cnt[k][1] + cnt[k - 1][1]};
  a.resize(cnt[nc][0]);
  b.resize(cnt[nc][1]);
  tbb::parallel_for(size_t{0}, nc, [&](size_t k) {
    size_t pa = cnt[k][0], pb = cnt[k][1];
    for (size_t i = k * n / nc, e = (k + 1) * n / nc; i < e; ++i) {
      if (c[i] == 1) a[pa++] = static_cast<int32_t>(i);
      else if (c[i] == 2) b[pb++] = static_cast<int32_t>(i);
    }
  });
}

// Items listed in the bands of rows their y-range meets (CSR).
template <class Items, class YRange>
std::pair<Vec<int32_t>, Vec<int32_t>> BinBands(const Lattice& grid, int nb, const Items& items,
                                                                YRange yrange, const Vec<int32_t>* only = nullptr) {
  // `only`: the items to list (by index), instead of all (or all kept).
  const double c0 = grid.c0y(), inv = 1 / grid.h;  // padded ranges: a rounded reciprocal is fine
  auto bandsOf = [&](double ylo, double yhi, int& b0, int& b1) {
    const int j0 = grid.CeilRow((ylo - c0) * inv), j1 = grid.FloorRow((yhi - c0) * inv);
    b0 = j0 / kBandRows;
    b1 = j1 < 0 ? -1 : j1 / kBandRows;
  };
  const size_t n = only ? only->size() : items.size();
  auto item = [&](size_t q) { return only ? static_cast<size_t>((*only)[q]) : q; };
  Vec<int32_t> list;
  Vec<int32_t> start = ParallelBuckets(n, static_cast<size_t>(nb), list, [&](size_t q, auto&& emit) {
    const size_t i = item(q);
    int b0, b1;
    double ylo, yhi;
    yrange(items[i], ylo, yhi);
    bandsOf(ylo, yhi, b0, b1);
    for (int b = b0; b <= b1; ++b) emit(static_cast<size_t>(b), static_cast<int32_t>(i));
  });
  return std::make_pair(std::move(start), std::move(list));
}

// The items of `srcs`, reordered by the first band of rows they meet (a counting sort), so the
// items a band visits lie together in memory.
template <class T, class YRange>
Vec<T> GatherByBand(const Lattice& grid, int nb, const std::vector<const Vec<T>*>& srcs, YRange yrange) {
  const double c0 = grid.c0y(), inv = 1 / grid.h;  // padded ranges: a rounded reciprocal is fine
  auto firstBand = [&](const T& it) {
    double ylo, yhi;
    yrange(it, ylo, yhi);
    const int j0 = grid.CeilRow((ylo - c0) * inv), j1 = grid.FloorRow((yhi - c0) * inv);
    return j0 > j1 ? nb : j0 / kBandRows;
  };
  // Item q of the sources taken as one list.
  std::vector<size_t> first(srcs.size() + 1, 0);
  for (size_t k = 0; k < srcs.size(); ++k) first[k + 1] = first[k] + srcs[k]->size();
  auto at = [&](size_t q) -> const T& {
    size_t k = 0;
    while (q >= first[k + 1]) ++k;
    return (*srcs[k])[q - first[k]];
  };
  Vec<T> out;
  ParallelBuckets(first.back(), static_cast<size_t>(nb) + 1, out, [&](size_t q, auto&& emit) {
    const T& it = at(q);
    emit(static_cast<size_t>(firstBand(it)), it);
  });
  return out;
}

}  // namespace cam::exact
