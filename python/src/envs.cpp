// Environments and vector environments for Python (the `traad._traad` module, module.cpp).
//
// Per environment E (RingEnv: FLOW's "stabilizing the ring" with its reward; RingDesiredVelocityEnv:
// the same ring with desired_velocity at each ring's equilibrium speed; FigureEightEnv: FLOW's
// figure-eight; LaneEnv: the open lane behind a prescribed leader) two classes:
//   <E>Core        one environment: reset(seed) -> observation, step(a) -> a dict of every
//                  output (observation, reward, terminated, truncated and the info: state,
//                  applied command, gate, fuel, ∂r/∂a, ∂s'/∂a, ∂o'/∂a), copies of small arrays;
//   <E>VectorCore  VectorEnv<E>: B environments in lockstep on P threads, whose outputs are
//                  read-only numpy views of the C++ buffers (no copy; valid while the object
//                  lives, overwritten by the next step).
// The options are EnvSettings fields (docs/environments.md); None keeps the scenario's default.
// The GIL is released while C++ steps, so Python threads may run meanwhile.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "traad/env/figure_eight_env.hpp"
#include "traad/env/lane_env.hpp"
#include "traad/env/ring_env.hpp"
#include "traad/env/vector_env.hpp"
#include "traad/road/figure_eight.hpp"

namespace py = pybind11;

namespace {

// The EnvSettings a Python user may set; unset fields keep the scenario's defaults.
struct Options {
    std::optional<std::size_t> horizon;
    std::optional<std::size_t> warmup_steps;
    std::optional<double> noise;
    std::optional<double> gate;  // the paper's gate threshold, m/s² (None: the scenario's gating)
    bool safe_speed = false;     // FLOW's safe-speed layer

    template <class Scenario>
    Scenario apply(Scenario sc) const {
        if (horizon) sc.env.horizon = *horizon;
        if (warmup_steps) sc.env.warmup_steps = *warmup_steps;
        if (noise) sc.env.noise = *noise;
        if (gate) sc.env.gating = {true, *gate};
        sc.env.safe_speed.enabled = safe_speed;
        return sc;
    }
};

py::array_t<double> copy_of(const std::vector<double>& v) {
    return py::array_t<double>(static_cast<py::ssize_t>(v.size()), v.data());
}

// A read-only numpy view of `size` doubles (rows × cols, C order) owned by `owner`.
py::array view(const double* data, py::ssize_t rows, py::ssize_t cols, const py::object& owner) {
    py::array a = cols < 0 ? py::array_t<double>({rows}, {static_cast<py::ssize_t>(sizeof(double))}, data, owner)
                           : py::array_t<double>({rows, cols},
                                                 {static_cast<py::ssize_t>(cols * sizeof(double)),
                                                  static_cast<py::ssize_t>(sizeof(double))},
                                                 data, owner);
    a.attr("setflags")(py::arg("write") = false);
    return a;
}

py::array view_of(const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& m,
                  const py::object& owner) {
    return view(m.data(), m.rows(), m.cols(), owner);
}
py::array view_of(const Eigen::VectorXd& m, const py::object& owner) { return view(m.data(), m.size(), -1, owner); }

// A read-only property: the view of the buffer `(vector.*get)()` owned by the Python object.
template <class Vector, class Get>
auto buffer_view(Get get) {
    return [get](py::object self) { return view_of((self.cast<const Vector&>().*get)(), self); };
}

// A read-only uint8 view of a vector of 0/1 flags owned by `owner`.
py::array flags_view(const std::vector<unsigned char>& flags, const py::object& owner) {
    py::array a = py::array_t<std::uint8_t>({static_cast<py::ssize_t>(flags.size())}, {py::ssize_t{1}}, flags.data(), owner);
    a.attr("setflags")(py::arg("write") = false);
    return a;
}

// Everything one step returned, as a dict of Python values and numpy copies.
py::dict result_dict(const traad::StepResult& r) {
    py::dict d;
    d["observation"] = copy_of(r.observation);
    d["reward"] = r.reward;
    d["terminated"] = r.terminated;
    d["truncated"] = r.truncated;
    d["d_reward_d_action"] = r.d_reward_d_action;
    d["d_observation_d_action"] = copy_of(r.d_observation_d_action);
    d["d_position_d_action"] = copy_of(r.d_state_d_action.x);
    d["d_speed_d_action"] = copy_of(r.d_state_d_action.v);
    d["position"] = copy_of(r.info.state.x);
    d["speed"] = copy_of(r.info.state.v);
    d["fuel"] = copy_of(r.info.fuel);
    d["time"] = r.info.time;
    d["action"] = r.info.action;
    d["applied_action"] = r.info.applied_action;
    d["expert_action"] = r.info.expert_action;
    d["gated"] = r.info.gated;
    d["capped"] = r.info.capped;
    d["collision"] = r.info.collision;
    return d;
}

template <class Env>
double road_length(const Env& env) {
    if constexpr (requires { env.road().length(); })
        return env.road().length();
    else
        return std::numeric_limits<double>::quiet_NaN();  // an open lane has no length
}

// The environment of a scenario with its reward: Env{scenario} (the reward's defaults) unless
// a factory says otherwise.
template <class Env>
struct DefaultReward {
    template <class Scenario>
    Env operator()(Scenario sc) const {
        return Env{std::move(sc)};
    }
};

template <class Env, class Scenario, class Make = DefaultReward<Env>>
void bind_env(py::module_& m, const char* name, const char* doc, Make make = {}) {
    using Vector = traad::VectorEnv<Env>;
    const auto options = [make](std::optional<std::size_t> horizon, std::optional<std::size_t> warmup,
                                std::optional<double> noise, std::optional<double> gate, bool safe_speed) {
        Scenario defaults;  // default-initialised: FigureEight's constructor is explicit
        return make(Options{horizon, warmup, noise, gate, safe_speed}.apply(std::move(defaults)));
    };

    py::class_<Env>(m, (std::string(name) + "Core").c_str(), doc)
        .def(py::init([options](std::optional<std::size_t> horizon, std::optional<std::size_t> warmup,
                                std::optional<double> noise, std::optional<double> gate, bool safe_speed) {
                 return options(horizon, warmup, noise, gate, safe_speed);
             }),
             py::arg("horizon") = py::none(), py::arg("warmup_steps") = py::none(), py::arg("noise") = py::none(),
             py::arg("gate") = py::none(), py::arg("safe_speed") = false)
        .def("reset", [](Env& e, std::uint64_t seed) { return result_dict(e.reset(seed)); }, py::arg("seed"))
        .def("step", [](Env& e, double a) { return result_dict(e.step(a)); }, py::arg("action"))
        .def_property_readonly("observation_size", &Env::observation_size)
        .def_property_readonly("action_low", [](const Env& e) { return e.action_bounds().low; })
        .def_property_readonly("action_high", [](const Env& e) { return e.action_bounds().high; })
        .def_property_readonly("running", &Env::running)
        .def_property_readonly("vehicles", [](const Env& e) { return e.settings().vehicles; })
        .def_property_readonly("controlled", [](const Env& e) { return e.settings().controlled; })
        .def_property_readonly("dt", [](const Env& e) { return e.settings().dt; })
        .def_property_readonly("horizon", [](const Env& e) { return e.settings().horizon; })
        .def_property_readonly("vehicle_length", [](const Env& e) { return e.settings().idm.length; })
        .def_property_readonly("road_length", [](const Env& e) { return road_length(e); })
        .def_property_readonly("steps", &Env::steps);

    py::class_<Vector>(m, (std::string(name) + "VectorCore").c_str(),
                       "B environments stepped in lockstep (traad::VectorEnv); outputs are read-only views")
        .def(py::init([options](std::size_t count, std::uint64_t seed, std::size_t threads,
                                std::optional<std::size_t> horizon, std::optional<std::size_t> warmup,
                                std::optional<double> noise, std::optional<double> gate, bool safe_speed) {
                 return new Vector{options(horizon, warmup, noise, gate, safe_speed), count, seed, threads};
             }),
             py::arg("count"), py::arg("seed"), py::arg("threads") = 1, py::arg("horizon") = py::none(),
             py::arg("warmup_steps") = py::none(), py::arg("noise") = py::none(), py::arg("gate") = py::none(),
             py::arg("safe_speed") = false)
        .def("reset", &Vector::reset, py::call_guard<py::gil_scoped_release>())
        .def(
            "step",
            [](Vector& v, const py::array_t<double, py::array::c_style | py::array::forcecast>& actions) {
                if (actions.ndim() != 1)
                    throw traad::InvalidArgument("traad: VectorEnv.step: actions: expected a 1-D array of " +
                                                 std::to_string(v.size()) + " accelerations, got " +
                                                 std::to_string(actions.ndim()) + " dimensions");
                const Eigen::Map<const Eigen::VectorXd> a(actions.data(), actions.shape(0));
                py::gil_scoped_release release;
                v.step(a);
            },
            py::arg("actions"))
        // Lambdas, not member pointers: these members are VectorEnvBase's, a type pybind11 does not know.
        .def_property_readonly("size", [](const Vector& v) { return v.size(); })
        .def_property_readonly("threads", [](const Vector& v) { return v.threads(); })
        .def_property_readonly("observation_size", [](const Vector& v) { return v.observation_size(); })
        .def_property_readonly("horizon", [](const Vector& v) { return v.prototype().settings().horizon; })
        .def_property_readonly("action_low", [](const Vector& v) { return v.action_bounds().low; })
        .def_property_readonly("action_high", [](const Vector& v) { return v.action_bounds().high; })
        .def("episodes_started", [](const Vector& v, std::size_t b) { return v.episodes_started(b); }, py::arg("b"))
        .def("episode_seed", [](const Vector& v, std::size_t b, std::uint64_t k) { return v.episode_seed(b, k); },
             py::arg("b"), py::arg("k"))
        .def("finished_return", [](const Vector& v, std::size_t b) { return v.finished_return(b); }, py::arg("b"))
        .def("finished_length", [](const Vector& v, std::size_t b) { return v.finished_length(b); }, py::arg("b"))
        .def_property_readonly("observations", buffer_view<Vector>(&Vector::observations))
        .def_property_readonly("final_observations", buffer_view<Vector>(&Vector::final_observations))
        .def_property_readonly("d_observation_d_action", buffer_view<Vector>(&Vector::d_observation_d_action))
        .def_property_readonly("rewards", buffer_view<Vector>(&Vector::rewards))
        .def_property_readonly("d_reward_d_action", buffer_view<Vector>(&Vector::d_reward_d_action))
        .def_property_readonly("state_gradient_norms", buffer_view<Vector>(&Vector::state_gradient_norms))
        // 0/1 bytes: numpy reads them as bool without a copy (`.view(numpy.bool_)`).
        .def_property_readonly("terminated",
                               [](py::object self) { return flags_view(self.cast<const Vector&>().terminated(), self); })
        .def_property_readonly("truncated",
                               [](py::object self) { return flags_view(self.cast<const Vector&>().truncated(), self); });
}

}  // namespace

void bind_envs(py::module_& m) {
    bind_env<traad::RingEnv<>, traad::RingScenario>(
        m, "RingEnv",
        "FLOW's 'stabilizing the ring': 21 noisy IDM humans + 1 controlled vehicle, ring length drawn per episode");
    bind_env<traad::RingEnv<traad::DesiredVelocity>, traad::RingScenario>(
        m, "RingDesiredVelocityEnv",
        "FLOW's ring with desired_velocity at each episode's ring equilibrium speed (DesiredVelocity::ring_equilibrium)",
        [](traad::RingScenario sc) {
            return traad::RingEnv<traad::DesiredVelocity>{std::move(sc), traad::DesiredVelocity::ring_equilibrium()};
        });
    bind_env<traad::FigureEightEnv<traad::FigureEight>, traad::FigureEightScenario<traad::FigureEight>>(
        m, "FigureEightEnv",
        "FLOW's figure-eight from FLOW's start: 13 noisy IDM humans + 1 controlled vehicle, desired_velocity");
    bind_env<traad::LaneEnv<>, traad::LaneScenario>(
        m, "LaneEnv", "An open lane behind a prescribed leader: 9 IDM humans + 1 controlled vehicle");
}
