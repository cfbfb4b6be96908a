// slice: receivers split into slices by a kd-tree over (position, normal x w) (paper sec. 4.2).
#pragma once

#include "../../formats/files.h"

namespace amc {

struct SliceOptions {
    uint32_t size = 1000;       // a slice holds at most this many receivers
    float normalWeight = 0.05f; // w = normalWeight x the scene's bounding-sphere radius
};

Json sliceParameters(const SliceOptions& o);
SliceFile sliceReceivers(const ReceiverShapes& receivers, const SliceOptions& o);
SliceFile sliceReceivers(const ReceiverFile& receivers, const SliceOptions& o);  // the same, of a file read in full

}  // namespace amc
