// detail::WorkerPool (core/worker_pool.hpp): every part runs once per call, on its own thread
// for parts > 0, and the pool is reusable; an exception of a part reaches the caller after all
// parts finished (the first by part index), and the pool still works afterwards.
#include <doctest/doctest.h>

#include <atomic>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "traad/core/worker_pool.hpp"

TEST_CASE("WorkerPool runs every part once per call and rethrows the first failure") {
    traad::detail::WorkerPool pool(3);
    CHECK(pool.parts() == 3);
    std::vector<int> runs(3, 0);
    std::vector<std::thread::id> ids(3);
    auto task = [&](std::size_t part) {
        ++runs[part];
        ids[part] = std::this_thread::get_id();
    };
    for (int call = 0; call < 5; ++call) pool.run(task);
    CHECK(runs == std::vector<int>{5, 5, 5});
    CHECK(ids[0] == std::this_thread::get_id());  // part 0 on the caller
    CHECK(ids[1] != ids[0]);
    CHECK(ids[2] != ids[1]);

    std::atomic<int> finished{0};
    auto failing = [&](std::size_t part) {
        ++finished;
        if (part >= 1) throw std::runtime_error("part " + std::to_string(part));
    };
    CHECK_THROWS_WITH_AS(pool.run(failing), "part 1", std::runtime_error);
    CHECK(finished == 3);  // the other parts completed
    pool.run(task);
    CHECK(runs == std::vector<int>{6, 6, 6});
}
