// cluster: a light tree over the VPLs, built top-down, and one lightcut per slice
// (paper sec. 4.3; Walter et al. 2005, adapted to slices).
#pragma once

#include "../../formats/files.h"

namespace amc {

struct ClusterOptions {
    uint32_t clusters = 1000;  // cut size per slice (fewer only when the tree has fewer leaves)
    float error = 0;           // > 0: refine until every bound is below error x the slice's estimated illumination
    float normalScale = 0.1f;  // normals scaled by this x the scene radius for the principal-axis split
    uint64_t seed = 1;         // representatives
};

Json clusterParameters(const ClusterOptions& o);

struct LightTree {
    std::vector<AmcLightNode> nodes;  // root first; depth first, a node's two children side by side
    std::vector<uint32_t> order;      // VPL indices; node ranges index it
    // What a cut reads of each node, the terms of nodeErrorBound that do not depend on the slice,
    // found once per tree (buildLightTree; sliceCut finds them itself for a tree without them).
    struct Bound {
        double intensity;   // the sum of the node's three
        double centre[3];   // of its box
        double diagonal2;   // its box's squared diagonal
        double diagonal;    // and its square root
        float bmin[3], bmax[3], coneAxis[3];
        float coneCos;
        float coneAngle;  // acos of coneCos (as a float, clamped to [-1, 1])
        uint32_t child0, child1;
    };
    std::vector<Bound> bounds;
};
// The bounds of a tree's nodes (LightTree::bounds).
std::vector<LightTree::Bound> lightTreeBounds(const std::vector<AmcLightNode>& nodes);
LightTree buildLightTree(const std::vector<AmcVpl>& vpls, float normalScale, uint64_t seed);

// Cosine of the slice's normal cone: the smallest dot product of a receiver's normal with the
// slice's mean normal.
float sliceNormalCone(const ReceiverShapes& receivers, const Slice& slice);

// The slice's estimated illumination from one node, for --error: its intensity over its squared
// distance to the slice centroid (clamped by d_min).
double nodeIlluminationEstimate(const AmcLightNode& node, const Slice& slice, float dmin);

// Upper bound of a node's contribution over a slice, without the material term (README "cluster").
double nodeErrorBound(const AmcLightNode& node, const Slice& slice, float sliceConeCos, float dmin);

// One cut per slice.
std::vector<uint32_t> sliceCut(const LightTree& tree, const Slice& slice, float sliceConeCos, float dmin, const ClusterOptions& o);

CutFile clusterLights(const VplFile& vpls, const ReceiverShapes& receivers, const SliceFile& slices, const ClusterOptions& o);
// The same, of a receiver file read in full.
CutFile clusterLights(const VplFile& vpls, const ReceiverFile& receivers, const SliceFile& slices, const ClusterOptions& o);

}  // namespace amc
