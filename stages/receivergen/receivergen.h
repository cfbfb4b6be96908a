// receivergen: camera rays to the first non-specular hit of each pixel sample.
#pragma once

#include <functional>

#include "../../formats/files.h"
#include "../lib/scene.h"

namespace amc {

struct ReceivergenOptions {
    uint32_t width = 0, height = 0;  // 0: the scene's extras.film, else 640 wide and the camera's aspect
    uint32_t spp = 4;                // a perfect square: sqrt(spp) x sqrt(spp) cell centres
    int maxSpecular = 10;            // mirror and glass bounces followed
    uint64_t seed = 1;               // glass: reflection or refraction is a random choice
    // --crop X Y W H: only the W x H pixels from (X, Y) of the width x height image (W 0: all of
    // it), each receiver the one the whole image has there, its pixel counted inside the crop.
    uint32_t cropX = 0, cropY = 0, cropWidth = 0, cropHeight = 0;
};

Json receivergenParameters(const ReceivergenOptions& o);
// Fills in width and height from the scene when they are 0.
void resolveImageSize(const Scene& scene, ReceivergenOptions& o);
// The header of the receivers below (o's image size resolved, and checked: spp a perfect square,
// a camera, the crop inside the image, at most 2^31 receivers).
ReceiverHeader receiverHeader(const Scene& scene, ReceivergenOptions& o);
// Traces h's receivers (from receiverHeader(scene, o)) and hands them to sink in file order
// (pixel-major, then sample), kReceiverBlock at a time (the last block shorter), the next blocks
// traced while sink takes one. The same receivers on any thread count.
constexpr size_t kReceiverBlock = 65536;
void traceReceivers(const Scene& scene, const ReceiverHeader& h, const ReceivergenOptions& o,
                    const std::function<void(const AmcReceiver*, size_t)>& sink);
// Every receiver, in memory.
ReceiverFile generateReceivers(const Scene& scene, const ReceivergenOptions& o);
// The same receivers written to path ("-": stdout) as they are traced, with a few blocks in
// memory: the file writeReceivers(path, generateReceivers(scene, o)) writes, byte for byte.
// Returns its header.
ReceiverHeader writeGeneratedReceivers(const Scene& scene, const ReceivergenOptions& o, const std::string& path);

}  // namespace amc
