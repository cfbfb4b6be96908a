// The estimator in lanes (stages/lib/estimator_lanes.h) against the scalar one, and the
// reference built on it against the brute force written out pair by pair.
#include <cmath>
#include <cstring>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "stages/lib/estimator_lanes.h"
#include "stages/lib/pair_rays.h"
#include "stages/receivergen/receivergen.h"
#include "stages/reference/reference.h"
#include "stages/vplgen/vplgen.h"

using namespace amc;

namespace {

struct Draw {
    std::mt19937 g{20261224};
    float uniform(float a, float b) { return std::uniform_real_distribution<float>(a, b)(g); }
    int below(int n) { return std::uniform_int_distribution<int>(0, n - 1)(g); }
    void unit(float* v, bool axis) {
        if (axis) {  // a unit axis, as the walls of a room have
            const int a = below(3);
            v[0] = v[1] = v[2] = 0.0f;
            v[a] = below(2) ? 1.0f : -1.0f;
            return;
        }
        float l = 0;
        do {
            for (int c = 0; c < 3; ++c) v[c] = uniform(-1, 1);
            l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        } while (l < 0.1f);
        for (int c = 0; c < 3; ++c) v[c] /= l;
    }
    float roughness() {
        const float r[] = {0.0f, 0.01f, 0.3f, 1.0f};
        return below(5) ? r[below(4)] : uniform(0, 1);
    }
};

AmcReceiver drawReceiver(Draw& d) {
    AmcReceiver r{};
    for (int c = 0; c < 3; ++c) r.pos[c] = d.uniform(-1, 1), r.albedo[c] = d.uniform(0, 1);
    d.unit(r.normal, d.below(3) == 0);
    d.unit(r.wo, false);
    if (d.below(4)) {  // mostly on the normal's side, as a camera path leaves it
        const float c = r.normal[0] * r.wo[0] + r.normal[1] * r.wo[1] + r.normal[2] * r.wo[2];
        if (c < 0)
            for (int k = 0; k < 3; ++k) r.wo[k] -= 2 * c * r.normal[k];
    }
    for (int c = 0; c < 3; ++c) r.geomNormal[c] = r.normal[c];
    r.roughness = d.roughness();
    r.metallic = d.below(3) ? 0.0f : d.uniform(0, 1);
    r.specular = d.below(2) ? 1.0f : d.uniform(0, 1);
    return r;
}

AmcVpl drawVpl(Draw& d, uint32_t kind, const AmcReceiver* onto) {
    AmcVpl v{};
    v.kind = kind;
    for (int c = 0; c < 3; ++c) v.pos[c] = onto ? onto->pos[c] : d.uniform(-1.5f, 1.5f), v.power[c] = d.uniform(0, 2), v.albedo[c] = d.uniform(0, 1);
    if (kind != AMC_VPL_POINT && kind != AMC_VPL_DISTANT) d.unit(v.normal, d.below(3) == 0);
    d.unit(v.win, false);
    v.roughness = d.roughness();
    v.metallic = d.below(3) ? 0.0f : d.uniform(0, 1);
    v.specular = d.below(2) ? 1.0f : d.uniform(0, 1);
    v.cosOuter = d.uniform(-0.2f, 0.9f);
    v.cosInner = d.below(6) ? std::min(1.0f, v.cosOuter + d.uniform(0, 0.3f)) : v.cosOuter - 0.1f;  // sometimes inner <= outer
    return v;
}

bool sameBits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

// Lane k of estimateLanes is amcEstimateSides of receiver k, bit for bit, for every kind of
// light, behind or in front of either end, coincident points, rough and smooth, metal and not,
// with any number of lanes in use (the rest padded).
TEST(EstimatorLanes, EqualsTheScalarEstimatorBitForBit) {
    Draw d;
    const uint32_t kinds[] = {AMC_VPL_AREA, AMC_VPL_POINT, AMC_VPL_SPOT, AMC_VPL_SURFACE, AMC_VPL_DISTANT};
    std::map<uint32_t, std::pair<size_t, size_t>> seen;  // kind: lanes with light, lanes without
    size_t compared = 0, mismatched = 0;
    for (int trial = 0; trial < 4000; ++trial) {
        const size_t count = 1 + size_t(d.below(16));
        AmcReceiver r[kEstimatorLanes];
        AmcBsdfSide rs[kEstimatorLanes];
        ReceiverLanes L;
        for (size_t k = 0; k < count; ++k) {
            r[k] = drawReceiver(d);
            rs[k] = amcReceiverSide(&r[k]);
            L.set(k, r[k], rs[k]);
        }
        L.count = count;
        L.pad();
        const uint32_t kind = kinds[trial % 5];
        const AmcVpl v = drawVpl(d, kind, d.below(50) == 0 ? &r[0] : nullptr);  // now and then at a receiver
        const AmcBsdfSide vs = amcVplSide(&v);
        const float dmin = d.below(3) ? 0.1f : 0.0f;
        alignas(64) float cr[kEstimatorLanes], cg[kEstimatorLanes], cb[kEstimatorLanes];
        estimateLanes(L, v, vs, dmin, cr, cg, cb);
        for (size_t k = 0; k < count; ++k) {
            const AmcV3 want = amcEstimateSides(&r[k], &rs[k], &v, &vs, dmin);
            ++compared;
            const bool same = sameBits(cr[k], want.x) && sameBits(cg[k], want.y) && sameBits(cb[k], want.z);
            if (!same && ++mismatched <= 5)
                ADD_FAILURE() << "trial " << trial << " lane " << k << " kind " << kind << ": (" << cr[k] << ", " << cg[k] << ", " << cb[k]
                              << ") against (" << want.x << ", " << want.y << ", " << want.z << ")";
            auto& s = seen[kind];
            (want.x > 0 || want.y > 0 || want.z > 0 ? s.first : s.second)++;
        }
    }
    EXPECT_EQ(mismatched, 0u) << "of " << compared;
    for (uint32_t kind : kinds) {  // each kind both lit and unlit some receivers
        EXPECT_GT(seen[kind].first, 100u) << "kind " << kind;
        EXPECT_GT(seen[kind].second, 100u) << "kind " << kind;
    }
}

// Lane k of estimateVslLanes is amcEstimateVsl of receiver k, bit for bit: surface VPLs and
// area-emitter samples with spheres from vanishing (the point estimate) to larger than their
// distance, points and spots (the point estimate), radius 0, any column (the seed), any number
// of lanes in use.
TEST(EstimatorLanes, VslEqualsTheScalarEstimatorBitForBit) {
    Draw d;
    const uint32_t kinds[] = {AMC_VPL_SURFACE, AMC_VPL_AREA, AMC_VPL_SURFACE, AMC_VPL_AREA, AMC_VPL_POINT, AMC_VPL_SPOT};
    size_t compared = 0, mismatched = 0, spheres = 0, points = 0, dark = 0;
    for (int trial = 0; trial < 3000; ++trial) {
        const size_t count = 1 + size_t(d.below(16));
        AmcReceiver r[kEstimatorLanes];
        AmcBsdfSide rs[kEstimatorLanes];
        AmcVslReceiver rq[kEstimatorLanes];
        ReceiverLanes L;
        VslLanes Q;
        for (size_t k = 0; k < count; ++k) {
            r[k] = drawReceiver(d);
            r[k].pixel = uint32_t(d.below(1 << 20)), r[k].sample = uint32_t(d.below(16));
            rs[k] = amcReceiverSide(&r[k]);
            rq[k] = amcVslReceiver(&r[k], &rs[k]);
            L.set(k, r[k], rs[k]);
            Q.set(k, rq[k]);
        }
        L.count = count;
        L.pad();
        Q.pad(count);
        const uint32_t kind = kinds[trial % 6];
        const AmcVpl v = drawVpl(d, kind, d.below(50) == 0 ? &r[0] : nullptr);
        const AmcBsdfSide vs = amcVplSide(&v);
        const float dmin = d.below(3) ? 0.1f : 0.0f;
        const int size = d.below(8);
        const float radius = size == 0 ? 0.0f : size == 1 ? 1e-5f : size == 2 ? d.uniform(1.0f, 4.0f) : d.uniform(0.0f, 0.8f);
        const uint32_t column = uint32_t(d.below(100000));
        alignas(64) float cr[kEstimatorLanes], cg[kEstimatorLanes], cb[kEstimatorLanes];
        estimateVslLanes(L, Q, v, vs, dmin, radius, column, cr, cg, cb);
        for (size_t k = 0; k < count; ++k) {
            const AmcV3 want = amcEstimateVsl(&r[k], &rs[k], &rq[k], &v, &vs, dmin, radius, amcVslSeed(&r[k], column));
            ++compared;
            const bool same = sameBits(cr[k], want.x) && sameBits(cg[k], want.y) && sameBits(cb[k], want.z);
            if (!same && ++mismatched <= 5)
                ADD_FAILURE() << "trial " << trial << " lane " << k << " kind " << kind << " radius " << radius << ": (" << cr[k] << ", "
                              << cg[k] << ", " << cb[k] << ") against (" << want.x << ", " << want.y << ", " << want.z << ")";
            const bool lit = want.x > 0 || want.y > 0 || want.z > 0;
            const AmcV3 point = amcEstimateSides(&r[k], &rs[k], &v, &vs, dmin);
            if (!lit) ++dark;
            else if (sameBits(want.x, point.x) && sameBits(want.y, point.y) && sameBits(want.z, point.z)) ++points;
            else ++spheres;
        }
    }
    EXPECT_EQ(mismatched, 0u) << "of " << compared;
    // every case was met: a sphere's estimate, the point estimate, no light
    EXPECT_GT(spheres, 2000u);
    EXPECT_GT(points, 2000u);
    EXPECT_GT(dark, 2000u);
}

// The reference (blocks of receivers against each VPL, the estimator in lanes, packets of
// shadow rays) against the brute force written out: per receiver, every VPL's amcEstimate and
// a single traced ray (pairVisible), summed in VPL order. Embree may answer a ray differently in
// another packet (README "complete-vis"), so a receiver may differ by one pair's share.
TEST(EstimatorLanes, ReferenceEqualsTheBruteForceWrittenOut) {
    auto scene = loadScene("scenes/cornell-box.gltf");
    VplgenOptions vo;
    vo.count = 400;
    const VplFile vpls = generateVpls(*scene, vo);
    ReceivergenOptions ro;
    ro.width = 40;
    ro.height = 30;
    ro.spp = 4;
    const ReceiverFile rcv = generateReceivers(*scene, ro);
    ReferenceStats stats;
    const RadianceFile got = renderReference(*scene, vpls, rcv, &stats);
    ASSERT_EQ(got.radiance.size(), rcv.receivers.size());
    size_t exact = 0, lit = 0;
    uint64_t rays = 0;
    for (size_t i = 0; i < rcv.receivers.size(); ++i) {
        const AmcReceiver& r = rcv.receivers[i];
        double sum[3] = {0, 0, 0};
        if (!(r.flags & AMC_RCV_BACKGROUND))
            for (const AmcVpl& v : vpls.vpls) {
                const AmcV3 c = amcEstimate(&r, &v, vpls.clampDistance);
                if (!(c.x > 0 || c.y > 0 || c.z > 0)) continue;
                ++rays;
                if (!pairVisible(*scene, r, v)) continue;
                sum[0] += c.x, sum[1] += c.y, sum[2] += c.z;
            }
        const std::array<float, 3> want = {float(sum[0]), float(sum[1]), float(sum[2])};
        exact += got.radiance[i] == want;
        lit += want[0] > 0;
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(got.radiance[i][c], want[c], 0.02 * want[c] + 1e-7) << "receiver " << i << " channel " << c;
    }
    EXPECT_EQ(stats.rays, rays);
    EXPECT_GT(lit, rcv.receivers.size() / 2);
    EXPECT_GE(exact, rcv.receivers.size() - rcv.receivers.size() / 1000) << "receivers not bit for bit the written-out sum";
}
