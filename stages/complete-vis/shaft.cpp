#include "shaft.h"

#include <algorithm>
#include <cmath>

// The traversal's helpers are inlined into each of its clones (else they would run the default
// target's code).
#if defined(__GNUC__)
#define AMC_INLINE inline __attribute__((always_inline))
#else
#define AMC_INLINE inline
#endif

namespace amc {

namespace {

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
    if (n) build(idx, 0, uint32_t(n), s, box);
    else nodes_.push_back(Node{{0, 0, 0}, {-1, -1, -1}, 0, true});  // a box of negative size: nothing to meet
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
        // The origins as the ray set-up computes them (setupPacket, Scene::offset), then in the frame.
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
    return r;
}

ShaftCuller::Proof ShaftCuller::classify(const Receivers& r, const float b[3], const float nb[3], bool hasNb) const {
    if (r.groups == 0) return kUnknown;
    const double* boxMin[kGroups];
    const double* boxMax[kGroups];
    double apex[kGroups][3];
    for (int g = 0; g < r.groups; ++g) {
        // Which side every ray of the group leaves its receiver from: the sign of
        // dot(n_i, b - a_i), bounded over the group by its normals' and dot(n_i, a_i)'s ranges.
        // Unproven when it may differ between rows, or lies within the tolerance of 0 (where
        // rounding picks the side).
        const Group& gr = r.group[g];
        double lo = -gr.cMax, hi = -gr.cMin;
        addDotRange(gr.nMin, gr.nMax, b, &lo, &hi);
        if (lo > tol_) boxMin[g] = gr.frontMin, boxMax[g] = gr.frontMax;
        else if (hi < -tol_) boxMin[g] = gr.backMin, boxMax[g] = gr.backMax;
        else return kUnknown;
        // The far end: the representative offset to the side of the group's receivers, the
        // same for all of them.
        if (hasNb) {
            double nbb = 0, alo = 0, ahi = 0;  // dot(nb, b), and dot(nb, a) over the receiver points
            for (int c = 0; c < 3; ++c) nbb += double(nb[c]) * b[c];
            addDotRange(gr.posMin, gr.posMax, nb, &alo, &ahi);
            float eb;
            if (alo - nbb > tol_) eb = float(eps_);
            else if (ahi - nbb < -tol_) eb = -float(eps_);
            else return kUnknown;
            for (int c = 0; c < 3; ++c) apex[g][c] = double(b[c] + eb * nb[c]);
        } else {
            for (int c = 0; c < 3; ++c) apex[g][c] = b[c];
        }
    }
    int blocked = 0;
    for (; blocked < r.groups; ++blocked)
        if (!hullClear(r.group[blocked].axis, boxMin[blocked], boxMax[blocked], apex[blocked], &r.lastBlocker[blocked], &r.leavesTested)) break;
    if (blocked == r.groups) return kVisible;
    // Hidden: each group by one triangle, tried among the one that hid it last and those of the
    // leaf that blocked its hull (the blocked group's from the test above; the others' from
    // earlier columns, as their tests stopped at the first blocked group).
    for (int g = 0; g < r.groups; ++g) {
        const Group& gr = r.group[g];
        bool hidden = r.lastOccluder[g] < leaves_.size() * kLeaf && hides(r.lastOccluder[g], gr.axis, boxMin[g], boxMax[g], apex[g]);
        const uint32_t leaf = r.lastBlocker[g];
        for (int k = 0; !hidden && leaf < leaves_.size() && k < int(leaves_[leaf].count); ++k)
            if (hides(leaf * kLeaf + uint32_t(k), gr.axis, boxMin[g], boxMax[g], apex[g])) {
                hidden = true;
                r.lastOccluder[g] = leaf * kLeaf + uint32_t(k);
            }
        if (!hidden) return kUnknown;
    }
    return kHidden;
}

// True when every segment from the box (frame coordinates) to the apex crosses triangle tri
// (leaf * kLeaf + lane) inside it, by more than the tolerance, and farther than the ray offset
// plus the tolerance from the apex (a shadow ray stops the offset short of its end): the box and
// the apex on opposite sides of the triangle's plane, and the hull's cross-section there, the
// convex hull of the box corners' central projections from the apex, inside the triangle.
bool ShaftCuller::hides(uint32_t tri, const double axis[3][3], const double boxMin[3], const double boxMax[3], const double apex[3]) const {
    const Leaf& lf = leaves_[tri / kLeaf];
    const int k = int(tri % kLeaf);
    const double n[3] = {lf.n[0][k], lf.n[1][k], lf.n[2][k]};
    if (n[0] == 0 && n[1] == 0 && n[2] == 0) return false;  // degenerate
    const double sa = dot3(n, apex) - lf.d[k];
    if (!(std::fabs(sa) > eps_ + tol_)) return false;
    double v[3][3];
    for (int q = 0; q < 3; ++q)
        for (int c = 0; c < 3; ++c) v[q][c] = lf.v[q][c][k];
    double inward[3][3], off[3];  // the edges' inward normals (unit) and offsets
    for (int e = 0; e < 3; ++e) {
        double ed[3];
        for (int c = 0; c < 3; ++c) ed[c] = v[(e + 1) % 3][c] - v[e][c];
        cross3(n, ed, inward[e]);
        const double l = std::sqrt(dot3(inward[e], inward[e]));
        if (!(l > 0)) return false;
        for (int c = 0; c < 3; ++c) inward[e][c] /= l;
        off[e] = dot3(inward[e], v[e]);
    }
    for (int corner = 0; corner < 8; ++corner) {
        double p[3] = {0, 0, 0};
        for (int a = 0; a < 3; ++a) {
            const double t = (corner >> a) & 1 ? boxMax[a] : boxMin[a];
            for (int c = 0; c < 3; ++c) p[c] += t * axis[a][c];
        }
        const double sp = dot3(n, p) - lf.d[k];
        if (!(sp * sa < 0 && std::fabs(sp) > tol_)) return false;  // on the apex's side, or too near the plane
        const double t = sa / (sa - sp);  // from the apex toward the corner, to the plane
        double x[3];
        for (int c = 0; c < 3; ++c) x[c] = apex[c] + t * (p[c] - apex[c]);
        for (int e = 0; e < 3; ++e)
            if (!(dot3(inward[e], x) - off[e] > tol_)) return false;
    }
    return true;
}

namespace {

// The planes through the box's silhouette edges and the apex (silhouetteEdges, in the frame).
// Planes that come out degenerate are left out (a looser hull, never a wrong one).
void silhouettePlanes(Hull& hu) {
    const double *boxMin = hu.boxMin, *boxMax = hu.boxMax, *al = hu.al, *cl = hu.cl, *h = hu.h;
    const double(*axis)[3] = hu.axis;
    HullPlanes& pl = hu.planes;
    for (int p = 0; p < 8; ++p) pl.n[0][p] = pl.n[1][p] = pl.n[2][p] = pl.d[p] = 0, pl.tol[p] = HUGE_VAL;
    int np = 0;
    int region = 0;
    for (int q = 2; q >= 0; --q) region = 3 * region + (al[q] < boxMin[q] ? 0 : al[q] > boxMax[q] ? 2 : 1);
    const EdgeList& edges = silhouetteEdges().byRegion[region];
    for (int k = 0; k < edges.count; ++k) {
        // The edge runs along axis a3 through the corner q of the faces (a1, s1), (a2, s2): the
        // plane through it and the apex holds the a3 axis, so that its normal is the
        // perpendicular, in the (a1, a2) plane, of the apex's offset f from q.
        const Edge& ed = edges.edge[k];
        const double q1 = ed.s1 ? boxMax[ed.a1] : boxMin[ed.a1], q2 = ed.s2 ? boxMax[ed.a2] : boxMin[ed.a2];
        const double f1 = al[ed.a1] - q1, f2 = al[ed.a2] - q2;
        double n1 = f2, n2 = -f1;
        const double n2sum = n1 * n1 + n2 * n2;
        if (!(n2sum > 0)) continue;  // the apex on the edge's line
        // Oriented so that the box lies on the side n.x <= d; a plane the box straddles
        // (rounding in a near-degenerate case) bounds nothing: left out.
        const double sc = n1 * (cl[ed.a1] - q1) + n2 * (cl[ed.a2] - q2), r = std::fabs(n1) * h[ed.a1] + std::fabs(n2) * h[ed.a2];
        const double len = std::sqrt(n2sum);
        if (std::fabs(sc) + 1e-9 * len * (std::fabs(q1) + std::fabs(q2) + h[ed.a1] + h[ed.a2]) < r) continue;
        if (sc > 0) n1 = -n1, n2 = -n2;
        for (int q = 0; q < 3; ++q) pl.n[q][np] = n1 * axis[ed.a1][q] + n2 * axis[ed.a2][q];
        pl.d[np] = n1 * q1 + n2 * q2;
        pl.tol[np] = hu.tol * len;
        ++np;
    }
    hu.planesReady = true;
}

// Which of a leaf's triangles no simple plane separates from the hull: bit k set for lane k.
// Tested: the hull's bounding box, and the triangle's own plane, with the box and the apex on
// one side of it.
AMC_INLINE unsigned unseparated(const ShaftCuller::Leaf& lf, const Hull& hu) {
    int keep[8];  // a lane at a time, with no branch: a loop the compiler vectorizes
    const double(*tn)[8] = lf.n;
    for (int k = 0; k < 8; ++k) {
        const double sc = tn[0][k] * hu.c[0] + tn[1][k] * hu.c[1] + tn[2][k] * hu.c[2] - lf.d[k];
        double r = 0;
        for (int a = 0; a < 3; ++a) r += hu.h[a] * std::fabs(tn[0][k] * hu.axis[a][0] + tn[1][k] * hu.axis[a][1] + tn[2][k] * hu.axis[a][2]);
        const double sa = tn[0][k] * hu.apex[0] + tn[1][k] * hu.apex[1] + tn[2][k] * hu.apex[2] - lf.d[k];
        const bool out = (lf.hi[0][k] < hu.lo[0]) | (lf.lo[0][k] > hu.hi[0]) | (lf.hi[1][k] < hu.lo[1]) | (lf.lo[1][k] > hu.hi[1]) |
                         (lf.hi[2][k] < hu.lo[2]) | (lf.lo[2][k] > hu.hi[2]) | (std::min(sc - r, sa) > hu.tol) | (std::max(sc + r, sa) < -hu.tol);
        keep[k] = out ? 0 : 1;
    }
    unsigned mask = 0;
    for (int k = 0; k < 8; ++k) mask |= unsigned(keep[k]) << k;
    return mask;
}

// True when a plane separates triangle lane k of the leaf: its three corners beyond it.
AMC_INLINE bool planesSeparate(const ShaftCuller::Leaf& lf, int k, const HullPlanes& pl) {
    int sep = 0;
    for (int p = 0; p < 8; ++p) {
        double s = HUGE_VAL;
        for (int q = 0; q < 3; ++q) s = std::min(s, pl.n[0][p] * lf.v[q][0][k] + pl.n[1][p] * lf.v[q][1][k] + pl.n[2][p] * lf.v[q][2][k]);
        sep |= s - pl.d[p] > pl.tol[p];
    }
    return sep != 0;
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

AMC_INLINE bool leafBlocks(const ShaftCuller::Leaf& lf, Hull& hu) {
    for (unsigned m = unseparated(lf, hu); m; m &= m - 1) {
        if (!hu.planesReady) silhouettePlanes(hu);
        if (!planesSeparate(lf, __builtin_ctz(m), hu.planes)) return true;
    }
    return false;
}

// The hull against the tree, depth first: a node outside the hull's bounding box, or an inner
// node beyond one of its planes (once a triangle has needed them), is skipped; a leaf's triangles are tested side by side, and those left against
// the planes. Returns 1 when the hull is clear, 0 when a triangle may meet it (*blocker set to
// its leaf), or when more than maxLeaves leaves would be tested; *visited: the leaves tested.
// Cloned for AVX-512 and AVX2.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
int traverse(const ShaftCuller::Node* nodes, const ShaftCuller::Leaf* leaves, size_t leafCount, Hull& hu, uint32_t* blocker,
             int maxLeaves, int* visitedOut) {
    int& visited = *visitedOut;
    if (blocker && *blocker < leafCount) {
        ++visited;
        if (leafBlocks(leaves[*blocker], hu)) return 0;
    }
    uint32_t stack[64];
    int sp = 0, tree = 0;  // tree: the leaves of the tree tested
    stack[sp++] = 0;
    while (sp) {
        const uint32_t at = stack[--sp];
        const ShaftCuller::Node& nd = nodes[at];
        bool out = false;
        for (int q = 0; q < 3; ++q) out |= (nd.c[q] + nd.h[q] < hu.lo[q]) | (nd.c[q] - nd.h[q] > hu.hi[q]);
        if (out) continue;
        if (!nd.leaf) {
            if (hu.planesReady && planesCull(nd, hu.planes)) continue;
            if (sp + 2 > 64) return 0;  // deeper than a median split of 2^31 triangles
            stack[sp++] = nd.index;  // right
            stack[sp++] = at + 1;    // left
            continue;
        }
        if (++tree > maxLeaves) return 0;
        ++visited;
        if (leafBlocks(leaves[nd.index], hu)) {
            if (blocker) *blocker = nd.index;
            return 0;
        }
    }
    return 1;
}

}  // namespace

bool ShaftCuller::hullClear(const double axis[3][3], const double boxMin[3], const double boxMax[3], const double apex[3],
                            uint32_t* blocker, uint64_t* leaves) const {
    Hull hu;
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
    const bool clear = traverse(nodes_.data(), leaves_.data(), leaves_.size(), hu, blocker, kMaxLeaves, &visited) != 0;
    if (leaves) *leaves += uint64_t(visited);
    return clear;
}

}  // namespace amc
