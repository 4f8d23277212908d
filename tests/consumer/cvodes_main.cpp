// Downstream smoke program for the cvodes component: traad::cvodes must bring the SUNDIALS
// headers and libraries (and KLU's, when traad was configured with it) so that
// <traad/integrators/cvodes.hpp> compiles and links. Integrates 3 IDM vehicles on a ring with
// every linear solver the installed package offers; returns 0 iff they agree.
#include <traad/integrators/cvodes.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/ring_road.hpp>

#include <cmath>
#include <cstdio>
#include <vector>

int main() {
    const traad::RingRoad ring{60.0};
    const traad::Idm<> idm{};
    auto state = ring.evenly_spaced(3, 2.0);
    state.x[0] += 1.0;
    const std::vector<double> times{10.0};
    std::vector<traad::CvodesLinearSolver> solvers{traad::CvodesLinearSolver::band, traad::CvodesLinearSolver::gmres};
#if defined(TRAAD_CVODES_HAVE_KLU)
    solvers.push_back(traad::CvodesLinearSolver::klu);
#endif
    std::vector<double> speeds;
    for (auto solver : solvers) {
        traad::CvodesOptions options;
        options.linear_solver = solver;
        speeds.push_back(traad::Cvodes{idm, ring, options}.integrate(state, 0.0, times).state.v[0]);
    }
    bool ok = true;
    for (double v : speeds) ok = ok && std::abs(v - speeds.front()) < 1e-4;
    std::printf("traad consumer: CVODES with %zu linear solvers: %s (v0(10 s) = %.6f m/s)\n", speeds.size(),
                ok ? "ok" : "failed", speeds.front());
    return ok ? 0 : 1;
}
