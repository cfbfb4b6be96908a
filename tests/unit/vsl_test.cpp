// Virtual spherical lights (shade --vsl): sphere radii, the cone estimator, and a glossy scene
// where point VPLs leave spikes that VSL removes while keeping the reference's energy.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "gltf_builder.h"
#include "kernels/estimator.h"
#include "stages/cluster/cluster.h"
#include "stages/combine/combine.h"
#include "stages/complete-vis/complete_vis.h"
#include "stages/lib/cli.h"
#include "stages/receivergen/receivergen.h"
#include "stages/reference/reference.h"
#include "stages/shade/opencl.h"
#include "stages/shade/shade.h"
#include "stages/lib/sampling.h"
#include "stages/shade/vsl.h"
#include "stages/slice/slice.h"
#include "stages/vplgen/vplgen.h"
#include "test_util.h"

using namespace amc;

namespace {

AmcVpl surfaceVpl(float x, float y, float z) {
    AmcVpl v{};
    v.pos[0] = x, v.pos[1] = y, v.pos[2] = z;
    v.kind = AMC_VPL_SURFACE;
    v.normal[1] = 1;
    v.win[1] = 1;
    v.power[0] = v.power[1] = v.power[2] = 1;
    v.roughness = 1;
    v.albedo[0] = v.albedo[1] = v.albedo[2] = 0.8f;
    v.specular = 0;
    return v;
}

}  // namespace

// A regular grid of spacing s: an interior VPL's 10 nearest are 4 at s, 4 at s sqrt 2 and
// 2 of the 4 at 2 s, so its radius is 2 x 2 s. Random points agree with brute force.
// amcSinCos (the sample directions' angles) against the double-precision sine and cosine: within
// 2.5e-7 over the angles amcEstimateVsl takes (up to 2 pi + 3 golden angles) and beyond, at
// the quadrants' edges and on either side of 0; sin^2 + cos^2 = 1 to the same; NaN gives
// finite values.
TEST(Vsl, SinCosWithinFloatRoundingOfTheDoubleOnes) {
    auto check = [&](float x) {
        float s, c;
        amcSinCos(x, &s, &c);
        const double es = std::fabs(double(s) - std::sin(double(x))), ec = std::fabs(double(c) - std::cos(double(x)));
        EXPECT_LE(es, 2.5e-7) << "sin " << x;
        EXPECT_LE(ec, 2.5e-7) << "cos " << x;
        EXPECT_NEAR(double(s) * s + double(c) * c, 1.0, 5e-7) << x;
    };
    for (int i = -200000; i <= 200000; ++i) check(float(i) * 1e-4f);  // [-20, 20]
    for (int k = -64; k <= 64; ++k)
        for (float e : {-1e-6f, 0.0f, 1e-6f}) check(float(k * M_PI / 4) + e);
    for (float x : {0.0f, -0.0f, 1e-30f, 100.0f, 1000.5f}) check(x);
    float s, c;
    amcSinCos(NAN, &s, &c);
    EXPECT_TRUE(std::isfinite(s) && std::isfinite(c));
}

TEST(Vsl, RadiusIsTwiceTheTenthNearestDistance) {
    VplFile f;
    const float s = 0.25f;
    for (int i = 0; i < 20; ++i)
        for (int k = 0; k < 20; ++k) f.vpls.push_back(surfaceVpl(i * s, 0, k * s));
    std::vector<float> r = vslRadii(f);
    for (int i = 3; i < 17; ++i)
        for (int k = 3; k < 17; ++k) EXPECT_NEAR(r[size_t(i) * 20 + k], 4 * s, 1e-5f) << i << " " << k;

    VplFile g;
    Rng rng(7, 0);
    for (int i = 0; i < 600; ++i) g.vpls.push_back(surfaceVpl(rng.uniform() * 3, rng.uniform() * 0.01f, rng.uniform() * 5));
    g.vpls[5].kind = AMC_VPL_POINT;
    std::vector<float> rg = vslRadii(g);
    for (size_t i = 0; i < g.vpls.size(); ++i) {
        if (i == 5) {
            EXPECT_EQ(rg[i], 0.0f) << "point lights stay points";
            continue;
        }
        std::vector<float> d;
        for (size_t j = 0; j < g.vpls.size(); ++j) {
            if (j == i) continue;
            float a = 0;
            for (int c = 0; c < 3; ++c) a += (g.vpls[i].pos[c] - g.vpls[j].pos[c]) * (g.vpls[i].pos[c] - g.vpls[j].pos[c]);
            d.push_back(a);
        }
        std::nth_element(d.begin(), d.begin() + 9, d.end());
        EXPECT_NEAR(rg[i], 2 * std::sqrt(d[9]), 1e-5f) << i;
    }
}

// The cone estimator is unbiased: its mean over many seeds equals a fine quadrature of the
// cone integral, on a glossy receiver whose lobe is narrower than the cone (the case the BSDF
// samples exist for) and on a rough one; a vanishing sphere gives the point estimate.
TEST(Vsl, ConeEstimatorMatchesQuadrature) {
    for (float roughness : {0.15f, 0.6f}) {
        AmcReceiver r{};
        r.normal[1] = 1;
        float wo[3] = {0.6f, 0.8f, 0.0f};  // the mirror direction of wo points toward the VPL
        for (int c = 0; c < 3; ++c) r.wo[c] = wo[c];
        r.albedo[0] = r.albedo[1] = r.albedo[2] = 0.3f;
        r.roughness = roughness;
        r.specular = 1;
        AmcVpl v = surfaceVpl(-0.6f, 0.8f, 0.0f);  // at distance 1 along the mirror direction
        v.normal[0] = 0.6f, v.normal[1] = -0.8f, v.normal[2] = 0;  // facing the receiver
        v.win[0] = 0.6f, v.win[1] = -0.8f;
        v.kind = AMC_VPL_AREA;
        const float radius = 0.3f;
        double mean = 0;
        const int seeds = 40000;
        AmcBsdfSide rs = amcReceiverSide(&r), vs = amcVplSide(&v);
        const AmcVslReceiver rq = amcVslReceiver(&r, &rs);
        for (int k = 0; k < seeds; ++k) mean += amcEstimateVsl(&r, &rs, &rq, &v, &vs, 0.0f, radius, amcHash(uint32_t(k))).y;
        mean /= seeds;
        // quadrature: (1/Omega) int_cone f dw, uniform in cos(theta) and phi
        AmcV3 w = amcNormalize(amcV3(-0.6f, 0.8f, 0.0f)), t, b;
        amcFrame(w, &t, &b);
        double cosC = std::sqrt(1.0 - radius * radius), q = 0;
        const int nt = 2000, np = 400;
        AmcMaterial m = amcReceiverMaterial(&r);
        for (int i = 0; i < nt; ++i)
            for (int j = 0; j < np; ++j) {
                double ct = 1 - (i + 0.5) / nt * (1 - cosC), st = std::sqrt(1 - ct * ct), ph = 2 * M_PI * (j + 0.5) / np;
                AmcV3 d = amcAdd(amcAdd(amcScale(t, float(st * std::cos(ph))), amcScale(b, float(st * std::sin(ph)))), amcScale(w, float(ct)));
                q += amcBsdfEval(m, amcLoad3(r.normal), d, amcLoad3(r.wo)).y;
            }
        // times the receiver cosine and the VPL's emission toward the receiver, at the centre
        q *= amcDot(amcLoad3(r.normal), w) * amcVplEmission(&v, &vs, amcScale(w, -1.0f)).y / (double(nt) * np);
        EXPECT_NEAR(mean, q, 0.01 * q) << "roughness " << roughness;
        AmcV3 point = amcEstimate(&r, &v, 0.0f), tiny = amcEstimateVsl(&r, &rs, &rq, &v, &vs, 0.0f, 1e-5f, 3);
        EXPECT_NEAR(tiny.y, point.y, 1e-3 * point.y) << "roughness " << roughness;
        // the point estimate of a narrow lobe is far above the cone mean: the spike VSL removes
        if (roughness < 0.2f) {
            EXPECT_GT(point.y, 3 * q);
        }
    }
}

namespace {

// A closed box of diffuse walls and a glossy floor, lit by a small ceiling light; the camera
// looks down at the floor, where the walls' VPLs are reflected.
struct GlossyBox {
    TempDir d;
    std::unique_ptr<Scene> scene;
    VplFile vpls;
    ReceiverFile rcv;
    static constexpr float kFloorRoughness = 0.1f;
    GlossyBox(uint64_t count) {
        gVerbosity = 0;
        GltfBuilder b;
        GltfBuilder::Mat wall, floor, light;
        wall.base = glm::vec3(0.75f);
        wall.specular = 0;
        floor.base = glm::vec3(0.9f);  // a glossy metal: all its light comes through the narrow lobe
        floor.metallic = 1;
        floor.roughness = kFloorRoughness;
        floor.specular = 1;
        light.base = glm::vec3(0.0f);
        light.emission = glm::vec3(30.0f);
        light.specular = 0;
        light.doubleSided = false;
        int mw = b.addMaterial(wall), mf = b.addMaterial(floor), ml = b.addMaterial(light);
        glm::vec3 p[8];
        for (int i = 0; i < 8; ++i) p[i] = glm::vec3(i & 1 ? 1 : 0, i & 2 ? 1 : 0, i & 4 ? 1 : 0);
        b.quad(mw, p[4], p[6], p[7], p[5]);  // z = 1, normal -z
        b.quad(mw, p[0], p[1], p[3], p[2]);  // z = 0
        b.quad(mf, p[0], p[4], p[5], p[1]);  // y = 0, the floor, normal +y
        b.quad(mw, p[2], p[3], p[7], p[6]);  // y = 1, the ceiling
        b.quad(mw, p[0], p[2], p[6], p[4]);  // x = 0
        b.quad(mw, p[1], p[5], p[7], p[3]);  // x = 1
        float y = 0.999f;                    // the light, facing down
        b.quad(ml, glm::vec3(0.45f, y, 0.45f), glm::vec3(0.55f, y, 0.45f), glm::vec3(0.55f, y, 0.55f), glm::vec3(0.45f, y, 0.55f));
        b.camPos = glm::vec3(0.5f, 0.6f, 0.98f);
        float a = -0.35f;  // pitch down
        b.camRot = glm::vec4(std::sin(a / 2), 0, 0, std::cos(a / 2));
        b.yfov = 1.1f;
        writeFileText(d.path("glossy.gltf"), b.json());
        scene = loadScene(d.path("glossy.gltf"));
        VplgenOptions vo;
        vo.count = count;
        vpls = generateVpls(*scene, vo);
        ReceivergenOptions ro;
        ro.width = 64;
        ro.height = 64;
        ro.spp = 1;
        rcv = generateReceivers(*scene, ro);
    }
    // Every VPL its own cluster, full visibility: only the estimator differs from the reference.
    std::vector<std::array<float, 3>> shade(bool vsl, bool opencl, CutFile* cutsOut = nullptr, ClKernel kernel = ClKernel::Auto,
                                            std::string* kernelName = nullptr) const {
        SliceOptions so;
        so.size = 400;
        SliceFile slices = sliceReceivers(rcv, so);
        ClusterOptions co;
        co.clusters = uint32_t(vpls.vpls.size());
        CutFile cuts = clusterLights(vpls, rcv, slices, co);
        CompleteVisOptions full;
        full.method = VisMethod::Full;
        std::vector<SliceVisibility> all;
        completeVisibility(*scene, rcv, slices, cuts, full, [&](const SliceVisibility& v) { all.push_back(v); });
        std::vector<float> radius = vsl ? vslRadii(vpls) : std::vector<float>{};
        std::vector<std::array<float, 3>> out(rcv.receivers.size(), {0, 0, 0});
        if (opencl) {
            ClShader cl("", kernel);
            cl.shade(rcv, vpls, cuts, all, out, radius);
            if (kernelName) *kernelName = cl.kernelName(vsl);
        } else {
            for (const auto& v : all) shadeSliceHost(rcv, vpls, cuts, v, out, radius);
        }
        if (cutsOut) *cutsOut = cuts;
        return out;
    }
    // Max over median of the floor receivers' luminance.
    double floorSpikeRatio(const std::vector<std::array<float, 3>>& rad) const {
        std::vector<double> l;
        for (size_t i = 0; i < rcv.receivers.size(); ++i)
            if (!(rcv.receivers[i].flags & AMC_RCV_BACKGROUND) && std::fabs(rcv.receivers[i].roughness - kFloorRoughness) < 1e-6f)
                l.push_back(amcLuminance(amcV3(rad[i][0], rad[i][1], rad[i][2])));
        EXPECT_GT(l.size(), rcv.receivers.size() / 5) << "the floor fills a good part of the image";
        std::sort(l.begin(), l.end());
        return l.back() / std::max(l[l.size() / 2], 1e-12);
    }
    static double total(const std::vector<std::array<float, 3>>& rad) {
        double s = 0;
        for (const auto& v : rad) s += double(v[0]) + v[1] + v[2];
        return s;
    }
};

}  // namespace

// 600 VPLs: few enough that the metal floor shows each one's reflection as a spike. The
// energy is compared with the brute-force reference converged (8000 VPLs): the 600-VPL
// reference is itself dominated by those spikes (its total is 13 % above the converged one).
TEST(Vsl, GlossyFloorLosesItsSpikesAndKeepsTheReferenceEnergy) {
    GlossyBox g(600), converged(8000);
    std::vector<std::array<float, 3>> point = g.shade(false, false), vsl = g.shade(true, false);
    RadianceFile ref = renderReference(*g.scene, g.vpls, g.rcv);
    RadianceFile refConverged = renderReference(*converged.scene, converged.vpls, converged.rcv);
    double ratioPoint = g.floorSpikeRatio(point), ratioVsl = g.floorSpikeRatio(vsl), ratioRef = g.floorSpikeRatio(refConverged.radiance);
    double ePoint = GlossyBox::total(point), eVsl = GlossyBox::total(vsl), eRef = GlossyBox::total(ref.radiance),
           eConverged = GlossyBox::total(refConverged.radiance);
    std::printf("glossy floor max/median: point VPLs %.1f, VSL %.2f, converged reference %.2f; energy against the converged "
                "reference: VSL %.4f, point VPLs %.4f\n",
                ratioPoint, ratioVsl, ratioRef, eVsl / eConverged, ePoint / eConverged);
    EXPECT_NEAR(ePoint / eRef, 1.0, 1e-4) << "clusters = VPLs and full visibility: the point estimate is the same VPLs' reference";
    EXPECT_LT(ratioVsl, 0.05 * ratioPoint) << "VSL removes the point VPLs' spikes on the glossy floor";
    EXPECT_NEAR(eVsl / eConverged, 1.0, 0.05) << "VSL keeps the total energy within 5 % of the reference";
}

// Both kernels that shade virtual spherical lights: shadeRows (one light at a time) and
// shadeLanesVsl (16 side by side, every branch a select), each against the host.
TEST(Vsl, OpenClAgreesWithHost) {
    GlossyBox g(800);
    std::vector<std::array<float, 3>> host = g.shade(true, false);
    for (ClKernel kernel : {ClKernel::Rows, ClKernel::Lanes}) {
        std::string name;
        std::vector<std::array<float, 3>> dev = g.shade(true, true, nullptr, kernel, &name);
        EXPECT_EQ(name, kernel == ClKernel::Rows ? "shadeRows" : "shadeLanesVsl");
        size_t lit = 0, off = 0;
        for (size_t i = 0; i < host.size(); ++i)
            for (int c = 0; c < 3; ++c) {
                const bool near = std::fabs(dev[i][c] - host[i][c]) <= 1e-4 * std::max(host[i][c], 1e-3f);
                if (!near && off++ < 10) ADD_FAILURE() << name << ", receiver " << i << ": " << dev[i][c] << " against the host's " << host[i][c];
                lit += host[i][c] > 0;
            }
        EXPECT_EQ(off, 0u) << name << ": receivers' channels off by more than 1e-4";
        EXPECT_GT(lit, host.size());
    }
}
