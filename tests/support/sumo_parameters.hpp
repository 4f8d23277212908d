#pragma once
// SUMO's IDM with FLOW's parameters and a given sub-step length (SumoIdmParameters::stepping, s).

#include <traad/models/sumo_idm.hpp>

namespace traad::test {

inline SumoIdmParameters<> flow_with(double stepping) {
    auto p = SumoIdmParameters<>::flow();
    p.stepping = stepping;
    return p;
}

}  // namespace traad::test
