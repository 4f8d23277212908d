#pragma once
/// \file
/// `DualArrays<T, K>`: N duals of width K in structure-of-arrays form — the N values in one
/// array, the N derivatives of each direction k in an array of their own — and `DualArrayState<K>`,
/// a traffic state of such duals.
///
/// A `std::vector<Dual<T, K>>` interleaves each value with its K derivatives (stride K + 1), so
/// a loop over vehicles on it can at best vectorise across the K directions of one vehicle. With
/// one array per component, the loop loads K + 1 contiguous vectors and vectorises across
/// vehicles, the way a plain `double` loop does: the integrators' `advance` on a `DualArrayState`
/// gathers each vehicle's duals into registers, runs the same per-vehicle update as on any other
/// scalar, and scatters the result (or hands it to a sink, `advance_into`: jacobian::ColouredDual's
/// step on a chain road).
///
///     traad::DualArrays<double, 2> a(3);
///     a.value()[1] = 4.0;          // the value row
///     a.derivative(0)[1] = 1.0;    // direction 0's row
///     const traad::Dual<double, 2> d = a[1];   // {4, {1, 0}}
///     a.set(2, d * d);

#include <bit>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"

namespace traad {

/// N duals of width K, each component in its own contiguous row of N (file comment).
template <class T, int K>
class DualArrays {
    static_assert(K >= 1, "traad::DualArrays: the number of directions K must be at least 1");

public:
    using value_type = Dual<T, K>;

    DualArrays() = default;
    /// N duals, all zero.
    explicit DualArrays(std::size_t n) { resize(n); }

    /// Number of duals.
    std::size_t size() const noexcept { return n_; }
    /// N duals. The contents after a resize that changes N are unspecified (the rows move; fill
    /// them before use). Keeps capacity, so a reused array does not allocate.
    void resize(std::size_t n) {
        n_ = n;
        stride_ = n + 2 * row_padding;
        data_.resize((static_cast<std::size_t>(K) + 1) * stride_);
        for (std::size_t r = 0; r <= std::size_t(K); ++r) data_[r * stride_ + row_padding - 1] = T(0);  // before each row
    }

    /// The row of the N values.
    T* value() noexcept { return data_.data() + row_padding; }
    const T* value() const noexcept { return data_.data() + row_padding; }
    /// The row of the N derivatives in direction k, 0 <= k < K.
    T* derivative(int k) noexcept { return data_.data() + (static_cast<std::size_t>(k) + 1) * stride_ + row_padding; }
    const T* derivative(int k) const noexcept { return data_.data() + (static_cast<std::size_t>(k) + 1) * stride_ + row_padding; }

    /// Dual i, gathered from the K + 1 rows.
    value_type operator[](std::size_t i) const noexcept { return before(i + 1); }
    /// Dual i − 1, and for i = 0 the zero slot before each row: a vehicle loop can read every
    /// vehicle's predecessor without a branch, and select vehicle 0's own leader instead.
    value_type before(std::size_t i) const noexcept {
        value_type d;
        d.v = data_[row_padding - 1 + i];
        for (std::size_t k = 0; k < std::size_t(K); ++k) d.d[k] = data_[(k + 1) * stride_ + row_padding - 1 + i];
        return d;
    }
    /// Scatters `d` into position i of the K + 1 rows.
    void set(std::size_t i, const value_type& d) noexcept {
        data_[row_padding + i] = d.v;
        for (std::size_t k = 0; k < std::size_t(K); ++k) data_[(k + 1) * stride_ + row_padding + i] = d.d[k];
    }

private:
    // Each row has 8 elements before it and 8 after: rows N + 16 apart, not N, since with N a
    // multiple of 512 doubles the rows would start 4 KiB apart, and a vehicle loop that loads
    // each row at index i and stores elsewhere at i stalls on the loads' false dependence on
    // those stores (4K aliasing; ColouredDual at N = 4096: 19.5 against 15.8 µs,
    // bench/eigen_autodiff_step); the element just before each row is the zero `before(0)`
    // reads, and the 8 keep the rows' alignment.
    static constexpr std::size_t row_padding = 8;

    std::vector<T> data_;  // row r (0: values, k + 1: direction k) at offset r·(N + 16) + 8
    std::size_t n_ = 0;
    std::size_t stride_ = 0;
};

namespace detail {
// A mask of all ones for true, of zeros for false, for `select_bits`.
inline std::uint64_t mask_of(bool condition) noexcept { return std::uint64_t{0} - std::uint64_t{condition}; }
// `mask ? a : b` for a mask of all ones or all zeros, by bits: no branch in a vehicle loop (GCC
// turns two `?:` on one condition into a branch there, and keeps the loop scalar).
inline double select_bits(std::uint64_t mask, double a, double b) noexcept {
    return std::bit_cast<double>((std::bit_cast<std::uint64_t>(a) & mask) | (std::bit_cast<std::uint64_t>(b) & ~mask));
}
// The same for each component of a dual.
template <int K>
Dual<double, K> select_dual(std::uint64_t mask, const Dual<double, K>& a, const Dual<double, K>& b) noexcept {
    Dual<double, K> r;
    r.v = select_bits(mask, a.v, b.v);
    [&]<std::size_t... k>(std::index_sequence<k...>) {
        ((r.d[k] = select_bits(mask, a.d[k], b.d[k])), ...);
    }(std::make_index_sequence<std::size_t(K)>{});
    return r;
}
}  // namespace detail

/// Positions (m) and speeds (m/s) of N vehicles as duals of width K in structure-of-arrays form;
/// vehicle 0 is the front-most, as in `TrafficState`.
template <int K>
struct DualArrayState {
    DualArrays<double, K> x;  ///< positions, m
    DualArrays<double, K> v;  ///< speeds, m/s

    /// Number of vehicles.
    std::size_t size() const noexcept { return x.size(); }
    /// Resizes both; keeps capacity.
    void resize(std::size_t n) {
        x.resize(n);
        v.resize(n);
    }
};

/// Throws InvalidArgument unless the state's positions and speeds have the same length (both are
/// public, so a caller can resize one alone).
template <int K>
void require_consistent_sizes(const DualArrayState<K>& s, std::string_view context) {
    if (s.x.size() != s.v.size()) [[unlikely]]
        detail::throw_invalid(context, "state.v.size()", static_cast<double>(s.v.size()),
                              "state.x.size() = " + std::to_string(s.x.size()) + " (one speed per position)");
}

}  // namespace traad
