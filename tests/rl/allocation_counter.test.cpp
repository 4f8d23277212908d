// The global operator new of the rl test executable, replaced by one that counts its calls, for
// the allocation checks of the learners (shac.test.cpp). In its own file so that no test's
// inlined new/delete pairs meet the replacement (GCC's -Wmismatched-new-delete).
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

namespace {
std::atomic<std::size_t> allocations{0};
}  // namespace

/// Calls of the global operator new so far.
std::size_t traad_test_allocations() noexcept { return allocations.load(std::memory_order_relaxed); }

void* operator new(std::size_t size) {
    allocations.fetch_add(1, std::memory_order_relaxed);
    if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
