#include "shaft.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#endif

#include "../lib/cpu.h"

// The traversal's helpers are inlined into each of its clones (else they would run the default
// target's code).
#if defined(__GNUC__)
#define AMC_INLINE inline __attribute__((always_inline))
#else
#define AMC_INLINE inline
#endif

namespace amc {

namespace {

// Whether the CPU has AVX-512F: the far ends' plane tests and the hidden test take their vector
// paths then.
const bool kAvx512f = cpuFeatures().avx512f;

inline double dot3(const double* a, const double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline void cross3(const double* a, const double* b, double* out) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

// The hull's silhouette planes n.x = d, as arrays of 8 (the most a box has is 6; the rest never
// separate anything: n = 0, tol infinite). The hull lies where n.x - d <= 0; tol: the tolerance
// times |n|.
struct HullPlanes {
    double n[3][8], d[8], tol[8];
};

// What the traversal tests against: the hull's bounding box widened by the tolerance, the box
// (world center c, frame axes, half widths h), the apex, the tolerance, and the planes.
struct Hull {
    double lo[3], hi[3], c[3], axis[3][3], h[3], apex[3], tol;
    double boxMin[3], boxMax[3], al[3], cl[3];  // the box's corners, the apex and the center in the frame
    bool planesReady;  // the planes are found when first needed (silhouettePlanes)
    HullPlanes planes;
    // The box's least and greatest signed distance to each leaf's lanes' planes (per leaf, 16
    // doubles), cached across the columns of a slice; null: computed each time.
    double* boxRange;
    uint8_t* boxReady;
    // Separating planes found for earlier columns of the same box (Receivers::BoxSides::planes);
    // null: none kept.
    double* cachedPlanes;
    uint8_t* planeSlots;
};

// The box edges a point's silhouette runs along, by the point's region: for each axis q, 0 below
// the box, 1 within its extent, 2 above (region = r0 + 3 r1 + 9 r2). An edge parallel to axis a3
// lies where the faces (a1, s1) and (a2, s2) meet (s: 0 the low face, 1 the high one); it is on
// the silhouette when the point lies outside exactly one of the two faces.
struct Edge {
    uint8_t a1, s1, a2, s2, a3;
};
struct EdgeList {
    Edge edge[12];
    int count = 0;
};
struct SilhouetteEdges {
    EdgeList byRegion[27];
    SilhouetteEdges() {
        for (int region = 0; region < 27; ++region) {
            const int r[3] = {region % 3, region / 3 % 3, region / 9};
            auto outside = [&](int axis, int side) { return side ? r[axis] == 2 : r[axis] == 0; };
            EdgeList& l = byRegion[region];
            for (int a1 = 0; a1 < 3; ++a1)
                for (int a2 = a1 + 1; a2 < 3; ++a2)
                    for (int s1 = 0; s1 < 2; ++s1)
                        for (int s2 = 0; s2 < 2; ++s2)
                            if (outside(a1, s1) != outside(a2, s2))
                                l.edge[l.count++] = Edge{uint8_t(a1), uint8_t(s1), uint8_t(a2), uint8_t(s2), uint8_t(3 - a1 - a2)};
        }
    }
};
const SilhouetteEdges& silhouetteEdges() {
    static const SilhouetteEdges e;
    return e;
}

// k when v is the unit axis +-e_k (its other components zeros of either sign), else -1.
template <typename T>
int unitAxis(const T* v) {
    int axis = -1, units = 0, zeros = 0;
    for (int c = 0; c < 3; ++c) {
        if (std::fabs(v[c]) == 1) axis = c, ++units;
        else zeros += v[c] == 0;
    }
    return units == 1 && zeros == 2 ? axis : -1;
}

// The range of dot(v, x) over the box lo <= v <= hi, added to [*min, *max]: its least and greatest
// value are at corners, one coordinate at a time.
inline void addDotRange(const double* lo, const double* hi, const float* x, double* min, double* max) {
    for (int c = 0; c < 3; ++c) {
        const double p = lo[c] * x[c], q = hi[c] * x[c];
        *min += std::min(p, q), *max += std::max(p, q);
    }
}

// A triangle's corners in double (exact copies of the scene's floats).
void corners(const Scene& s, uint32_t t, double v[3][3]) {
    for (int k = 0; k < 3; ++k)
        for (int c = 0; c < 3; ++c) v[k][c] = double(s.positions[3 * size_t(t) + size_t(k)][c]);
}

}  // namespace

ShaftCuller::ShaftCuller(const Scene& s) {
    eps_ = s.rayEpsilon;
    // Coordinates reach about |center| + radius: the ray set-up's and Embree's float rounding
    // stays near 1e-6 of that (a few ulps of each operand). The tolerance is ten times more, and
    // at most a tenth of the ray offset, so that the surfaces rays leave and reach stay apart.
    const double scale = std::max<double>(1e-30, double(glm::length(s.sphereCenter)) + double(s.sphereRadius));
    tol_ = std::min(1e-5 * scale, 0.1 * double(s.rayEpsilon));
    const size_t n = s.triangleCount();
    std::vector<uint32_t> idx(n);
    for (size_t t = 0; t < n; ++t) idx[t] = uint32_t(t);
    std::vector<std::array<double, 6>> box(n);
    for (size_t t = 0; t < n; ++t) {
        double v[3][3];
        corners(s, uint32_t(t), v);
        for (int c = 0; c < 3; ++c) box[t][c] = std::min({v[0][c], v[1][c], v[2][c]}), box[t][3 + c] = std::max({v[0][c], v[1][c], v[2][c]});
    }
    // Every leaf but the last is full (build splits off whole leaves): ceil(n / kLeaf) leaves.
    const size_t leaves = (n + kLeaf - 1) / kLeaf;
    leaves_.reserve(leaves), nodes_.reserve(2 * leaves), sceneTriangle_.reserve(leaves * kLeaf);
    if (n) build(idx, 0, uint32_t(n), s, box);  // else no node: every hull is clear (hullClear)
    findPartners(s);
}

// Each triangle's partner for the hidden test: the first triangle, in tree order, that shares one
// of its edges exactly (the same two corners, as floats) and lies in nearly its plane (normals
// within about 0.1 degree, either winding). Edges are matched by sorting them.
void ShaftCuller::findPartners(const Scene& s) {
    const size_t T = sceneTriangle_.size();
    partners_.assign(T, Partner{});
    struct EdgeKey {
        uint32_t bits[6];  // the two corners' coordinates as float bits, the lesser corner first
        uint32_t tri;
        uint8_t edge;
        bool operator<(const EdgeKey& o) const {
            for (int k = 0; k < 6; ++k)
                if (bits[k] != o.bits[k]) return bits[k] < o.bits[k];
            return tri < o.tri;
        }
        bool sameEdge(const EdgeKey& o) const { return std::equal(bits, bits + 6, o.bits); }
    };
    std::vector<EdgeKey> edges;
    edges.reserve(3 * T);
    // An alpha-masked triangle hides nothing (rays pass through its holes): it gets no outline,
    // and is no triangle's partner. It still counts against a hull being clear.
    auto masked = [&](size_t t) { return sceneTriangle_[t] != ~0u && s.masked(sceneTriangle_[t]); };
    for (size_t t = 0; t < T; ++t) {
        if (sceneTriangle_[t] == ~0u || masked(t)) continue;
        for (int e = 0; e < 3; ++e) {
            uint32_t a[3], b[3];
            memcpy(a, &s.positions[3 * size_t(sceneTriangle_[t]) + size_t(e)], sizeof a);
            memcpy(b, &s.positions[3 * size_t(sceneTriangle_[t]) + size_t((e + 1) % 3)], sizeof b);
            EdgeKey k{};
            const bool swap = std::lexicographical_compare(b, b + 3, a, a + 3);
            memcpy(k.bits, swap ? b : a, sizeof a);
            memcpy(k.bits + 3, swap ? a : b, sizeof b);
            k.tri = uint32_t(t), k.edge = uint8_t(e);
            edges.push_back(k);
        }
    }
    std::sort(edges.begin(), edges.end());
    auto normal = [&](uint32_t t, int c) { return leaves_[t / kLeaf].n[c][t % kLeaf]; };
    for (size_t first = 0, last; first < edges.size(); first = last) {
        for (last = first + 1; last < edges.size() && edges[last].sameEdge(edges[first]); ++last) {}
        for (size_t x = first; x < last; ++x)
            for (size_t y = first; y < last && partners_[edges[x].tri].tri == ~0u; ++y) {
                const uint32_t tx = edges[x].tri, ty = edges[y].tri;
                if (tx == ty) continue;
                const double c = normal(tx, 0) * normal(ty, 0) + normal(tx, 1) * normal(ty, 1) + normal(tx, 2) * normal(ty, 2);
                if (!(std::fabs(c) > 1 - 1e-6)) continue;
                partners_[tx] = Partner{ty, edges[x].edge, edges[y].edge};
            }
    }
    // The outlines: each edge from, to, the corner on its inner side, and its plane.
    outlines_.assign(T, Outline{});
    auto corner = [&](uint32_t t, int k, double* out) {
        for (int c = 0; c < 3; ++c) out[c] = leaves_[t / kLeaf].v[k % 3][c][t % kLeaf];
    };
    for (size_t t = 0; t < T; ++t) {
        if (sceneTriangle_[t] == ~0u || masked(t)) continue;  // edges 0: hidesWith proves nothing with it
        const Partner& pa = partners_[t];
        double v[2][3][3];
        for (int k = 0; k < 3; ++k) corner(uint32_t(t), k, v[0][k]);
        struct Edge {
            const double *from, *to, *inner;
            int plane;
        } outline[4];
        int edges = 0;
        if (pa.tri == ~0u) {
            for (int e = 0; e < 3; ++e) outline[edges++] = Edge{v[0][e], v[0][(e + 1) % 3], v[0][(e + 2) % 3], 0};
        } else {
            for (int k = 0; k < 3; ++k) corner(pa.tri, k, v[1][k]);
            const double* a = v[0][pa.edge];
            const double* b = v[0][(pa.edge + 1) % 3];
            const double* c = v[0][(pa.edge + 2) % 3];
            const double* f = v[1][(pa.partnerEdge + 2) % 3];
            outline[edges++] = Edge{c, a, b, 0};
            outline[edges++] = Edge{b, c, a, 0};
            outline[edges++] = Edge{a, f, b, 1};
            outline[edges++] = Edge{f, b, a, 1};
        }
        Outline& o = outlines_[t];
        const uint32_t tris[2] = {uint32_t(t), pa.tri};
        bool ok = true;
        for (int e = 0; e < edges && ok; ++e) {
            const Edge& oe = outline[e];
            const uint32_t pt = tris[oe.plane];
            const double n[3] = {leaves_[pt / kLeaf].n[0][pt % kLeaf], leaves_[pt / kLeaf].n[1][pt % kLeaf], leaves_[pt / kLeaf].n[2][pt % kLeaf]};
            double ed[3], toInner[3];
            for (int c = 0; c < 3; ++c) ed[c] = oe.to[c] - oe.from[c], toInner[c] = oe.inner[c] - oe.from[c];
            cross3(n, ed, o.in[e]);
            const double l = std::sqrt(dot3(o.in[e], o.in[e]));
            ok = l > 0;
            const double sign = dot3(o.in[e], toInner) < 0 ? -1.0 : 1.0;
            for (int c = 0; c < 3; ++c) o.in[e][c] *= sign / l;
            o.off[e] = dot3(o.in[e], oe.from);
            o.plane[e] = uint8_t(oe.plane);
        }
        o.edges = ok ? uint8_t(edges) : 0;
    }
}

// Appends the node of triangles idx[first, first + count) and its subtree (the left child right
// after it): a split of the centroids along their longest axis near the median, into whole
// leaves of kLeaf triangles on the left.
uint32_t ShaftCuller::build(std::vector<uint32_t>& idx, uint32_t first, uint32_t count, const Scene& s,
                            const std::vector<std::array<double, 6>>& box) {
    const uint32_t at = uint32_t(nodes_.size());
    nodes_.push_back(Node{});
    Node node{};
    double blo[3], bhi[3], clo[3], chi[3];
    for (int c = 0; c < 3; ++c) blo[c] = clo[c] = HUGE_VAL, bhi[c] = chi[c] = -HUGE_VAL;
    for (uint32_t k = first; k < first + count; ++k) {
        for (int c = 0; c < 3; ++c) {
            const double lo = box[idx[k]][c], hi = box[idx[k]][3 + c];
            blo[c] = std::min(blo[c], lo), bhi[c] = std::max(bhi[c], hi);
            clo[c] = std::min(clo[c], lo + hi), chi[c] = std::max(chi[c], lo + hi);
        }
    }
    // Center and half widths, rounded outward: the box in doubles holds the triangles' corners.
    for (int c = 0; c < 3; ++c) {
        node.c[c] = 0.5 * (blo[c] + bhi[c]);
        node.h[c] = std::nextafter(std::max(node.c[c] - blo[c], bhi[c] - node.c[c]), HUGE_VAL);
        node.lo[c] = node.c[c] - node.h[c], node.hi[c] = node.c[c] + node.h[c];
    }
    if (count <= uint32_t(kLeaf)) {
        Leaf leaf{};
        leaf.count = count;
        for (int k = 0; k < kLeaf; ++k) {
            if (k >= int(count)) {
                for (int c = 0; c < 3; ++c) leaf.lo[c][k] = HUGE_VAL, leaf.hi[c][k] = -HUGE_VAL;
                continue;
            }
            double v[3][3];
            corners(s, idx[first + uint32_t(k)], v);
            double e1[3], e2[3], nrm[3];
            for (int c = 0; c < 3; ++c) {
                leaf.lo[c][k] = std::min({v[0][c], v[1][c], v[2][c]});
                leaf.hi[c][k] = std::max({v[0][c], v[1][c], v[2][c]});
                e1[c] = v[1][c] - v[0][c], e2[c] = v[2][c] - v[0][c];
                for (int q = 0; q < 3; ++q) leaf.v[q][c][k] = v[q][c];
            }
            cross3(e1, e2, nrm);
            const double len = std::sqrt(dot3(nrm, nrm));
            for (int c = 0; c < 3; ++c) leaf.n[c][k] = len > 0 ? nrm[c] / len : 0.0;
            double nk[3] = {leaf.n[0][k], leaf.n[1][k], leaf.n[2][k]};
            leaf.d[k] = dot3(nk, v[0]);
        }
        node.leaf = true;
        node.index = uint32_t(leaves_.size());
        leaves_.push_back(leaf);
        sceneTriangle_.resize(leaves_.size() * kLeaf, ~0u);
        for (uint32_t k = 0; k < count; ++k) sceneTriangle_[size_t(node.index) * kLeaf + k] = idx[first + k];
        nodes_[at] = node;
        return at;
    }
    int axis = 0;
    for (int c = 1; c < 3; ++c)
        if (chi[c] - clo[c] > chi[axis] - clo[axis]) axis = c;
    auto key = [&](uint32_t t) { return box[t][axis] + box[t][3 + axis]; };
    // The left part a whole number of leaves: leaves come out full.
    const uint32_t half = (count / 2 + kLeaf - 1) / kLeaf * kLeaf;
    std::nth_element(idx.begin() + first, idx.begin() + first + half, idx.begin() + first + count, [&](uint32_t a, uint32_t b) {
        const double ka = key(a), kb = key(b);
        return ka < kb || (ka == kb && a < b);
    });
    build(idx, first, half, s, box);
    node.index = build(idx, first + half, count - half, s, box);
    node.leaf = false;
    nodes_[at] = node;
    return at;
}

ShaftCuller::Receivers ShaftCuller::receivers(const ReceiverPoint* rows, size_t n) const {
    Receivers r;
    if (n == 0) return r;
    // Groups of nearly the same normal (within about 2.5 degrees of the group's first), up to
    // kGroups; more, and every row is in one group.
    std::vector<uint8_t> of(n, 0);
    float rep[kGroups][3];
    int groups = 0;
    for (size_t i = 0; i < n && groups <= kGroups; ++i) {
        const float* na = rows[i].geomNormal;
        int g = 0;
        while (g < groups && !(rep[g][0] * na[0] + rep[g][1] * na[1] + rep[g][2] * na[2] > 0.999f)) ++g;
        if (g == groups) {
            if (groups == kGroups) {
                groups = kGroups + 1;
                break;
            }
            for (int c = 0; c < 3; ++c) rep[g][c] = na[c];
            ++groups;
        }
        of[i] = uint8_t(g);
    }
    if (groups > kGroups) {
        groups = 1;
        std::fill(of.begin(), of.end(), 0);
    }
    r.groups = groups;
    for (int g = 0; g < groups; ++g) {
        Group& gr = r.group[g];
        for (int c = 0; c < 3; ++c) {
            gr.frontMin[c] = gr.backMin[c] = gr.posMin[c] = gr.nMin[c] = HUGE_VAL;
            gr.frontMax[c] = gr.backMax[c] = gr.posMax[c] = gr.nMax[c] = -HUGE_VAL;
            for (int k = 0; k < 3; ++k) gr.axis[k][c] = k == c;
        }
        gr.cMin = HUGE_VAL, gr.cMax = -HUGE_VAL;
    }
    // Each group's frame: its mean normal, and two axes across it (the world's axes when the
    // normals cancel).
    double mean[kGroups][3] = {};
    size_t count[kGroups] = {};
    for (size_t i = 0; i < n; ++i) {
        ++count[of[i]];
        for (int c = 0; c < 3; ++c) mean[of[i]][c] += rows[i].geomNormal[c];
    }
    for (int g = 0; g < groups; ++g) {
        const double ml = std::sqrt(dot3(mean[g], mean[g]));
        if (!(ml > 1e-3 * double(count[g]))) continue;
        double* u0 = r.group[g].axis[0];
        double* u1 = r.group[g].axis[1];
        for (int c = 0; c < 3; ++c) u0[c] = mean[g][c] / ml;
        int e = 0;  // the world axis most across u0
        for (int c = 1; c < 3; ++c)
            if (std::fabs(u0[c]) < std::fabs(u0[e])) e = c;
        for (int c = 0; c < 3; ++c) u1[c] = (c == e) - u0[e] * u0[c];
        const double l1 = std::sqrt(dot3(u1, u1));
        for (int c = 0; c < 3; ++c) u1[c] /= l1;
        cross3(u0, u1, r.group[g].axis[2]);
    }
    const float eps = float(eps_);
    for (size_t i = 0; i < n; ++i) {
        Group& gr = r.group[of[i]];
        const float* a = rows[i].pos;
        const float* na = rows[i].geomNormal;
        // The origins as the ray set-up computes them (setupShadowPacket, Scene::offset), then in the frame.
        const bool hasNa = (na[0] * na[0] + na[1] * na[1]) + na[2] * na[2] > 0;
        double front[3], back[3];
        for (int c = 0; c < 3; ++c) {
            front[c] = hasNa ? double(a[c] + eps * na[c]) : double(a[c]);
            back[c] = hasNa ? double(a[c] + -eps * na[c]) : double(a[c]);
            gr.posMin[c] = std::min(gr.posMin[c], double(a[c])), gr.posMax[c] = std::max(gr.posMax[c], double(a[c]));
            gr.nMin[c] = std::min(gr.nMin[c], double(na[c])), gr.nMax[c] = std::max(gr.nMax[c], double(na[c]));
        }
        for (int k = 0; k < 3; ++k) {
            const double f = dot3(gr.axis[k], front), b = dot3(gr.axis[k], back);
            gr.frontMin[k] = std::min(gr.frontMin[k], f), gr.frontMax[k] = std::max(gr.frontMax[k], f);
            gr.backMin[k] = std::min(gr.backMin[k], b), gr.backMax[k] = std::max(gr.backMax[k], b);
        }
        const double cdot = double(na[0]) * a[0] + double(na[1]) * a[1] + double(na[2]) * a[2];
        gr.cMin = std::min(gr.cMin, cdot), gr.cMax = std::max(gr.cMax, cdot);
    }
    for (int g = 0; g < groups; ++g) {
        Group& gr = r.group[g];
        // The two boxes' corners in the world (the hidden test's, the same for every column).
        for (int side = 0; side < 2; ++side) {
            const double* lo = side ? gr.backMin : gr.frontMin;
            const double* hi = side ? gr.backMax : gr.frontMax;
            for (int corner = 0; corner < 8; ++corner) {
                double* p = gr.corners[side][corner];
                p[0] = p[1] = p[2] = 0;
                for (int a = 0; a < 3; ++a) {
                    const double t = (corner >> a) & 1 ? hi[a] : lo[a];
                    for (int c = 0; c < 3; ++c) p[c] += t * gr.axis[a][c];
                }
            }
        }
        if (!std::equal(gr.nMin, gr.nMin + 3, gr.nMax)) continue;  // not one normal
        const int axis = unitAxis(gr.nMin);
        if (axis >= 0) gr.normalAxis = axis, gr.normalSign = gr.nMin[axis];
    }
    return r;
}

AMC_INLINE bool ShaftCuller::farEnds(const Receivers& r, const float b[3], const float nb[3], bool hasNb, int box[kGroups], double apex[kGroups][3]) const {
    if (r.groups == 0) return false;
    const int nk = hasNb ? unitAxis(nb) : -1;  // nb's axis, when nb is a unit axis (as normalAxis)
    for (int g = 0; g < r.groups; ++g) {
        // Which side every ray of the group leaves its receiver from: the sign of
        // dot(n_i, b - a_i), bounded over the group by its normals' and dot(n_i, a_i)'s ranges.
        // Unproven when it may differ between rows, or lies within the tolerance of 0 (where
        // rounding picks the side).
        const Group& gr = r.group[g];
        int side = 0;  // 1: every ray leaves the front side; -1: the back side
        if (gr.normalAxis >= 0) {
            // The set-up's dot product is exactly sign * (b_k - a_k) (a difference rounded to its
            // sign, the other terms zeros); 0 counts as the front.
            const int k = gr.normalAxis;
            if (gr.normalSign > 0) side = b[k] >= gr.posMax[k] ? 1 : b[k] < gr.posMin[k] ? -1 : 0;
            else side = b[k] <= gr.posMin[k] ? 1 : b[k] > gr.posMax[k] ? -1 : 0;
        } else {
            double lo = -gr.cMax, hi = -gr.cMin;
            addDotRange(gr.nMin, gr.nMax, b, &lo, &hi);
            side = lo > tol_ ? 1 : hi < -tol_ ? -1 : 0;
        }
        if (side == 0) return false;
        box[g] = side > 0 ? 0 : 1;
        // The far end: the representative offset to the side of the group's receivers, the
        // same for all of them.
        if (nk >= 0) {
            // The set-up's test is exactly the sign of nb_k * (a_k - b_k), 0 counting as positive.
            float eb;
            if (nb[nk] > 0) eb = gr.posMin[nk] >= b[nk] ? float(eps_) : gr.posMax[nk] < b[nk] ? -float(eps_) : 0.0f;
            else eb = b[nk] >= gr.posMax[nk] ? float(eps_) : b[nk] < gr.posMin[nk] ? -float(eps_) : 0.0f;
            if (eb == 0.0f) return false;
            for (int c = 0; c < 3; ++c) apex[g][c] = double(b[c] + eb * nb[c]);
        } else if (hasNb) {
            double nbb = 0, alo = 0, ahi = 0;  // dot(nb, b), and dot(nb, a) over the receiver points
            for (int c = 0; c < 3; ++c) nbb += double(nb[c]) * b[c];
            addDotRange(gr.posMin, gr.posMax, nb, &alo, &ahi);
            float eb;
            if (alo - nbb > tol_) eb = float(eps_);
            else if (ahi - nbb < -tol_) eb = -float(eps_);
            else return false;
            for (int c = 0; c < 3; ++c) apex[g][c] = double(b[c] + eb * nb[c]);
        } else {
            for (int c = 0; c < 3; ++c) apex[g][c] = b[c];
        }
    }
    return true;
}

ShaftCuller::Proof ShaftCuller::classify(const Receivers& r, const float b[3], const float nb[3], bool hasNb) const {
    int box[kGroups];  // each group's box: 0 the front one, 1 the back one (Group::corners, Receivers::sides)
    double apex[kGroups][3];
    if (!farEnds(r, b, nb, hasNb, box, apex)) return kUnknown;
    // After a hidden column, the next (its light most often near the last one's) is first tried
    // on the triangles that hid the last one: a proof by itself, and no hull to traverse.
    if (r.lastHidden) {
        int g = 0;
        while (g < r.groups && r.lastOccluder[g] < leaves_.size() * kLeaf &&
               hides(r.lastOccluder[g], r.group[g].corners[box[g]], apex[g]))
            ++g;
        if (g == r.groups) return kHidden;
    }
    r.lastHidden = false;
    int blocked = 0;
    unsigned lanes = 0;  // the blocked group's blocking lanes
    for (; blocked < r.groups; ++blocked) {
        const Group& gr = r.group[blocked];
        const int k = box[blocked];
        if (!hullClear(gr.axis, k ? gr.backMin : gr.frontMin, k ? gr.backMax : gr.frontMax, apex[blocked], &r.lastBlocker[blocked], &r.leavesTested,
                       &lanes, &r.sides[blocked][k]))
            break;
    }
    if (blocked == r.groups) return kVisible;
    // Hidden: each group by one triangle, tried among the one that hid it last and those of the
    // leaf that blocked its hull (the blocked group's from the test above, only its lanes that
    // meet the hull; the others' from earlier columns, as their tests stopped at the first
    // blocked group).
    for (int g = 0; g < r.groups; ++g) {
        const Group& gr = r.group[g];
        const double(*corners)[3] = gr.corners[box[g]];
        bool hidden = r.lastOccluder[g] < leaves_.size() * kLeaf && hides(r.lastOccluder[g], corners, apex[g]);
        const uint32_t leaf = r.lastBlocker[g];
        const unsigned tryLanes = g == blocked ? lanes : ~0u;
        for (int k = 0; !hidden && leaf < leaves_.size() && k < int(leaves_[leaf].count); ++k)
            if ((tryLanes >> k & 1u) && leaf * kLeaf + uint32_t(k) != r.lastOccluder[g] && hides(leaf * kLeaf + uint32_t(k), corners, apex[g])) {
                hidden = true;
                r.lastOccluder[g] = leaf * kLeaf + uint32_t(k);
            }
        if (!hidden) return kUnknown;
    }
    r.lastHidden = true;
    return kHidden;
}

// True when every segment from the box (frame coordinates) to the apex crosses triangle tri
// (leaf * kLeaf + lane), or it and its partner, inside them by more than the tolerance, and
// farther than the ray offset plus the tolerance from the apex (a shadow ray stops the offset
// short of its end).
//
// One triangle: the box and the apex on opposite sides of its plane, and the hull's
// cross-section there, the convex hull of the box corners' central projections from the apex,
// inside the triangle.
//
// With its partner (shared edge a b, other corners c and f): the box beyond both planes, every
// corner inside the four outer edges (each measured in its own triangle's plane, where the
// segment crosses it), and c and f on opposite sides of the plane through the apex and a b. A
// segment on c's side of that plane then lies in the cone from the apex over the triangle a b c
// and crosses it before its end; one on f's side, the partner. A segment through the shared edge
// itself meets both triangles' common edge, whose corners are the same floats in both.
// The test itself, for the box's terms (sp: each corner's signed distance to the triangle's
// plane and its partner's; ic: its dot product with each outline edge's inward normal) as
// terms(corner, sp, ic) gives them: cached for a slice's box, or computed as the test goes.
// hidesWith's first step: the apex's signed distances to the triangle's plane and its partner's
// (sa); the planes (1 or 2), or 0 when the triangle cannot hide it (degenerate, or the apex
// within the ray offset and the tolerance of a plane).
AMC_INLINE int ShaftCuller::apexSides(uint32_t tri, const double apex[3], double sa[2]) const {
    if (outlines_[tri].edges == 0) return 0;  // degenerate
    const Partner& pa = partners_[tri];
    const int planes = pa.tri == ~0u ? 1 : 2;
    const uint32_t tris[2] = {tri, pa.tri};
    for (int q = 0; q < planes; ++q) {
        const Leaf& lf = leaves_[tris[q] / kLeaf];
        const int k = int(tris[q] % kLeaf);
        sa[q] = lf.n[0][k] * apex[0] + lf.n[1][k] * apex[1] + lf.n[2][k] * apex[2] - lf.d[k];
        if (!(std::fabs(sa[q]) > eps_ + tol_)) return 0;
    }
    return planes;
}

template <typename CornerTerms>
bool ShaftCuller::hidesWith(uint32_t tri, const double apex[3], CornerTerms terms) const {
    const Outline& o = outlines_[tri];
    double sa[2];
    const int planes = apexSides(tri, apex, sa);
    if (planes == 0) return false;
    double ia[4];  // the apex's dot product with each edge's inward normal
    for (int e = 0; e < o.edges; ++e) ia[e] = dot3(o.in[e], apex);
    for (int corner = 0; corner < 8; ++corner) {
        double sp[2], ic[4];
        terms(corner, planes, o, sp, ic);
        // Where the segment from the apex to the corner crosses each plane, x = apex + t (corner -
        // apex): its dot product with an edge's normal is ia + t (ic - ia).
        double t[2];
        for (int q = 0; q < planes; ++q) {
            if (!(sp[q] * sa[q] < 0 && std::fabs(sp[q]) > tol_)) return false;  // on the apex's side, or too near the plane
            t[q] = sa[q] / (sa[q] - sp[q]);
        }
        for (int e = 0; e < o.edges; ++e)
            if (!(ia[e] + t[o.plane[e]] * (ic[e] - ia[e]) - o.off[e] > tol_)) return false;
    }
    return planes == 1 || folds(tri, apex);
}

// hidesWith's last test, for a triangle with a partner: c and f on opposite sides of the plane
// through the apex and a b (the shared edge), by the tolerance.
bool ShaftCuller::folds(uint32_t tri, const double apex[3]) const {
    const Partner& pa = partners_[tri];
    const Leaf& lx = leaves_[tri / kLeaf];
    const Leaf& ly = leaves_[pa.tri / kLeaf];
    const int kx = int(tri % kLeaf), ky = int(pa.tri % kLeaf);
    double ea[3], eb[3], ec[3], ef[3], nab[3];
    for (int c = 0; c < 3; ++c) {
        ea[c] = lx.v[pa.edge][c][kx] - apex[c];
        eb[c] = lx.v[(pa.edge + 1) % 3][c][kx] - apex[c];
        ec[c] = lx.v[(pa.edge + 2) % 3][c][kx] - apex[c];
        ef[c] = ly.v[(pa.partnerEdge + 2) % 3][c][ky] - apex[c];
    }
    cross3(ea, eb, nab);
    const double l = std::sqrt(dot3(nab, nab)), sc = dot3(nab, ec), sf = dot3(nab, ef);
    return l > 0 && ((sc > tol_ * l && sf < -tol_ * l) || (sc < -tol_ * l && sf > tol_ * l));
}

// One box corner's terms for hidesWith: its signed distance to the triangle's plane (and its
// partner's: planes of them), and its dot product with each outline edge's inward normal.
void ShaftCuller::cornerTerms(uint32_t tri, int planes, const double* p, double* sp, double* ic) const {
    const uint32_t tris[2] = {tri, partners_[tri].tri};
    for (int q = 0; q < planes; ++q) {
        const Leaf& lf = leaves_[tris[q] / kLeaf];
        const int k = int(tris[q] % kLeaf);
        sp[q] = lf.n[0][k] * p[0] + lf.n[1][k] * p[1] + lf.n[2][k] * p[2] - lf.d[k];
    }
    const Outline& o = outlines_[tri];
    for (int e = 0; e < o.edges; ++e) ic[e] = dot3(o.in[e], p);
}

bool ShaftCuller::hides(uint32_t tri, const double (*corners)[3], const double apex[3]) const {
    return hidesWith(tri, apex, [&](int corner, int planes, const Outline&, double* sp, double* ic) {
        cornerTerms(tri, planes, corners[corner], sp, ic);
    });
}

// The box's terms for hidesWith, the same for every apex.
void ShaftCuller::hideTerms(uint32_t tri, const double (*corners)[3], HideTerms& h) const {
    const int planes = partners_[tri].tri == ~0u ? 1 : 2;
    for (int c = 0; c < 8; ++c) {
        double sp[2], ic[4];
        cornerTerms(tri, planes, corners[c], sp, ic);
        for (int q = 0; q < planes; ++q) h.sp[q][c] = sp[q];
        for (int e = 0; e < outlines_[tri].edges; ++e) h.ic[e][c] = ic[e];
    }
}

bool ShaftCuller::hides(uint32_t tri, const HideTerms& h, const double apex[3]) const {
    return hidesWith(tri, apex, [&](int corner, int planes, const Outline& o, double* sp, double* ic) {
        for (int q = 0; q < planes; ++q) sp[q] = h.sp[q][corner];
        for (int e = 0; e < o.edges; ++e) ic[e] = h.ic[e][corner];
    });
}

#if defined(__GNUC__) && defined(__x86_64__)
// hides with the box's terms, the 8 corners side by side (HideTerms holds each term's 8 corners
// in a row): the same products, sums, quotients and comparisons, lane by lane, as hidesWith's
// corner loop, so the same answer (a lane that fails there ends the loop; here it clears its
// bit, and the quotients of the lanes already failed are never read).
__attribute__((target("avx512f"))) bool ShaftCuller::hidesAvx512(uint32_t tri, const HideTerms& h, const double apex[3]) const {
    const Outline& o = outlines_[tri];
    double sa[2];
    const int planes = apexSides(tri, apex, sa);
    if (planes == 0) return false;
    const __m512d zero = _mm512_setzero_pd(), tol = _mm512_set1_pd(tol_);
    __mmask8 ok = 0xff;
    __m512d t[2];
    for (int q = 0; q < planes; ++q) {
        const __m512d sp = _mm512_loadu_pd(h.sp[q]), a = _mm512_set1_pd(sa[q]);
        ok = _mm512_mask_cmp_pd_mask(ok, _mm512_mul_pd(sp, a), zero, _CMP_LT_OQ);
        ok = _mm512_mask_cmp_pd_mask(ok, _mm512_abs_pd(sp), tol, _CMP_GT_OQ);
        t[q] = _mm512_div_pd(a, _mm512_sub_pd(a, sp));
    }
    for (int e = 0; e < o.edges && ok; ++e) {
        const double ia = dot3(o.in[e], apex);
        const __m512d va = _mm512_set1_pd(ia), ic = _mm512_loadu_pd(h.ic[e]);
        const __m512d x = _mm512_sub_pd(_mm512_add_pd(va, _mm512_mul_pd(t[o.plane[e]], _mm512_sub_pd(ic, va))), _mm512_set1_pd(o.off[e]));
        ok = _mm512_mask_cmp_pd_mask(ok, x, tol, _CMP_GT_OQ);
    }
    if (ok != 0xff) return false;
    return planes == 1 || folds(tri, apex);
}
#endif

bool ShaftCuller::hidesCached(uint32_t tri, const HideTerms& h, const double apex[3], bool vector) const {
#if defined(__GNUC__) && defined(__x86_64__)
    if (vector && kAvx512f) return hidesAvx512(tri, h, apex);
#endif
    (void)vector;
    return hides(tri, h, apex);
}

bool ShaftCuller::hiddenBy(uint32_t tri, const double (*corners)[3], const double apex[3], bool vector) const {
    HideTerms h;
    hideTerms(tri, corners, h);
    return hidesCached(tri, h, apex, vector);
}

namespace {

// The planes through a point (pl: in the frame) and the silhouette edges of the box lo..hi
// (frame; cl, h: its center and half widths) seen from it (silhouetteEdges): f(n1, n2, a1, a2,
// d, len) for each, its normal n1 axis[a1] + n2 axis[a2] (of length len) oriented so that the box
// lies on the side n.x <= d. Planes that come out degenerate are left out (a looser hull, never a
// wrong one).
template <typename F>
AMC_INLINE void forSilhouettePlanes(const double* lo, const double* hi, const double* pl, const double* cl, const double* h, F f) {
    int region = 0;
    for (int q = 2; q >= 0; --q) region = 3 * region + (pl[q] < lo[q] ? 0 : pl[q] > hi[q] ? 2 : 1);
    const EdgeList& edges = silhouetteEdges().byRegion[region];
    for (int k = 0; k < edges.count; ++k) {
        // The edge runs along axis a3 through the corner q of the faces (a1, s1), (a2, s2): the
        // plane through it and the point holds the a3 axis, so that its normal is the
        // perpendicular, in the (a1, a2) plane, of the point's offset f from q.
        const Edge& ed = edges.edge[k];
        const double q1 = ed.s1 ? hi[ed.a1] : lo[ed.a1], q2 = ed.s2 ? hi[ed.a2] : lo[ed.a2];
        const double f1 = pl[ed.a1] - q1, f2 = pl[ed.a2] - q2;
        double n1 = f2, n2 = -f1;
        const double n2sum = n1 * n1 + n2 * n2;
        if (!(n2sum > 0)) continue;  // the point on the edge's line
        // Oriented so that the box lies on the side n.x <= d; a plane the box straddles
        // (rounding in a near-degenerate case) bounds nothing: left out.
        const double sc = n1 * (cl[ed.a1] - q1) + n2 * (cl[ed.a2] - q2), r = std::fabs(n1) * h[ed.a1] + std::fabs(n2) * h[ed.a2];
        const double len = std::sqrt(n2sum);
        if (std::fabs(sc) + 1e-9 * len * (std::fabs(q1) + std::fabs(q2) + h[ed.a1] + h[ed.a2]) < r) continue;
        if (sc > 0) n1 = -n1, n2 = -n2;
        f(n1, n2, ed.a1, ed.a2, n1 * q1 + n2 * q2, len);
    }
}

// The hull's planes: those through the box's silhouette edges and the apex.
void silhouettePlanes(Hull& hu) {
    HullPlanes& pl = hu.planes;
    for (int p = 0; p < 8; ++p) pl.n[0][p] = pl.n[1][p] = pl.n[2][p] = pl.d[p] = 0, pl.tol[p] = HUGE_VAL;
    int np = 0;
    forSilhouettePlanes(hu.boxMin, hu.boxMax, hu.al, hu.cl, hu.h, [&](double n1, double n2, int a1, int a2, double d, double len) {
        for (int q = 0; q < 3; ++q) pl.n[q][np] = n1 * hu.axis[a1][q] + n2 * hu.axis[a2][q];
        pl.d[np] = d;
        pl.tol[np] = hu.tol * len;
        ++np;
    });
    hu.planesReady = true;
}

// The hull's box's least and greatest signed distance to each of the leaf's lanes' planes:
// range[k] and range[8 + k] (the same for every column of a slice: cached, Receivers::BoxSides).
AMC_INLINE void boxRange(const ShaftCuller::Leaf& lf, const Hull& hu, double* range) {
    const double(*tn)[8] = lf.n;
    for (int k = 0; k < 8; ++k) {
        const double sc = tn[0][k] * hu.c[0] + tn[1][k] * hu.c[1] + tn[2][k] * hu.c[2] - lf.d[k];
        double r = 0;
        for (int a = 0; a < 3; ++a) r += hu.h[a] * std::fabs(tn[0][k] * hu.axis[a][0] + tn[1][k] * hu.axis[a][1] + tn[2][k] * hu.axis[a][2]);
        range[k] = sc - r, range[8 + k] = sc + r;
    }
}

// Which of a leaf's triangles no simple plane separates from the hull: bit k set for lane k.
// Tested: the hull's bounding box, and the triangle's own plane, with the box (its least and
// greatest signed distance to the plane: range, boxRange) and the apex on one side of it.
AMC_INLINE unsigned unseparated(const ShaftCuller::Leaf& lf, const Hull& hu, const double* range) {
    unsigned mask = 0;  // a lane at a time, with no branch: a loop the compiler vectorizes
    const double(*tn)[8] = lf.n;
    for (int k = 0; k < 8; ++k) {
        const double sa = tn[0][k] * hu.apex[0] + tn[1][k] * hu.apex[1] + tn[2][k] * hu.apex[2] - lf.d[k];
        const bool out = (lf.hi[0][k] < hu.lo[0]) | (lf.lo[0][k] > hu.hi[0]) | (lf.hi[1][k] < hu.lo[1]) | (lf.lo[1][k] > hu.hi[1]) |
                         (lf.hi[2][k] < hu.lo[2]) | (lf.lo[2][k] > hu.hi[2]) | (std::min(range[k], sa) > hu.tol) |
                         (std::max(range[8 + k], sa) < -hu.tol);
        mask |= unsigned(!out) << k;
    }
    return mask;
}

// The first plane that separates triangle lane k of the leaf (its three corners beyond it), -1
// when none does; *least: the least signed distance of the corners along its normal.
AMC_INLINE int planesSeparate(const ShaftCuller::Leaf& lf, int k, const HullPlanes& pl, double* least) {
    double s[8];
    unsigned sep = 0;
    for (int p = 0; p < 8; ++p) {
        s[p] = HUGE_VAL;
        for (int q = 0; q < 3; ++q) s[p] = std::min(s[p], pl.n[0][p] * lf.v[q][0][k] + pl.n[1][p] * lf.v[q][1][k] + pl.n[2][p] * lf.v[q][2][k]);
        sep |= unsigned(s[p] - pl.d[p] > pl.tol[p]) << p;
    }
    if (!sep) return -1;
    const int p = __builtin_ctz(sep);
    *least = s[p];
    return p;
}

// True when a plane kept for lane k of the leaf (Hull::cachedPlanes) has the apex on the box's
// side: the hull is then separated from the lane's triangle.
AMC_INLINE bool cachedSeparate(const Hull& hu, uint32_t leaf, int k) {
    const size_t lane = size_t(leaf) * ShaftCuller::kLeaf + size_t(k);
    const int held = hu.planeSlots[lane] & 15;
    const double* c = hu.cachedPlanes + lane * ShaftCuller::Receivers::kCachedPlanes * 4;
    bool sep = false;
    for (int t = 0; t < held; ++t, c += 4) sep |= c[0] * hu.apex[0] + c[1] * hu.apex[1] + c[2] * hu.apex[2] < c[3];
    return sep;
}

// Keeps plane p of the hull's planes, which separates lane k of the leaf (its corners at least
// `least` along its normal), for the columns to come (the oldest kept one replaced).
AMC_INLINE void keepPlane(const Hull& hu, uint32_t leaf, int k, int p, double least) {
    constexpr int K = ShaftCuller::Receivers::kCachedPlanes;
    const size_t lane = size_t(leaf) * ShaftCuller::kLeaf + size_t(k);
    uint8_t& slots = hu.planeSlots[lane];
    const int held = slots & 15, next = slots >> 4;
    double* c = hu.cachedPlanes + (lane * K + size_t(next)) * 4;
    const HullPlanes& pl = hu.planes;
    c[0] = pl.n[0][p], c[1] = pl.n[1][p], c[2] = pl.n[2][p], c[3] = least - pl.tol[p];
    slots = uint8_t(std::min(held + 1, K) | ((next + 1) % K) << 4);
}

// True when a plane leaves the node's box beyond it.
AMC_INLINE bool planesCull(const ShaftCuller::Node& nd, const HullPlanes& pl) {
    int out = 0;
    for (int p = 0; p < 8; ++p) {
        const double near = pl.n[0][p] * nd.c[0] + pl.n[1][p] * nd.c[1] + pl.n[2][p] * nd.c[2] - pl.d[p] -
                            (std::fabs(pl.n[0][p]) * nd.h[0] + std::fabs(pl.n[1][p]) * nd.h[1] + std::fabs(pl.n[2][p]) * nd.h[2]);
        out |= near > pl.tol[p];
    }
    return out != 0;
}

// The leaf's lanes whose triangles no plane separates from the hull (0: the leaf is clear of it).
AMC_INLINE unsigned leafBlocks(const ShaftCuller::Leaf* leaves, uint32_t leaf, Hull& hu) {
    const ShaftCuller::Leaf& lf = leaves[leaf];
    double local[16];
    double* range = local;
    if (hu.boxRange) {
        range = hu.boxRange + 16 * size_t(leaf);
        if (!hu.boxReady[leaf]) boxRange(lf, hu, range), hu.boxReady[leaf] = 1;
    } else {
        boxRange(lf, hu, range);
    }
    unsigned blocking = 0;
    for (unsigned m = unseparated(lf, hu, range); m; m &= m - 1) {
        const int k = __builtin_ctz(m);
        if (hu.cachedPlanes && cachedSeparate(hu, leaf, k)) continue;
        if (!hu.planesReady) silhouettePlanes(hu);
        double least = 0;
        const int p = planesSeparate(lf, k, hu.planes, &least);
        if (p < 0) blocking |= 1u << k;
        else if (hu.cachedPlanes) keepPlane(hu, leaf, k, p, least);
    }
    return blocking;
}

// The hull against the tree, depth first (a small tree: its leaves in that order): a node
// outside the hull's bounding box, or an inner node beyond one of its planes (found once a leaf
// is tested), is skipped; a leaf's triangles are tested side by side, and those left against the
// planes kept from the box's earlier columns, then against the hull's own. Returns 1 when the
// hull is clear, 0 when a triangle may meet it (*blocker set to its leaf, *lanes to its blocking
// lanes), or when more than maxLeaves leaves would be tested; *visited: the leaves tested.
// Cloned for AVX-512 and AVX2.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
int traverse(const ShaftCuller::Node* nodes, uint32_t nodeCount, const ShaftCuller::Leaf* leaves, size_t leafCount, Hull& hu,
             uint32_t* blocker, int maxLeaves, int* visitedOut, unsigned* lanes) {
    int& visited = *visitedOut;
    uint32_t clearFirst = ~0u;  // the leaf tested first, found clear: not tested again below (but counted)
    if (blocker && *blocker < leafCount) {
        ++visited;
        if ((*lanes = leafBlocks(leaves, *blocker, hu)) != 0) return 0;
        clearFirst = *blocker;
    }
    int tree = 0;  // tree: the leaves of the tree tested
    auto outside = [&](const ShaftCuller::Node& nd) {
        bool out = false;
        for (int q = 0; q < 3; ++q) out |= (nd.hi[q] < hu.lo[q]) | (nd.lo[q] > hu.hi[q]);
        return out;
    };
    // A leaf node met: false when the walk ends there (its triangles may meet the hull, or too
    // many leaves are tested).
    auto clearLeaf = [&](const ShaftCuller::Node& nd) {
        if (++tree > maxLeaves) return false;
        ++visited;
        if (nd.index != clearFirst && (*lanes = leafBlocks(leaves, nd.index, hu)) != 0) {
            if (blocker) *blocker = nd.index;
            return false;
        }
        return true;
    };
    if (leafCount <= ShaftCuller::kSmallScene) {
        // A small tree (a small scene's; larger ones are walked node by node, and find the hull's
        // planes for their inner nodes' sake): its leaves in the walk's order (the nodes are stored depth first), each
        // against the hull's bounding box, no inner node tested (in a small scene they all meet it).
        for (uint32_t at = 0; at < nodeCount; ++at)
            if (nodes[at].leaf && !outside(nodes[at]) && !clearLeaf(nodes[at])) return 0;
        return 1;
    }
    uint32_t stack[64];
    int sp = 0;
    stack[sp++] = 0;
    while (sp) {
        const uint32_t at = stack[--sp];
        const ShaftCuller::Node& nd = nodes[at];
        if (outside(nd)) continue;
        if (!nd.leaf) {
            // The planes cull inner nodes too: in a large tree they are found once a leaf is
            // tested, even when the kept planes have served its triangles (they spare far more
            // leaves than they cost).
            if (!hu.planesReady && tree > 0) silhouettePlanes(hu);
            if (hu.planesReady && planesCull(nd, hu.planes)) continue;
            if (sp + 2 > 64) return 0;  // deeper than a median split of 2^31 triangles
            stack[sp++] = nd.index;  // right
            stack[sp++] = at + 1;    // left
            continue;
        }
        if (!clearLeaf(nd)) return 0;
    }
    return 1;
}

}  // namespace

bool ShaftCuller::hullClear(const double axis[3][3], const double boxMin[3], const double boxMax[3], const double apex[3],
                            uint32_t* blocker, uint64_t* leaves, unsigned* lanes, Receivers::BoxSides* sides) const {
    Hull hu;
    hu.boxRange = nullptr, hu.boxReady = nullptr, hu.cachedPlanes = nullptr, hu.planeSlots = nullptr;
    if (sides) {
        if (!sides->range) {
            sides->range.reset(new double[16 * leaves_.size()]);
            sides->ready.assign(leaves_.size(), 0);
            sides->planes.reset(new double[size_t(kLeaf) * Receivers::kCachedPlanes * 4 * leaves_.size()]);
            sides->planeSlots.assign(size_t(kLeaf) * leaves_.size(), 0);
        }
        hu.boxRange = sides->range.get(), hu.boxReady = sides->ready.data();
        hu.cachedPlanes = sides->planes.get(), hu.planeSlots = sides->planeSlots.data();
    }
    const double tol = hu.tol = tol_;
    // The box: center and half widths in the frame, the center and extent in the world, and the
    // apex in the frame.
    double cl[3], al[3], ext[3] = {0, 0, 0};
    double* h = hu.h;
    for (int k = 0; k < 3; ++k) hu.c[k] = 0;
    for (int k = 0; k < 3; ++k) {
        cl[k] = 0.5 * (boxMin[k] + boxMax[k]), h[k] = 0.5 * (boxMax[k] - boxMin[k]);
        al[k] = dot3(axis[k], apex);
        for (int q = 0; q < 3; ++q) hu.c[q] += cl[k] * axis[k][q], ext[q] += h[k] * std::fabs(axis[k][q]), hu.axis[k][q] = axis[k][q];
        hu.apex[k] = apex[k];
    }
    for (int q = 0; q < 3; ++q)
        hu.lo[q] = std::min(hu.c[q] - ext[q], apex[q]) - tol, hu.hi[q] = std::max(hu.c[q] + ext[q], apex[q]) + tol;
    hu.planesReady = false;
    for (int k = 0; k < 3; ++k) hu.boxMin[k] = boxMin[k], hu.boxMax[k] = boxMax[k], hu.al[k] = al[k], hu.cl[k] = cl[k];
    int visited = 0;
    unsigned blocking = 0;
    const bool clear = nodes_.empty() || traverse(nodes_.data(), uint32_t(nodes_.size()), leaves_.data(), leaves_.size(), hu, blocker, kMaxLeaves, &visited, &blocking) != 0;
    if (lanes) *lanes = blocking;
    if (leaves) *leaves += uint64_t(visited);
    return clear;
}

namespace {

// A plane of the small-scene test, in floats: the hull of the box and an apex a is separated
// from the plane's triangle when (n0 a0 + n1 a1) + n2 a2 < theta, so evaluated in floats.
struct SepPlane {
    float n[3], theta;
    double dn[3], dtheta;  // the plane in doubles: n.a < theta separates (the boxes of apexes are tested so)
};

// True when the plane separates every point of the box lo..hi (of coordinates up to scale) from
// its triangle: the box's greatest n.x, with room for its rounding, below theta.
inline bool separatesBox(const SepPlane& p, const double* lo, const double* hi, double scale) {
    double s = 0;
    for (int c = 0; c < 3; ++c) s += std::max(p.dn[c] * lo[c], p.dn[c] * hi[c]);
    return s + 1e-12 * (scale + std::fabs(p.dtheta)) < p.dtheta;
}

// A stage's planes (TrianglePlanes::stage): at most 24 (stage 3's, 3 edges by 8 corners).
struct PlaneList {
    SepPlane p[24];
    size_t n = 0;
    void push_back(const SepPlane& q) { p[n++] = q; }
    void clear() { n = 0; }
    const SepPlane* data() const { return p; }
    size_t size() const { return n; }
    const SepPlane* begin() const { return p; }
    const SepPlane* end() const { return p + n; }
};

// The box of a small-scene test: the frame, its corners' coordinates in it, the center (world)
// and half widths, and the magnitude of its coordinates (for the rounding allowances).
struct BoxShape {
    double axis[3][3], lo[3], hi[3], cl[3], c[3], h[3], scale;
    double wlo[3], whi[3], wh[3], wcorner[8][3];  // the box widened by twice the tolerance: in the frame, and its corners (world)
    BoxShape(const double a[3][3], const double* boxMin, const double* boxMax, double tol) {
        scale = 0;
        for (int k = 0; k < 3; ++k) {
            for (int q = 0; q < 3; ++q) axis[k][q] = a[k][q];
            lo[k] = boxMin[k], hi[k] = boxMax[k];
            cl[k] = 0.5 * (lo[k] + hi[k]), h[k] = 0.5 * (hi[k] - lo[k]);
            scale = std::max({scale, std::fabs(lo[k]), std::fabs(hi[k])});
        }
        for (int q = 0; q < 3; ++q) c[q] = cl[0] * axis[0][q] + cl[1] * axis[1][q] + cl[2] * axis[2][q];
        for (int k = 0; k < 3; ++k) wlo[k] = lo[k] - 2 * tol, whi[k] = hi[k] + 2 * tol, wh[k] = h[k] + 2 * tol;
        for (int cn = 0; cn < 8; ++cn) {
            for (int q = 0; q < 3; ++q) wcorner[cn][q] = 0;
            for (int k = 0; k < 3; ++k)
                for (int q = 0; q < 3; ++q) wcorner[cn][q] += ((cn >> k & 1) ? whi[k] : wlo[k]) * axis[k][q];
        }
    }
    // The greatest n.x over the box.
    double support(const double* n) const {
        double s = dot3(n, c);
        for (int k = 0; k < 3; ++k) s += h[k] * std::fabs(dot3(n, axis[k]));
        return s;
    }
};

// The planes of one triangle against one box, found in stages (planes): 0, its own plane; 1,
// the world's and the box frame's axes; 2, the planes through one of its corners and a
// silhouette edge, seen from that corner, of the box widened by twice the tolerance (so that the
// box itself lies below the plane by the tolerance); 3, the planes through one of its edges and
// a corner of that widened box. Each plane is kept when it separates the box from the triangle
// by the tolerance: theta the triangle's least n.x less the tolerance, the box wholly at or below
// it (with room for the rounding of these sums). In floats, theta is lowered by a bound on the
// rounding of n's floats and of the float test for apexes of coordinates up to apexScale.
struct TrianglePlanes {
    const BoxShape& bx;
    double v[3][3], tn[3], vscale, tol, apexScale;
    TrianglePlanes(const BoxShape& b, const ShaftCuller::Leaf& lf, int k, double tolerance, double scale)
        : bx(b), tol(tolerance), apexScale(scale) {
        vscale = 0;
        for (int q = 0; q < 3; ++q)
            for (int c = 0; c < 3; ++c) v[q][c] = lf.v[q][c][k], vscale = std::max(vscale, std::fabs(v[q][c]));
        for (int c = 0; c < 3; ++c) tn[c] = lf.n[c][k];
    }
    // n of unit length, the triangle's least n.x and the box's greatest.
    void add(const double* n, double least, double support, PlaneList& out) const {
        const double theta = least - tol;
        if (!(support + 1e-12 * (bx.scale + vscale + 1) <= theta)) return;
        // |float test - n.a| <= 4.01 2^-24 |n|_1 max|a| (n's floats, and three products and two sums).
        const double l1 = std::fabs(n[0]) + std::fabs(n[1]) + std::fabs(n[2]);
        const double lowered = theta - 5.0 * 0x1p-24 * l1 * apexScale - 1e-30;
        float t = float(lowered);
        if (double(t) > lowered) t = std::nextafter(t, -HUGE_VALF);
        if (!std::isfinite(t)) return;
        out.push_back(SepPlane{{float(n[0]), float(n[1]), float(n[2])}, t, {n[0], n[1], n[2]}, theta});
    }
    void add(const double* n, PlaneList& out) const {
        add(n, std::min({dot3(n, v[0]), dot3(n, v[1]), dot3(n, v[2])}), bx.support(n), out);
    }
    // Adds stage `stage`'s planes; false when there is no such stage.
    bool stage(int stage, PlaneList& out) const {
        if (stage == 0) {
            if (!(dot3(tn, tn) > 0)) return true;  // degenerate: no plane of its own
            const double minus[3] = {-tn[0], -tn[1], -tn[2]};
            add(tn, out);     // the box below the plane
            add(minus, out);  // ... above it
            return true;
        }
        if (stage == 1) {
            for (int a = 0; a < 3; ++a) {
                const double lo = std::min({v[0][a], v[1][a], v[2][a]}), hi = std::max({v[0][a], v[1][a], v[2][a]});
                double ext = 0;
                for (int k = 0; k < 3; ++k) ext += bx.h[k] * std::fabs(bx.axis[k][a]);
                double e[3] = {0, 0, 0};
                e[a] = 1;
                add(e, lo, bx.c[a] + ext, out);
                e[a] = -1;
                add(e, -hi, ext - bx.c[a], out);
                const double f[3] = {bx.axis[a][0], bx.axis[a][1], bx.axis[a][2]};
                const double fd[3] = {dot3(f, v[0]), dot3(f, v[1]), dot3(f, v[2])};
                add(f, std::min({fd[0], fd[1], fd[2]}), bx.hi[a], out);
                const double g[3] = {-f[0], -f[1], -f[2]};
                add(g, -std::max({fd[0], fd[1], fd[2]}), -bx.lo[a], out);
            }
            return true;
        }
        if (stage == 2) {
            for (int q = 0; q < 3; ++q) {
                double pl[3];
                for (int a = 0; a < 3; ++a) pl[a] = dot3(bx.axis[a], v[q]);
                forSilhouettePlanes(bx.wlo, bx.whi, pl, bx.cl, bx.wh, [&](double n1, double n2, int a1, int a2, double, double len) {
                    double n[3];
                    for (int c = 0; c < 3; ++c) n[c] = (n1 * bx.axis[a1][c] + n2 * bx.axis[a2][c]) / len;
                    add(n, out);
                });
            }
            return true;
        }
        if (stage == 3) {
            // Through an edge of the triangle and a corner of the box widened by twice the
            // tolerance (each corner a candidate; add keeps those with the box below). Each
            // edge's 8 candidates are found side by side, with no branch, and only those whose
            // corner is the box's farthest along the normal are added.
            for (int e = 0; e < 3; ++e) {
                const double* p = v[e];
                const double* q = v[(e + 1) % 3];
                const double* w = v[(e + 2) % 3];
                double ed[3];
                for (int k = 0; k < 3; ++k) ed[k] = q[k] - p[k];
                double n[8][3], sign[8];
                bool farthest[8];
                const double tw[3] = {w[0] - p[0], w[1] - p[1], w[2] - p[2]};
                for (int c = 0; c < 8; ++c) {
                    const double tc[3] = {bx.wcorner[c][0] - p[0], bx.wcorner[c][1] - p[1], bx.wcorner[c][2] - p[2]};
                    cross3(ed, tc, n[c]);
                    // Oriented toward the triangle's third corner; the box below it only when
                    // the corner is the box's farthest along n (its side of each frame axis).
                    sign[c] = dot3(n[c], tw) < 0 ? -1.0 : 1.0;
                    bool far = true;
                    for (int a = 0; a < 3; ++a) {
                        const double na = sign[c] * dot3(n[c], bx.axis[a]);
                        far &= (na == 0) | ((na > 0) == bool(c >> a & 1));
                    }
                    farthest[c] = far;
                }
                for (int c = 0; c < 8; ++c) {
                    if (!farthest[c]) continue;
                    double* m = n[c];
                    const double len = std::sqrt(dot3(m, m));
                    if (!(len > 0)) continue;
                    for (int k = 0; k < 3; ++k) m[k] *= sign[c] / len;
                    add(m, out);
                }
            }
            return true;
        }
        return false;
    }
};

// Which apexes (x, y, z, blocks of 16) no plane of the list separates: masks[b] bit k for apex
// 16 b + k, kept only where it is set already (a block with none set is skipped; an apex with a
// coordinate NaN meets every plane). The same floats on every path:
// products and sums in one order, none fused (the planes allow for the rounding of either). A
// block's planes are tried from the one that settled the block before (blocks of nearby
// apexes are mostly settled by the same plane); which lanes meet them all does not depend on it.
void meetPlanesScalar(const SepPlane* planes, size_t count, const float* x, const float* y, const float* z, size_t blocks, uint16_t* masks) {
    size_t start = 0;
    for (size_t b = 0; b < blocks; ++b) {
        unsigned meet = masks[b];
        for (size_t i = 0; i < count && meet; ++i) {
            const size_t p = (start + i) % count;
            const SepPlane& pl = planes[p];
            for (int k = 0; k < 16; ++k) {
                const float s = (pl.n[0] * x[16 * b + k] + pl.n[1] * y[16 * b + k]) + pl.n[2] * z[16 * b + k];
                if (s < pl.theta) meet &= ~(1u << k);
            }
            if (!meet) start = p;
        }
        masks[b] = uint16_t(meet);
    }
}
#if defined(__GNUC__) && defined(__x86_64__)
__attribute__((target("avx512f"))) void meetPlanesAvx512(const SepPlane* planes, size_t count, const float* x, const float* y, const float* z,
                                                         size_t blocks, uint16_t* masks) {
    size_t start = 0;
    for (size_t b = 0; b < blocks; ++b) {
        __mmask16 meet = masks[b];
        if (!meet) continue;
        const __m512 X = _mm512_loadu_ps(x + 16 * b), Y = _mm512_loadu_ps(y + 16 * b), Z = _mm512_loadu_ps(z + 16 * b);
        for (size_t i = 0, p = start; i < count && meet; ++i, p = p + 1 == count ? 0 : p + 1) {
            const SepPlane& pl = planes[p];
            const __m512 s = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(_mm512_set1_ps(pl.n[0]), X), _mm512_mul_ps(_mm512_set1_ps(pl.n[1]), Y)),
                                           _mm512_mul_ps(_mm512_set1_ps(pl.n[2]), Z));
            meet = _mm512_mask_cmp_ps_mask(meet, s, _mm512_set1_ps(pl.theta), _CMP_NLT_UQ);
            if (!meet) start = p;
        }
        masks[b] = uint16_t(meet);
    }
}
#endif
using MeetPlanes = void (*)(const SepPlane*, size_t, const float*, const float*, const float*, size_t, uint16_t*);
#if defined(__GNUC__) && defined(__x86_64__)
const MeetPlanes meetPlanes = kAvx512f ? meetPlanesAvx512 : meetPlanesScalar;
#else
const MeetPlanes meetPlanes = meetPlanesScalar;
#endif

}  // namespace

void ShaftCuller::clearHulls(const double axis[3][3], const double boxMin[3], const double boxMax[3], const float* x, const float* y,
                             const float* z, size_t n, uint64_t* meets, bool vector) const {
    const MeetPlanes meet = vector ? meetPlanes : meetPlanesScalar;
    if (!smallScene()) throw std::logic_error("ShaftCuller::clearHulls: not a small scene");
    std::fill(meets, meets + 2 * n, 0);
    if (n == 0) return;
    const BoxShape bx(axis, boxMin, boxMax, tol_);
    // The apexes' bounding box and magnitude.
    const size_t blocks = (n + 15) / 16;
    double all[6] = {HUGE_VAL, HUGE_VAL, HUGE_VAL, -HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    for (size_t k = 0; k < n; ++k) {
        const double p[3] = {x[k], y[k], z[k]};
        for (int c = 0; c < 3; ++c) all[c] = std::min(all[c], p[c]), all[3 + c] = std::max(all[3 + c], p[c]);
    }
    double apexScale = 0;
    for (int c = 0; c < 6; ++c) apexScale = std::max(apexScale, std::fabs(all[c]));
    // Each triangle against every apex, a stage of planes at a time (TrianglePlanes): a stage's
    // planes against the apexes' box (most triangles are done there), then against the apexes
    // still left, 16 at a time side by side; the next stage only while some are left.
    PlaneList planes;
    std::vector<uint16_t> masks(blocks), every(blocks);  // every: each apex (set before a triangle's first vector test)
    for (size_t b = 0; b < blocks; ++b) every[b] = uint16_t(n - 16 * b < 16 ? (1u << (n - 16 * b)) - 1 : 0xffffu);
    for (uint32_t leaf = 0; leaf < leaves_.size(); ++leaf)
        for (int k = 0; k < int(leaves_[leaf].count); ++k) {
            const uint32_t tri = leaf * kLeaf + uint32_t(k);
            const TrianglePlanes tp(bx, leaves_[leaf], k, tol_, apexScale);
            planes.clear();
            bool left = true;  // some apex meets every plane so far
            for (int stage = 0; left && tp.stage(stage, planes); ++stage, planes.clear()) {
                bool boxClear = false;
                for (const SepPlane& p : planes) boxClear |= separatesBox(p, all, all + 3, apexScale);
                left = !boxClear;
                if (!left) break;
                if (stage == 0) std::copy(every.begin(), every.end(), masks.begin());
                meet(planes.data(), planes.size(), x, y, z, blocks, masks.data());
                left = false;
                for (size_t b = 0; b < blocks && !left; ++b) left = masks[b] != 0;
            }
            if (!left) continue;
            for (size_t b = 0; b < blocks; ++b)
                for (unsigned m = masks[b]; m; m &= m - 1) meets[2 * (16 * b + size_t(__builtin_ctz(m))) + tri / 64] |= uint64_t(1) << (tri % 64);
        }
}

void ShaftCuller::proveAll(const Receivers& r, const FarEnd* ends, uint32_t cols, std::vector<uint8_t>& proven) const {
    proven.assign(cols, kUnknown);
    if (r.groups == 0 || cols == 0) return;
    // Each column's boxes and far ends, and per group and box the columns that use it.
    const size_t G = size_t(r.groups);
    std::vector<int8_t> boxOf(cols * G, -1);  // -1: the column is not tested
    struct Batch {
        std::vector<uint32_t> columns;
        std::vector<float> x, y, z;
        std::vector<uint64_t> meets;
    };
    Batch batch[kGroups][2];
    std::vector<uint32_t> at(cols * G);  // the column's place in its group's batch
    for (int g = 0; g < r.groups; ++g)
        for (Batch& bt : batch[g]) bt.columns.reserve(cols), bt.x.reserve(cols + 16), bt.y.reserve(cols + 16), bt.z.reserve(cols + 16);
    for (uint32_t j = 0; j < cols; ++j) {
        int box[kGroups];
        double apex[kGroups][3];
        if (!farEnds(r, ends[j].b, ends[j].nb, ends[j].hasNb, box, apex)) continue;
        for (int g = 0; g < r.groups; ++g) {
            Batch& bt = batch[g][box[g]];
            boxOf[j * G + size_t(g)] = int8_t(box[g]);
            at[j * G + size_t(g)] = uint32_t(bt.columns.size());
            bt.columns.push_back(j);
            // The far end is a float sum (farEnds), held exactly (the hidden test reads it back).
            bt.x.push_back(float(apex[g][0])), bt.y.push_back(float(apex[g][1])), bt.z.push_back(float(apex[g][2]));
        }
    }
    for (int g = 0; g < r.groups; ++g)
        for (int k = 0; k < 2; ++k) {
            Batch& bt = batch[g][k];
            const size_t n = bt.columns.size();
            if (n == 0) continue;
            const size_t padded = (n + 15) / 16 * 16;  // the last apex repeated
            bt.x.resize(padded, bt.x.back()), bt.y.resize(padded, bt.y.back()), bt.z.resize(padded, bt.z.back());
            bt.meets.resize(2 * n);
            const Group& gr = r.group[g];
            clearHulls(gr.axis, k ? gr.backMin : gr.frontMin, k ? gr.backMax : gr.frontMax, bt.x.data(), bt.y.data(), bt.z.data(), n,
                       bt.meets.data());
        }
    const uint32_t T = uint32_t(leaves_.size()) * kLeaf;
    std::vector<int32_t> termsAt(size_t(2 * kGroups) * T, -1);  // per group, box and triangle: its HideTerms in terms
    std::vector<HideTerms> terms;
    for (uint32_t j = 0; j < cols; ++j) {
        if (boxOf[j * G] < 0) continue;
        const uint64_t* m[kGroups];
        int blocked = 0;
        for (int g = 0; g < r.groups; ++g) {
            const size_t q = j * G + size_t(g);
            m[g] = batch[g][boxOf[q]].meets.data() + 2 * size_t(at[q]);
            blocked += (m[g][0] | m[g][1]) != 0;
        }
        if (blocked == 0) {
            proven[j] = kVisible;
            continue;
        }
        if (blocked < r.groups) continue;  // a clear group sees the light: not hidden
        // Hidden: each group by one of the triangles that may meet its hull, the one that hid it
        // last tried first (the box's terms for each triangle found once).
        bool hidden = true;
        for (int g = 0; g < r.groups && hidden; ++g) {
            const size_t q = j * G + size_t(g);
            const int k = boxOf[q];
            const Batch& bt = batch[g][k];
            const double apex[3] = {bt.x[at[q]], bt.y[at[q]], bt.z[at[q]]};
            auto tries = [&](uint32_t t) {
                int32_t& slot = termsAt[size_t(2 * g + k) * T + t];
                if (slot < 0) {
                    slot = int32_t(terms.size());
                    terms.emplace_back();
                    hideTerms(t, r.group[g].corners[k], terms.back());
                }
                return hidesCached(t, terms[size_t(slot)], apex, true);
            };
            const uint32_t last = r.lastOccluder[g];
            hidden = last < T && (m[g][last / 64] >> (last % 64) & 1u) && tries(last);
            for (int w = 0; w < 2 && !hidden; ++w)
                for (uint64_t bits = m[g][w]; bits && !hidden; bits &= bits - 1) {
                    const uint32_t t = uint32_t(64 * w + __builtin_ctzll(bits));
                    if (t != last && tries(t)) hidden = true, r.lastOccluder[g] = t;
                }
        }
        if (hidden) proven[j] = kHidden;
    }
}

}  // namespace amc
