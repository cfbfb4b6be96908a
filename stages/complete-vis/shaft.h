// Shaft culling (past the paper): proves a whole column of a slice's visibility matrix visible
// with no ray traced. A column's shadow segments run from the slice's receivers (offset off their
// surfaces) to one representative (offset off its own): they all lie in the convex hull of the
// box around the ray origins and the segments' common far end. When no triangle of the scene
// meets that hull, widened by a tolerance far above the rounding of Embree's ray tests, no ray of
// the column can be occluded, and every entry is 1, as tracing would have found.
//
// The test is conservative: a triangle counts as meeting the hull unless a plane separates
// them, found among the hull's bounding box, the planes through the box's silhouette edges and
// the far end (Haines and Wallace's shaft), and the triangle's own plane. A triangle the hull
// only touches (the receivers' or the representative's own surface, an offset away) is
// separated; one the hull passes near may stay unproven, which costs rays, never accuracy.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "../../formats/files.h"
#include "../lib/scene.h"

namespace amc {

class ShaftCuller {
public:
    explicit ShaftCuller(const Scene& s);

    // What a slice's receivers give every column's test, computed once per slice. The receivers
    // fall in up to kGroups groups of nearly the same normal (a slice across a corner: two), or
    // else one group. Each group's ray origins are bounded by a box in a frame whose first axis
    // is the group's mean normal, so that receivers on a surface at a slant to the world's axes
    // are bounded by a thin box still; a column is proven when every group's hull is clear.
    static constexpr int kGroups = 4;
    struct Group {
        double axis[3][3];                // the frame: orthonormal axes, axis[k] the k-th
        double frontMin[3], frontMax[3];  // the ray origins when every ray leaves the front side (frame coordinates)
        double backMin[3], backMax[3];    // ... the back side
        double posMin[3], posMax[3];      // the receiver points (world)
        double nMin[3], nMax[3];          // the geometric normals' components (world)
        double cMin, cMax;                // dot(normal, point)
    };
    struct Receivers {
        Group group[kGroups];
        int groups = 0;  // 0: no receivers
    };
    Receivers receivers(const ReceiverPoint* rows, size_t n) const;

    // True when every shadow ray from the receivers to the light at b (offset along nb when
    // hasNb; the offset eps, Scene::rayEpsilon) is proven unoccluded.
    bool clear(const Receivers& r, const float b[3], const float nb[3], bool hasNb) const;

    // The test itself, for the hull of a box (given in the frame `axis`, as in Receivers) and a
    // point (world), no offsets applied: what the tests check against brute-force segments.
    bool hullClear(const double axis[3][3], const double boxMin[3], const double boxMax[3], const double apex[3]) const;

    double tolerance() const { return tol_; }

private:
    static constexpr int kLeaf = 8;  // triangles per leaf, tested side by side
    struct Node {
        double lo[3], hi[3];
        uint32_t index;  // inner: the right child (the left one is the next node); leaf: its Leaf
        bool leaf;
    };
    // A leaf's triangles as arrays, for a test the compiler vectorizes; lanes past `count` are
    // empty boxes, which every test separates.
    struct Leaf {
        double lo[3][kLeaf], hi[3][kLeaf];
        double n[3][kLeaf], d[kLeaf];  // the plane n.x = d, n of unit length (0 when degenerate)
        double v[3][3][kLeaf];         // vertex, coordinate, lane
        uint32_t count;
    };
    uint32_t build(std::vector<uint32_t>& idx, uint32_t first, uint32_t count, const Scene& s);
    std::vector<Node> nodes_;
    std::vector<Leaf> leaves_;
    double tol_ = 0, eps_ = 0;
};

}  // namespace amc
