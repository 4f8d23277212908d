#pragma once
/// \file
/// Colouring of the leader graph, so that forward-mode duals (or finite differences) recover
/// every block of a `StepJacobian` from a handful of directions instead of 2N.
///
/// Row block i of the step Jacobian has non-zero columns only at vehicle i and at its leader
/// L(i). If every vehicle's colour differs from its leader's, c(i) ≠ c(L(i)), then seeding all
/// vehicles of one colour at once (one direction for x, one for v) never mixes two non-zero
/// columns of the same row: reading row i in the directions of colours c(i) and c(L(i)) gives
/// exactly its self and leader blocks. The graph with edges {i, L(i)} has one outgoing edge per
/// vehicle, so a greedy colouring needs 2 colours on an open lane or an even ring and 3 on an
/// odd ring. A self-loop (a ring of one vehicle) is ignored: that vehicle's blocks add up.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace traad::jacobian {

/// Greedy proper colouring of the leader graph, recomputed only when the leaders change.
class LeaderColouring {
public:
    /// Colours the graph given by `leader` (−1 for none). Cheap when nothing changed.
    void update(const std::vector<int>& leader) {
        if (leader == cached_leader_ && !colour_.empty()) return;
        cached_leader_ = leader;
        const std::size_t n = leader.size();
        // Followers of each vehicle in compressed rows (counting sort by leader).
        offset_.assign(n + 1, 0);
        for (std::size_t i = 0; i < n; ++i)
            if (leader[i] >= 0 && static_cast<std::size_t>(leader[i]) != i) ++offset_[static_cast<std::size_t>(leader[i]) + 1];
        for (std::size_t i = 0; i < n; ++i) offset_[i + 1] += offset_[i];
        followers_.resize(offset_[n]);
        fill_.assign(offset_.begin(), offset_.end() - 1);
        for (std::size_t i = 0; i < n; ++i)
            if (leader[i] >= 0 && static_cast<std::size_t>(leader[i]) != i)
                followers_[static_cast<std::size_t>(fill_[static_cast<std::size_t>(leader[i])]++)] = static_cast<int>(i);

        ++generation_;
        colour_.assign(n, -1);
        count_ = 0;
        forbidden_.clear();
        for (std::size_t i = 0; i < n; ++i) {
            auto forbid = [&](int j) {
                if (j < 0 || static_cast<std::size_t>(j) == i) return;
                const int c = colour_[static_cast<std::size_t>(j)];
                if (c >= 0) forbidden_[static_cast<std::size_t>(c)] = static_cast<int>(i);
            };
            forbidden_.resize(static_cast<std::size_t>(count_) + 1, -1);
            forbid(leader[i]);
            for (int k = offset_[i]; k < offset_[i + 1]; ++k) forbid(followers_[static_cast<std::size_t>(k)]);
            int c = 0;
            while (forbidden_[static_cast<std::size_t>(c)] == static_cast<int>(i)) ++c;
            colour_[i] = c;
            count_ = std::max(count_, c + 1);
        }
    }

    /// Colour of vehicle i, in [0, count()).
    int colour(std::size_t i) const { return colour_[i]; }
    /// The colours of vehicles 0 … N − 1.
    const int* colours() const noexcept { return colour_.data(); }
    /// Counts the colourings computed (1 after the first `update`): unchanged while `update`
    /// finds the leaders unchanged, so a caller can keep what it derived from the colours.
    std::uint64_t generation() const noexcept { return generation_; }
    /// Number of colours used.
    int count() const noexcept { return count_; }
    /// True when c(i) ≠ c(L(i)) for every vehicle with a leader other than itself.
    bool is_proper(const std::vector<int>& leader) const {
        for (std::size_t i = 0; i < leader.size(); ++i)
            if (leader[i] >= 0 && static_cast<std::size_t>(leader[i]) != i &&
                colour_[i] == colour_[static_cast<std::size_t>(leader[i])])
                return false;
        return true;
    }

private:
    std::vector<int> cached_leader_;
    std::vector<int> colour_;
    std::vector<int> offset_, fill_, followers_, forbidden_;
    int count_ = 0;
    std::uint64_t generation_ = 0;
};

}  // namespace traad::jacobian
