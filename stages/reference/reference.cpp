#include "reference.h"

#include <atomic>
#include <chrono>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "../../kernels/estimator.h"
#include "../lib/bsdf_host.h"
#include "../lib/cli.h"
#include "../lib/estimator_lanes.h"
#include "../lib/pair_rays.h"
#include "../lib/resources.h"
#include "../lib/shadow_packet.h"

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
    std::vector<PacketLight> light(vpls.vpls.size());  // and the light end of its shadow rays (pairShadowRay's)
    for (size_t j = 0; j < vpls.vpls.size(); ++j) {
        const AmcVpl& v = vpls.vpls[j];
        vplSides[j] = amcVplSide(&v);
        const float none[3] = {0.0f, 0.0f, 0.0f};
        light[j] = packetLight(v.pos, orientedVpl(v) ? v.normal : none, s.rayEpsilon);
    }
    Progress progress("receivers", rcv.receivers.size());
    // Blocks of kBlock receivers (consecutive in the file: neighbouring pixels and their samples)
    // against each VPL in turn: the pairs' shadow rays toward one VPL from nearby points, one
    // coherent 16-wide packet, where one receiver's rays toward every VPL scatter over its
    // hemisphere. Each receiver's sum still runs in VPL order (the same on any thread count).
    constexpr size_t kBlock = 16;
    // The blocks are fixed by the file alone (Embree's answer for a ray can depend on the others in
    // its packet), so every thread count traces the same packets.
    const size_t blocks = (rcv.receivers.size() + kBlock - 1) / kBlock;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks, 4), [&](const tbb::blocked_range<size_t>& blockRange) {
        const tbb::blocked_range<size_t> range(blockRange.begin() * kBlock, std::min(rcv.receivers.size(), blockRange.end() * kBlock));
        uint64_t localRays = 0;
        uint32_t lane[kBlock];  // the block's receivers that are not background (offsets in the block)
        ReceiverLanes L;        // their positions, normals and BSDFs with w_out fixed
        alignas(64) double sr[kBlock], sg[kBlock], sb[kBlock];
        alignas(64) float cr[kBlock], cg[kBlock], cb[kBlock];
        uint32_t shift[kBlock];  // lane k's bit of the lanes seen: k
        for (size_t k = 0; k < kBlock; ++k) shift[k] = uint32_t(k);
        alignas(64) Scene::RayPacket16 p;
        alignas(64) int valid[kBlock];
        bool lit[kBlock];
        initShadowPacket(p);
        for (size_t first = range.begin(); first < range.end(); first += kBlock) {
            const size_t m = L.load(std::min(kBlock, range.end() - first), [&](size_t q) -> const AmcReceiver& { return rcv.receivers[first + q]; }, lane);
            for (size_t k = 0; k < kBlock; ++k) sr[k] = sg[k] = sb[k] = 0.0;
            for (size_t j = 0; j < vpls.vpls.size() && m; ++j) {
                const AmcVpl& v = vpls.vpls[j];
                estimateLanes(L, v, vplSides[j], dmin, cr, cg, cb);  // amcEstimateSides, lane by lane
                // The lanes with an unshadowed contribution, one ray each (pairShadowRay's floats;
                // a segment too short to be blocked is left out of the packet, unblocked).
                size_t n = 0;
                for (size_t k = 0; k < m; ++k) n += lit[k] = (cr[k] > 0) | (cg[k] > 0) | (cb[k] > 0);
                if (!n) continue;
                localRays += n;
                setupShadowPacket(L.px, L.py, L.pz, L.gx, L.gy, L.gz, light[j], m, p, valid);
                int any = 0;
                for (size_t k = 0; k < m; ++k) any |= valid[k] = lit[k] ? valid[k] : 0;
                if (any) s.occludedFirst(m, valid, p);
                uint32_t seen = 0;
                for (size_t k = 0; k < m; ++k) seen |= uint32_t(lit[k] && !(valid[k] && p.tfar[k] < 0.0f)) << k;
                accumulateLanes(seen, shift, cr, cg, cb, sr, sg, sb);
            }
            for (size_t k = 0; k < m; ++k) out.radiance[first + lane[k]] = {float(sr[k]), float(sg[k]), float(sb[k])};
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
