// The benchmarks compare traad with the tools a user would pick instead; here those peers are
// first checked to compute the same numbers. Eigen's AutoDiffScalar (coloured and dense) must
// reproduce the Analytic step Jacobian to round-off; the state and the dense Jacobian are
// written for bench/torch_agreement.py, which checks PyTorch's autograd on the same step. Where
// PyTorch is not installed, the committed golden/torch_jacobian.csv (PyTorch 2.x's autograd
// Jacobian of bench/torch_idm.py's step at golden/torch_state.csv, written by
// `torch_agreement.py <dir> --golden tests/peers/golden`) holds the same check.

#include <doctest/doctest.h>

#include <cstddef>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <traad/core/state.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/jacobian/step_jacobian.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>
#include <traad/sim/step.hpp>

#include "../../bench/eigen_autodiff_adapter.hpp"
#include "support/scenarios.hpp"

TEST_CASE("Eigen AutoDiffScalar with traad's colouring reproduces the Analytic Jacobian") {
    const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    const traad::ExplicitEuler euler{0.1};
    for (std::size_t n : {2u, 8u, 64u}) {
        auto sc = traad::test::random_scenario(n, 21);
        const traad::RingRoad ring{sc.ring_length};
        traad::test::keep_away_from_clip(sc.state, ring, idm, 0.1);
        traad::StepJacobian<double> analytic, eigen;
        traad::TrafficState<double> next;
        traad::step(idm, ring, euler, sc.state, 0.0, next, analytic, traad::jacobian::Analytic{});
        traad::bench::EigenColouredJacobian<> peer;
        peer(idm, ring, euler, sc.state, eigen);
        const Eigen::MatrixXd a = analytic.to_dense();
        CHECK((a - eigen.to_dense()).cwiseAbs().maxCoeff() <= 1e-12 * traad::test::scale_of(a));
    }
}

TEST_CASE("The state and Jacobian exported for the PyTorch agreement check") {
    // The same ring and state shape as bench/torch_idm.py: N = 16 vehicles at 260/22 m each.
    const std::size_t n = 16;
    const traad::RingRoad ring{260.0 / 22.0 * static_cast<double>(n)};
    auto s = ring.evenly_spaced(n, 4.0);
    for (std::size_t i = 0; i < n; i += 7) s.x[i] += 0.5;
    const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    traad::Simulation sim{idm, ring, traad::ExplicitEuler{0.1}, s};
    sim.run(200);
    traad::StepJacobian<double> J;
    traad::TrafficState<double> next;
    traad::step(idm, ring, traad::ExplicitEuler{0.1}, sim.state(), 0.0, next, J, traad::jacobian::Analytic{});
    const Eigen::MatrixXd D = J.to_dense();
    std::ofstream state("peers_state.csv"), jac("peers_jacobian.csv");
    state.precision(17);
    jac.precision(17);
    state << ring.length() << '\n';
    for (std::size_t i = 0; i < n; ++i) state << sim.state().x[i] << ',' << sim.state().v[i] << '\n';
    for (Eigen::Index r = 0; r < D.rows(); ++r)
        for (Eigen::Index c = 0; c < D.cols(); ++c) jac << D(r, c) << (c + 1 < D.cols() ? ',' : '\n');
    CHECK(state.good());
    CHECK(jac.good());
}

TEST_CASE("traad's Analytic step Jacobian equals PyTorch autograd's committed one (golden/)") {
    const std::string dir = std::string(TRAAD_TESTS_DIR) + "/peers/golden/";
    std::ifstream state(dir + "torch_state.csv"), jac(dir + "torch_jacobian.csv");
    REQUIRE(state.good());
    REQUIRE(jac.good());
    double ring_length = 0.0;
    REQUIRE(static_cast<bool>(state >> ring_length));
    traad::TrafficState<double> s;
    double x = 0.0, v = 0.0;
    char comma = 0;
    while (state >> x >> comma >> v) {
        s.x.push_back(x);
        s.v.push_back(v);
    }
    REQUIRE(s.size() == 16);
    std::vector<double> torch_entries;
    std::string line;
    while (std::getline(jac, line)) {
        std::istringstream row(line);
        std::string field;
        while (std::getline(row, field, ',')) torch_entries.push_back(std::stod(field));
    }
    const std::size_t entries = 4 * s.size() * s.size();
    REQUIRE(torch_entries.size() == entries);
    // torch_idm.py orders the state [x1 v1 … xN vN], as StepJacobian::to_dense.
    const traad::RingRoad ring{ring_length};
    traad::StepJacobian<double> J;
    traad::TrafficState<double> next;
    traad::step(traad::Idm<>{traad::IdmParameters<>::flow_highway()}, ring, traad::ExplicitEuler{0.1}, s, 0.0, next,
                J, traad::jacobian::Analytic{});
    const Eigen::MatrixXd D = J.to_dense();
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> torch_j(
        torch_entries.data(), D.rows(), D.cols());
    CHECK((D - torch_j).cwiseAbs().maxCoeff() <= 1e-12 * traad::test::scale_of(D));
    CHECK(torch_j.cwiseAbs().maxCoeff() > 0.5);  // the file holds the Jacobian, not zeros
}
