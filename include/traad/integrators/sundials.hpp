#pragma once
/// \file
/// Move-only owners of the SUNDIALS handles traad uses, `check` (every failed SUNDIALS call
/// becomes a `traad::SolverError` with the function name, SUNDIALS' flag name from
/// `CVodeGetReturnFlagName` and SUNDIALS' message), and `CallbackErrors`, which keeps C++
/// exceptions from crossing the C callback boundary.
///
/// Lifetimes follow SUNDIALS' rule: the context is created first and freed last, and every
/// vector, matrix and solver attached to a CVODES memory outlives that memory. Declare the
/// owners in that order and C++ destroys them in reverse:
///
///     traad::sundials::Context ctx;                       // first
///     traad::sundials::Vector y(3, ctx);
///     traad::sundials::Matrix A = traad::sundials::Matrix::dense(3, 3, ctx);
///     traad::sundials::LinearSolver ls = traad::sundials::LinearSolver::dense(y, A, ctx);
///     traad::sundials::Cvode cvode(CV_BDF, ctx);          // last, so it is freed first
///     cvode.check(CVodeInit(cvode.get(), rhs, 0.0, y.get()), "CVodeInit");
///
/// A callback body runs inside `errors.run([&] { …; return 0; })`: an exception is stashed and
/// the callback returns −1 (unrecoverable); after the CVODES call `errors.rethrow()` throws it
/// again. A body returns +1 for a recoverable failure (a non-finite right-hand side), so that
/// CVODES retries with a smaller step.

#include <cstddef>
#include <cstdlib>
#include <exception>
#include <memory>
#include <string>
#include <utility>

#include <cvodes/cvodes.h>
#include <cvodes/cvodes_ls.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>
#include <sundials/sundials_nonlinearsolver.h>
#include <sundials/sundials_nvector.h>
#include <sunlinsol/sunlinsol_band.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunlinsol/sunlinsol_spgmr.h>
#include <sunmatrix/sunmatrix_band.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunmatrix/sunmatrix_sparse.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>
#if defined(TRAAD_CVODES_HAVE_KLU)
#include <sunlinsol/sunlinsol_klu.h>
#endif

#include "traad/core/errors.hpp"
#include "traad/integrators/detail/sundials_compat.hpp"

namespace traad {

/// A SUNDIALS call failed: carries the function, its return flag, SUNDIALS' name for the flag
/// (e.g. "CV_TOO_MUCH_WORK") and SUNDIALS' own message when it gave one.
class SolverError : public NumericalError {
public:
    SolverError(std::string function, long flag, std::string flag_name, std::string message)
        : NumericalError(compose(function, flag, flag_name, message)), function_(std::move(function)), flag_(flag),
          flag_name_(std::move(flag_name)), message_(std::move(message)) {}

    /// The SUNDIALS function that failed, e.g. "CVode".
    const std::string& function() const noexcept { return function_; }
    /// Its return flag (negative), or 0 for a constructor that returned NULL.
    long flag() const noexcept { return flag_; }
    /// SUNDIALS' name of the flag, e.g. "CV_TOO_MUCH_WORK" ("NULL" for a NULL handle).
    const std::string& flag_name() const noexcept { return flag_name_; }
    /// SUNDIALS' message for this failure (empty if it gave none).
    const std::string& sundials_message() const noexcept { return message_; }

private:
    static std::string compose(const std::string& function, long flag, const std::string& name,
                               const std::string& message) {
        std::string s = "traad: SUNDIALS " + function + " failed: " + name + " (" + std::to_string(flag) + ")";
        if (!message.empty()) s.append(": ").append(message);
        return s;
    }

    std::string function_;
    long flag_;
    std::string flag_name_;
    std::string message_;
};

namespace sundials {

/// Which SUNDIALS table names a flag: CVODES' main functions (CV_*), its linear-solver
/// interface (CVLS_*), or anything else (SUNContext, SUNLinSol, …: the number only).
enum class FlagTable { cvode, linear, other };

namespace detail {

// SUNDIALS' name of a flag. CVodeGet*ReturnFlagName return malloc'ed strings: freed here.
inline std::string flag_name(long flag, FlagTable table) {
    char* name = nullptr;
    if (table == FlagTable::cvode) name = CVodeGetReturnFlagName(flag);
    if (table == FlagTable::linear) name = CVodeGetLinReturnFlagName(flag);
    if (name == nullptr) return "flag " + std::to_string(flag);
    std::string s(name);
    std::free(name);
    return s;
}

}  // namespace detail

/// Returns `flag` if it is >= 0 (success, or a positive return such as CV_ROOT_RETURN); else
/// throws SolverError naming `function`, the flag and, if `sink` holds a message for this
/// flag, SUNDIALS' message (which is then cleared).
inline int check(int flag, const char* function, detail::MessageSink* sink = nullptr,
                 FlagTable table = FlagTable::cvode) {
    if (flag >= 0) return flag;
    std::string message;
    if (sink != nullptr && sink->last_error_code == flag) {
        message = std::move(sink->last_error);
        sink->last_error.clear();
        sink->last_error_code = 0;
    }
    throw SolverError(function, flag, detail::flag_name(flag, table), std::move(message));
}

/// Returns `handle` unless it is null; a null handle throws SolverError (flag name "NULL").
template <class Handle>
Handle check_handle(Handle handle, const char* function) {
    if (handle == nullptr) throw SolverError(function, 0, "NULL", "returned NULL (out of memory or invalid arguments)");
    return handle;
}

/// A move-only owner of one C handle, released by `Release` (a function object).
template <class Handle, class Release>
class Owner {
public:
    Owner() = default;
    explicit Owner(Handle handle) noexcept : handle_(handle) {}
    Owner(Owner&& other) noexcept : handle_(std::exchange(other.handle_, Handle{})) {}
    Owner& operator=(Owner&& other) noexcept {
        if (this != &other) {
            reset();
            handle_ = std::exchange(other.handle_, Handle{});
        }
        return *this;
    }
    Owner(const Owner&) = delete;
    Owner& operator=(const Owner&) = delete;
    ~Owner() { reset(); }

    Handle get() const noexcept { return handle_; }
    explicit operator bool() const noexcept { return handle_ != Handle{}; }
    void reset() noexcept {
        if (handle_ != Handle{}) Release{}(handle_);
        handle_ = Handle{};
    }

private:
    Handle handle_{};
};

/// The SUNDIALS context; create it first, free it last. Routes SUNDIALS' messages into a
/// sink that `check` reads (nothing is printed to stderr).
class Context {
public:
    Context() : sink_(std::make_unique<detail::MessageSink>()) {
        SUNContext ctx = nullptr;
        check(detail::create_context(&ctx), "SUNContext_Create", nullptr, FlagTable::other);
        ctx_ = Owner<SUNContext, Free>(check_handle(ctx, "SUNContext_Create"));
        check(detail::route_context_messages(ctx, sink_.get()), "SUNContext_PushErrHandler", nullptr,
              FlagTable::other);
    }

    SUNContext get() const noexcept { return ctx_.get(); }
    /// Where SUNDIALS' messages go (stable address: it moves with the context).
    detail::MessageSink* messages() const noexcept { return sink_.get(); }

private:
    struct Free {
        void operator()(SUNContext ctx) const noexcept { SUNContext_Free(&ctx); }
    };
    std::unique_ptr<detail::MessageSink> sink_;  // destroyed after the context
    Owner<SUNContext, Free> ctx_;
};

/// A serial N_Vector of doubles, zero-initialised.
class Vector {
public:
    Vector() = default;
    Vector(std::size_t length, const Context& ctx)
        : v_(check_handle(N_VNew_Serial(static_cast<sunindextype>(length), ctx.get()), "N_VNew_Serial")) {
        N_VConst(0.0, v_.get());
    }

    N_Vector get() const noexcept { return v_.get(); }
    sunrealtype* data() const noexcept { return N_VGetArrayPointer(v_.get()); }
    std::size_t size() const noexcept { return static_cast<std::size_t>(N_VGetLength(v_.get())); }

private:
    struct Free {
        void operator()(N_Vector v) const noexcept { N_VDestroy(v); }
    };
    Owner<N_Vector, Free> v_;
};

/// `count` vectors shaped like a template vector (N_VCloneVectorArray), zero-initialised.
class VectorArray {
public:
    VectorArray() = default;
    VectorArray(int count, const Vector& like)
        : v_(check_handle(N_VCloneVectorArray(count, like.get()), "N_VCloneVectorArray")), count_(count) {
        for (int k = 0; k < count_; ++k) N_VConst(0.0, v_[k]);
    }
    VectorArray(VectorArray&& other) noexcept
        : v_(std::exchange(other.v_, nullptr)), count_(std::exchange(other.count_, 0)) {}
    VectorArray& operator=(VectorArray&& other) noexcept {
        if (this != &other) {
            release();
            v_ = std::exchange(other.v_, nullptr);
            count_ = std::exchange(other.count_, 0);
        }
        return *this;
    }
    VectorArray(const VectorArray&) = delete;
    VectorArray& operator=(const VectorArray&) = delete;
    ~VectorArray() { release(); }

    N_Vector* get() const noexcept { return v_; }
    int size() const noexcept { return count_; }
    sunrealtype* data(int k) const noexcept { return N_VGetArrayPointer(v_[k]); }

private:
    void release() noexcept {
        if (v_ != nullptr) N_VDestroyVectorArray(v_, count_);
        v_ = nullptr;
        count_ = 0;
    }
    N_Vector* v_ = nullptr;
    int count_ = 0;
};

/// A SUNMatrix (dense, band or compressed-sparse-column).
class Matrix {
public:
    Matrix() = default;
    static Matrix dense(std::size_t rows, std::size_t cols, const Context& ctx) {
        return Matrix(check_handle(
            SUNDenseMatrix(static_cast<sunindextype>(rows), static_cast<sunindextype>(cols), ctx.get()),
            "SUNDenseMatrix"));
    }
    /// n×n band matrix with upper bandwidth `upper` and lower bandwidth `lower`.
    static Matrix band(std::size_t n, std::size_t upper, std::size_t lower, const Context& ctx) {
        return Matrix(check_handle(SUNBandMatrix(static_cast<sunindextype>(n), static_cast<sunindextype>(upper),
                                                 static_cast<sunindextype>(lower), ctx.get()),
                                   "SUNBandMatrix"));
    }
    /// n×n compressed-sparse-column matrix with room for `nonzeros` entries.
    static Matrix sparse_csc(std::size_t n, std::size_t nonzeros, const Context& ctx) {
        return Matrix(check_handle(SUNSparseMatrix(static_cast<sunindextype>(n), static_cast<sunindextype>(n),
                                                   static_cast<sunindextype>(nonzeros), CSC_MAT, ctx.get()),
                                   "SUNSparseMatrix"));
    }

    SUNMatrix get() const noexcept { return m_.get(); }

private:
    explicit Matrix(SUNMatrix m) : m_(m) {}
    struct Free {
        void operator()(SUNMatrix m) const noexcept { SUNMatDestroy(m); }
    };
    Owner<SUNMatrix, Free> m_;
};

/// A SUNLinearSolver: dense or band LU, sparse KLU, or matrix-free GMRES.
class LinearSolver {
public:
    LinearSolver() = default;
    static LinearSolver dense(const Vector& y, const Matrix& A, const Context& ctx) {
        return LinearSolver(check_handle(SUNLinSol_Dense(y.get(), A.get(), ctx.get()), "SUNLinSol_Dense"));
    }
    static LinearSolver band(const Vector& y, const Matrix& A, const Context& ctx) {
        return LinearSolver(check_handle(SUNLinSol_Band(y.get(), A.get(), ctx.get()), "SUNLinSol_Band"));
    }
#if defined(TRAAD_CVODES_HAVE_KLU)
    static LinearSolver klu(const Vector& y, const Matrix& A, const Context& ctx) {
        return LinearSolver(check_handle(SUNLinSol_KLU(y.get(), A.get(), ctx.get()), "SUNLinSol_KLU"));
    }
#endif
    /// Unpreconditioned GMRES with Krylov dimension `krylov_dim` (0: SUNDIALS' default, 5).
    static LinearSolver gmres(const Vector& y, int krylov_dim, const Context& ctx) {
        return LinearSolver(
            check_handle(SUNLinSol_SPGMR(y.get(), SUN_PREC_NONE, krylov_dim, ctx.get()), "SUNLinSol_SPGMR"));
    }

    SUNLinearSolver get() const noexcept { return s_.get(); }

private:
    explicit LinearSolver(SUNLinearSolver s) : s_(s) {}
    struct Free {
        void operator()(SUNLinearSolver s) const noexcept { SUNLinSolFree(s); }
    };
    Owner<SUNLinearSolver, Free> s_;
};

/// A SUNNonlinearSolver: fixed-point (functional) iteration, for Adams on non-stiff problems.
class NonlinearSolver {
public:
    NonlinearSolver() = default;
    /// Fixed-point iteration without acceleration, for the state alone.
    static NonlinearSolver fixed_point(const Vector& y, const Context& ctx) {
        return NonlinearSolver(check_handle(SUNNonlinSol_FixedPoint(y.get(), 0, ctx.get()), "SUNNonlinSol_FixedPoint"));
    }
    /// Fixed-point iteration over `count` stacked vectors (state + sensitivities, simultaneous).
    static NonlinearSolver fixed_point_sens(int count, const Vector& y, const Context& ctx) {
        return NonlinearSolver(
            check_handle(SUNNonlinSol_FixedPointSens(count, y.get(), 0, ctx.get()), "SUNNonlinSol_FixedPointSens"));
    }

    SUNNonlinearSolver get() const noexcept { return s_.get(); }

private:
    explicit NonlinearSolver(SUNNonlinearSolver s) : s_(s) {}
    struct Free {
        void operator()(SUNNonlinearSolver s) const noexcept { SUNNonlinSolFree(s); }
    };
    Owner<SUNNonlinearSolver, Free> s_;
};

/// CVODES memory (CVodeCreate / CVodeFree); also frees its adjoint and backward problems.
/// The context, and everything attached to this memory, must outlive it.
class Cvode {
public:
    Cvode() = default;
    /// `lmm` is CV_BDF or CV_ADAMS. Routes CVODES' messages into the context's sink.
    Cvode(int lmm, const Context& ctx)
        : mem_(check_handle(CVodeCreate(lmm, ctx.get()), "CVodeCreate")), sink_(ctx.messages()) {
        check(detail::route_cvode_messages(mem_.get(), sink_), "CVodeSetErrHandlerFn");
    }

    void* get() const noexcept { return mem_.get(); }
    /// `sundials::check` with this memory's messages and CVODES' flag names (CV_*).
    int check(int flag, const char* function) const { return sundials::check(flag, function, sink_); }
    /// The same for CVODES' linear-solver interface (CVLS_* names).
    int check_linear(int flag, const char* function) const {
        return sundials::check(flag, function, sink_, FlagTable::linear);
    }
    /// Routes the messages of backward problem `which` into the same sink.
    void route_backward_messages(int which) const {
        check(detail::route_cvode_messages(CVodeGetAdjCVodeBmem(mem_.get(), which), sink_), "CVodeSetErrHandlerFn");
    }

private:
    struct Free {
        void operator()(void* mem) const noexcept { CVodeFree(&mem); }
    };
    Owner<void*, Free> mem_;
    detail::MessageSink* sink_ = nullptr;
};

/// The first exception thrown inside a SUNDIALS callback, kept until the C call returns.
class CallbackErrors {
public:
    /// Runs a callback body (returns 0, or +1 for a recoverable failure); an exception is
    /// stashed and −1 returned instead, so nothing unwinds through SUNDIALS' C frames.
    template <class Body>
    int run(Body&& body) noexcept {
        try {
            return body();
        } catch (...) {
            if (!error_) error_ = std::current_exception();
            return -1;
        }
    }
    /// Rethrows (and forgets) a stashed exception; does nothing if there is none.
    void rethrow() {
        if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
    }
    /// Forgets a stashed exception (before a new SUNDIALS call).
    void clear() noexcept { error_ = nullptr; }

private:
    std::exception_ptr error_;
};

}  // namespace sundials
}  // namespace traad
