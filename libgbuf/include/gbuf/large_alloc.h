// LargeAllocator<T>: the allocator of big planes and scratch arrays.
//
// Blocks under 1 MiB come from std::allocator. Bigger ones are mapped directly, 2 MiB-aligned,
// with transparent huge pages requested (madvise; the kernel's default mode on Debian), so a
// fresh multi-megabyte plane costs one fault per 2 MiB instead of one per 4 KiB page. On a VM a
// 4 KiB fault costs ~9 µs: a 6 MB CL plane took ~14 ms to touch, with huge pages ~0.4 ms. Where
// the kernel has huge pages off, the mapping behaves as plain pages. Freed blocks are kept (up to
// 512 MiB, oldest released first) and handed out again for a request of the same size: a job or a
// benchmark that rebuilds planes of one size does not pay the kernel's zeroing each time.
#pragma once

#include <cstddef>
#include <memory>
#include <new>
#include <utility>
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
  // Elements made without a value are default-initialized: vector(n) of a trivial type is not
  // zero-filled (a big scratch array is written before it is read; give a value to fill).
  template <class U>
  void construct(U* p) noexcept(noexcept(::new(static_cast<void*>(p)) U)) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
  template <class U>
  bool operator==(const LargeAllocator<U>&) const noexcept {
    return true;
  }
};

template <class T>
using LargeVector = std::vector<T, LargeAllocator<T>>;

}  // namespace gbuf
