#include "shade.h"

#include <tbb/parallel_for.h>

#include "../../kernels/estimator.h"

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
    tbb::parallel_for(uint32_t(0), vis.rows, [&](uint32_t i) {
        const AmcReceiver& r = rcv.receivers[vis.receivers[i]];
        if (r.flags & AMC_RCV_BACKGROUND) return;
        const AmcBsdfSide rs = amcReceiverSide(&r);
        double sum[3] = {0, 0, 0};
        for (uint32_t j = 0; j < vis.cols; ++j) {
            if (!vis.get(i, j)) continue;
            AmcV3 c = vsl ? amcEstimateVsl(&r, &rs, &lights[j], &sides[j], dmin, radius[j], amcVslSeed(&r, j))
                          : amcEstimateSides(&r, &rs, &lights[j], &sides[j], dmin);
            sum[0] += c.x;
            sum[1] += c.y;
            sum[2] += c.z;
        }
        radiance[vis.receivers[i]] = {float(sum[0]), float(sum[1]), float(sum[2])};
    });
}

}  // namespace amc
