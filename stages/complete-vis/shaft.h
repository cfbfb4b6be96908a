// Shaft culling (past the paper): proves a whole column of a slice's visibility matrix visible,
// or hidden, with no ray traced. A column's shadow segments run from the slice's receivers
// (offset off their surfaces) to one representative (offset off its own): they all lie in the
// convex hull of the box around the ray origins and the segments' common far end. When no
// triangle of the scene meets that hull, widened by a tolerance far above the rounding of
// Embree's ray tests, no ray of the column can be occluded, and every entry is 1, as tracing
// would have found; when every segment crosses one triangle inside it, every entry is 0.
//
// The test is conservative: a triangle counts as meeting the hull unless a plane separates
// them, found among the hull's bounding box, the planes through the box's silhouette edges and
// the far end (Haines and Wallace's shaft), and the triangle's own plane. A triangle the hull
// only touches (the receivers' or the representative's own surface, an offset away) is
// separated; one the hull passes near may stay unproven, which costs rays, never accuracy.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "../../formats/files.h"
#include "../lib/scene.h"
#include "bamc.h"

namespace amc {

class ShaftCuller {
public:
    explicit ShaftCuller(const Scene& s);

    // What a slice's receivers give every column's test, computed once per slice. The receivers
    // fall in up to kGroups groups of nearly the same normal (a slice across a corner: two), or
    // else one group. Each group's ray origins are bounded by a box in a frame whose first axis
    // is the group's mean normal, so that receivers on a surface at a slant to the world's axes
    // are bounded by a thin box still; a column is proven when every group's is proven the same way.
    static constexpr int kGroups = 4;
    struct Group {
        double axis[3][3];                // the frame: orthonormal axes, axis[k] the k-th
        double frontMin[3], frontMax[3];  // the ray origins when every ray leaves the front side (frame coordinates)
        double backMin[3], backMax[3];    // ... the back side
        double posMin[3], posMax[3];      // the receiver points (world)
        double nMin[3], nMax[3];          // the geometric normals' components (world)
        double cMin, cMax;                // dot(normal, point)
        double corners[2][8][3];          // the front box's corners (world), then the back box's
        // When every normal of the group is the same unit axis, sign * e_k (zeros of either sign):
        // k, else -1. The ray set-up's side test is then exact: the sign of sign * (b_k - a_k).
        int normalAxis = -1;
        double normalSign = 0;
    };
    struct Receivers {
        Group group[kGroups];
        int groups = 0;  // 0: no receivers
        // The leaf that last blocked each group's hull, tested first: the next column's hull is
        // most often blocked by the same triangles. Only the order of the tests, and so the time
        // a hull that is not clear takes, depends on it (and on the columns tested before, in
        // their order: the same on any thread count).
        static_assert(kGroups == 4, "the initializers below hold one entry per group");
        mutable uint32_t lastBlocker[kGroups] = {~0u, ~0u, ~0u, ~0u};
        mutable uint32_t lastOccluder[kGroups] = {~0u, ~0u, ~0u, ~0u};  // the triangle (leaf * kLeaf + lane) that last hid the group
        mutable uint64_t leavesTested = 0;  // the work so far: leaves tested, over every column and group
        mutable bool lastHidden = false;    // the column tested last was proven hidden
        // What the leaves' triangles give against each group's front and back box, the same for
        // every column: filled as the leaves are first tested (BoxSides).
        struct BoxSides {
            std::unique_ptr<double[]> range;  // per leaf, lane: the box's least, then greatest, signed distance to the plane
            std::vector<uint8_t> ready;       // per leaf
            // Per leaf and lane, up to kCachedPlanes planes that separated the box and an earlier
            // column's hull from the lane's triangle (silhouette planes: through a box edge and
            // that column's apex), each as n and theta: the box lies where n.x < theta and the
            // triangle beyond theta by the tolerance, so that a hull whose apex also has
            // n.apex < theta is separated from it too, with no plane of its own computed.
            std::unique_ptr<double[]> planes;  // [leaf][lane][slot][4]: n, theta
            std::vector<uint8_t> planeSlots;   // per leaf and lane: planes held (low 4 bits), next slot to fill (high 4)
        };
        static constexpr int kCachedPlanes = 2;
        mutable BoxSides sides[kGroups][2];  // [group][0: front, 1: back]
    };
    Receivers receivers(const ReceiverPoint* rows, size_t n) const;

    // What the shadow rays from the receivers to the light at b (offset along nb when hasNb; the
    // offset eps, Scene::rayEpsilon) are proven to be: kVisible, every one unoccluded; kHidden,
    // every one occluded (for each group, one triangle that every segment from the group's box
    // to the far end crosses inside, by more than the tolerance and before the ray's end: tried
    // on the triangles that blocked the hull, and the one that hid the group last); kUnknown.
    using Proof = ColumnProof;  // what completeBamc takes
    static constexpr Proof kUnknown = kNotProven, kVisible = kProvenVisible, kHidden = kProvenHidden;
    Proof classify(const Receivers& r, const float b[3], const float nb[3], bool hasNb) const;
    bool clear(const Receivers& r, const float b[3], const float nb[3], bool hasNb) const { return classify(r, b, nb, hasNb) == kVisible; }

    // The test itself, for the hull of a box (given in the frame `axis`, as in Receivers) and a
    // point (world), no offsets applied: what the tests check against brute-force segments.
    // blocker: the leaf to test first (~0u: none), set to the leaf that blocks the hull.
    // A hull that needs more than kMaxLeaves leaves tested stays unproven (bounded work per
    // column in large scenes).
    // leaves: adds the leaves tested.
    // lanes: set, when the hull is blocked, to the blocking leaf's lanes whose triangles no plane
    // separates from it (only those can hide the hull).
    // sides: the box's terms cached for its leaves (Receivers::BoxSides; null: none).
    bool hullClear(const double axis[3][3], const double boxMin[3], const double boxMax[3], const double apex[3],
                   uint32_t* blocker = nullptr, uint64_t* leaves = nullptr, unsigned* lanes = nullptr,
                   Receivers::BoxSides* sides = nullptr) const;
    static constexpr int kMaxLeaves = 64;

    // Proves a slice's columns (proven[j] = kVisible or kHidden for those proven), in column order, while it pays:
    // once kTrial columns are tested, testing stops for the rest of the slice when more than
    // kLeavesPerProof leaves have been tested for each column proven (a proof saves bamc about
    // three Embree calls, which cost about as much as that many leaves). The work is counted in
    // leaves, not time, so the proofs are the same on every run. lights[j]: column j's light
    // (its b, nb and hasNb, as SliceRays::Light).
    //
    // A small scene (kSmallScene leaves at most) is tested another way, every column of the
    // slice at once (clearHulls): the same kind of proofs, with planes found once per box.
    static constexpr int kTrial = 64, kLeavesPerProof = 24;
    template <typename Light>
    void prove(const ReceiverPoint* rows, size_t n, const Light* lights, uint32_t cols, std::vector<uint8_t>& proven) const {
        prove(receivers(rows, n), lights, cols, proven);
    }
    template <typename Light>
    void prove(const Receivers& r, const Light* lights, uint32_t cols, std::vector<uint8_t>& proven) const {
        if (smallScene()) {
            std::vector<FarEnd> ends(cols);
            for (uint32_t j = 0; j < cols; ++j) {
                for (int c = 0; c < 3; ++c) ends[j].b[c] = lights[j].b[c], ends[j].nb[c] = lights[j].nb[c];
                ends[j].hasNb = lights[j].hasNb;
            }
            proveAll(r, ends.data(), cols, proven);
            return;
        }
        proven.assign(cols, 0);
        uint64_t tested = 0, count = 0;
        for (uint32_t j = 0; j < cols; ++j) {
            if (tested >= uint64_t(kTrial) && r.leavesTested > uint64_t(kLeavesPerProof) * count) break;
            proven[j] = classify(r, lights[j].b, lights[j].nb, lights[j].hasNb);
            ++tested, count += proven[j] != kUnknown;
        }
    }

    double tolerance() const { return tol_; }

    // complete-vis --shaft auto (the default) tests scenes of at most this many triangles. In
    // larger ones the tests cost about what they save (320 x 240 x 4, 100k VPLs, bench-vis and
    // runs side by side: the modern hall, 31 247 triangles, ran 5-12 % slower with them in each of
    // twelve runs, the classroom, 103 848, 1 % faster to 11 % slower, with 50 MiB more memory),
    // while the Cornell box with each triangle split into 16 and 64 (608 and 2432 triangles, 400 x
    // 300 x 4) still ran 8 % and 3 % faster with them, and split into 256 and 1024 (9728 and
    // 38 912) 2-5 % and 5-6 % slower: the crossover lies between 2432 and 9728
    // (stages/complete-vis/README.md).
    static constexpr size_t kAutoTriangles = 8192;

    // The small-scene test. A scene of at most kSmallScene leaves (kLeaf triangles each) gets,
    // for each box, the planes that separate it from each triangle whatever the apex (a plane
    // with the box on one side and the triangle beyond it by the tolerance: the triangle's own,
    // the world's and the box frame's axes, those through a triangle corner and an edge of the
    // box, and those through a triangle edge and a corner of the box; the hull of the box and an
    // apex on the box's side of one of them is separated from the triangle). Then each apex is
    // tested against them, 16 apexes side by side, in floats whose rounding the planes' offsets
    // allow for.
    static constexpr size_t kSmallScene = 16;
    bool smallScene() const { return !leaves_.empty() && leaves_.size() <= kSmallScene; }
    // A light of prove's: its representative b, offset along nb when hasNb (SliceRays::Light).
    struct FarEnd {
        float b[3], nb[3];
        bool hasNb;
    };
    // Every column of a slice, in a small scene: proven[j] as classify would prove it, from the
    // same hull and hidden tests.
    void proveAll(const Receivers& r, const FarEnd* ends, uint32_t cols, std::vector<uint8_t>& proven) const;
    // The box (frame axis, boxMin..boxMax) and n apexes (floats, x[k], y[k], z[k]; n rounded up to
    // 16 apexes readable): meets[2 k], meets[2 k + 1] set to the triangles (bit t % 64 of word t / 64
    // for triangle leaf * kLeaf + lane) that may meet the hull of the box and apex k (none: the hull
    // is clear). A small scene only. vector false: the apexes tested with scalar code (the same
    // floats as the vector path, which is taken where the CPU has AVX-512).
    void clearHulls(const double axis[3][3], const double boxMin[3], const double boxMax[3], const float* x, const float* y,
                    const float* z, size_t n, uint64_t* meets, bool vector = true) const;

    // The tree, public for the traversal's vectorized clones (shaft.cpp): nodes depth first.
    static constexpr int kLeaf = 8;  // triangles per leaf, tested side by side
    struct Node {
        double c[3], h[3];    // the box: center, half widths
        double lo[3], hi[3];  // c - h and c + h, as the traversal's box test rounds them
        uint32_t index;     // inner: the right child (the left one is the next node); leaf: its Leaf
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

    // The hidden test tests a triangle (leaf * kLeaf + lane) alone, or with a partner: a
    // neighbour in nearly its plane sharing one of its edges exactly (the two halves of a split
    // rectangle, where a shadow across the diagonal is hidden by neither alone). ~0u: none.
    struct Partner {
        uint32_t tri = ~0u;
        uint8_t edge = 0, partnerEdge = 0;  // the shared edge: corners edge, edge + 1 of each (mod 3)
    };
    Partner partner(uint32_t tri) const { return tri < partners_.size() ? partners_[tri] : Partner{}; }
    // The scene's triangle at tri (leaf * kLeaf + lane); ~0u for an empty lane.
    uint32_t sceneTriangle(uint32_t tri) const { return tri < sceneTriangle_.size() ? sceneTriangle_[tri] : ~0u; }
    // Whether triangle tri (leaf * kLeaf + lane) hides every segment from the box of the 8
    // corners (world) to the apex, by the hidden test proveAll runs (the box's terms found first,
    // as proveAll finds them once per box). vector false: the scalar path, which the vector path
    // (taken where the CPU has AVX-512) answers the same as, bit for bit.
    bool hiddenBy(uint32_t tri, const double (*corners)[3], const double apex[3], bool vector = true) const;
    // The outline the hidden test checks the hull's cross-section against (tri alone: its three
    // edges; with its partner: the quad's four outer ones), each edge in the plane of its own
    // triangle: inward unit normal there, offset, and which plane (0: tri's, 1: the partner's).
    // edges 0: degenerate, never hides.
    struct Outline {
        double in[4][3], off[4];
        uint8_t plane[4];
        uint8_t edges = 0;
    };

private:
    // box[t]: triangle t's bounds, lo then hi
    void findPartners(const Scene& s);
    bool hides(uint32_t tri, const double (*corners)[3], const double apex[3]) const;
    // hides in two parts: what it reads of the box (the same for every apex), then the apex.
    struct HideTerms {
        double sp[2][8];  // each corner's signed distance to the triangle's plane, and its partner's
        double ic[4][8];  // each corner's dot product with each outline edge's inward normal
    };
    template <typename CornerTerms>
    bool hidesWith(uint32_t tri, const double apex[3], CornerTerms terms) const;
    void cornerTerms(uint32_t tri, int planes, const double* corner, double* sp, double* ic) const;
    void hideTerms(uint32_t tri, const double (*corners)[3], HideTerms& h) const;
    bool hides(uint32_t tri, const HideTerms& h, const double apex[3]) const;
    bool hidesAvx512(uint32_t tri, const HideTerms& h, const double apex[3]) const;
    // hides with the box's terms: the vector path (hidesAvx512) where the CPU has it and vector is set.
    bool hidesCached(uint32_t tri, const HideTerms& h, const double apex[3], bool vector) const;
    bool folds(uint32_t tri, const double apex[3]) const;  // hidesWith's fold test (a triangle with a partner)
    int apexSides(uint32_t tri, const double apex[3], double sa[2]) const;  // hidesWith's first step
    // classify's first part: each group's box (0 front, 1 back) and far end; false when a
    // group's side is not certain (the column stays unproven).
    bool farEnds(const Receivers& r, const float b[3], const float nb[3], bool hasNb, int box[kGroups], double apex[kGroups][3]) const;

    uint32_t build(std::vector<uint32_t>& idx, uint32_t first, uint32_t count, const Scene& s, const std::vector<std::array<double, 6>>& box);
    std::vector<Node> nodes_;
    std::vector<Leaf> leaves_;
    std::vector<uint32_t> sceneTriangle_;  // by leaf * kLeaf + lane: the scene's triangle (~0u: an empty lane)
    std::vector<Partner> partners_;        // by leaf * kLeaf + lane
    std::vector<Outline> outlines_;        // by leaf * kLeaf + lane
    double tol_ = 0, eps_ = 0;
};

}  // namespace amc
