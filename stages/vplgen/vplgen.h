// vplgen: light random walks that leave virtual point lights (paper sec. 4.3).
#pragma once

#include <cstdint>

#include "../../formats/files.h"
#include "../lib/scene.h"

namespace amc {

struct VplgenOptions {
    uint64_t count = 100000;  // VPLs wanted; the number of paths adapts to reach it
    int maxDepth = 10;        // VPLs are stored at depths 0 .. maxDepth - 1 (bounces after the emitter)
    int minDepth = 0;         // and only those at minDepth or deeper (1: indirect light alone)
    float clamping = 0.1f;    // d_min = mean_near + clamping (mean_far - mean_near); 0: off
    uint64_t seed = 1;
    int probeRays = 128;      // clamping probes per VPL
    uint32_t probeVpls = 2048;  // VPLs probed (evenly spaced); all when fewer
};

Json vplgenParameters(const VplgenOptions& o);
// The scene's emitted power (RGB flux) summed over its emitters, as the paths sample it.
glm::dvec3 emittedPower(const Scene& scene);
VplFile generateVpls(const Scene& scene, const VplgenOptions& o);

}  // namespace amc
