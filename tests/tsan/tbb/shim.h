// A ThreadSanitizer stand-in for the part of oneTBB that gbcam uses (parallel_for,
// parallel_reduce, parallel_invoke, parallel_sort, blocked_range, enumerable_thread_specific),
// built only in the TSan lane (scripts/sanitize.sh puts this folder before the system's).
//
// Why: Debian's libtbb is not built with TSan, so the hand-off of a task from the thread that
// spawns it to the worker that runs it, and back at the join, is invisible to TSan, and every
// result written by a worker and read after the loop is reported as a race (measured: a plain
// parallel_for over a vector, read after the loop, is reported). Suppressing those reports would
// suppress ours too (every body runs under TBB's frames). Here the work runs on std::threads
// started per call and joined before it returns, which TSan understands, with chunks handed out
// dynamically so that bodies really run concurrently and in varying order. Semantics as TBB's
// (ranges split to the grain size; reductions combine partial results); not for speed.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <functional>
#include <list>
#include <mutex>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

namespace tbb {

namespace shim {

inline int Workers() { return 4; }  // more than CI's cores: bodies interleave

// Runs work(k) for k in [0, n) on Workers() threads, chunks taken from a shared counter.
template <typename F>
void Run(size_t n, F&& work) {
  if (n == 0) return;
  std::atomic<size_t> next{0};
  auto loop = [&] {
    for (size_t k; (k = next.fetch_add(1)) < n;) work(k);
  };
  std::vector<std::thread> threads;
  const int w = static_cast<int>(std::min<size_t>(static_cast<size_t>(Workers()), n));
  for (int t = 1; t < w; ++t) threads.emplace_back(loop);
  loop();
  for (auto& t : threads) t.join();
}

}  // namespace shim

template <typename Value>
class blocked_range {
 public:
  using const_iterator = Value;
  blocked_range(Value begin, Value end, size_t grain = 1) : begin_(begin), end_(end), grain_(grain ? grain : 1) {}
  Value begin() const { return begin_; }
  Value end() const { return end_; }
  size_t size() const { return static_cast<size_t>(end_ - begin_); }
  bool empty() const { return !(begin_ < end_); }
  size_t grainsize() const { return grain_; }

  // The chunks a parallel loop hands out: pieces of at most the grain size (at least 64 pieces
  // when the grain allows, so small ranges still run on several threads).
  std::vector<blocked_range> Chunks() const {
    std::vector<blocked_range> out;
    const size_t n = size();
    const size_t step = std::max<size_t>(1, std::min(grain_, (n + 63) / 64));
    for (size_t k = 0; k < n; k += step)
      out.emplace_back(static_cast<Value>(begin_ + k), static_cast<Value>(begin_ + std::min(n, k + step)), grain_);
    return out;
  }

 private:
  Value begin_, end_;
  size_t grain_;
};

template <typename Range, typename Body>
void parallel_for(const Range& range, const Body& body) {
  const auto chunks = range.Chunks();
  shim::Run(chunks.size(), [&](size_t k) { body(chunks[k]); });
}

template <typename Index, typename Body,
          typename = std::enable_if_t<std::is_integral_v<Index>>>
void parallel_for(Index first, Index last, const Body& body) {
  if (!(first < last)) return;
  shim::Run(static_cast<size_t>(last - first), [&](size_t k) { body(static_cast<Index>(first + static_cast<Index>(k))); });
}

template <typename Range, typename Value, typename RealBody, typename Reduction>
Value parallel_reduce(const Range& range, const Value& identity, const RealBody& body, const Reduction& reduce) {
  const auto chunks = range.Chunks();
  std::vector<Value> part(chunks.size(), identity);
  shim::Run(chunks.size(), [&](size_t k) { part[k] = body(chunks[k], identity); });
  Value v = identity;
  for (const Value& p : part) v = reduce(v, p);
  return v;
}

template <typename... F>
void parallel_invoke(const F&... f) {
  std::vector<std::function<void()>> fs{std::function<void()>(f)...};
  shim::Run(fs.size(), [&](size_t k) { fs[k](); });
}

template <typename It, typename Compare>
void parallel_sort(It first, It last, const Compare& cmp) {
  std::sort(first, last, cmp);
}
template <typename It>
void parallel_sort(It first, It last) {
  std::sort(first, last);
}

// One T per thread that asks (local()), made by the initializer or copied from the exemplar;
// iterating visits every thread's T (in the order the threads first asked).
template <typename T>
class enumerable_thread_specific {
 public:
  enumerable_thread_specific() : make_([] { return T(); }) {}
  template <typename Init>
  explicit enumerable_thread_specific(Init init) {
    if constexpr (std::is_invocable_r_v<T, Init>)
      make_ = [init] { return init(); };
    else
      make_ = [v = T(init)] { return v; };
  }

  T& local() {
    const std::thread::id me = std::this_thread::get_id();
    std::lock_guard<std::mutex> lock(mu_);
    for (auto& [id, v] : items_)
      if (id == me) return v;
    items_.emplace_back(me, make_());
    return items_.back().second;
  }

  class const_iterator {
   public:
    using inner = typename std::list<std::pair<std::thread::id, T>>::const_iterator;
    explicit const_iterator(inner it) : it_(it) {}
    const T& operator*() const { return it_->second; }
    const T* operator->() const { return &it_->second; }
    const_iterator& operator++() {
      ++it_;
      return *this;
    }
    bool operator!=(const const_iterator& o) const { return it_ != o.it_; }
    bool operator==(const const_iterator& o) const { return it_ == o.it_; }

   private:
    inner it_;
  };
  const_iterator begin() const { return const_iterator(items_.begin()); }
  const_iterator end() const { return const_iterator(items_.end()); }
  size_t size() const { return items_.size(); }

 private:
  std::function<T()> make_;
  std::mutex mu_;
  std::list<std::pair<std::thread::id, T>> items_;  // a list: local() references stay valid
};

}  // namespace tbb
