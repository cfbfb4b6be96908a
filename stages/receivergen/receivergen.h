// receivergen: camera rays to the first non-specular hit of each pixel sample.
#pragma once

#include "../../formats/files.h"
#include "../lib/scene.h"

namespace amc {

struct ReceivergenOptions {
    uint32_t width = 0, height = 0;  // 0: the scene's extras.film, else 640 wide and the camera's aspect
    uint32_t spp = 4;                // a perfect square: sqrt(spp) x sqrt(spp) cell centres
    int maxSpecular = 10;            // mirror and glass bounces followed
    uint64_t seed = 1;               // glass: reflection or refraction is a random choice
};

Json receivergenParameters(const ReceivergenOptions& o);
// Fills in width and height from the scene when they are 0.
void resolveImageSize(const Scene& scene, ReceivergenOptions& o);
ReceiverFile generateReceivers(const Scene& scene, const ReceivergenOptions& o);

}  // namespace amc
