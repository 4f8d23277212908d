// Roads, models, integrators, step Jacobians and rollout gradients for Python (the
// `traad._traad` module, module.cpp).
//
// `Simulation(road, model, integrator, dt, length=None, parameters={})` builds one of the
// library's (model, road, integrator) combinations behind one interface (SimulationCore):
//
//   road        "ring" (length in m) or "lane" (an open lane, vehicle 0 on a free road)
//   model       "idm" (IdmParameters), "sumo_idm" (SumoIdmParameters), "krauss"
//               (KraussParameters), "newell" (NewellParameters)
//   integrator  idm: "euler" (the paper's explicit Euler), "semi_implicit_euler", "ballistic",
//               "rk4"; sumo_idm: "sumo"; krauss and newell: "map" (the map step)
//
// A state is two float64 arrays x (m) and v (m/s), front-most vehicle first. `step` returns
// the next state; `jacobian` also the step Jacobian, dense (2N × 2N, the paper's interleaved
// order [x1 v1 … xN vN]) or as COO triples (rows, cols, values) for scipy.sparse.coo_matrix;
// `rollout` runs T steps and returns the states (T+1, N) and the gradient of
// φ = Σ_i (gx_i x_i(T) + gv_i v_i(T)) with respect to the initial state and the parameters.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstddef>
#include <memory>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/integrators/ballistic.hpp"
#include "traad/integrators/explicit_euler.hpp"
#include "traad/integrators/map_step.hpp"
#include "traad/integrators/rk4.hpp"
#include "traad/integrators/semi_implicit_euler.hpp"
#include "traad/integrators/sumo_euler.hpp"
#include "traad/jacobian/policies.hpp"
#include "traad/models/idm.hpp"
#include "traad/models/krauss.hpp"
#include "traad/models/newell.hpp"
#include "traad/models/sumo_idm.hpp"
#include "traad/road/open_lane.hpp"
#include "traad/road/ring_road.hpp"
#include "traad/sim/rollout.hpp"
#include "traad/sim/step.hpp"

namespace py = pybind11;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

traad::TrafficState<double> state_of(const Array& x, const Array& v) {
    if (x.ndim() != 1 || v.ndim() != 1)
        throw traad::InvalidArgument("traad: Simulation: x and v must be 1-D arrays (one entry per vehicle)");
    if (x.shape(0) != v.shape(0))
        throw traad::InvalidArgument("traad: Simulation: v has " + std::to_string(v.shape(0)) +
                                     " entries, expected as many as x (" + std::to_string(x.shape(0)) + ")");
    return {std::vector<double>(x.data(), x.data() + x.shape(0)), std::vector<double>(v.data(), v.data() + v.shape(0))};
}

py::array_t<double> array_of(const std::vector<double>& v) {
    return py::array_t<double>(static_cast<py::ssize_t>(v.size()), v.data());
}

// What every (model, road, integrator) combination offers Python.
class SimulationCore {
public:
    virtual ~SimulationCore() = default;
    virtual py::tuple step(const Array& x, const Array& v, double t) const = 0;
    virtual py::tuple jacobian(const Array& x, const Array& v, double t, bool sparse) const = 0;
    virtual py::tuple rollout(const Array& x, const Array& v, std::size_t steps, const Array& gx, const Array& gv) = 0;
    virtual std::vector<std::string> parameter_names() const = 0;
    virtual double dt() const = 0;
};

template <class Model, class Road, class Integrator>
class SimulationImpl final : public SimulationCore {
public:
    SimulationImpl(Model model, Road road, Integrator integrator, std::vector<std::string> names)
        : model_(std::move(model)), road_(std::move(road)), integrator_(std::move(integrator)),
          names_(std::move(names)) {}

    py::tuple step(const Array& x, const Array& v, double t) const override {
        const auto in = checked(x, v, t);
        traad::TrafficState<double> out;
        traad::Leaders<double> leaders;
        traad::step(model_, road_, integrator_, in, t, out, leaders);
        return py::make_tuple(array_of(out.x), array_of(out.v));
    }

    py::tuple jacobian(const Array& x, const Array& v, double t, bool sparse) const override {
        if constexpr (traad::jacobian::SingleStageIntegrator<Integrator>) {
            const auto in = checked(x, v, t);
            traad::TrafficState<double> out;
            traad::StepJacobian<double> J;
            traad::step(model_, road_, integrator_, in, t, out, J, traad::jacobian::Analytic{});
            if (!sparse) {
                const Eigen::MatrixXd D = J.to_dense();
                py::array_t<double> dense({D.rows(), D.cols()});
                auto w = dense.mutable_unchecked<2>();
                for (Eigen::Index r = 0; r < D.rows(); ++r)
                    for (Eigen::Index c = 0; c < D.cols(); ++c) w(r, c) = D(r, c);
                return py::make_tuple(array_of(out.x), array_of(out.v), dense);
            }
            // COO triples in the interleaved order: row 2i is x'_i, row 2i+1 is v'_i.
            std::vector<long> rows, cols;
            std::vector<double> values;
            const auto add = [&](std::size_t r, std::size_t c, double value) {
                rows.push_back(static_cast<long>(r));
                cols.push_back(static_cast<long>(c));
                values.push_back(value);
            };
            for (std::size_t i = 0; i < J.size(); ++i) {
                add(2 * i, 2 * i, J.self_xx(i));
                add(2 * i, 2 * i + 1, J.self_xv(i));
                add(2 * i + 1, 2 * i, J.vx[i]);
                add(2 * i + 1, 2 * i + 1, J.vv[i]);
                if (J.leader[i] < 0) continue;
                const auto l = static_cast<std::size_t>(J.leader[i]);
                add(2 * i, 2 * l, J.leader_xx(i));
                add(2 * i, 2 * l + 1, J.leader_xv(i));
                add(2 * i + 1, 2 * l, J.lvx[i]);
                add(2 * i + 1, 2 * l + 1, J.lvv[i]);
            }
            return py::make_tuple(array_of(out.x), array_of(out.v),
                                  py::make_tuple(py::array_t<long>(static_cast<py::ssize_t>(rows.size()), rows.data()),
                                                 py::array_t<long>(static_cast<py::ssize_t>(cols.size()), cols.data()),
                                                 array_of(values)));
        } else {
            (void)x, (void)v, (void)t, (void)sparse;
            throw traad::InvalidArgument(
                "traad: Simulation.jacobian: this integrator is multi-stage (rk4): its step Jacobian is not block "
                "sparse; use rollout() for its gradients, or a single-stage integrator");
        }
    }

    py::tuple rollout(const Array& x, const Array& v, std::size_t steps, const Array& gx, const Array& gv) override {
        const auto initial = state_of(x, v);
        const auto g = state_of(gx, gv);
        if (g.size() != initial.size())
            throw traad::InvalidArgument("traad: Simulation.rollout: the final-state weights have " +
                                         std::to_string(g.size()) + " entries, expected " +
                                         std::to_string(initial.size()) + " (one per vehicle)");
        traad::Rollout<Model, Road, Integrator> r{model_, road_, integrator_};
        r.run(initial, steps);
        const auto grad = r.gradient_of_final(g);
        const auto n = static_cast<py::ssize_t>(initial.size());
        py::array_t<double> xs({static_cast<py::ssize_t>(steps + 1), n}), vs({static_cast<py::ssize_t>(steps + 1), n});
        auto wx = xs.mutable_unchecked<2>();
        auto wv = vs.mutable_unchecked<2>();
        for (std::size_t k = 0; k <= steps; ++k)
            for (py::ssize_t i = 0; i < n; ++i) {
                wx(static_cast<py::ssize_t>(k), i) = r.states()[k].x[static_cast<std::size_t>(i)];
                wv(static_cast<py::ssize_t>(k), i) = r.states()[k].v[static_cast<std::size_t>(i)];
            }
        std::vector<double> dtheta(grad.parameters.data(), grad.parameters.data() + grad.parameters.size());
        return py::make_tuple(xs, vs, array_of(grad.initial_state.x), array_of(grad.initial_state.v),
                              array_of(dtheta));
    }

    std::vector<std::string> parameter_names() const override { return names_; }
    double dt() const override { return integrator_.dt(); }

private:
    traad::TrafficState<double> checked(const Array& x, const Array& v, double t) const {
        auto s = state_of(x, v);
        road_.validate(s, traad::value_of(model_.length()), t, "Simulation: state");
        return s;
    }

    Model model_;
    Road road_;
    Integrator integrator_;
    std::vector<std::string> names_;
};

// Reads parameters[key] into `field` when given; every key must be known (no silent typo).
class ParameterReader {
public:
    explicit ParameterReader(const py::dict& d) : dict_(d) {}
    template <class T>
    void read(const char* key, T& field) {
        known_.emplace_back(key);
        if (dict_.contains(key)) field = dict_[key].cast<T>();
    }
    void finish(const std::string& model) const {
        for (const auto& item : dict_) {
            const auto key = item.first.cast<std::string>();
            if (std::find(known_.begin(), known_.end(), key) == known_.end()) {
                std::string list;
                for (const auto& k : known_) list += (list.empty() ? "" : ", ") + k;
                throw traad::InvalidArgument("traad: Simulation: parameters: unknown key '" + key + "' for model = " +
                                             model + " (known: " + list + ")");
            }
        }
    }

private:
    const py::dict& dict_;
    std::vector<std::string> known_;
};

void read_idm(ParameterReader& r, traad::IdmParameters<>& p) {
    r.read("desired_speed", p.desired_speed);
    r.read("time_headway", p.time_headway);
    r.read("max_acceleration", p.max_acceleration);
    r.read("comfortable_deceleration", p.comfortable_deceleration);
    r.read("delta", p.delta);
    r.read("min_gap", p.min_gap);
    r.read("length", p.length);
    r.read("floor_interaction", p.floor_interaction);
}

const std::vector<std::string> idm_names{"desired_speed",  "time_headway", "max_acceleration",
                                         "comfortable_deceleration", "delta", "min_gap", "length"};

template <class Road>
std::unique_ptr<SimulationCore> make_for_road(Road road, const std::string& model, const std::string& integrator,
                                              double dt, const py::dict& parameters) {
    ParameterReader reader{parameters};
    const auto refuse = [&](const char* allowed) -> std::unique_ptr<SimulationCore> {
        throw traad::InvalidArgument("traad: Simulation: integrator = '" + integrator + "' with model = " + model +
                                     ": expected " + allowed);
    };
    if (model == "idm") {
        traad::IdmParameters<> p;
        read_idm(reader, p);
        reader.finish(model);
        const traad::Idm<> m{p};
        if (integrator == "euler")
            return std::make_unique<SimulationImpl<traad::Idm<>, Road, traad::ExplicitEuler>>(
                m, road, traad::ExplicitEuler{dt}, idm_names);
        if (integrator == "semi_implicit_euler")
            return std::make_unique<SimulationImpl<traad::Idm<>, Road, traad::SemiImplicitEuler>>(
                m, road, traad::SemiImplicitEuler{dt}, idm_names);
        if (integrator == "ballistic")
            return std::make_unique<SimulationImpl<traad::Idm<>, Road, traad::Ballistic>>(m, road, traad::Ballistic{dt},
                                                                                          idm_names);
        if (integrator == "rk4")
            return std::make_unique<SimulationImpl<traad::Idm<>, Road, traad::Rk4>>(m, road, traad::Rk4{dt}, idm_names);
        return refuse("one of euler, semi_implicit_euler, ballistic, rk4");
    }
    if (model == "sumo_idm") {
        traad::SumoIdmParameters<> p;
        read_idm(reader, p.idm);
        reader.read("emergency_deceleration", p.emergency_deceleration);
        reader.read("max_speed", p.max_speed);
        reader.read("stepping", p.stepping);
        reader.finish(model);
        if (integrator != "sumo") return refuse("sumo (SUMO's sub-stepped Euler)");
        return std::make_unique<SimulationImpl<traad::SumoIdm<>, Road, traad::SumoEuler>>(
            traad::SumoIdm<>{p}, road, traad::SumoEuler{dt}, idm_names);
    }
    if (model == "krauss") {
        auto p = traad::KraussParameters<>::deterministic();
        reader.read("max_acceleration", p.max_acceleration);
        reader.read("deceleration", p.deceleration);
        reader.read("emergency_deceleration", p.emergency_deceleration);
        reader.read("sigma", p.sigma);
        reader.read("tau", p.tau);
        reader.read("min_gap", p.min_gap);
        reader.read("length", p.length);
        reader.read("max_speed", p.max_speed);
        reader.read("seed", p.seed);
        reader.finish(model);
        if (integrator != "map") return refuse("map (the map step)");
        return std::make_unique<SimulationImpl<traad::Krauss<>, Road, traad::MapStep>>(
            traad::Krauss<>{p}, road, traad::MapStep{dt},
            std::vector<std::string>{"max_acceleration", "deceleration", "emergency_deceleration", "sigma", "tau",
                                     "min_gap", "length", "max_speed"});
    }
    if (model == "newell") {
        traad::NewellParameters<> p;
        reader.read("free_speed", p.free_speed);
        reader.read("wave_time", p.wave_time);
        reader.read("jam_gap", p.jam_gap);
        reader.read("length", p.length);
        reader.finish(model);
        if (integrator != "map") return refuse("map (the map step)");
        return std::make_unique<SimulationImpl<traad::Newell<>, Road, traad::MapStep>>(
            traad::Newell<>{p}, road, traad::MapStep{dt},
            std::vector<std::string>{"free_speed", "wave_time", "jam_gap", "length"});
    }
    throw traad::InvalidArgument("traad: Simulation: model = '" + model +
                                 "': expected one of idm, sumo_idm, krauss, newell");
}

std::unique_ptr<SimulationCore> make_simulation(const std::string& road, std::optional<double> length,
                                                const std::string& model, const std::string& integrator, double dt,
                                                const py::dict& parameters) {
    if (road == "ring") {
        if (!length) throw traad::InvalidArgument("traad: Simulation: road = 'ring' needs length (m)");
        return make_for_road(traad::RingRoad{*length}, model, integrator, dt, parameters);
    }
    if (road == "lane") {
        if (length) throw traad::InvalidArgument("traad: Simulation: length: only with road = 'ring'");
        return make_for_road(traad::OpenLane{}, model, integrator, dt, parameters);
    }
    throw traad::InvalidArgument("traad: Simulation: road = '" + road + "': expected ring or lane");
}

}  // namespace

void bind_simulation(py::module_& m) {
    py::class_<SimulationCore>(m, "SimulationCore", "A (model, road, integrator) of the library (simulation.cpp)")
        .def(py::init(&make_simulation), py::arg("road"), py::arg("length") = py::none(), py::arg("model") = "idm",
             py::arg("integrator") = "euler", py::arg("dt") = 0.1, py::arg("parameters") = py::dict())
        .def("step", &SimulationCore::step, py::arg("x"), py::arg("v"), py::arg("t") = 0.0)
        .def("jacobian", &SimulationCore::jacobian, py::arg("x"), py::arg("v"), py::arg("t") = 0.0,
             py::arg("sparse") = false)
        .def("rollout", &SimulationCore::rollout, py::arg("x"), py::arg("v"), py::arg("steps"), py::arg("gx"),
             py::arg("gv"))
        .def_property_readonly("parameter_names", &SimulationCore::parameter_names)
        .def_property_readonly("dt", &SimulationCore::dt);
}
