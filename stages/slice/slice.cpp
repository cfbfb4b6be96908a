#include "slice.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "../lib/cli.h"

namespace amc {

namespace {

using Point6 = std::array<float, 6>;

// Splits [begin, end) of idx on the widest of the 6 dimensions at its midpoint; when that
// leaves a child empty or below an eighth of the parent, splits at the median instead.
// Returns the split position.
size_t splitNode(const std::vector<Point6>& pts, std::vector<uint32_t>& idx, size_t begin, size_t end) {
    Point6 lo, hi;
    lo.fill(INFINITY);
    hi.fill(-INFINITY);
    for (size_t i = begin; i < end; ++i)
        for (int d = 0; d < 6; ++d) {
            lo[d] = std::min(lo[d], pts[idx[i]][d]);
            hi[d] = std::max(hi[d], pts[idx[i]][d]);
        }
    int dim = 0;
    for (int d = 1; d < 6; ++d)
        if (hi[d] - lo[d] > hi[dim] - lo[dim]) dim = d;
    float mid = 0.5f * (lo[dim] + hi[dim]);
    auto first = idx.begin() + begin, last = idx.begin() + end;
    auto m = std::stable_partition(first, last, [&](uint32_t i) { return pts[i][dim] < mid; });
    size_t n = end - begin, left = size_t(m - first);
    size_t tiny = std::max<size_t>(1, n / 8);
    if (left < tiny || n - left < tiny) {
        // Median by index order: sort this range along dim, ties by receiver index (deterministic).
        std::sort(first, last, [&](uint32_t a, uint32_t b) {
            return pts[a][dim] < pts[b][dim] || (pts[a][dim] == pts[b][dim] && a < b);
        });
        left = n / 2;
    }
    return begin + left;
}

// Orders [begin, end) in kd-tree order, down to leaves of at most 4 receivers.
void kdOrder(const std::vector<Point6>& pts, std::vector<uint32_t>& idx, size_t begin, size_t end) {
    if (end - begin <= 4) return;
    size_t m = splitNode(pts, idx, begin, end);
    kdOrder(pts, idx, begin, m);
    kdOrder(pts, idx, m, end);
}

// Appends the slices of [begin, end) to out, in kd-tree order. A large range's two halves are
// built in parallel, the second's slices gathered apart and appended after the first's: each
// split is a function of its range alone, so the slices and their order are the same on any
// thread count. (Every split leaves each child at least an eighth of its parent: the depth is
// logarithmic.)
constexpr size_t kParallelReceivers = 16384;
void buildSlices(const std::vector<Point6>& pts, std::vector<uint32_t>& idx, size_t begin, size_t end, uint32_t size,
                 std::vector<std::pair<size_t, size_t>>& out) {
    if (end - begin <= size) {
        kdOrder(pts, idx, begin, end);
        out.push_back({begin, end});
        return;
    }
    size_t m = splitNode(pts, idx, begin, end);
    if (end - begin < kParallelReceivers) {
        buildSlices(pts, idx, begin, m, size, out);
        buildSlices(pts, idx, m, end, size, out);
        return;
    }
    std::vector<std::pair<size_t, size_t>> second;
    tbb::parallel_invoke([&] { buildSlices(pts, idx, begin, m, size, out); }, [&] { buildSlices(pts, idx, m, end, size, second); });
    out.insert(out.end(), second.begin(), second.end());
}

}  // namespace

Json sliceParameters(const SliceOptions& o) { return {{"size", o.size}, {"normal_weight", o.normalWeight}}; }

SliceFile sliceReceivers(const ReceiverFile& rcv, const SliceOptions& o) { return sliceReceivers(receiverShapes(rcv), o); }

SliceFile sliceReceivers(const ReceiverShapes& rcv, const SliceOptions& o) {
    if (o.size == 0) throw UsageError("--size must be at least 1");
    if (!(o.normalWeight >= 0) || !std::isfinite(o.normalWeight)) throw UsageError("--normal-weight must be a non-negative number");
    float w = o.normalWeight * rcv.sceneRadius;
    std::vector<Point6> pts(rcv.shapes.size());
    std::vector<uint32_t> idx;
    for (uint32_t i = 0; i < rcv.shapes.size(); ++i) {
        const ReceiverShape& r = rcv.shapes[i];
        if (r.flags & AMC_RCV_BACKGROUND) continue;
        pts[i] = {r.pos[0], r.pos[1], r.pos[2], r.normal[0] * w, r.normal[1] * w, r.normal[2] * w};
        idx.push_back(i);
    }
    std::vector<std::pair<size_t, size_t>> ranges;
    if (!idx.empty()) buildSlices(pts, idx, 0, idx.size(), o.size, ranges);
    SliceFile f;
    f.receiversId = rcv.info.id;
    f.receiverCount = rcv.shapes.size();
    f.slices.resize(ranges.size());
    tbb::parallel_for(size_t(0), ranges.size(), [&](size_t s) {
        Slice& sl = f.slices[s];
        sl.receivers.assign(idx.begin() + ranges[s].first, idx.begin() + ranges[s].second);
        double c[3] = {0, 0, 0}, n[3] = {0, 0, 0};
        sl.bmin = {INFINITY, INFINITY, INFINITY};
        sl.bmax = {-INFINITY, -INFINITY, -INFINITY};
        for (uint32_t i : sl.receivers) {
            const ReceiverShape& r = rcv.shapes[i];
            for (int k = 0; k < 3; ++k) {
                c[k] += r.pos[k];
                n[k] += r.normal[k];
                sl.bmin[k] = std::min(sl.bmin[k], r.pos[k]);
                sl.bmax[k] = std::max(sl.bmax[k], r.pos[k]);
            }
        }
        double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (int k = 0; k < 3; ++k) {
            sl.centroid[k] = float(c[k] / double(sl.receivers.size()));
            sl.meanNormal[k] = len > 0 ? float(n[k] / len) : 0.0f;
        }
    });
    Json params = sliceParameters(o);
    std::vector<InputRef> inputs = {{"receivers", rcv.info.id}};
    f.info.id = lineageId(Kind::Slices, params, inputIds(inputs));
    f.info.meta = makeMeta("slice", params, inputs);
    return f;
}

}  // namespace amc
