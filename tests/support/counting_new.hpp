#pragma once
// The global operator new of a test executable, replaced by one that counts its calls, for the
// checks that a warm loop does not allocate. Include it in exactly one file of the executable (a
// replacement is defined once per program); other files declare
//     std::size_t traad_test_allocations() noexcept;
// A file of its own keeps the tests' inlined new/delete pairs away from the replacement (GCC's
// -Wmismatched-new-delete).
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

namespace counting_new {
inline std::atomic<std::size_t> allocations{0};
}  // namespace counting_new

/// Calls of the global operator new so far.
std::size_t traad_test_allocations() noexcept { return counting_new::allocations.load(std::memory_order_relaxed); }

void* operator new(std::size_t size) {
    counting_new::allocations.fetch_add(1, std::memory_order_relaxed);
    if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
