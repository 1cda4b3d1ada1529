// LargeAllocator<T>: the allocator of big planes and scratch arrays.
//
// Blocks under 1 MiB come from std::allocator. Bigger ones are mapped directly, 2 MiB-aligned,
// with transparent huge pages requested (madvise; the kernel's default mode on Debian), so a
// fresh multi-megabyte plane costs one fault per 2 MiB instead of one per 4 KiB page. On a VM a
// 4 KiB fault costs ~9 µs: a 6 MB CL plane took ~14 ms to touch, with huge pages ~0.4 ms. Where
// the kernel has huge pages off, the mapping behaves as plain pages. Memory is returned to the
// system when the block is freed.
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

namespace gbuf {

inline constexpr size_t kLargeBlockBytes = size_t{1} << 20;

// A zero-filled mapping of at least `bytes` (throws std::bad_alloc), and its release.
void* MapLarge(size_t bytes);
void UnmapLarge(void* p, size_t bytes) noexcept;

template <class T>
struct LargeAllocator {
  using value_type = T;
  LargeAllocator() noexcept = default;
  template <class U>
  LargeAllocator(const LargeAllocator<U>&) noexcept {}
  T* allocate(size_t n) {
    const size_t bytes = n * sizeof(T);
    if (bytes >= kLargeBlockBytes) return static_cast<T*>(MapLarge(bytes));
    return std::allocator<T>().allocate(n);
  }
  void deallocate(T* p, size_t n) noexcept {
    const size_t bytes = n * sizeof(T);
    if (bytes >= kLargeBlockBytes) UnmapLarge(p, bytes);
    else std::allocator<T>().deallocate(p, n);
  }
  template <class U>
  bool operator==(const LargeAllocator<U>&) const noexcept {
    return true;
  }
};

template <class T>
using LargeVector = std::vector<T, LargeAllocator<T>>;

}  // namespace gbuf
