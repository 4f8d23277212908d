#pragma once
/// \file
/// The exceptions traad throws and the helpers that build their messages.
///
/// | exception          | thrown when                                                     |
/// |--------------------|-----------------------------------------------------------------|
/// | `InvalidArgument`  | a parameter, a state or a setting is out of its domain; thrown   |
/// |                    | before anything is modified                                      |
/// | `CollisionError`   | a rollout produced a non-positive gap (the vehicles overlap)     |
/// | `NumericalError`   | a computation produced a non-finite number from finite input     |

#include <cmath>
#include <cstddef>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace traad {

/// Bad input: the message names the context, the field, its value and what was expected.
class InvalidArgument : public std::invalid_argument {
public:
    using std::invalid_argument::invalid_argument;
};

/// Two vehicles overlap after a step (gap <= 0): the message names the vehicle and the time.
class CollisionError : public std::runtime_error {
public:
    CollisionError(const std::string& what, std::size_t vehicle, double time)
        : std::runtime_error(what), vehicle_(vehicle), time_(time) {}
    /// Index of the follower whose gap became non-positive.
    std::size_t vehicle() const noexcept { return vehicle_; }
    /// Simulated time of the step that produced the collision (s).
    double time() const noexcept { return time_; }

private:
    std::size_t vehicle_;
    double time_;
};

/// A non-finite number appeared where the input was finite. Raised by a step check with the
/// vehicle and the time; `vehicle()` is `no_vehicle` and `time()` NaN when it names neither.
class NumericalError : public std::runtime_error {
public:
    static constexpr std::size_t no_vehicle = static_cast<std::size_t>(-1);

    using std::runtime_error::runtime_error;
    NumericalError(const std::string& what, std::size_t vehicle, double time)
        : std::runtime_error(what), vehicle_(vehicle), time_(time) {}
    /// Index of the vehicle whose position or speed is not finite, or `no_vehicle`.
    std::size_t vehicle() const noexcept { return vehicle_; }
    /// Simulated time of the state that holds the non-finite number (s), or NaN.
    double time() const noexcept { return time_; }

private:
    std::size_t vehicle_ = no_vehicle;
    double time_ = std::numeric_limits<double>::quiet_NaN();
};

namespace detail {

/// Formats a number with full precision for error messages ("nan" for any NaN, whatever its sign bit).
inline std::string format_number(double value) {
    if (std::isnan(value)) return "nan";
    std::ostringstream out;
    out.precision(17);
    out << value;
    return out.str();
}

/// Throws InvalidArgument: "<context>: <field> = <value>, expected <expected>".
[[noreturn]] inline void throw_invalid(std::string_view context, std::string_view field, double value,
                                       std::string_view expected) {
    std::string message;
    message.append(context).append(": ").append(field).append(" = ").append(format_number(value));
    message.append(", expected ").append(expected);
    throw InvalidArgument(message);
}

/// Throws unless `value` is finite and strictly positive.
inline void require_positive(std::string_view context, std::string_view field, double value) {
    if (!(std::isfinite(value) && value > 0.0)) throw_invalid(context, field, value, "a finite value > 0");
}

/// Throws unless `value` is finite and non-negative.
inline void require_non_negative(std::string_view context, std::string_view field, double value) {
    if (!(std::isfinite(value) && value >= 0.0)) throw_invalid(context, field, value, "a finite value >= 0");
}

/// Throws unless `value` is finite.
inline void require_finite(std::string_view context, std::string_view field, double value) {
    if (!std::isfinite(value)) throw_invalid(context, field, value, "a finite value");
}

}  // namespace detail
}  // namespace traad
