// A shared pointer to an immutable object with the count in the same
// allocation (intrusive): what the persistent landmark maps are made of.
//
// Against std::shared_ptr: one count, not a control block with a second
// (weak) count and a virtual dispose called through it; and the pointer is
// 8 bytes, not 16, in every tree node. Freeing the last reference takes no
// atomic write (the count-of-one fast path, as libstdc++'s since GCC 12). The object is built in place and never changes, so many
// threads may read it and copy or drop pointers to it at once (the count is
// atomic).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <utility>

namespace rsslam {

template <typename T>
class ImmutablePtr {
  struct Box {
    template <typename... Args>
    explicit Box(Args&&... args) : value(std::forward<Args>(args)...) {}
    mutable std::atomic<int32_t> count{1};
    const T value;
  };

 public:
  ImmutablePtr() = default;
  ImmutablePtr(std::nullptr_t) {}  // NOLINT: like std::shared_ptr
  ImmutablePtr(const ImmutablePtr& other) : box_(other.box_) {
    if (box_) box_->count.fetch_add(1, std::memory_order_relaxed);
  }
  ImmutablePtr(ImmutablePtr&& other) noexcept : box_(std::exchange(other.box_, nullptr)) {}
  ImmutablePtr& operator=(ImmutablePtr other) noexcept {
    std::swap(box_, other.box_);
    return *this;
  }
  ~ImmutablePtr() { Release(box_); }

  template <typename... Args>
  static ImmutablePtr Make(Args&&... args) {
    return ImmutablePtr(new Box(std::forward<Args>(args)...));
  }

  const T* get() const { return box_ ? &box_->value : nullptr; }
  const T& operator*() const { return box_->value; }
  const T* operator->() const { return &box_->value; }
  explicit operator bool() const { return box_ != nullptr; }
  friend bool operator==(const ImmutablePtr& a, const ImmutablePtr& b) { return a.box_ == b.box_; }
  friend bool operator!=(const ImmutablePtr& a, const ImmutablePtr& b) { return a.box_ != b.box_; }
  friend bool operator==(const ImmutablePtr& a, std::nullptr_t) { return a.box_ == nullptr; }
  friend bool operator!=(const ImmutablePtr& a, std::nullptr_t) { return a.box_ != nullptr; }

  // Bytes of one object with its count (memory accounting).
  static constexpr size_t AllocationBytes() { return sizeof(Box); }

 private:
  explicit ImmutablePtr(const Box* box) : box_(box) {}
  static void Release(const Box* box) {
    if (!box) return;
    // A count of 1 is this pointer alone: no other thread can reach the box
    // to copy it, so the atomic decrement can be skipped. Acquire: the
    // decrements of the threads that dropped it before happen before the
    // delete.
    if (box->count.load(std::memory_order_acquire) == 1 ||
        box->count.fetch_sub(1, std::memory_order_acq_rel) == 1)
      delete box;
  }

  const Box* box_ = nullptr;
};

}  // namespace rsslam
