#include "gbuf/large_alloc.h"

#include <sys/mman.h>

#include <cstdint>
#include <new>

namespace gbuf {

namespace {
constexpr size_t kHuge = size_t{2} << 20;
size_t RoundUp(size_t bytes) { return (bytes + kHuge - 1) / kHuge * kHuge; }
}  // namespace

void* MapLarge(size_t bytes) {
  const size_t size = RoundUp(bytes);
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

void UnmapLarge(void* p, size_t bytes) noexcept {
  if (p) munmap(p, RoundUp(bytes));
}

}  // namespace gbuf
