#include "cluster.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "../lib/cli.h"
#include "../lib/sampling.h"

namespace amc {

namespace {

bool isOmni(const AmcVpl& v) { return AMC_VPL_OMNI(v.kind); }
float weight(const float* p) { return p[0] + p[1] + p[2]; }

// The largest eigenvector of a symmetric 6x6 matrix, by power iteration from a fixed start.
std::array<double, 6> principalAxis(const double C[6][6]) {
    std::array<double, 6> v = {1, 0.9, 0.8, 0.7, 0.6, 0.5};
    for (int it = 0; it < 32; ++it) {
        std::array<double, 6> w{};
        for (int i = 0; i < 6; ++i)
            for (int j = 0; j < 6; ++j) w[i] += C[i][j] * v[j];
        double n = 0;
        for (double x : w) n += x * x;
        n = std::sqrt(n);
        if (!(n > 0)) return v;
        for (int i = 0; i < 6; ++i) v[i] = w[i] / n;
    }
    return v;
}

struct Builder {
    const std::vector<AmcVpl>& vpls;
    float scale;
    LightTree tree;

    void point(uint32_t i, double p[6]) const {
        const AmcVpl& v = vpls[i];
        for (int k = 0; k < 3; ++k) {
            p[k] = v.pos[k];
            p[3 + k] = double(v.normal[k]) * scale;
        }
    }

    // Splits order[b, e) in two non-empty parts; returns the split position.
    size_t split(size_t b, size_t e) {
        auto first = tree.order.begin() + b, last = tree.order.begin() + e;
        // Omni lights and oriented VPLs apart first: their bounds differ.
        size_t omni = 0;
        for (size_t i = b; i < e; ++i) omni += isOmni(vpls[tree.order[i]]);
        if (omni && omni < e - b) {
            std::stable_partition(first, last, [&](uint32_t i) { return isOmni(vpls[i]); });
            return b + omni;
        }
        double mean[6] = {}, C[6][6] = {};
        for (size_t i = b; i < e; ++i) {
            double p[6];
            point(tree.order[i], p);
            for (int k = 0; k < 6; ++k) mean[k] += p[k];
        }
        double n = double(e - b);
        for (double& m : mean) m /= n;
        for (size_t i = b; i < e; ++i) {
            double p[6];
            point(tree.order[i], p);
            for (int r = 0; r < 6; ++r)
                for (int c = r; c < 6; ++c) C[r][c] += (p[r] - mean[r]) * (p[c] - mean[c]);
        }
        for (int r = 0; r < 6; ++r)
            for (int c = 0; c < r; ++c) C[r][c] = C[c][r];
        std::array<double, 6> axis = principalAxis(C);
        auto proj = [&](uint32_t i) {
            double p[6], s = 0;
            point(i, p);
            for (int k = 0; k < 6; ++k) s += (p[k] - mean[k]) * axis[k];
            return s;
        };
        auto m = std::stable_partition(first, last, [&](uint32_t i) { return proj(i) < 0.0; });
        size_t left = size_t(m - first);
        if (left == 0 || left == e - b) {
            // Every projection equal (coincident VPLs): halve by index order.
            std::sort(first, last);
            left = (e - b) / 2;
        }
        return b + left;
    }

    // Top-down: ranges are split in place. Node `node` holds order[b, e), and its descendants take
    // the indices [next, next + 2 (e - b) - 2): its children next and next + 1, then the first
    // child's descendants, then the second's. That is the numbering of a depth-first build, so a
    // subtree's indices are known before it is built: large ranges are built in parallel (their
    // splits, each a function of its range alone, are the same on any thread count), smaller ones
    // and deep chains of lopsided splits one after the other with an explicit stack.
    static constexpr size_t kParallelVpls = 4096;
    static constexpr int kParallelDepth = 48;
    // Sets node's range of order[b, e) and, unless it holds one VPL, splits it, its children at
    // next and next + 1. Returns the split position (b for a leaf).
    size_t splitNodeAt(uint32_t node, size_t b, size_t e, uint32_t next) {
        AmcLightNode& nd = tree.nodes[node];
        nd.firstVpl = uint32_t(b);
        nd.vplCount = uint32_t(e - b);
        nd.child0 = nd.child1 = AMC_NO_CHILD;
        if (e - b == 1) return b;
        const size_t m = split(b, e);
        nd.child0 = next;
        nd.child1 = next + 1;
        return m;
    }
    void splitDown(uint32_t node, size_t b, size_t e, uint32_t next, int depth) {
        if (e - b < kParallelVpls || depth >= kParallelDepth) return splitSerial(node, b, e, next);
        const size_t m = splitNodeAt(node, b, e, next);
        tbb::parallel_invoke([&] { splitDown(next, b, m, next + 2, depth + 1); },
                             [&] { splitDown(next + 1, m, e, next + 2 * uint32_t(m - b), depth + 1); });
    }
    void splitSerial(uint32_t node, size_t b, size_t e, uint32_t next) {
        struct Task { uint32_t node; size_t b, e; };
        std::vector<Task> stack;
        stack.push_back({node, b, e});
        while (!stack.empty()) {
            Task t = stack.back();
            stack.pop_back();
            const size_t m = splitNodeAt(t.node, t.b, t.e, next);
            if (m == t.b) continue;  // a leaf
            stack.push_back({next + 1, m, t.e});
            stack.push_back({next, t.b, m});
            next += 2;
        }
    }

    // Node k's bounds, intensity, cone and representative, from its children's (or its VPL's).
    void finishNode(size_t k, uint64_t seed) {
        AmcLightNode& nd = tree.nodes[k];
        nd.pad0 = 0;
        nd.pad1 = nd.pad2 = 0;
        if (nd.child0 == AMC_NO_CHILD) {
            uint32_t vi = tree.order[nd.firstVpl];
            const AmcVpl& v = vpls[vi];
            for (int c = 0; c < 3; ++c) {
                nd.bmin[c] = nd.bmax[c] = v.pos[c];
                nd.intensity[c] = v.power[c];
                nd.coneAxis[c] = isOmni(v) ? 0.0f : v.normal[c];
            }
            nd.coneCos = isOmni(v) ? -1.0f : 1.0f;
            setRepresentative(nd, vi);
            return;
        }
        const AmcLightNode& a = tree.nodes[nd.child0];
        const AmcLightNode& b = tree.nodes[nd.child1];
        for (int c = 0; c < 3; ++c) {
            nd.bmin[c] = std::min(a.bmin[c], b.bmin[c]);
            nd.bmax[c] = std::max(a.bmax[c], b.bmax[c]);
            nd.intensity[c] = a.intensity[c] + b.intensity[c];
        }
        // Normal cone: the children's axes averaged, half-angle covering both cones.
        if (a.coneCos < -0.5f || b.coneCos < -0.5f) {
            nd.coneCos = -1.0f;
            nd.coneAxis[0] = nd.coneAxis[1] = nd.coneAxis[2] = 0.0f;
        } else {
            double ax[3], len = 0;
            for (int c = 0; c < 3; ++c) {
                ax[c] = double(a.coneAxis[c]) + b.coneAxis[c];
                len += ax[c] * ax[c];
            }
            len = std::sqrt(len);
            if (len < 1e-6) {
                nd.coneCos = -1.0f;
                nd.coneAxis[0] = nd.coneAxis[1] = nd.coneAxis[2] = 0.0f;
            } else {
                double half = 0;
                for (const AmcLightNode* ch : {&a, &b}) {
                    double d = 0;
                    for (int c = 0; c < 3; ++c) d += ax[c] / len * ch->coneAxis[c];
                    double ang = std::acos(std::max(-1.0, std::min(1.0, d))) + std::acos(std::max(-1.0f, std::min(1.0f, ch->coneCos)));
                    half = std::max(half, ang);
                }
                for (int c = 0; c < 3; ++c) nd.coneAxis[c] = float(ax[c] / len);
                nd.coneCos = half >= 3.14159265 ? -1.0f : float(std::cos(half));
            }
        }
        // Representative: a child's, with probability proportional to its intensity; the
        // root's is thus a VPL drawn in proportion to its intensity.
        float wa = weight(a.intensity), wb = weight(b.intensity);
        Rng rng(seed, k);
        float u = rng.uniform();
        setRepresentative(nd, (wa + wb > 0 ? u * (wa + wb) < wa : u < 0.5f) ? a.representative : b.representative);
    }
    void setRepresentative(AmcLightNode& nd, uint32_t vi) const {
        const AmcVpl& r = vpls[vi];
        nd.representative = vi;
        nd.repKind = r.kind;
        for (int c = 0; c < 3; ++c) {
            nd.repPos[c] = r.pos[c];
            nd.repNormal[c] = r.normal[c];
        }
    }
    // Bottom-up (children before their parent) over a subtree of `count` VPLs whose descendants
    // take the indices [next, next + 2 count - 2): each node depends on its children alone (and its
    // index), so subtrees are finished in parallel, as splitDown built them.
    void finishUp(uint32_t node, uint32_t next, size_t count, int depth, uint64_t seed) {
        if (count < kParallelVpls || depth >= kParallelDepth) {
            for (size_t k = next + 2 * count - 2; k-- > next;) finishNode(k, seed);
        } else {
            const uint32_t c0 = tree.nodes[node].child0, c1 = tree.nodes[node].child1;
            const uint32_t m = tree.nodes[c0].vplCount;
            tbb::parallel_invoke([&] { finishUp(c0, next + 2, m, depth + 1, seed); },
                                 [&] { finishUp(c1, next + 2 * m, count - m, depth + 1, seed); });
        }
        finishNode(node, seed);
    }

    void build(uint64_t seed) {
        size_t n = vpls.size();
        tree.order.resize(n);
        for (uint32_t i = 0; i < n; ++i) tree.order[i] = i;
        tree.nodes.assign(2 * n - 1, AmcLightNode{});
        splitDown(0, 0, n, 1, 0);
        finishUp(0, 1, n, 0, seed);
    }
};

float boxDistance2(const float* amin, const float* amax, const std::array<float, 3>& bmin, const std::array<float, 3>& bmax) {
    float d2 = 0;
    for (int c = 0; c < 3; ++c) {
        float g = std::max({0.0f, amin[c] - bmax[c], bmin[c] - amax[c]});
        d2 += g * g;
    }
    return d2;
}

// Upper bound of the cosine between a cone (axis, cos half-angle, and that angle) and any
// direction from the centre region `from` (radius rf) to region `to` (radius rt): direction d =
// to - from.
float coneCosBound(const float axis[3], float coneCos, float coneAngle, const double d[3], double spread) {
    if (coneCos < -0.5f) return 1.0f;
    double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (len <= spread || len <= 0) return 1.0f;
    double c = (axis[0] * d[0] + axis[1] * d[1] + axis[2] * d[2]) / len;
    double angle = std::acos(std::max(-1.0, std::min(1.0, c)));
    double slack = coneAngle + std::asin(std::min(1.0, spread / len));
    double a = angle - slack;
    if (a <= 0) return 1.0f;
    if (a >= 1.5707963) return 0.0f;
    return float(std::cos(a));
}

float coneAngleOf(float coneCos) { return std::acos(std::max(-1.0f, std::min(1.0f, coneCos))); }

// A box's centre and its diagonal, squared and not, in doubles (the bound's terms of a node's
// box and of a slice's).
void boxTerms(const float* bmin, const float* bmax, double centre[3], double& diagonal2, double& diagonal) {
    diagonal2 = 0;
    for (int c = 0; c < 3; ++c) {
        centre[c] = 0.5 * (double(bmin[c]) + bmax[c]);
        diagonal2 += (double(bmax[c]) - bmin[c]) * (double(bmax[c]) - bmin[c]);
    }
    diagonal = std::sqrt(diagonal2);
}

LightTree::Bound boundOf(const AmcLightNode& n) {
    LightTree::Bound b;
    b.intensity = double(n.intensity[0]) + n.intensity[1] + n.intensity[2];
    boxTerms(n.bmin, n.bmax, b.centre, b.diagonal2, b.diagonal);
    for (int c = 0; c < 3; ++c) b.bmin[c] = n.bmin[c], b.bmax[c] = n.bmax[c], b.coneAxis[c] = n.coneAxis[c];
    b.coneCos = n.coneCos;
    b.coneAngle = coneAngleOf(n.coneCos);
    b.child0 = n.child0, b.child1 = n.child1;
    return b;
}

// What nodeErrorBound reads of the slice, found once per cut.
struct SliceBound {
    double centre[3], diagonal2, diagonal;
    std::array<float, 3> bmin, bmax;
    float meanNormal[3];
    float coneCos, coneAngle;
    double floor2;  // dmin^2
};

SliceBound sliceBoundOf(const Slice& s, float sliceConeCos, float dmin) {
    SliceBound b;
    boxTerms(s.bmin.data(), s.bmax.data(), b.centre, b.diagonal2, b.diagonal);
    for (int c = 0; c < 3; ++c) b.meanNormal[c] = s.meanNormal[c];
    b.bmin = s.bmin, b.bmax = s.bmax;
    b.coneCos = sliceConeCos;
    b.coneAngle = coneAngleOf(sliceConeCos);
    b.floor2 = double(dmin) * dmin;
    return b;
}

// I x G_ub: intensity x (VPL cosine bound) x (receiver cosine bound) / max(d_min_box, d_min)^2.
double errorBound(const LightTree::Bound& n, const SliceBound& s) {
    const double I = n.intensity;
    if (I <= 0) return 0;
    double d[3];
    for (int c = 0; c < 3; ++c) d[c] = s.centre[c] - n.centre[c];  // light toward receivers
    double spread = 0.5 * (n.diagonal + s.diagonal);
    float cl = coneCosBound(n.coneAxis, n.coneCos, n.coneAngle, d, spread);
    double back[3] = {-d[0], -d[1], -d[2]};
    float cr = coneCosBound(s.meanNormal, s.coneCos, s.coneAngle, back, spread);
    double d2 = boxDistance2(n.bmin, n.bmax, s.bmin, s.bmax);
    double floor2 = std::max(s.floor2, 1e-12 * (n.diagonal2 + s.diagonal2 + 1e-30));
    return I * cl * cr / std::max(d2, floor2);
}

}  // namespace

Json clusterParameters(const ClusterOptions& o) {
    return {{"clusters", o.clusters}, {"error", o.error}, {"normal_scale", o.normalScale}, {"seed", o.seed}};
}

LightTree buildLightTree(const std::vector<AmcVpl>& vpls, float normalScale, uint64_t seed) {
    if (vpls.empty()) throw std::runtime_error("no VPLs to cluster");
    Builder b{vpls, normalScale, {}};
    b.build(seed);
    b.tree.bounds = lightTreeBounds(b.tree.nodes);
    return std::move(b.tree);
}

double nodeErrorBound(const AmcLightNode& n, const Slice& s, float sliceConeCos, float dmin) {
    return errorBound(boundOf(n), sliceBoundOf(s, sliceConeCos, dmin));
}

std::vector<LightTree::Bound> lightTreeBounds(const std::vector<AmcLightNode>& nodes) {
    std::vector<LightTree::Bound> b(nodes.size());
    tbb::parallel_for(size_t(0), nodes.size(), size_t(4096), [&](size_t k) {
        for (size_t i = k; i < std::min(nodes.size(), k + 4096); ++i) b[i] = boundOf(nodes[i]);
    });
    return b;
}

float sliceNormalCone(const ReceiverShapes& rcv, const Slice& s) {
    float coneCos = 1.0f;
    for (uint32_t i : s.receivers) {
        const float* n = rcv.shapes[i].normal;
        coneCos = std::min(coneCos, n[0] * s.meanNormal[0] + n[1] * s.meanNormal[1] + n[2] * s.meanNormal[2]);
    }
    return coneCos;
}

double nodeIlluminationEstimate(const AmcLightNode& n, const Slice& s, float dmin) {
    double d2 = 0;
    for (int c = 0; c < 3; ++c) {
        double g = 0.5 * (double(n.bmin[c]) + n.bmax[c]) - s.centroid[c];
        d2 += g * g;
    }
    return (double(n.intensity[0]) + n.intensity[1] + n.intensity[2]) / std::max(d2, double(dmin) * dmin + 1e-12);
}

std::vector<uint32_t> sliceCut(const LightTree& t, const Slice& s, float sliceConeCos, float dmin, const ClusterOptions& o) {
    std::vector<LightTree::Bound> own;
    if (t.bounds.size() != t.nodes.size()) own = lightTreeBounds(t.nodes);
    const LightTree::Bound* nodes = own.empty() ? t.bounds.data() : own.data();
    const SliceBound sb = sliceBoundOf(s, sliceConeCos, dmin);
    // The nodes to refine, largest bound first (ties: the lower index first), in a binary heap:
    // refining the top replaces it by its first child and adds the second, one sift down and one
    // sift up where popping and pushing both would take three. The order is total, so the
    // nodes are refined in the same order whatever the heap's layout.
    struct Item {
        double err;
        uint32_t node;
    };
    auto before = [](const Item& a, const Item& b) { return a.err > b.err || (a.err == b.err && a.node < b.node); };
    std::vector<Item> heap;
    heap.reserve(std::min<size_t>(t.nodes.size(), size_t(o.clusters) + 1));
    auto siftDown = [&](size_t i) {
        const size_t n = heap.size();
        const Item x = heap[i];
        for (;;) {
            size_t c = 2 * i + 1;
            if (c >= n) break;
            if (c + 1 < n && before(heap[c + 1], heap[c])) ++c;
            if (!before(heap[c], x)) break;
            heap[i] = heap[c];
            i = c;
        }
        heap[i] = x;
    };
    auto push = [&](Item x) {
        size_t i = heap.size();
        heap.push_back(x);
        while (i > 0 && before(x, heap[(i - 1) / 2])) {
            heap[i] = heap[(i - 1) / 2];
            i = (i - 1) / 2;
        }
        heap[i] = x;
    };
    auto pop = [&] {
        heap[0] = heap.back();
        heap.pop_back();
        if (!heap.empty()) siftDown(0);
    };
    std::vector<uint32_t> done;  // leaves and nodes no longer refined
    heap.push_back({errorBound(nodes[0], sb), 0});
    size_t size = 1;
    // The slice's estimated illumination (--error only).
    auto estimate = [&](uint32_t k) { return nodeIlluminationEstimate(t.nodes[k], s, dmin); };
    const bool byError = o.error > 0;
    double est = byError ? estimate(0) : 0;
    const size_t cap = byError ? t.nodes.size() : o.clusters;
    while (!heap.empty() && size < cap) {
        const Item top = heap[0];
        const LightTree::Bound& n = nodes[top.node];
        if (byError && top.err < o.error * est) break;
        if (n.child0 == AMC_NO_CHILD) {
            done.push_back(top.node);
            pop();
            continue;
        }
        if (byError) est -= estimate(top.node);
        heap[0] = {errorBound(nodes[n.child0], sb), n.child0};
        siftDown(0);
        push({errorBound(nodes[n.child1], sb), n.child1});
        if (byError) est += estimate(n.child0), est += estimate(n.child1);
        ++size;
    }
    for (const Item& i : heap) done.push_back(i.node);
    // In index order: a bit per node of the tree, read a word at a time (a sort of the cut's
    // thousand indices took longer).
    std::vector<uint64_t> in((t.nodes.size() + 63) / 64, 0);
    for (uint32_t k : done) in[k / 64] |= uint64_t(1) << (k % 64);
    size_t n = 0;
    for (size_t w = 0; w < in.size(); ++w)
        for (uint64_t m = in[w]; m; m &= m - 1) done[n++] = uint32_t(64 * w + size_t(__builtin_ctzll(m)));
    return done;
}

CutFile clusterLights(const VplFile& vpls, const ReceiverFile& rcv, const SliceFile& slices, const ClusterOptions& o) {
    return clusterLights(vpls, receiverShapes(rcv), slices, o);
}

CutFile clusterLights(const VplFile& vpls, const ReceiverShapes& rcv, const SliceFile& slices, const ClusterOptions& o) {
    if (o.clusters == 0) throw UsageError("--clusters must be at least 1");
    LightTree tree = buildLightTree(vpls.vpls, o.normalScale * rcv.sceneRadius, o.seed);
    CutFile f;
    f.vplsId = vpls.info.id;
    f.slicesId = slices.info.id;
    f.vplCount = vpls.vpls.size();
    f.cuts.resize(slices.slices.size());
    Progress progress("slice cuts", slices.slices.size());
    tbb::parallel_for(size_t(0), slices.slices.size(), [&](size_t k) {
        const Slice& s = slices.slices[k];
        f.cuts[k] = sliceCut(tree, s, sliceNormalCone(rcv, s), vpls.clampDistance, o);
        progress.add(1);
    });
    progress.done();
    f.nodes = std::move(tree.nodes);
    f.vplOrder = std::move(tree.order);
    Json params = clusterParameters(o);
    std::vector<InputRef> inputs = {{"vpls", vpls.info.id}, {"receivers", rcv.info.id}, {"slices", slices.info.id}};
    f.info.id = lineageId(Kind::Cuts, params, inputIds(inputs));
    f.info.meta = makeMeta("cluster", params, inputs);
    return f;
}

}  // namespace amc
