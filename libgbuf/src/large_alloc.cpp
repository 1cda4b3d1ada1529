#include "gbuf/large_alloc.h"

#include <sys/mman.h>

#include <cstdint>
#include <mutex>
#include <new>
#include <vector>

namespace gbuf {

namespace {

constexpr size_t kHuge = size_t{2} << 20;
size_t RoundUp(size_t bytes) { return (bytes + kHuge - 1) / kHuge * kHuge; }

// Freed mappings kept for reuse, so a pipeline that builds and drops planes of the same sizes over
// and over (a job's operations, a benchmark's iterations) does not pay the kernel's page zeroing
// each time. Bounded: past kCacheBytes the oldest go back to the system.
constexpr size_t kCacheBytes = size_t{512} << 20;
struct Block {
  void* p;
  size_t size;
};
std::mutex g_mutex;
std::vector<Block>& Cache() {
  static std::vector<Block>* cache = new std::vector<Block>();  // never destroyed: safe at exit
  return *cache;
}
size_t g_cached = 0;

void* MapFresh(size_t size) {
  // Map one huge page more than needed and trim both ends to a 2 MiB boundary.
  void* raw = mmap(nullptr, size + kHuge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (raw == MAP_FAILED) throw std::bad_alloc();
  const uintptr_t base = reinterpret_cast<uintptr_t>(raw);
  const uintptr_t aligned = (base + kHuge - 1) / kHuge * kHuge;
  if (aligned > base) munmap(raw, aligned - base);
  const uintptr_t end = base + size + kHuge, used = aligned + size;
  if (end > used) munmap(reinterpret_cast<void*>(used), end - used);
  void* p = reinterpret_cast<void*>(aligned);
  madvise(p, size, MADV_HUGEPAGE);  // a hint: without huge pages the block works the same
  return p;
}

}  // namespace

void* MapLarge(size_t bytes) {
  const size_t size = RoundUp(bytes);
  {
    // A cached block of exactly this size (a block is always released with the size it was asked
    // for, so sizes must match for the mapping to be returned whole).
    std::lock_guard<std::mutex> lock(g_mutex);
    std::vector<Block>& cache = Cache();
    for (size_t k = cache.size(); k-- > 0;)
      if (cache[k].size == size) {
        void* p = cache[k].p;
        g_cached -= size;
        cache.erase(cache.begin() + static_cast<std::ptrdiff_t>(k));
        return p;
      }
  }
  return MapFresh(size);
}

void UnmapLarge(void* p, size_t bytes) noexcept {
  if (!p) return;
  const size_t size = RoundUp(bytes);
  std::vector<Block> release;
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    std::vector<Block>& cache = Cache();
    try {
      cache.push_back({p, size});
      g_cached += size;
    } catch (...) {
      munmap(p, size);
      return;
    }
    while (g_cached > kCacheBytes && !cache.empty()) {
      release.push_back(cache.front());
      g_cached -= cache.front().size;
      cache.erase(cache.begin());
    }
  }
  for (const Block& b : release) munmap(b.p, b.size);
}

}  // namespace gbuf
