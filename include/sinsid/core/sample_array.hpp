#pragma once
// Per-sample array that either owns its elements (a SampleVector) or views a
// read-only file mapping (zero-copy load of the binary drive format).
//
// Why: on the VMs this project runs on, the first write to fresh memory costs
// far more than the copy itself (the host backs guest pages lazily), so
// copying a 300 MB drive into new memory took 0.5-1.2 s while mapping the
// file's page-cache pages takes ~0.05 s. A view is mapped MAP_PRIVATE and
// writable, so writing an element changes only this process's copy of the page
// (copy-on-write); any operation that changes the size first copies the view
// into owned memory. Copies of a SampleArray are always deep (value semantics).
#include <algorithm>
#include <cstddef>
#include <cstring>
#include <initializer_list>
#include <stdexcept>
#include <memory>
#include <type_traits>
#include <utility>

#include "sinsid/core/bulk_allocator.hpp"

namespace sinsid {

/// Keeps a mapping alive while views into it exist.
class MappedRegion {
 public:
  virtual ~MappedRegion() = default;
};

template <class T>
class SampleArray {
  static_assert(std::is_trivially_copyable_v<T>, "SampleArray holds trivially copyable samples");

 public:
  using value_type = T;
  using iterator = T*;
  using const_iterator = const T*;
  using size_type = size_t;

  SampleArray() = default;
  SampleArray(size_t n, const T& v = T()) : own_(n, v) {}
  SampleArray(std::initializer_list<T> il) : own_(il) {}
  SampleArray(SampleVector<T>&& v) noexcept : own_(std::move(v)) {}  // NOLINT: adopt
  SampleArray(const SampleArray& o) : own_(o.begin(), o.end()) {}
  SampleArray(SampleArray&& o) noexcept = default;
  SampleArray& operator=(const SampleArray& o) {
    if (this != &o) {
      SampleVector<T> v(o.begin(), o.end());
      *this = SampleArray(std::move(v));
    }
    return *this;
  }
  SampleArray& operator=(SampleArray&& o) noexcept = default;
  SampleArray& operator=(SampleVector<T>&& v) noexcept {
    map_.reset();
    view_ = nullptr;
    view_n_ = 0;
    own_ = std::move(v);
    return *this;
  }

  /// View `n` elements at `p` inside `region` (kept alive by this array).
  static SampleArray View(std::shared_ptr<const MappedRegion> region, T* p, size_t n) {
    SampleArray a;
    a.map_ = std::move(region);
    a.view_ = p;
    a.view_n_ = n;
    return a;
  }
  [[nodiscard]] bool is_view() const { return map_ != nullptr; }

  [[nodiscard]] size_t size() const { return is_view() ? view_n_ : own_.size(); }
  [[nodiscard]] bool empty() const { return size() == 0; }
  [[nodiscard]] size_t capacity() const { return is_view() ? view_n_ : own_.capacity(); }
  T* data() { return is_view() ? view_ : own_.data(); }
  const T* data() const { return is_view() ? view_ : own_.data(); }
  T& operator[](size_t i) { return data()[i]; }
  const T& operator[](size_t i) const { return data()[i]; }
  T& at(size_t i) { return own_check(i), data()[i]; }
  const T& at(size_t i) const { return own_check(i), data()[i]; }
  T& front() { return data()[0]; }
  const T& front() const { return data()[0]; }
  T& back() { return data()[size() - 1]; }
  const T& back() const { return data()[size() - 1]; }
  T* begin() { return data(); }
  T* end() { return data() + size(); }
  const T* begin() const { return data(); }
  const T* end() const { return data() + size(); }

  // Size-changing operations work on owned memory (a view is copied first).
  void push_back(const T& v) { Own().push_back(v); }
  template <class... A>
  T& emplace_back(A&&... a) { return Own().emplace_back(std::forward<A>(a)...); }
  void reserve(size_t n) { Own().reserve(n); }
  void resize(size_t n) { Own().resize(n); }
  void resize(size_t n, const T& v) { Own().resize(n, v); }
  void clear() { *this = SampleArray(); }
  template <class It>
  void assign(It first, It last) { *this = SampleArray(SampleVector<T>(first, last)); }
  T* erase(const T* first, const T* last) {
    const auto i = first - data(), j = last - data();
    auto& v = Own();
    return v.data() + (v.erase(v.begin() + i, v.begin() + j) - v.begin());
  }
  T* erase(const T* pos) { return erase(pos, pos + 1); }
  T* insert(const T* pos, const T& value) {
    const auto i = pos - data();
    auto& v = Own();
    return v.data() + (v.insert(v.begin() + i, value) - v.begin());
  }

  friend bool operator==(const SampleArray& a, const SampleArray& b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](const T& x, const T& y) {
             return std::memcmp(&x, &y, sizeof(T)) == 0;
           });
  }

 private:
  void own_check(size_t i) const {
    if (i >= size()) throw std::out_of_range("SampleArray::at");
  }
  SampleVector<T>& Own() {
    if (is_view()) {
      SampleVector<T> v(view_, view_ + view_n_);
      map_.reset();
      view_ = nullptr;
      view_n_ = 0;
      own_ = std::move(v);
    }
    return own_;
  }

  SampleVector<T> own_;
  std::shared_ptr<const MappedRegion> map_;
  T* view_ = nullptr;
  size_t view_n_ = 0;
};

}  // namespace sinsid
