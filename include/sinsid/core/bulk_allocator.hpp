#pragma once
// Allocator for large sample arrays. On the VMs this project runs on, first
// touch of fresh anonymous memory costs ~10 us per 4 KiB page (one VM exit per
// fault): zero-filling 300 MB took 0.6-0.8 s, while mmap(MAP_POPULATE) maps
// and zeroes the same in ~0.06 s. Blocks of 1 MiB or more are therefore
// mapped populated; smaller ones come from the ordinary heap. Elements of
// trivial types are default-initialised (no second zero-fill on resize).
#include <sys/mman.h>

#include <cstddef>
#include <cstring>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace sinsid {

template <class T>
class BulkAllocator {
 public:
  using value_type = T;
  static constexpr size_t kMapThresholdBytes = size_t{1} << 20;

  BulkAllocator() noexcept = default;
  template <class U>
  BulkAllocator(const BulkAllocator<U>&) noexcept {}  // NOLINT: rebinding

  T* allocate(size_t n) {
    const size_t bytes = n * sizeof(T);
    if (bytes < kMapThresholdBytes) return std::allocator<T>{}.allocate(n);
    void* p = ::mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_POPULATE, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) noexcept {
    const size_t bytes = n * sizeof(T);
    if (bytes < kMapThresholdBytes) {
      std::allocator<T>{}.deallocate(p, n);
    } else {
      ::munmap(p, bytes);
    }
  }
  /// Default-initialise trivial types (value-init would memset pages again).
  template <class U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
    if constexpr (std::is_trivially_default_constructible_v<U>) {
      ::new (static_cast<void*>(p)) U;
    } else {
      ::new (static_cast<void*>(p)) U();
    }
  }
  /// Copies of trivially copyable samples as plain 8-byte-aligned moves (GCC
  /// otherwise emits a slow `rep movs` per 56-byte record).
  template <class U>
    requires std::is_trivially_copyable_v<U>
  void construct(U* p, const U& src) noexcept {
    std::memcpy(static_cast<void*>(p), &src, sizeof(U));
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
  template <class U>
  bool operator==(const BulkAllocator<U>&) const noexcept { return true; }
};

/// Vector for per-sample arrays (IMU records, temperatures, replay outputs).
template <class T>
using SampleVector = std::vector<T, BulkAllocator<T>>;

}  // namespace sinsid
