#pragma once
/// \file
/// Distillation from a teacher policy to a student (behaviour cloning, DAgger, the student's
/// observation and file format, gating masks; docs/distillation.md). With `traad/rl.hpp`.

#include "traad/rl.hpp"

#include "traad/distill/behaviour_cloning.hpp"
#include "traad/distill/dagger.hpp"
#include "traad/distill/distill_dataset.hpp"
#include "traad/distill/gating_mask.hpp"
#include "traad/distill/imitation_loss.hpp"
#include "traad/distill/student.hpp"
#include "traad/distill/student_file.hpp"
#include "traad/distill/student_observation.hpp"
