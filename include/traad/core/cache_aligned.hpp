#pragma once
/// \file
/// `CacheAlignedVector<T>`: a `std::vector` whose storage starts on a cache line (64 bytes).
///
/// Vectors of per-environment values that several threads write, each its own slice: when the
/// storage starts on a line and a slice boundary falls on a multiple of 64 bytes (for doubles,
/// slices of a multiple of 8 environments, as B = 64 on 2 threads), no line holds two threads'
/// values, so no thread's store invalidates a line another thread is using (false sharing).

#include <cstddef>
#include <new>
#include <vector>

namespace traad {

/// The cache line of the machines traad targets, bytes.
inline constexpr std::size_t cache_line_bytes = 64;

/// An allocator whose every block starts on a cache line.
template <class T>
struct CacheAlignedAllocator {
    using value_type = T;
    CacheAlignedAllocator() noexcept = default;
    template <class U>
    CacheAlignedAllocator(const CacheAlignedAllocator<U>&) noexcept {}
    T* allocate(std::size_t n) {
        return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t{cache_line_bytes}));
    }
    void deallocate(T* p, std::size_t) noexcept { ::operator delete(p, std::align_val_t{cache_line_bytes}); }
    template <class U>
    bool operator==(const CacheAlignedAllocator<U>&) const noexcept {
        return true;
    }
};

/// A `std::vector` of T on cache-aligned storage.
template <class T>
using CacheAlignedVector = std::vector<T, CacheAlignedAllocator<T>>;

}  // namespace traad
