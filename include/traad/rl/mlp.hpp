#pragma once
/// \file
/// `Mlp`: the architecture of a fully connected network with tanh hidden layers and a linear
/// output layer, and the three passes on a batch that RL needs — forward, exact backprop
/// (reverse mode) and a forward-mode JVP with respect to the parameters. The parameters are not
/// part of the object: every pass takes a flat vector θ, so an optimiser, a line search or a
/// conjugate-gradient solver works on plain `Eigen::VectorXd`s.
///
/// Layer l = 1 … L maps a_{l−1} (n_{l−1} × B, one column per sample) to
///
///     z_l = W_l a_{l−1} + b_l,     a_l = tanh(z_l) (l < L),   a_L = z_L
///
/// θ holds, layer after layer, W_l (n_l × n_{l−1}, column-major) and then b_l (n_l).
/// Backward, for a loss with ∂L/∂a_L = G_L:  G_l ← G_l ⊙ (1 − a_l²) for a hidden layer,
/// ∂L/∂W_l = G_l a_{l−1}ᵀ, ∂L/∂b_l = G_l 1, G_{l−1} = W_lᵀ G_l.
/// JVP along θ̇ = (Ẇ_l, ḃ_l):  ȧ_0 = 0,  ż_l = Ẇ_l a_{l−1} + W_l ȧ_{l−1} + ḃ_l,
/// ȧ_l = (1 − a_l²) ⊙ ż_l for a hidden layer, ȧ_L = ż_L.
///
/// Initialisation (`initial_parameters`): orthogonal weights scaled by a gain (Saxe et al.
/// 2014; CleanRL and SB3 use √2 for hidden layers and 0.01 / 1 for the policy / value head)
/// and zero biases. An orthogonal matrix is the Q of the QR factorisation of a standard-normal
/// matrix, its columns' signs fixed by diag(R) so that Q is Haar-distributed.
///
/// A `MlpWorkspace` keeps a batch's activations between the passes; its matrices keep their
/// storage while the batch size does not change, so a training loop that reuses one workspace
/// per batch size does not allocate.
///
/// `BasicMlp<Real>` computes in `Real` (double or float: float halves the memory traffic of the
/// matrix products, at about 1e-7 relative rounding); `Mlp` is `BasicMlp<double>`, which every
/// learner uses. The passes are defined outside the class, so that a build may instantiate Mlp's
/// matrix products and QR once instead of in every translation unit (about 8 s of compile time
/// each): compile `template class traad::BasicMlp<double>;` in one file and define
/// `TRAAD_EXTERN_TEMPLATES` in all the others (traad's own build does, src/instances.cpp).

#include <cmath>
#include <concepts>
#include <cstddef>
#include <numbers>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/QR>

#include "traad/core/errors.hpp"
#include "traad/core/random.hpp"

namespace traad {

/// Activations of one batch, kept from `forward` for `backward` and `jvp`.
template <std::floating_point Real>
struct BasicMlpWorkspace {
    using Matrix = Eigen::Matrix<Real, Eigen::Dynamic, Eigen::Dynamic>;
    std::vector<Matrix> activations;  ///< a_0 (a copy of the input) … a_L
    Matrix gradient;                  ///< G_l during `backward`
    Matrix gradient_next;             ///< G_{l−1} during `backward`
    std::vector<Matrix> tangents;     ///< ȧ_1 … ȧ_L during `jvp`
    Matrix scratch;                   ///< expm1 terms of `tanh_in_place`
};
using MlpWorkspace = BasicMlpWorkspace<double>;

namespace detail {

/// z ← tanh z elementwise, as sign(z) · (−m)/(m + 2) with m = expm1(−2|z|): within about one ulp
/// of std::tanh (the tests check 4·10⁻¹⁶ relative) and 2.4× faster than Eigen's `tanh()` (one
/// std::tanh call per element) on a 64 × 2048 batch here, the rest of the formula vectorising.
template <class Matrix>
void tanh_in_place(Matrix& z, Matrix& scratch) {
    scratch = (-2 * z.array().abs()).expm1().matrix();
    z = (z.array().sign() * (-scratch.array() / (scratch.array() + 2))).matrix();
}

}  // namespace detail

/// Architecture and passes of a tanh MLP computing in `Real` (file comment).
template <std::floating_point Real>
class BasicMlp {
public:
    using Matrix = Eigen::Matrix<Real, Eigen::Dynamic, Eigen::Dynamic>;
    using Vector = Eigen::Matrix<Real, Eigen::Dynamic, 1>;
    using Workspace = BasicMlpWorkspace<Real>;

    BasicMlp() = default;

    /// `sizes` = {inputs, hidden…, outputs}: at least two entries, each >= 1.
    explicit BasicMlp(std::vector<std::size_t> sizes);

    const std::vector<std::size_t>& sizes() const noexcept { return sizes_; }
    std::size_t input_size() const noexcept { return sizes_.empty() ? 0 : sizes_.front(); }
    std::size_t output_size() const noexcept { return sizes_.empty() ? 0 : sizes_.back(); }
    std::size_t layer_count() const noexcept { return sizes_.empty() ? 0 : sizes_.size() - 1; }
    /// P = Σ_l n_l (n_{l−1} + 1).
    std::size_t parameter_count() const noexcept { return parameter_count_; }

    /// Orthogonal weights with `hidden_gain` on every layer but the last and `output_gain` on
    /// the last; zero biases.
    Vector initial_parameters(EnvRandom& rng, double hidden_gain = std::numbers::sqrt2,
                              double output_gain = 1.0) const;

    /// a_L for the batch `input` (n_0 × B); the result lives in `ws` until its next pass.
    const Matrix& forward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& input,
                          Workspace& ws) const;

    /// `forward` with every column computed on its own (coefficient-wise products, a fixed
    /// summation order per output): a column's bits do not depend on the other columns of the
    /// batch. Matrix products pick kernels by batch width, so `forward` may round a column
    /// differently in batches of 1 and of 64; a rollout split over threads uses this instead, so
    /// that it is the same for any number of threads. Slower than `forward` for wide batches.
    const Matrix& forward_each(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& input,
                               Workspace& ws) const;

    /// Adds ∂L/∂θ to `gradient` (size P) for the batch of the last `forward` in `ws`, given
    /// ∂L/∂a_L = `output_gradient` (n_L × B); with `input_gradient`, also sets it to ∂L/∂a_0
    /// (n_0 × B), the gradient with respect to the input.
    void backward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& output_gradient,
                  Workspace& ws, Eigen::Ref<Vector> gradient, Matrix* input_gradient = nullptr) const;

    /// ȧ_L = (∂a_L/∂θ) θ̇ (n_L × B) for the batch of the last `forward` in `ws`.
    const Matrix& jvp(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Vector>& theta_dot,
                      Workspace& ws) const;

private:
    // W_l and b_l inside a flat parameter vector (read-only or writable).
    Eigen::Map<const Matrix> weight(const Real* theta, std::size_t l) const {
        return {theta + weight_offsets_[l], static_cast<Eigen::Index>(sizes_[l + 1]), static_cast<Eigen::Index>(sizes_[l])};
    }
    Eigen::Map<Matrix> weight(Real* theta, std::size_t l) const {
        return {theta + weight_offsets_[l], static_cast<Eigen::Index>(sizes_[l + 1]), static_cast<Eigen::Index>(sizes_[l])};
    }
    Eigen::Map<const Vector> bias(const Real* theta, std::size_t l) const {
        return {theta + bias_offsets_[l], static_cast<Eigen::Index>(sizes_[l + 1])};
    }
    Eigen::Map<Vector> bias(Real* theta, std::size_t l) const {
        return {theta + bias_offsets_[l], static_cast<Eigen::Index>(sizes_[l + 1])};
    }

    void check_parameters(const Eigen::Ref<const Vector>& theta, const char* who) const;
    template <bool EachColumn>
    const Matrix& forward_impl(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& input,
                               Workspace& ws, const char* who) const;
    void require_forward(const Workspace& ws, Eigen::Index batch, const char* who) const;
    // A rows × cols matrix with orthonormal columns (rows >= cols) or rows (rows < cols).
    static Eigen::MatrixXd orthogonal(std::size_t rows, std::size_t cols, EnvRandom& rng);

    std::vector<std::size_t> sizes_;
    std::vector<std::size_t> weight_offsets_;
    std::vector<std::size_t> bias_offsets_;
    std::size_t parameter_count_ = 0;
};

using Mlp = BasicMlp<double>;

// ---------------------------------------------------------------------------------------------
// The passes (outside the class, so that an explicit instantiation declaration suppresses them)
// ---------------------------------------------------------------------------------------------

template <std::floating_point Real>
BasicMlp<Real>::BasicMlp(std::vector<std::size_t> sizes) : sizes_(std::move(sizes)) {
    if (sizes_.size() < 2)
        detail::throw_invalid("Mlp", "sizes.size()", static_cast<double>(sizes_.size()),
                              "at least 2 (inputs and outputs)");
    for (std::size_t l = 0; l < sizes_.size(); ++l)
        if (sizes_[l] == 0) detail::throw_invalid("Mlp", "sizes[" + std::to_string(l) + "]", 0.0, "a layer width >= 1");
    std::size_t offset = 0;
    for (std::size_t l = 1; l < sizes_.size(); ++l) {
        weight_offsets_.push_back(offset);
        offset += sizes_[l] * sizes_[l - 1];
        bias_offsets_.push_back(offset);
        offset += sizes_[l];
    }
    parameter_count_ = offset;
}

template <std::floating_point Real>
auto BasicMlp<Real>::initial_parameters(EnvRandom& rng, double hidden_gain, double output_gain) const -> Vector {
    if constexpr (!std::is_same_v<Real, double>) {
        // Drawn in double and rounded, so that float and double networks start from the same
        // weights (and the QR is instantiated once, in Mlp's).
        return BasicMlp<double>(sizes_).initial_parameters(rng, hidden_gain, output_gain).template cast<Real>();
    } else {
        detail::require_finite("Mlp::initial_parameters", "hidden_gain", hidden_gain);
        detail::require_finite("Mlp::initial_parameters", "output_gain", output_gain);
        Vector theta = Vector::Zero(static_cast<Eigen::Index>(parameter_count_));
        for (std::size_t l = 0; l < layer_count(); ++l) {
            const double gain = l + 1 == layer_count() ? output_gain : hidden_gain;
            weight(theta.data(), l) = gain * orthogonal(sizes_[l + 1], sizes_[l], rng);
        }
        return theta;
    }
}

template <std::floating_point Real>
auto BasicMlp<Real>::forward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& input,
                             Workspace& ws) const -> const Matrix& {
    return forward_impl<false>(theta, input, ws, "forward");
}

template <std::floating_point Real>
auto BasicMlp<Real>::forward_each(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& input,
                                  Workspace& ws) const -> const Matrix& {
    return forward_impl<true>(theta, input, ws, "forward_each");
}

template <std::floating_point Real>
template <bool EachColumn>
auto BasicMlp<Real>::forward_impl(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& input,
                                  Workspace& ws, const char* who) const -> const Matrix& {
    check_parameters(theta, who);
    if (input.rows() != static_cast<Eigen::Index>(input_size()))
        detail::throw_invalid(std::string("Mlp::") + who, "input.rows()", static_cast<double>(input.rows()),
                              "the input size " + std::to_string(input_size()));
    const std::size_t layers = layer_count();
    ws.activations.resize(layers + 1);
    ws.activations[0] = input;
    for (std::size_t l = 0; l < layers; ++l) {
        Matrix& z = ws.activations[l + 1];
        if constexpr (EachColumn) z.noalias() = weight(theta.data(), l).lazyProduct(ws.activations[l]);
        else z.noalias() = weight(theta.data(), l) * ws.activations[l];
        z.colwise() += bias(theta.data(), l);
        if (l + 1 < layers) detail::tanh_in_place(z, ws.scratch);
    }
    return ws.activations[layers];
}

template <std::floating_point Real>
void BasicMlp<Real>::backward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& output_gradient,
                              Workspace& ws, Eigen::Ref<Vector> gradient, Matrix* input_gradient) const {
    check_parameters(theta, "backward");
    require_forward(ws, output_gradient.cols(), "backward");
    if (output_gradient.rows() != static_cast<Eigen::Index>(output_size()))
        detail::throw_invalid("Mlp::backward", "output_gradient.rows()", static_cast<double>(output_gradient.rows()),
                              "the output size " + std::to_string(output_size()));
    if (gradient.size() != static_cast<Eigen::Index>(parameter_count_))
        detail::throw_invalid("Mlp::backward", "gradient.size()", static_cast<double>(gradient.size()),
                              "the parameter count " + std::to_string(parameter_count_));
    const std::size_t layers = layer_count();
    ws.gradient = output_gradient;
    for (std::size_t l = layers; l-- > 0;) {
        if (l + 1 < layers) ws.gradient.array() *= 1 - ws.activations[l + 1].array().square();
        weight(gradient.data(), l).noalias() += ws.gradient * ws.activations[l].transpose();
        bias(gradient.data(), l) += ws.gradient.rowwise().sum();
        if (l > 0) {
            ws.gradient_next.noalias() = weight(theta.data(), l).transpose() * ws.gradient;
            std::swap(ws.gradient, ws.gradient_next);
        } else if (input_gradient) {
            input_gradient->noalias() = weight(theta.data(), 0).transpose() * ws.gradient;
        }
    }
}

template <std::floating_point Real>
auto BasicMlp<Real>::jvp(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Vector>& theta_dot,
                         Workspace& ws) const -> const Matrix& {
    check_parameters(theta, "jvp");
    check_parameters(theta_dot, "jvp");
    const Eigen::Index batch = ws.activations.empty() ? 0 : ws.activations[0].cols();
    require_forward(ws, batch, "jvp");
    const std::size_t layers = layer_count();
    ws.tangents.resize(layers);
    for (std::size_t l = 0; l < layers; ++l) {
        Matrix& t = ws.tangents[l];
        t.noalias() = weight(theta_dot.data(), l) * ws.activations[l];
        if (l > 0) t.noalias() += weight(theta.data(), l) * ws.tangents[l - 1];
        t.colwise() += bias(theta_dot.data(), l);
        if (l + 1 < layers) t.array() *= 1 - ws.activations[l + 1].array().square();
    }
    return ws.tangents[layers - 1];
}

template <std::floating_point Real>
void BasicMlp<Real>::check_parameters(const Eigen::Ref<const Vector>& theta, const char* who) const {
    if (parameter_count_ == 0) throw std::logic_error(std::string("traad: Mlp::") + who + ": no architecture");
    if (theta.size() != static_cast<Eigen::Index>(parameter_count_))
        detail::throw_invalid(std::string("Mlp::") + who, "theta.size()", static_cast<double>(theta.size()),
                              "the parameter count " + std::to_string(parameter_count_));
}

template <std::floating_point Real>
void BasicMlp<Real>::require_forward(const Workspace& ws, Eigen::Index batch, const char* who) const {
    if (ws.activations.size() != layer_count() + 1 || ws.activations[0].cols() != batch || batch == 0)
        throw std::logic_error(std::string("traad: Mlp::") + who +
                               ": the workspace holds no forward pass of this batch (call forward first)");
}

template <std::floating_point Real>
Eigen::MatrixXd BasicMlp<Real>::orthogonal(std::size_t rows, std::size_t cols, EnvRandom& rng) {
    const bool tall = rows >= cols;
    const auto m = static_cast<Eigen::Index>(tall ? rows : cols);
    const auto n = static_cast<Eigen::Index>(tall ? cols : rows);
    Eigen::MatrixXd gaussian(m, n);
    for (Eigen::Index j = 0; j < n; ++j)
        for (Eigen::Index i = 0; i < m; ++i) gaussian(i, j) = rng.normal();
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(gaussian);
    Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(m, n);
    const Eigen::MatrixXd& r = qr.matrixQR();
    for (Eigen::Index j = 0; j < n; ++j)
        if (r(j, j) < 0.0) q.col(j) = -q.col(j);
    if (tall) return q;
    return q.transpose();
}

#if defined(TRAAD_EXTERN_TEMPLATES)
extern template class BasicMlp<double>;
#endif

}  // namespace traad
