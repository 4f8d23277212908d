// Regression test of traad's SUNDIALS layer (RAII owners, check, callback guard) against a
// published SUNDIALS example: cvsRoberts_FSA_dns, the Robertson chemical kinetics problem
//
//     y1' = −p1 y1 + p2 y2 y3,   y2' = p1 y1 − p2 y2 y3 − p3 y2²,   y3' = p3 y2²,
//     y(0) = (1, 0, 0),  p = (0.04, 1e4, 3e7),
//
// with forward sensitivities w.r.t. p, BDF + dense Newton with the analytic Jacobian,
// rtol 1e-4, atol (1e-8, 1e-14, 1e-6), simultaneous corrector, full error control, parameter
// scaling p̄ = p. Reference: SUNDIALS' examples/cvodes/serial/cvsRoberts_FSA_dns_-sensi_sim_t.out
// (5 significant digits).

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <stdexcept>
#include <type_traits>

#include <traad/integrators/detail/sundials_compat.hpp>
#include <traad/integrators/sundials.hpp>

namespace {

namespace sun = traad::sundials;

struct Robertson {
    std::array<double, 3> p{0.04, 1.0e4, 3.0e7};
    sun::CallbackErrors errors;
    bool throw_in_rhs = false;  // to check that an exception crosses the C boundary safely

    static Robertson& of(void* data) { return *static_cast<Robertson*>(data); }

    static int rhs(sunrealtype, N_Vector yv, N_Vector ydv, void* data) {
        Robertson& r = of(data);
        return r.errors.run([&] {
            if (r.throw_in_rhs) throw std::runtime_error("thrown inside the RHS");
            const double* y = N_VGetArrayPointer(yv);
            double* yd = N_VGetArrayPointer(ydv);
            yd[0] = -r.p[0] * y[0] + r.p[1] * y[1] * y[2];
            yd[2] = r.p[2] * y[1] * y[1];
            yd[1] = -yd[0] - yd[2];
            return 0;
        });
    }

    static int jac(sunrealtype, N_Vector yv, N_Vector, SUNMatrix J, void* data, N_Vector, N_Vector, N_Vector) {
        Robertson& r = of(data);
        return r.errors.run([&] {
            const double* y = N_VGetArrayPointer(yv);
            auto at = [&](int i, int j) -> double& { return SM_ELEMENT_D(J, i, j); };
            at(0, 0) = -r.p[0];
            at(0, 1) = r.p[1] * y[2];
            at(0, 2) = r.p[1] * y[1];
            at(1, 0) = r.p[0];
            at(1, 1) = -r.p[1] * y[2] - 2.0 * r.p[2] * y[1];
            at(1, 2) = -r.p[1] * y[1];
            at(2, 1) = 2.0 * r.p[2] * y[1];
            return 0;
        });
    }

    // s_i' = J s_i + ∂f/∂p_i, one sensitivity at a time (CVodeSensInit1).
    static int sens_rhs(int, sunrealtype, N_Vector yv, N_Vector, int is, N_Vector sv, N_Vector sdv, void* data,
                        N_Vector, N_Vector) {
        Robertson& r = of(data);
        return r.errors.run([&] {
            const double* y = N_VGetArrayPointer(yv);
            const double* s = N_VGetArrayPointer(sv);
            double* sd = N_VGetArrayPointer(sdv);
            double d0 = -r.p[0] * s[0] + r.p[1] * y[2] * s[1] + r.p[1] * y[1] * s[2];
            double d2 = 2.0 * r.p[2] * y[1] * s[1];
            double d1 = -d0 - d2;
            if (is == 0) {
                d0 -= y[0];
                d1 += y[0];
            } else if (is == 1) {
                d0 += y[1] * y[2];
                d1 -= y[1] * y[2];
            } else {
                d1 -= y[1] * y[1];
                d2 += y[1] * y[1];
            }
            sd[0] = d0;
            sd[1] = d1;
            sd[2] = d2;
            return 0;
        });
    }

    // Error weights 1/(rtol |y_i| + atol_i), as the example's ewt function.
    static int weights(N_Vector yv, N_Vector wv, void*) {
        const double* y = N_VGetArrayPointer(yv);
        double* w = N_VGetArrayPointer(wv);
        const std::array<double, 3> atol{1e-8, 1e-14, 1e-6};
        for (int i = 0; i < 3; ++i) w[i] = 1.0 / (1e-4 * std::abs(y[i]) + atol[static_cast<std::size_t>(i)]);
        return 0;
    }
};

// One problem: context first, then vectors, matrix, solver, CVODES memory last.
struct Setup {
    Robertson problem;
    sun::Context ctx;
    sun::Vector y{3, ctx};
    sun::VectorArray s{3, y};
    sun::Matrix A = sun::Matrix::dense(3, 3, ctx);
    sun::LinearSolver ls = sun::LinearSolver::dense(y, A, ctx);
    sun::Cvode cvode{CV_BDF, ctx};

    explicit Setup(bool sensitivities) {
        y.data()[0] = 1.0;
        void* mem = cvode.get();
        cvode.check(CVodeInit(mem, Robertson::rhs, 0.0, y.get()), "CVodeInit");
        cvode.check(CVodeWFtolerances(mem, Robertson::weights), "CVodeWFtolerances");
        cvode.check(CVodeSetUserData(mem, &problem), "CVodeSetUserData");
        cvode.check_linear(CVodeSetLinearSolver(mem, ls.get(), A.get()), "CVodeSetLinearSolver");
        cvode.check_linear(CVodeSetJacFn(mem, Robertson::jac), "CVodeSetJacFn");
        if (sensitivities) {
            cvode.check(CVodeSensInit1(mem, 3, CV_SIMULTANEOUS, Robertson::sens_rhs, s.get()), "CVodeSensInit1");
            cvode.check(CVodeSensEEtolerances(mem), "CVodeSensEEtolerances");
            cvode.check(CVodeSetSensErrCon(mem, SUNTRUE), "CVodeSetSensErrCon");
            std::array<double, 3> pbar = problem.p;
            cvode.check(CVodeSetSensParams(mem, nullptr, pbar.data(), nullptr), "CVodeSetSensParams");
        }
    }

    double advance(double tout) {
        double t = 0.0;
        problem.errors.clear();
        const int flag = CVode(cvode.get(), tout, y.get(), &t, CV_NORMAL);
        problem.errors.rethrow();
        cvode.check(flag, "CVode");
        return t;
    }
};

// The value printed as the example prints it (%12.4e) gives the published digits.
void check_published(double value, double published) {
    std::array<char, 32> ours{}, theirs{};
    std::snprintf(ours.data(), ours.size(), "%.4e", value);
    std::snprintf(theirs.data(), theirs.size(), "%.4e", published);
    CAPTURE(value);
    CHECK(std::string(ours.data()) == std::string(theirs.data()));
}

}  // namespace

TEST_CASE("Robertson with forward sensitivities reproduces SUNDIALS' cvsRoberts_FSA_dns output") {
    Setup run(true);
    // (t, y, s1, s2, s3) from cvsRoberts_FSA_dns_-sensi_sim_t.out
    struct Row {
        double t;
        std::array<double, 3> y, s1, s2, s3;
    };
    const std::array<Row, 4> published{{
        {0.4,
         {9.8517e-01, 3.3864e-05, 1.4794e-02},
         {-3.5595e-01, 3.9025e-04, 3.5556e-01},
         {9.5431e-08, -2.1309e-10, -9.5218e-08},
         {-1.5833e-11, -5.2900e-13, 1.6362e-11}},
        {4.0,
         {9.0552e-01, 2.2405e-05, 9.4459e-02},
         {-1.8761e+00, 1.7922e-04, 1.8759e+00},
         {2.9614e-06, -5.8305e-10, -2.9608e-06},
         {-4.9334e-10, -2.7626e-13, 4.9362e-10}},
        {40.0,
         {7.1583e-01, 9.1856e-06, 2.8416e-01},
         {-4.2475e+00, 4.5913e-05, 4.2475e+00},
         {1.3731e-05, -2.3573e-10, -1.3730e-05},
         {-2.2883e-09, -1.1380e-13, 2.2884e-09}},
        {4.0e10,
         {5.5845e-08, 2.2338e-13, 1.0000e+00},
         {-2.6510e-06, -4.9641e-12, 2.6510e-06},
         {1.0604e-11, 1.9856e-17, -1.0604e-11},
         {-1.8615e-15, -7.4460e-21, 1.8615e-15}},
    }};
    // The example's output times 0.4·10^k, k = 0…11 (CVode's default 500 steps per call).
    std::size_t next = 0;
    double tout = 0.4;
    for (int k = 0; k < 12; ++k, tout *= 10.0) {
        const double t = run.advance(tout);
        if (next == published.size() || std::abs(published[next].t - tout) > 1e-12 * tout) continue;
        const Row& row = published[next++];
        CAPTURE(row.t);
        CHECK(t == doctest::Approx(row.t));
        double tret = 0.0;
        run.cvode.check(CVodeGetSens(run.cvode.get(), &tret, run.s.get()), "CVodeGetSens");
        for (std::size_t i = 0; i < 3; ++i) {
            check_published(run.y.data()[i], row.y[i]);
            check_published(run.s.data(0)[i], row.s1[i]);
            check_published(run.s.data(1)[i], row.s2[i]);
            check_published(run.s.data(2)[i], row.s3[i]);
        }
    }
    CHECK(next == published.size());
}

TEST_CASE("SUNDIALS failures become SolverError with the flag name and SUNDIALS' message") {
    Setup run(false);
    run.cvode.check(CVodeSetMaxNumSteps(run.cvode.get(), 3), "CVodeSetMaxNumSteps");
    try {
        run.advance(4.0e10);
        FAIL("expected a SolverError");
    } catch (const traad::SolverError& e) {
        CHECK(e.function() == "CVode");
        CHECK(e.flag() == CV_TOO_MUCH_WORK);
        CHECK(e.flag_name() == "CV_TOO_MUCH_WORK");
        CHECK(e.sundials_message().find("mxstep") != std::string::npos);
        CHECK(std::string(e.what()).find("CV_TOO_MUCH_WORK") != std::string::npos);
    }
    // A bad argument to a setter is reported the same way (negative tolerance).
    CHECK_THROWS_AS(run.cvode.check(CVodeSStolerances(run.cvode.get(), -1.0, 1e-8), "CVodeSStolerances"),
                    traad::SolverError);
}

TEST_CASE("an exception inside a callback is stashed, CVODES stops, and it is rethrown afterwards") {
    Setup run(false);
    run.problem.throw_in_rhs = true;
    CHECK_THROWS_WITH_AS(run.advance(0.4), "thrown inside the RHS", std::runtime_error);
    // The memory is still usable and freed normally (ASan checks the rest).
    run.problem.throw_in_rhs = false;
    CHECK_NOTHROW(run.cvode.check(CVodeReInit(run.cvode.get(), 0.0, run.y.get()), "CVodeReInit"));
}

TEST_CASE("SUNDIALS owners are move-only and release exactly once") {
    static_assert(!std::is_copy_constructible_v<sun::Vector> && std::is_nothrow_move_constructible_v<sun::Vector>);
    static_assert(!std::is_copy_assignable_v<sun::Cvode> && std::is_nothrow_move_assignable_v<sun::Cvode>);
    static_assert(!std::is_copy_constructible_v<sun::VectorArray>);
    sun::Context ctx;
    sun::Vector a(4, ctx);
    a.data()[2] = 7.0;
    sun::Vector b = std::move(a);
    CHECK(a.get() == nullptr);
    CHECK(b.size() == 4);
    CHECK(b.data()[2] == 7.0);
    sun::Vector c(2, ctx);
    c = std::move(b);  // c's old vector is destroyed here
    CHECK(c.size() == 4);
    sun::VectorArray arr(2, c);
    sun::VectorArray arr2 = std::move(arr);
    CHECK(arr.size() == 0);
    CHECK(arr2.size() == 2);
    CHECK(arr2.data(1)[3] == 0.0);
}
