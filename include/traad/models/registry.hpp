#pragma once
/// \file
/// The model registry: the models a front end (traad-sim) builds by name, filled by the model
/// headers themselves. A header adds its model with one inline variable,
///
///     inline const bool ovm_registered =
///         register_model<Ovm<>>("ovm", {{"sensitivity", &OvmParameters<>::sensitivity}, …});
///
/// naming the model and the scenario key of each of its double parameters; a program that
/// includes the header finds it (`find_model`, `registered_models`) with no table to edit.
/// An entry builds its model from one value per key (validated by the model's constructor:
/// `InvalidArgument` naming the parameter) as an `AnyOdeModel` or `AnyMapModel`: the model
/// behind one virtual call per vehicle, an `OdeModel` / `MapModel` with double scalars and
/// no parameters, for forward simulation only (derivatives need the model's own type).
/// A registered model provides `free_speed()`, its speed on a free road (m/s).

#include <algorithm>
#include <cstddef>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/random.hpp"
#include "traad/models/concepts.hpp"

namespace traad {

/// A registered model behind a virtual call: double scalars, no parameter derivatives.
template <ModelKind Kind>
class AnyModel {
public:
    using Scalar = double;
    static constexpr std::size_t num_parameters = 0;

    /// The model's one function: a (m/s²) of an ODE model, v' (m/s) of a map model.
    struct Dynamics {
        virtual ~Dynamics() = default;
        virtual double evaluate(double v, double v_lead, double gap, double dt,
                                const VehicleContext& context) const = 0;
    };

    /// The kernel: the model's length and its one function.
    struct Kernel {
        const Dynamics* dynamics;
        double length;  ///< l, m

        double acceleration(double v, double v_lead, double gap) const
            requires(Kind == ModelKind::ode)
        {
            return dynamics->evaluate(v, v_lead, gap, 0.0, VehicleContext{0.0, 0});
        }
        double next_speed(double v, double v_lead, double gap, double dt, const VehicleContext& context) const
            requires(Kind == ModelKind::map)
        {
            return dynamics->evaluate(v, v_lead, gap, dt, context);
        }
    };

    AnyModel(std::shared_ptr<const Dynamics> dynamics, double length, double free_speed)
        : dynamics_(std::move(dynamics)), length_(length), free_speed_(free_speed) {}

    /// Vehicle length l (m).
    double length() const noexcept { return length_; }
    /// Speed on a free road (m/s).
    double free_speed() const noexcept { return free_speed_; }

    template <class F>
    decltype(auto) with_kernel(F&& f) const {
        return std::forward<F>(f)(Kernel{dynamics_.get(), length_});
    }

private:
    std::shared_ptr<const Dynamics> dynamics_;
    double length_, free_speed_;
};

using AnyOdeModel = AnyModel<ModelKind::ode>;
using AnyMapModel = AnyModel<ModelKind::map>;

/// One registered model.
struct ModelEntry {
    std::string name;               ///< as in a scenario's `model = name`
    ModelKind kind;                 ///< which integrators apply
    std::vector<std::string> keys;  ///< the scenario keys of its parameters
    std::vector<double> defaults;   ///< their defaults, in the order of `keys`
    /// The model from one value per key (in the order of `keys`); throws InvalidArgument for a
    /// bad value, naming the parameter.
    std::function<std::variant<AnyOdeModel, AnyMapModel>(const std::vector<double>&)> make;
};

namespace detail {

inline std::vector<ModelEntry>& model_registry() {
    static std::vector<ModelEntry> entries;
    return entries;
}

template <class Model, ModelKind Kind>
struct AnyDynamics final : AnyModel<Kind>::Dynamics {
    explicit AnyDynamics(Model m) : model(std::move(m)) {}
    double evaluate(double v, double v_lead, double gap, double dt, const VehicleContext& context) const override {
        return model.with_kernel([&](const auto& k) {
            if constexpr (Kind == ModelKind::ode)
                return k.acceleration(v, v_lead, gap);
            else
                return k.next_speed(v, v_lead, gap, dt, context);
        });
    }
    Model model;
};

}  // namespace detail

/// Adds `Model` (an OdeModel or MapModel with double parameters) under `name`, with the scenario
/// key of each double field of its `Parameters`. Returns true (for the inline variable that
/// calls it). Throws std::logic_error if another model has that name.
template <class Model>
bool register_model(std::string name, std::vector<std::pair<std::string, double Model::Parameters::*>> keys) {
    static_assert(OdeModel<Model> || MapModel<Model>, "register_model: an OdeModel or a MapModel");
    constexpr ModelKind kind = OdeModel<Model> ? ModelKind::ode : ModelKind::map;
    auto& entries = detail::model_registry();
    if (std::any_of(entries.begin(), entries.end(), [&](const ModelEntry& e) { return e.name == name; }))
        throw std::logic_error("traad::register_model: a model named '" + name + "' is registered already");
    ModelEntry entry{std::move(name), kind, {}, {}, {}};
    const typename Model::Parameters defaults{};
    for (const auto& [key, field] : keys) {
        entry.keys.push_back(key);
        entry.defaults.push_back(defaults.*field);
    }
    entry.make = [keys, context = entry.name](const std::vector<double>& values) {
        if (values.size() != keys.size())
            detail::throw_invalid(context, "number of parameter values", static_cast<double>(values.size()),
                                  std::to_string(keys.size()));
        typename Model::Parameters p{};
        for (std::size_t k = 0; k < keys.size(); ++k) p.*(keys[k].second) = values[k];
        const Model model{p};  // validates
        const double length = value_of(model.length()), free = model.free_speed();
        return std::variant<AnyOdeModel, AnyMapModel>{
            AnyModel<kind>{std::make_shared<const detail::AnyDynamics<Model, kind>>(model), length, free}};
    };
    entries.push_back(std::move(entry));
    return true;
}

/// Every registered model, by name.
inline std::vector<const ModelEntry*> registered_models() {
    std::vector<const ModelEntry*> out;
    for (const auto& e : detail::model_registry()) out.push_back(&e);
    std::sort(out.begin(), out.end(), [](const ModelEntry* a, const ModelEntry* b) { return a->name < b->name; });
    return out;
}

/// The model registered as `name`, or nullptr.
inline const ModelEntry* find_model(const std::string& name) {
    for (const auto& e : detail::model_registry())
        if (e.name == name) return &e;
    return nullptr;
}

}  // namespace traad
