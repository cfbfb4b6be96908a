// reference: brute-force many-lights rendering, every VPL with a traced shadow ray: the ground truth.
#pragma once

#include "../../formats/files.h"
#include "../lib/scene.h"

namespace amc {

struct ReferenceStats {
    uint64_t pairs = 0, rays = 0;  // rays: pairs whose unshadowed contribution is non-zero
    double seconds = 0;
};

// Radiance leaving each receiver toward its viewer (without the camera path throughput or
// the emission seen, which combine applies). Background receivers get 0.
RadianceFile renderReference(const Scene& scene, const VplFile& vpls, const ReceiverFile& receivers, ReferenceStats* stats = nullptr);

}  // namespace amc
