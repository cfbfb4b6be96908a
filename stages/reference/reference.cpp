#include "reference.h"

#include <atomic>
#include <chrono>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "../../kernels/estimator.h"
#include "../lib/bsdf_host.h"
#include "../lib/cli.h"

namespace amc {

bool pairVisible(const Scene& s, const AmcReceiver& r, const AmcVpl& v) {
    bool oriented = v.kind == AMC_VPL_AREA || v.kind == AMC_VPL_SURFACE;
    return s.visible(load3(r.pos), load3(r.geomNormal), load3(v.pos), oriented ? load3(v.normal) : glm::vec3(0.0f));
}

RadianceFile renderReference(const Scene& s, const VplFile& vpls, const ReceiverFile& rcv, ReferenceStats* stats) {
    auto t0 = std::chrono::steady_clock::now();
    RadianceFile out;
    out.receiversId = rcv.info.id;
    out.radiance.assign(rcv.receivers.size(), {0.0f, 0.0f, 0.0f});
    const float dmin = vpls.clampDistance;
    std::atomic<uint64_t> rays{0};
    Progress progress("receivers", rcv.receivers.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, rcv.receivers.size(), 64), [&](const tbb::blocked_range<size_t>& range) {
        uint64_t localRays = 0;
        for (size_t i = range.begin(); i < range.end(); ++i) {
            const AmcReceiver& r = rcv.receivers[i];
            if (r.flags & AMC_RCV_BACKGROUND) continue;
            double sum[3] = {0, 0, 0};  // fixed VPL order: the same sum on any thread count
            for (const AmcVpl& v : vpls.vpls) {
                AmcV3 c = amcEstimate(&r, &v, dmin);
                if (!(c.x > 0 || c.y > 0 || c.z > 0)) continue;
                ++localRays;
                if (!pairVisible(s, r, v)) continue;
                sum[0] += c.x;
                sum[1] += c.y;
                sum[2] += c.z;
            }
            out.radiance[i] = {float(sum[0]), float(sum[1]), float(sum[2])};
        }
        rays += localRays;
        progress.add(range.size());
    });
    progress.done();
    if (stats) {
        stats->pairs = uint64_t(rcv.receivers.size()) * vpls.vpls.size();
        stats->rays = rays;
        stats->seconds = secondsSince(t0);
    }
    Json params = Json::object();
    std::vector<InputRef> inputs = {{"scene", s.id}, {"vpls", vpls.info.id}, {"receivers", rcv.info.id}};
    out.info.id = lineageId(Kind::Radiance, params, inputIds(inputs));
    out.info.meta = makeMeta("reference", params, inputs);
    out.info.meta["method"] = "reference";
    out.info.meta["vpl_count"] = vpls.vpls.size();
    out.info.meta["rays_traced"] = uint64_t(rays);
    return out;
}

}  // namespace amc
