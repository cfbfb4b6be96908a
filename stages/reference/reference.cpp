#include "reference.h"

#include <atomic>
#include <chrono>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "../../kernels/estimator.h"
#include "../lib/bsdf_host.h"
#include "../lib/cli.h"
#include "../lib/pair_rays.h"
#include "../lib/resources.h"

namespace amc {

RadianceFile renderReference(const Scene& s, const VplFile& vpls, const ReceiverFile& rcv, ReferenceStats* stats) {
    auto t0 = std::chrono::steady_clock::now();
    // The inputs are in memory already; the output and the per-thread ray buffers are what it adds.
    requireMemory(double(rcv.receivers.size()) * 12 + double(vpls.vpls.size()) * 48 * 4, "the reference's radiance and ray buffers");
    RadianceFile out;
    out.receiversId = rcv.info.id;
    reserveOnHugePages(out.radiance, rcv.receivers.size());
    out.radiance.assign(rcv.receivers.size(), {0.0f, 0.0f, 0.0f});
    const float dmin = vpls.clampDistance;
    std::atomic<uint64_t> rays{0};
    std::vector<AmcBsdfSide> vplSides(vpls.vpls.size());  // each VPL's BSDF with w_in fixed, once
    for (size_t j = 0; j < vpls.vpls.size(); ++j) vplSides[j] = amcVplSide(&vpls.vpls[j]);
    Progress progress("receivers", rcv.receivers.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, rcv.receivers.size(), 16), [&](const tbb::blocked_range<size_t>& range) {
        uint64_t localRays = 0;
        // Per receiver: the unshadowed contributions, then their shadow rays in 16-wide packets
        // (all from one point: coherent), then the sum in VPL order (the same on any thread count).
        std::vector<AmcV3> contrib;
        std::vector<glm::vec3> org, dir;
        std::vector<float> tfar;
        std::vector<uint8_t> blocked;
        for (size_t i = range.begin(); i < range.end(); ++i) {
            const AmcReceiver& r = rcv.receivers[i];
            if (r.flags & AMC_RCV_BACKGROUND) continue;
            contrib.clear();
            org.clear();
            dir.clear();
            tfar.clear();
            const AmcBsdfSide rs = amcReceiverSide(&r);
            for (size_t j = 0; j < vpls.vpls.size(); ++j) {
                const AmcVpl& v = vpls.vpls[j];
                AmcV3 c = amcEstimateSides(&r, &rs, &v, &vplSides[j], dmin);
                if (!(c.x > 0 || c.y > 0 || c.z > 0)) continue;
                glm::vec3 o, d;
                float t;
                if (!pairShadowRay(s, r, v, o, d, t)) t = 0;  // too short to be blocked
                contrib.push_back(c);
                org.push_back(o);
                dir.push_back(d);
                tfar.push_back(t);
            }
            blocked.resize(contrib.size());
            s.occludedBatch(contrib.size(), org.data(), dir.data(), tfar.data(), blocked.data());
            localRays += contrib.size();
            double sum[3] = {0, 0, 0};
            for (size_t k = 0; k < contrib.size(); ++k) {
                if (blocked[k]) continue;
                sum[0] += contrib[k].x;
                sum[1] += contrib[k].y;
                sum[2] += contrib[k].z;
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
