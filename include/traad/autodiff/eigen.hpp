// traad/autodiff/eigen.hpp — Eigen 3.4 integration of traad::Dual.
//
// Makes `Eigen::Matrix<traad::Dual<T, K>, ...>` a first-class Eigen scalar type:
//   * Eigen::NumTraits<Dual<T, K>> (real, signed, non-integer; limits from std::numeric_limits,
//     costs scaled by the K + 1 components);
//   * Eigen::ScalarBinaryOpTraits so that Dual × T, T × Dual (and Dual × other arithmetic types)
//     yield Dual: `Md * 2.0`, `Md * Mdouble`, `Mdouble * vd`, `vd.dot(vdouble)` all compile.
// The math Eigen needs (sqrt, abs, abs2, min/max, isfinite, exp, log, ...) is reached through
// Eigen::numext, which calls the unqualified names with `using std::...`: ADL finds traad's
// overloads, so no numext specialisation is required. Products, norms, and the
// PartialPivLU / FullPivLU / LLT / LDLT / HouseholderQR solvers work on dual matrices.
//
// Mixed-scalar products (dual matrix × double matrix/vector, either order): Eigen's blocked
// GEMM/GEMV kernels only handle mixed scalars for complex × real, so for these the large-size
// product paths (GemvProduct, GemmProduct) are redirected to Eigen's coefficient-based lazy
// product, which handles any pair allowed by ScalarBinaryOpTraits. Dual × dual products keep
// Eigen's regular kernels.
//
// Dual<T, K> has a non-trivial (zeroing) default constructor, so RequireInitialization is 1:
// Eigen calls it, and dual matrices are zero-initialised where double matrices would hold
// garbage. Relocation (conservativeResize) still uses memcpy since Dual is trivially copyable.
#pragma once

#include <type_traits>

#include <Eigen/Core>

#include "traad/autodiff/dual.hpp"

namespace traad::detail {

// True for a dense product of a dual scalar type with a different (non-dual or other dual) one.
template <class A, class B>
inline constexpr bool dual_eigen_mixed_v = !std::is_same_v<A, B> && (is_dual_v<A> || is_dual_v<B>);

// Mixed dual / non-dual dense product, evaluated coefficient-wise (file comment).
template <class Lhs, class Rhs>
struct DualEigenMixedProduct
    : Eigen::internal::generic_product_impl<Lhs, Rhs, Eigen::DenseShape, Eigen::DenseShape,
                                            Eigen::CoeffBasedProductMode> {
    using Scalar = typename Eigen::Product<Lhs, Rhs>::Scalar;

    // dst += alpha * lhs * rhs
    template <class Dst>
    static void scaleAndAddTo(Dst& dst, const Lhs& lhs, const Rhs& rhs, const Scalar& alpha) {
        Eigen::internal::call_assignment_no_alias(dst, alpha * lhs.lazyProduct(rhs),
                                                  Eigen::internal::add_assign_op<typename Dst::Scalar, Scalar>());
    }
};

}  // namespace traad::detail

namespace Eigen {

/// Numeric traits of a dual: a real, signed, non-integer scalar; limits are constant duals.
template <class T, int K>
struct NumTraits<traad::Dual<T, K>> : GenericNumTraits<traad::Dual<T, K>> {
    using Real = traad::Dual<T, K>;
    using NonInteger = traad::Dual<T, K>;
    using Nested = traad::Dual<T, K>;
    using Literal = traad::Dual<T, K>;

    enum {
        IsComplex = 0,
        IsInteger = 0,
        IsSigned = 1,
        RequireInitialization = 1,
        ReadCost = (K + 1) * int(NumTraits<T>::ReadCost),
        AddCost = (K + 1) * int(NumTraits<T>::AddCost),
        // one value product, and per direction two products and a sum
        MulCost = (2 * K + 1) * int(NumTraits<T>::MulCost) + K * int(NumTraits<T>::AddCost)
    };

    static inline Real epsilon() { return Real(NumTraits<T>::epsilon()); }
    static inline Real dummy_precision() { return Real(NumTraits<T>::dummy_precision()); }
    static inline Real highest() { return Real(NumTraits<T>::highest()); }
    static inline Real lowest() { return Real(NumTraits<T>::lowest()); }
    static inline Real infinity() { return Real(NumTraits<T>::infinity()); }
    static inline Real quiet_NaN() { return Real(NumTraits<T>::quiet_NaN()); }
    static inline int digits10() { return NumTraits<T>::digits10(); }
    static inline int digits() { return NumTraits<T>::digits(); }
    static inline int min_exponent() { return NumTraits<T>::min_exponent(); }
    static inline int max_exponent() { return NumTraits<T>::max_exponent(); }
};

/// Dual ⊙ arithmetic scalar (T itself when T is arithmetic) → Dual.
template <class T, int K, class S, class BinaryOp>
    requires(std::is_arithmetic_v<S> && !std::is_same_v<S, bool>)
struct ScalarBinaryOpTraits<traad::Dual<T, K>, S, BinaryOp> {
    using ReturnType = traad::Dual<T, K>;
};

/// Arithmetic scalar ⊙ Dual → Dual.
template <class T, int K, class S, class BinaryOp>
    requires(std::is_arithmetic_v<S> && !std::is_same_v<S, bool>)
struct ScalarBinaryOpTraits<S, traad::Dual<T, K>, BinaryOp> {
    using ReturnType = traad::Dual<T, K>;
};

/// Nested dual ⊙ its (dual) value type T → the nested dual.
template <class T, int K, class BinaryOp>
    requires traad::is_dual_v<T>
struct ScalarBinaryOpTraits<traad::Dual<T, K>, T, BinaryOp> {
    using ReturnType = traad::Dual<T, K>;
};

/// (Dual) value type T ⊙ nested dual → the nested dual.
template <class T, int K, class BinaryOp>
    requires traad::is_dual_v<T>
struct ScalarBinaryOpTraits<T, traad::Dual<T, K>, BinaryOp> {
    using ReturnType = traad::Dual<T, K>;
};

namespace internal {

template <class Lhs, class Rhs>
    requires traad::detail::dual_eigen_mixed_v<typename Lhs::Scalar, typename Rhs::Scalar>
struct generic_product_impl<Lhs, Rhs, DenseShape, DenseShape, GemvProduct>
    : traad::detail::DualEigenMixedProduct<Lhs, Rhs> {};

template <class Lhs, class Rhs>
    requires traad::detail::dual_eigen_mixed_v<typename Lhs::Scalar, typename Rhs::Scalar>
struct generic_product_impl<Lhs, Rhs, DenseShape, DenseShape, GemmProduct>
    : traad::detail::DualEigenMixedProduct<Lhs, Rhs> {};

}  // namespace internal

}  // namespace Eigen
