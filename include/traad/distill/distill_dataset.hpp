#pragma once
/// \file
/// `DistillDataset`: the (student observation, label) pairs behaviour cloning fits — one column
/// o_n (the student's inputs) and one target y_n (m/s²) per sample. It grows by `add` (the
/// DAgger rollouts, distill/dagger.hpp) or from a traffic-annotated dataset file
/// (io/dataset.hpp) by `append_dataset`.
///
/// From a dataset file. A row holds the traffic state *after* its step, and the action and the
/// expert's command taken at the state *before* it. So for two consecutive rows k, k+1 of one
/// episode (step_{k+1} = step_k + 1) the pair is
///
///     o = the student observation of row k's state (its time, the given road),
///     y = mask.label(row_{k+1}.<target>, row_{k+1}.expert_action)
///
/// with <target> the applied action u (what was executed; the default), the action as given, or
/// the expert's command. The history of o is built from the earlier rows of the same episode
/// (filled with the episode's first row, as `StudentObservation::reset`). The file does not
/// store the road: the caller gives it (one road for all the rows; on a ring whose length is
/// drawn per episode, split the rows by episode).

#include <cmath>
#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/distill/gating_mask.hpp"
#include "traad/distill/student_observation.hpp"
#include "traad/io/dataset.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// Inputs and labels for behaviour cloning (file comment).
class DistillDataset {
public:
    /// An empty dataset of inputs of size `input_size` (>= 1).
    explicit DistillDataset(std::size_t input_size) : input_size_(input_size) {
        if (input_size == 0) detail::throw_invalid("DistillDataset", "input_size", 0.0, "at least 1");
    }

    /// Appends one sample; throws InvalidArgument (nothing added) for a wrong size or a
    /// non-finite input or label.
    void add(std::span<const double> input, double label) {
        if (input.size() != input_size_)
            detail::throw_invalid("DistillDataset::add", "input.size()", static_cast<double>(input.size()),
                                  "the dataset's input size " + std::to_string(input_size_));
        for (std::size_t k = 0; k < input.size(); ++k)
            if (!std::isfinite(input[k]))
                detail::throw_invalid("DistillDataset::add", "input[" + std::to_string(k) + "]", input[k],
                                      "a finite value");
        detail::require_finite("DistillDataset::add", "label", label);
        inputs_.insert(inputs_.end(), input.begin(), input.end());
        labels_.push_back(label);
    }

    std::size_t size() const noexcept { return labels_.size(); }
    std::size_t input_size() const noexcept { return input_size_; }
    bool empty() const noexcept { return labels_.empty(); }
    void clear() noexcept {
        inputs_.clear();
        labels_.clear();
    }

    /// The inputs as an input_size × size() matrix (column n = o_n).
    Eigen::Map<const Eigen::MatrixXd> inputs() const {
        return {inputs_.data(), static_cast<Eigen::Index>(input_size_), static_cast<Eigen::Index>(size())};
    }
    /// The labels y_n, m/s².
    const std::vector<double>& labels() const noexcept { return labels_; }

private:
    std::size_t input_size_;
    std::vector<double> inputs_;
    std::vector<double> labels_;
};

/// Which column of a dataset row is the label (file comment).
enum class DatasetTarget {
    Applied,  ///< u, the executed command (`applied_action`)
    Action,   ///< the action as given (`action`)
    Expert,   ///< the safety expert's command (`expert_action`)
};

/// The vehicle and sensors a dataset file is read with (file comment).
struct DatasetReading {
    std::size_t controlled = 0;               ///< c, the vehicle whose sensors the student has
    double length = 5.0;                      ///< l, m (the IDM vehicle length of the run)
    StudentObservationSettings observation{};  ///< must match the student's
    DatasetTarget target = DatasetTarget::Applied;
    GatingMask mask{false, 0.0};              ///< off by default: the label is <target> as recorded
};

/// Appends the pairs of `data` (file comment) to `out`; returns the number added. Throws
/// InvalidArgument (nothing added) for an input size other than the observation's, a controlled
/// vehicle outside the file's, a non-positive length or a bad mask.
template <class Road>
std::size_t append_dataset(DistillDataset& out, const Dataset& data, const Road& road, const DatasetReading& how) {
    constexpr const char* ctx = "append_dataset";
    how.observation.validate(ctx);
    how.mask.validate(ctx);
    detail::require_positive(ctx, "length", how.length);
    if (out.input_size() != how.observation.size())
        detail::throw_invalid(ctx, "out.input_size()", static_cast<double>(out.input_size()),
                              "the observation's size " + std::to_string(how.observation.size()));
    if (how.controlled >= data.vehicles)
        detail::throw_invalid(ctx, "controlled", static_cast<double>(how.controlled),
                              "a vehicle index below the file's " + std::to_string(data.vehicles));
    const auto target_of = [&](const DatasetRow& r) {
        switch (how.target) {
            case DatasetTarget::Action: return r.action;
            case DatasetTarget::Expert: return r.expert_action;
            case DatasetTarget::Applied: break;
        }
        return r.applied_action;
    };
    DistillDataset added(out.input_size());
    StudentObservation sensor(how.observation);
    Leaders<double> leaders;
    for (std::size_t k = 0; k < data.rows.size(); ++k) {
        const DatasetRow& row = data.rows[k];
        const bool continues = k > 0 && data.rows[k - 1].episode == row.episode && data.rows[k - 1].step + 1 == row.step;
        const VehicleReading reading =
            read_vehicle(road, row.state, row.time, how.controlled, how.length, how.observation.gap_max, leaders);
        if (continues)
            sensor.update(reading);
        else
            sensor.reset(reading);
        if (k + 1 == data.rows.size()) break;
        const DatasetRow& next = data.rows[k + 1];
        if (next.episode != row.episode || next.step != row.step + 1) continue;
        added.add(sensor.values(), how.mask.label(target_of(next), next.expert_action));
    }
    for (std::size_t n = 0; n < added.size(); ++n) {
        const auto col = added.inputs().col(static_cast<Eigen::Index>(n));
        out.add(std::span<const double>(col.data(), static_cast<std::size_t>(col.size())), added.labels()[n]);
    }
    return added.size();
}

}  // namespace traad
