#include "shade.h"

#include <algorithm>

#include <tbb/parallel_for.h>

#include "../../kernels/estimator.h"
#include "../lib/estimator_lanes.h"

namespace amc {

AmcVpl clusterLight(const VplFile& vpls, const AmcLightNode& node) {
    AmcVpl v = vpls.vpls[node.representative];
    for (int c = 0; c < 3; ++c) v.power[c] = node.intensity[c];
    return v;
}

void checkSliceShape(const VisibilityInfo& info, const CutFile& cuts, const SliceVisibility& vis) {
    if (vis.slice >= cuts.cuts.size())
        throw FormatError(info.info.name, "slice " + std::to_string(vis.slice) + " has no cut in the cut file");
    if (vis.cols != cuts.cuts[vis.slice].size())
        throw FormatError(info.info.name, "slice " + std::to_string(vis.slice) + " has " + std::to_string(vis.cols) +
                                              " columns, its cut " + std::to_string(cuts.cuts[vis.slice].size()) + " clusters");
}

SliceVisibility sliceRows(const SliceVisibility& v, uint32_t first, uint32_t count) {
    if (first % 64 || count == 0 || first > v.rows || count > v.rows - first)
        throw std::logic_error("sliceRows: rows " + std::to_string(first) + " + " + std::to_string(count) + " of " + std::to_string(v.rows));
    SliceVisibility part;
    part.slice = v.slice;
    part.resize(count, v.cols, false);
    std::copy(v.receivers.begin() + first, v.receivers.begin() + first + count, part.receivers.begin());
    const uint32_t W = v.wordsPerColumn(), Wp = part.wordsPerColumn();
    const uint64_t last = count % 64 ? (uint64_t(1) << (count % 64)) - 1 : ~uint64_t(0);  // no bit past the part's last row
    for (uint32_t j = 0; j < v.cols; ++j) {
        const uint64_t* from = v.bits.data() + size_t(j) * W + first / 64;
        uint64_t* to = part.bits.data() + size_t(j) * Wp;
        std::copy(from, from + Wp, to);
        to[Wp - 1] &= last;
    }
    return part;
}

namespace {

// a[r] bit c -> a[c] bit r (the recursive block swap of Hacker's Delight, 7-3).
void transpose64(uint64_t a[64]) {
    uint64_t m = 0x00000000FFFFFFFFull;
    for (int j = 32; j != 0; j >>= 1, m ^= (m << j))
        for (int k = 0; k < 64; k = ((k | j) + 1) & ~j) {
            uint64_t t = ((a[k] >> j) ^ a[k | j]) & m;
            a[k] ^= t << j;
            a[k | j] ^= t;
        }
}

}  // namespace

void appendRowMajorBits(const SliceVisibility& v, const std::vector<uint32_t>& columns, std::vector<uint64_t>& out) {
    const uint32_t W = v.wordsPerColumn(), n = uint32_t(columns.size()), Wr = (n + 63) / 64;
    const size_t base = out.size();
    out.resize(base + size_t(v.rows) * Wr, 0);
    uint64_t a[64];
    for (uint32_t rb = 0; rb < W; ++rb)
        for (uint32_t cb = 0; cb < Wr; ++cb) {
            for (uint32_t c = 0; c < 64; ++c) {
                uint32_t k = cb * 64 + c;
                a[c] = k < n ? v.bits[size_t(columns[k]) * W + rb] : 0;  // a[c] bit r = V(rb * 64 + r, columns[k])
            }
            transpose64(a);  // a[r] bit c = V(rb * 64 + r, columns[cb * 64 + c])
            for (uint32_t r = 0; r < 64 && rb * 64 + r < v.rows; ++r) out[base + size_t(rb * 64 + r) * Wr + cb] = a[r];
        }
}

std::vector<uint32_t> visibleColumns(const SliceVisibility& v) {
    const uint32_t W = v.wordsPerColumn();
    std::vector<uint32_t> out;
    out.reserve(v.cols);
    for (uint32_t j = 0; j < v.cols; ++j) {
        uint64_t any = 0;
        for (uint32_t w = 0; w < W; ++w) any |= v.bits[size_t(j) * W + w];  // no bit is set past the last row
        if (any) out.push_back(j);
    }
    return out;
}

void shadeSliceHost(const ReceiverFile& rcv, const VplFile& vpls, const CutFile& cuts, const SliceVisibility& vis,
                    std::vector<std::array<float, 3>>& radiance, const std::vector<float>& vslRadius) {
    const std::vector<uint32_t>& cut = cuts.cuts[vis.slice];
    std::vector<AmcVpl> lights(cut.size());
    std::vector<AmcBsdfSide> sides(cut.size());
    std::vector<float> radius(cut.size(), 0.0f);
    for (size_t j = 0; j < cut.size(); ++j) {
        lights[j] = clusterLight(vpls, cuts.nodes[cut[j]]);
        sides[j] = amcVplSide(&lights[j]);
        radius[j] = clusterVslRadius(vslRadius, cuts.nodes[cut[j]]);
    }
    const bool vsl = !vslRadius.empty();
    const float dmin = vpls.clampDistance;
    // Blocks of 16 rows against each column in turn, the estimator in lanes (the floats of
    // amcEstimateSides, or of amcEstimateVsl); each receiver's sum still runs in column order.
    const uint32_t blocks = (vis.rows + uint32_t(kEstimatorLanes) - 1) / uint32_t(kEstimatorLanes);
    tbb::parallel_for(uint32_t(0), blocks, [&](uint32_t b) {
        ReceiverLanes L;
        VslLanes Q;
        uint32_t row[kEstimatorLanes], shift[kEstimatorLanes];
        alignas(64) double sr[kEstimatorLanes], sg[kEstimatorLanes], sb[kEstimatorLanes];
        alignas(64) float cr[kEstimatorLanes], cg[kEstimatorLanes], cb[kEstimatorLanes];
        const uint32_t first = b * uint32_t(kEstimatorLanes);
        auto receiver = [&](size_t q) -> const AmcReceiver& { return rcv.receivers[vis.receivers[first + q]]; };
        // With vsl, each receiver's terms beyond its side too, from the side load finds.
        const size_t m = L.load(std::min<size_t>(kEstimatorLanes, vis.rows - first), receiver, row,
                                [&](size_t k, const AmcReceiver& r, const AmcBsdfSide& rs) {
                                    if (vsl) Q.set(k, amcVslReceiver(&r, &rs));
                                });
        if (!m) return;
        if (vsl) Q.pad(m);
        // The block's rows are 16 consecutive bits of one word of each column (first is a multiple
        // of 16; no bit is set past the last row): lane k's is bit shift[k] of them. The padding
        // lanes take lane 0's bit; their sums are not kept.
        uint32_t taken = 0;
        for (size_t k = 0; k < kEstimatorLanes; ++k) {
            shift[k] = row[k < m ? k : 0];  // the lane's offset in the block, 0 to 15
            taken |= 1u << shift[k];
            sr[k] = sg[k] = sb[k] = 0.0;
        }
        for (size_t k = 0; k < m; ++k) row[k] += first;
        const uint32_t W = vis.wordsPerColumn();
        for (uint32_t j = 0; j < vis.cols; ++j) {
            const uint32_t bits = uint32_t(vis.bits[size_t(j) * W + first / 64] >> (first % 64)) & 0xffffu;
            if (!(bits & taken)) continue;  // no receiver of the block sees the cluster
            if (vsl) estimateVslLanes(L, Q, lights[j], sides[j], dmin, radius[j], j, cr, cg, cb);
            else estimateLanes(L, lights[j], sides[j], dmin, cr, cg, cb);
            accumulateLanes(bits, shift, cr, cg, cb, sr, sg, sb);
        }
        for (size_t k = 0; k < m; ++k) radiance[vis.receivers[row[k]]] = {float(sr[k]), float(sg[k]), float(sb[k])};
    });
}

}  // namespace amc
