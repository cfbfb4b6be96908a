// Virtual spherical lights (shade --vsl): each VPL's sphere radius.
#pragma once

#include <vector>

#include "../../formats/files.h"

namespace amc {

// Per VPL: scale x the distance to its k-th nearest other VPL (the paper's code: k = 10,
// scale = 2); 0 for point and spot lights, which stay points. With fewer than k + 1 VPLs, the
// farthest one is used. Deterministic and independent of the thread count.
std::vector<float> vslRadii(const VplFile& vpls, int k = 10, float scale = 2.0f);

}  // namespace amc
