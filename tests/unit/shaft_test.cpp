// Shaft culling: the hull test against brute-force segments, and proofs against traced rays.
#include <random>

#include <gtest/gtest.h>

#include "gltf_builder.h"
#include "stages/complete-vis/shaft.h"
#include "stages/lib/pair_rays.h"
#include "test_util.h"

using namespace amc;

namespace {

std::unique_ptr<Scene> sceneFrom(const TempDir& d, const GltfBuilder& b) {
    writeFileText(d.path("scene.gltf"), b.json());
    SceneOptions so;
    so.requireCamera = false;
    so.requireLight = false;
    return loadScene(d.path("scene.gltf"), so);
}

// Segment pq against triangle abc, in doubles: true when they meet (Moller-Trumbore, edges included).
bool segmentMeets(const double* p, const double* q, const glm::vec3& a, const glm::vec3& b, const glm::vec3& c) {
    double d[3], e1[3], e2[3], s[3];
    for (int k = 0; k < 3; ++k) d[k] = q[k] - p[k], e1[k] = double(b[k]) - a[k], e2[k] = double(c[k]) - a[k], s[k] = p[k] - a[k];
    auto cross = [](const double* x, const double* y, double* o) {
        o[0] = x[1] * y[2] - x[2] * y[1], o[1] = x[2] * y[0] - x[0] * y[2], o[2] = x[0] * y[1] - x[1] * y[0];
    };
    auto dot = [](const double* x, const double* y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
    double h[3], qv[3];
    cross(d, e2, h);
    const double det = dot(e1, h);
    if (std::fabs(det) < 1e-14) return false;  // parallel (the random scenes have no coplanar cases)
    const double u = dot(s, h) / det;
    cross(s, e1, qv);
    const double v = dot(d, qv) / det, t = dot(e2, qv) / det;
    return u >= 0 && v >= 0 && u + v <= 1 && t >= 0 && t <= 1;
}

// A random orthonormal frame (rows).
void randomFrame(std::mt19937& rng, double axis[3][3]) {
    std::normal_distribution<double> g;
    double a[3] = {g(rng), g(rng), g(rng)}, b[3] = {g(rng), g(rng), g(rng)};
    double la = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    for (double& x : a) x /= la;
    const double ab = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    for (int k = 0; k < 3; ++k) b[k] -= ab * a[k];
    double lb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    for (double& x : b) x /= lb;
    for (int k = 0; k < 3; ++k) axis[0][k] = a[k], axis[1][k] = b[k];
    axis[2][0] = a[1] * b[2] - a[2] * b[1], axis[2][1] = a[2] * b[0] - a[0] * b[2], axis[2][2] = a[0] * b[1] - a[1] * b[0];
}

// A scene of `count` random triangles in the cube [0, 10]^3, each within a cube of side 0.5 +
// spread x U(0, 1) around its center (tris: their corners, three per triangle), and its culler.
struct RandomTriangles {
    TempDir d;
    std::vector<glm::vec3> tris;
    std::unique_ptr<Scene> scene;
    std::unique_ptr<ShaftCuller> culler;
    RandomTriangles(int count, double spread, std::mt19937& rng) {
        std::uniform_real_distribution<double> u01(0, 1);
        GltfBuilder b;
        const int m = b.addMaterial(GltfBuilder::Mat{});
        for (int t = 0; t < count; ++t) {
            glm::vec3 c(float(10 * u01(rng)), float(10 * u01(rng)), float(10 * u01(rng)));
            const float size = float(0.5 + spread * u01(rng));
            glm::vec3 v[3];
            for (auto& x : v) x = c + size * glm::vec3(float(u01(rng) - 0.5), float(u01(rng) - 0.5), float(u01(rng) - 0.5));
            b.tri(m, v[0], v[1], v[2]);
            tris.insert(tris.end(), {v[0], v[1], v[2]});
        }
        scene = sceneFrom(d, b);
        culler = std::make_unique<ShaftCuller>(*scene);
    }
};

// Whether one of `segments` segments from the box (frame axis, lo..hi: its corners, its center, then
// random points) to the apex meets one of the triangles.
bool sampledSegmentMeets(const double axis[3][3], const double* lo, const double* hi, const double* apex,
                         const std::vector<glm::vec3>& tris, std::mt19937& rng, int segments = 300) {
    std::uniform_real_distribution<double> u01(0, 1);
    bool meets = false;
    for (int s = 0; s < segments && !meets; ++s) {
        double l[3], p[3] = {0, 0, 0};
        for (int k = 0; k < 3; ++k) {
            const double f = s < 8 ? double((s >> k) & 1) : s == 8 ? 0.5 : u01(rng);
            l[k] = lo[k] + f * (hi[k] - lo[k]);
        }
        for (int k = 0; k < 3; ++k)
            for (int c = 0; c < 3; ++c) p[c] += l[k] * axis[k][c];
        for (size_t t = 0; t < tris.size() && !meets; t += 3) meets = segmentMeets(p, apex, tris[t], tris[t + 1], tris[t + 2]);
    }
    return meets;
}

// A floor (y = 0, 20 x 20 around the origin) and a wall standing on it at x = 2.
int addFloorAndWall(GltfBuilder& b) {
    const int m = b.addMaterial(GltfBuilder::Mat{});
    b.quad(m, {-10, 0, -10}, {10, 0, -10}, {10, 0, 10}, {-10, 0, 10});  // the floor, y = 0
    b.quad(m, {2, 0, -3}, {2, 4, -3}, {2, 4, 3}, {2, 0, 3});            // a wall at x = 2
    return m;
}

// How many of the receivers see the light at lp through their own shadow rays: a surface VPL of
// normal ln when oriented, else a point light.
size_t seenFrom(const Scene& scene, const std::vector<ReceiverPoint>& receivers, const float* lp, const float* ln, bool oriented = true) {
    AmcVpl v{};
    for (int c = 0; c < 3; ++c) v.pos[c] = lp[c], v.normal[c] = ln[c];
    v.kind = oriented ? AMC_VPL_SURFACE : AMC_VPL_POINT;
    size_t seen = 0;
    for (const ReceiverPoint& p : receivers) {
        AmcReceiver a{};
        for (int c = 0; c < 3; ++c) a.pos[c] = p.pos[c], a.geomNormal[c] = p.geomNormal[c];
        seen += pairVisible(scene, a, v);
    }
    return seen;
}

}  // namespace

// Random triangles, random boxes in random frames (some flat), random apexes: whenever the test
// says the hull is clear, none of 300 segments from the box (its corners, center and random
// points) to the apex meets a triangle. And it is not vacuous: it proves a good share of the
// clear hulls, and refuses every hull a sampled segment shows blocked.
TEST(Shaft, HullClearAgreesWithBruteForceSegments) {
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u01(0, 1);
    uint64_t clear = 0, blocked = 0, refusedFree = 0;
    for (int sceneNo = 0; sceneNo < 4; ++sceneNo) {
        // 12, 32, 52 and 200 triangles: one, and several, tree levels; the last a tree of more than
        // 16 leaves (ShaftCuller walks small trees' leaves in a row, larger ones node by node)
        const RandomTriangles rt(sceneNo < 3 ? 12 + 20 * sceneNo : 200, sceneNo < 3 ? 3 : 1.5, rng);
        const std::vector<glm::vec3>& tris = rt.tris;
        const ShaftCuller& sc = *rt.culler;
        for (int trial = 0; trial < 1500; ++trial) {
            double axis[3][3], lo[3], hi[3], apex[3], center[3];
            randomFrame(rng, axis);
            for (int k = 0; k < 3; ++k) center[k] = 10 * u01(rng), apex[k] = -2 + 14 * u01(rng);
            for (int k = 0; k < 3; ++k) {
                const double c = axis[k][0] * center[0] + axis[k][1] * center[1] + axis[k][2] * center[2];
                const double h = u01(rng) < 0.2 ? 0.0 : 1.5 * u01(rng);  // flat along some axes
                lo[k] = c - h, hi[k] = c + h;
            }
            const bool proven = sc.hullClear(axis, lo, hi, apex);
            const bool meets = sampledSegmentMeets(axis, lo, hi, apex, tris, rng);
            ASSERT_FALSE(proven && meets) << "scene " << sceneNo << " trial " << trial << ": proven clear, but a segment meets a triangle";
            clear += proven, blocked += meets, refusedFree += !proven && !meets;
        }
    }
    std::printf("hulls proven clear %lu, shown blocked %lu, refused with no blocked segment found %lu\n", (unsigned long)clear,
                (unsigned long)blocked, (unsigned long)refusedFree);
    EXPECT_GT(clear, 1000u);
    EXPECT_GT(blocked, 1000u);
    EXPECT_LT(refusedFree, clear / 2) << "the test proves most of the hulls no sampled segment shows blocked";
}

// The planes kept across the columns of one box (Receivers::BoxSides): random triangles, one
// box per run and many apexes, every hull tested with the box's cache, as a slice's columns are.
// Whenever the test says the hull is clear, none of 300 segments from the box to the apex meets
// a triangle; the kept planes are used (most lanes' separations come from them once the cache
// fills), and the test with the cache proves at least every hull the test without it proves.
TEST(Shaft, KeptPlanesAgreeWithBruteForceSegments) {
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u01(0, 1);
    uint64_t clear = 0, clearWithout = 0, blocked = 0, kept = 0;
    for (int run = 0; run < 7; ++run) {
        const RandomTriangles rt(run < 6 ? 16 + 8 * run : 200, run < 6 ? 2 : 1, rng);  // the last: a tree of more than 16 leaves
        const std::vector<glm::vec3>& tris = rt.tris;
        const ShaftCuller& sc = *rt.culler;
        double axis[3][3], lo[3], hi[3], center[3];
        randomFrame(rng, axis);
        for (int k = 0; k < 3; ++k) center[k] = 10 * u01(rng);
        for (int k = 0; k < 3; ++k) {
            const double c = axis[k][0] * center[0] + axis[k][1] * center[1] + axis[k][2] * center[2];
            const double h = k == 0 ? 0.0 : 0.3 + u01(rng);  // flat along its first axis, as a slice's box
            lo[k] = c - h, hi[k] = c + h;
        }
        ShaftCuller::Receivers::BoxSides sides;
        for (int trial = 0; trial < 2000; ++trial) {
            double apex[3];
            for (int k = 0; k < 3; ++k) apex[k] = -2 + 14 * u01(rng);
            const bool proven = sc.hullClear(axis, lo, hi, apex, nullptr, nullptr, nullptr, &sides);
            const bool provenWithout = sc.hullClear(axis, lo, hi, apex);
            const bool meets = sampledSegmentMeets(axis, lo, hi, apex, tris, rng);
            ASSERT_FALSE(proven && meets) << "run " << run << " trial " << trial << ": proven clear with kept planes, but a segment meets a triangle";
            ASSERT_TRUE(proven || !provenWithout) << "run " << run << " trial " << trial << ": the kept planes lost a proof";
            clear += proven, clearWithout += provenWithout, blocked += meets;
        }
        for (uint8_t slots : sides.planeSlots) kept += slots & 15;
    }
    std::printf("hulls proven clear %lu with kept planes, %lu without, shown blocked %lu, planes kept %lu\n", (unsigned long)clear,
                (unsigned long)clearWithout, (unsigned long)blocked, (unsigned long)kept);
    EXPECT_GT(clear, 2000u);
    EXPECT_GT(blocked, 2000u);
    EXPECT_GT(kept, 100u);
}

// The small-scene test (clearHulls): random triangles (up to 16 leaves), one box per run, many
// apexes tested at once. For every apex and every triangle it leaves out of the apex's set, none
// of 40 segments from the box (its corners, center and random points) to the apex meets that
// triangle. It proves nearly every hull the traversal proves, and more besides; the scalar path
// gives the same sets; a larger scene is refused.
TEST(Shaft, SmallSceneHullsAgreeWithBruteForceSegments) {
    std::mt19937 rng(23);
    std::uniform_real_distribution<double> u01(0, 1);
    uint64_t clear = 0, clearTraversal = 0, lostProofs = 0, leftOut = 0;
    for (int run = 0; run < 8; ++run) {
        const RandomTriangles rt(run < 7 ? 8 + 17 * run : 128, 2, rng);  // 1 to 16 leaves
        const std::vector<glm::vec3>& tris = rt.tris;
        const ShaftCuller& sc = *rt.culler;
        ASSERT_TRUE(sc.smallScene());
        double axis[3][3], lo[3], hi[3], center[3];
        randomFrame(rng, axis);
        for (int k = 0; k < 3; ++k) center[k] = 10 * u01(rng);
        for (int k = 0; k < 3; ++k) {
            const double c = axis[k][0] * center[0] + axis[k][1] * center[1] + axis[k][2] * center[2];
            const double h = k == 0 && run % 2 == 0 ? 0.0 : 0.2 + u01(rng);  // flat along its first axis in half the runs
            lo[k] = c - h, hi[k] = c + h;
        }
        const size_t n = 600;
        std::vector<float> x(n + 16), y(n + 16), z(n + 16);
        for (size_t k = 0; k < n; ++k) x[k] = float(-2 + 14 * u01(rng)), y[k] = float(-2 + 14 * u01(rng)), z[k] = float(-2 + 14 * u01(rng));
        std::vector<uint64_t> meets(2 * n);
        sc.clearHulls(axis, lo, hi, x.data(), y.data(), z.data(), n, meets.data());
        std::vector<uint64_t> scalar(2 * n);
        sc.clearHulls(axis, lo, hi, x.data(), y.data(), z.data(), n, scalar.data(), false);
        ASSERT_EQ(meets, scalar) << "run " << run << ": the scalar path tests the apexes as the vector path does";
        for (size_t k = 0; k < n; ++k) {
            const double apex[3] = {x[k], y[k], z[k]};
            const bool proven = (meets[2 * k] | meets[2 * k + 1]) == 0;
            const bool traversal = sc.hullClear(axis, lo, hi, apex);
            clear += proven, clearTraversal += traversal, lostProofs += traversal && !proven;
            for (uint32_t t = 0; t < 128; ++t) {
                if (meets[2 * k + t / 64] >> (t % 64) & 1u) continue;
                const uint32_t st = sc.sceneTriangle(t);
                if (st == ~0u) continue;  // an empty lane
                ++leftOut;
                const std::vector<glm::vec3> one(tris.begin() + 3 * st, tris.begin() + 3 * st + 3);
                ASSERT_FALSE(sampledSegmentMeets(axis, lo, hi, apex, one, rng, 40))
                    << "run " << run << " apex " << k << ": triangle " << t << " left out, but a segment meets it";
            }
        }
    }
    std::printf("small-scene hulls proven clear %lu, by the traversal %lu (of those, %lu not by the small-scene test); triangles left out %lu\n",
                (unsigned long)clear, (unsigned long)clearTraversal, (unsigned long)lostProofs, (unsigned long)leftOut);
    EXPECT_GT(clear, 500u);
    EXPECT_GE(clear, clearTraversal);
    EXPECT_LE(lostProofs, clearTraversal / 100);
    std::mt19937 big(1);
    const RandomTriangles large(200, 1, big);
    EXPECT_FALSE(large.culler->smallScene());
    const double axis[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
    std::vector<float> p(16, 5.0f);
    std::vector<uint64_t> m(2);
    EXPECT_THROW(large.culler->clearHulls(axis, lo, hi, p.data(), p.data(), p.data(), 1, m.data()), std::logic_error);
}

// A floor with a wall standing on it, receivers on the floor: a light above the far side of the
// wall is hidden from some of them (unproven), one low behind the wall from all of them (proven
// hidden), one on the near side is proven visible, one in the floor's plane is unproven (the side
// its rays leave from is rounding's choice); every proof agrees with every receiver's own shadow ray.
TEST(Shaft, ProofsAgreeWithShadowRays) {
    TempDir d;
    GltfBuilder b;
    addFloorAndWall(b);
    auto scene = sceneFrom(d, b);
    ShaftCuller sc(*scene);
    std::vector<ReceiverPoint> rows;
    for (int i = 0; i < 10; ++i)
        for (int k = 0; k < 10; ++k) rows.push_back(ReceiverPoint{{-3.0f + 0.2f * float(i), 0.0f, -1.0f + 0.2f * float(k)}, {0, 1, 0}});
    const ShaftCuller::Receivers r = sc.receivers(rows.data(), rows.size());
    auto seenBy = [&](const float* lp, const float* ln) { return seenFrom(*scene, rows, lp, ln); };
    auto seenByAll = [&](const float* lp, const float* ln) { return seenBy(lp, ln) == rows.size(); };
    const float down[3] = {0, -1, 0}, up[3] = {0, 1, 0}, none[3] = {0, 0, 0};
    const float near[3] = {-2, 5, 0}, far[3] = {6, 1, 5}, onFloor[3] = {-8, 0, 0}, ceiling[3] = {0, 9.9f, 0};
    EXPECT_TRUE(sc.clear(r, near, down, true));
    EXPECT_TRUE(sc.clear(r, ceiling, down, true));
    EXPECT_TRUE(sc.clear(r, near, none, false)) << "a point light";
    EXPECT_EQ(sc.classify(r, far, down, true), ShaftCuller::kUnknown) << "behind the wall, seen by some";
    EXPECT_FALSE(seenByAll(far, down));
    EXPECT_GT(seenBy(far, down), 0u);
    const float low[3] = {6, 1, 0};
    EXPECT_EQ(sc.classify(r, low, down, true), ShaftCuller::kHidden) << "low behind the wall";
    EXPECT_EQ(seenBy(low, down), 0u);
    const float lowWide[3] = {6, 1, 9};  // past the wall's end as seen from some receivers
    EXPECT_NE(sc.classify(r, lowWide, down, true), ShaftCuller::kHidden);
    EXPECT_GT(seenBy(lowWide, down), 0u);
    // In the receivers' plane: the floor's normal is exactly +y, so the set-up's side tests are
    // exact (every ray leaves the front, at height eps, toward the light's offset end at eps).
    EXPECT_TRUE(sc.clear(r, onFloor, up, true)) << "a surface light in the receivers' plane";
    EXPECT_TRUE(seenByAll(onFloor, up));
    EXPECT_FALSE(sc.clear(r, onFloor, none, false)) << "a point light in the receivers' plane";
    // A light whose shadow crosses the wall's diagonal: neither of its triangles alone hides the
    // receivers, the two together do.
    const float acrossDiagonal[3] = {6, 4, 0};
    EXPECT_EQ(sc.classify(r, acrossDiagonal, down, true), ShaftCuller::kHidden) << "behind both halves of the wall";
    EXPECT_EQ(seenBy(acrossDiagonal, down), 0u);
    // Below the floor: the rays leave from its back side, into empty space.
    const float below[3] = {-2, -5, 0};
    EXPECT_TRUE(sc.clear(r, below, up, true));
    for (const float* l : {near, ceiling, below}) EXPECT_TRUE(seenByAll(l, l == below ? up : down));
    // Random lights in the room: every proof is confirmed by the rays.
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-9.5f, 9.5f);
    // A third of them on the floor (normal up) or on the wall's plane (normal -x or +x), where
    // the side tests are the exact ones.
    const float minusX[3] = {-1, 0, 0}, plusX[3] = {1, 0, 0};
    int visible = 0, hidden = 0, inPlane = 0;
    for (int t = 0; t < 900; ++t) {
        float l[3] = {u(rng), 0.05f + std::fabs(u(rng)) / 2, u(rng)};
        const float* n = down;
        if (t % 3 == 1) l[1] = 0.0f, n = up;
        if (t % 6 == 2) l[0] = 2.0f, n = l[2] < 0 ? minusX : plusX;
        const ShaftCuller::Proof p = sc.classify(r, l, n, true);
        if (p == ShaftCuller::kVisible) {
            ++visible, inPlane += n != down;
            ASSERT_TRUE(seenByAll(l, n)) << "light at " << l[0] << " " << l[1] << " " << l[2];
        } else if (p == ShaftCuller::kHidden) {
            ++hidden, inPlane += n != down;
            ASSERT_EQ(seenBy(l, n), 0u) << "light at " << l[0] << " " << l[1] << " " << l[2];
        }
    }
    EXPECT_GT(visible, 150);
    EXPECT_GT(hidden, 10);
    EXPECT_GT(inPlane, 50);
    // Distant lights (point lights 1e4 scene radii out, README "Environments and directional lights"), half of them low
    // toward the wall (+x), the rest anywhere: every proof agrees with the rays, and far lights
    // are proven both visible and hidden.
    const float D = 1e4f * scene->sphereRadius;
    std::mt19937 farRng(7);
    std::uniform_real_distribution<float> uf(0.0f, 1.0f);
    int farVisible = 0, farHidden = 0;
    for (int t = 0; t < 400; ++t) {
        glm::vec3 w = t % 2 ? glm::vec3(1.0f, 0.6f * uf(farRng), 0.8f * (uf(farRng) - 0.5f)) : glm::vec3(uf(farRng) - 0.5f, uf(farRng) - 0.5f, uf(farRng) - 0.5f);
        w = glm::normalize(w);
        const glm::vec3 p = scene->sphereCenter + D * w;
        const float lf[3] = {p.x, p.y, p.z};
        const ShaftCuller::Proof proof = sc.classify(r, lf, none, false);
        if (proof == ShaftCuller::kUnknown) continue;
        (proof == ShaftCuller::kVisible ? farVisible : farHidden)++;
        ASSERT_EQ(seenFrom(*scene, rows, lf, none, false), proof == ShaftCuller::kVisible ? rows.size() : 0u)
            << "light toward " << w.x << " " << w.y << " " << w.z;
    }
    EXPECT_GT(farVisible, 100);
    EXPECT_GT(farHidden, 20);
    // Receivers on the wall's face toward -x (normal exactly -x), lights in the room and in the
    // wall's plane (on it, or past its ends).
    std::vector<ReceiverPoint> wall;
    for (int i = 0; i < 8; ++i)
        for (int k = 0; k < 8; ++k) wall.push_back(ReceiverPoint{{2.0f, 0.5f + 0.4f * float(i), -2.5f + 0.6f * float(k)}, {-1, 0, 0}});
    const ShaftCuller::Receivers rw = sc.receivers(wall.data(), wall.size());
    auto seenOnWall = [&](const float* lp, const float* ln) { return seenFrom(*scene, wall, lp, ln); };
    int wallProofs = 0, wallInPlane = 0;
    for (int t = 0; t < 600; ++t) {
        float l[3] = {u(rng), 0.05f + std::fabs(u(rng)) / 2, u(rng)};
        const float* n = down;
        if (t % 2) l[0] = 2.0f, n = t % 4 == 1 ? minusX : plusX;
        const ShaftCuller::Proof p = sc.classify(rw, l, n, true);
        if (p == ShaftCuller::kUnknown) continue;
        ++wallProofs, wallInPlane += n != down;
        ASSERT_EQ(seenOnWall(l, n), p == ShaftCuller::kVisible ? wall.size() : 0u) << "light at " << l[0] << " " << l[1] << " " << l[2];
    }
    EXPECT_GT(wallProofs, 100);
    EXPECT_GT(wallInPlane, 30);
}

// The small-scene proofs (prove, every column at once) in the floor and wall scene, a block
// standing on the floor too: receivers on the floor and on the wall's face (two groups), lights
// in the room (a third on the floor or on the wall's plane). Every proof agrees with every
// receiver's own shadow ray; the hidden proofs include every one classify finds, and the visible
// ones nearly all.
TEST(Shaft, SmallSceneProofsAgreeWithShadowRays) {
    TempDir d;
    GltfBuilder b;
    const int m = addFloorAndWall(b);
    b.quad(m, {-6, 0, 4}, {-6, 2, 4}, {-4, 2, 4}, {-4, 0, 4});  // a block's faces
    b.quad(m, {-6, 2, 4}, {-6, 2, 6}, {-4, 2, 6}, {-4, 2, 4});
    b.quad(m, {-6, 0, 4}, {-6, 0, 6}, {-6, 2, 6}, {-6, 2, 4});
    b.quad(m, {-4, 0, 4}, {-4, 2, 4}, {-4, 2, 6}, {-4, 0, 6});
    auto scene = sceneFrom(d, b);
    ShaftCuller sc(*scene);
    ASSERT_TRUE(sc.smallScene());
    struct Light {
        float b[3], nb[3];
        bool hasNb;
    };
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-9.5f, 9.5f);
    std::vector<Light> lights;
    for (int t = 0; t < 900; ++t) {
        Light l{{u(rng), 0.05f + std::fabs(u(rng)) / 2, u(rng)}, {0, -1, 0}, true};
        if (t % 3 == 1) l.b[1] = 0.0f, l.nb[1] = 1;
        if (t % 6 == 2) l.b[0] = 2.0f, l.nb[1] = 0, l.nb[0] = l.b[2] < 0 ? -1.0f : 1.0f;
        if (t % 10 == 9) l.hasNb = false, l.nb[0] = l.nb[1] = l.nb[2] = 0;  // a point light
        lights.push_back(l);
    }
    int visible = 0, hidden = 0, visibleClassify = 0, lost = 0;
    for (int groups = 1; groups <= 2; ++groups) {
        std::vector<ReceiverPoint> rows;
        for (int i = 0; i < 6; ++i)
            for (int k = 0; k < 6; ++k) {
                rows.push_back(ReceiverPoint{{-3.0f + 0.3f * float(i), 0.0f, -1.0f + 0.3f * float(k)}, {0, 1, 0}});
                if (groups == 2) rows.push_back(ReceiverPoint{{2.0f, 0.5f + 0.3f * float(i), -2.5f + 0.4f * float(k)}, {-1, 0, 0}});
            }
        const ShaftCuller::Receivers r = sc.receivers(rows.data(), rows.size());
        ASSERT_EQ(r.groups, groups);
        std::vector<uint8_t> proven;
        sc.prove(r, lights.data(), uint32_t(lights.size()), proven);
        ASSERT_EQ(proven.size(), lights.size());
        const ShaftCuller::Receivers r2 = sc.receivers(rows.data(), rows.size());
        for (size_t j = 0; j < lights.size(); ++j) {
            const Light& l = lights[j];
            const ShaftCuller::Proof c = sc.classify(r2, l.b, l.nb, l.hasNb);
            visibleClassify += c == ShaftCuller::kVisible;
            lost += c != ShaftCuller::kUnknown && proven[j] != c;
            if (c == ShaftCuller::kHidden) {
                EXPECT_EQ(proven[j], ShaftCuller::kHidden) << "light " << j;
            }
            if (proven[j] == ShaftCuller::kUnknown) continue;
            visible += proven[j] == ShaftCuller::kVisible, hidden += proven[j] == ShaftCuller::kHidden;
            const size_t seen = seenFrom(*scene, rows, l.b, l.nb, l.hasNb);
            ASSERT_EQ(seen, proven[j] == ShaftCuller::kVisible ? rows.size() : 0u) << "light " << j << " at " << l.b[0] << " " << l.b[1] << " " << l.b[2];
        }
    }
    std::printf("small-scene proofs: %d visible (classify %d), %d hidden; %d of classify's proofs not found\n", visible, visibleClassify, hidden, lost);
    EXPECT_GT(visible, 100);
    EXPECT_GT(hidden, 10);
    EXPECT_GE(visible, visibleClassify);
    EXPECT_LE(lost, visibleClassify / 100);
}

// The hidden test's vector path (the 8 box corners side by side, where the CPU has AVX-512)
// answers as the scalar one, for every triangle of a scene of quads (partners) and lone
// triangles, boxes in random frames and random apexes, a share of them behind the wall (so that
// both answers occur).
TEST(Shaft, HiddenTestVectorPathAnswersAsTheScalarOne) {
    TempDir d;
    GltfBuilder b;
    const int m = addFloorAndWall(b);
    b.quad(m, {-6, 0, 4}, {-6, 2, 4}, {-4, 2, 4}, {-4, 0, 4});
    b.tri(m, {5, 1, -4}, {5, 3, -1}, {5, 1, 2});    // lone triangles, facing x and at a slant
    b.tri(m, {6, 0, 3}, {8, 3, 4}, {7, 1, 6});
    auto scene = sceneFrom(d, b);
    ShaftCuller sc(*scene);
    std::vector<uint32_t> tris;
    for (uint32_t t = 0; t < 64 * ShaftCuller::kLeaf; ++t)
        if (sc.sceneTriangle(t) != ~0u) tris.push_back(t);
    ASSERT_EQ(tris.size(), 8u);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u01(0, 1);
    int hidden = 0, tested = 0, partnered = 0;
    for (int run = 0; run < 3000; ++run) {
        double axis[3][3], lo[3], hi[3], corners[8][3], apex[3];
        randomFrame(rng, axis);
        const bool behind = run % 2 == 0;  // a box before the wall (x < 2), the apex behind it
        double c[3] = {behind ? -2 + 3 * u01(rng) : -8 + 16 * u01(rng), 0.1 + 3 * u01(rng), -4 + 8 * u01(rng)};
        for (int k = 0; k < 3; ++k) {
            const double w = run % 5 == 0 ? 0.0 : 0.02 + 0.6 * u01(rng);  // some flat
            const double cc = c[0] * axis[k][0] + c[1] * axis[k][1] + c[2] * axis[k][2];
            lo[k] = cc - w, hi[k] = cc + w;
        }
        for (int q = 0; q < 8; ++q)
            for (int k = 0; k < 3; ++k) {
                corners[q][k] = 0;
                for (int a = 0; a < 3; ++a) corners[q][k] += ((q >> a) & 1 ? hi[a] : lo[a]) * axis[a][k];
            }
        apex[0] = behind ? 2.5 + 5 * u01(rng) : -8 + 16 * u01(rng), apex[1] = 0.2 + 4 * u01(rng), apex[2] = -4 + 8 * u01(rng);
        for (uint32_t t : tris) {
            const bool scalar = sc.hiddenBy(t, corners, apex, false), vector = sc.hiddenBy(t, corners, apex, true);
            ASSERT_EQ(vector, scalar) << "run " << run << ", triangle " << t;
            ++tested, hidden += scalar, partnered += scalar && sc.partner(t).tri != ~0u;
        }
    }
    std::printf("hidden test: %d of %d hidden (%d with a partner)\n", hidden, tested, partnered);
    EXPECT_GT(hidden, 300);
    EXPECT_GT(partnered, 100);
    EXPECT_GT(tested - hidden, 10000);
}

// Partners: the two halves of each quad, and no triangle with one in another plane.
TEST(Shaft, PartnersAreTheHalvesOfAQuad) {
    TempDir d;
    GltfBuilder b;
    const int m = addFloorAndWall(b);                 // the wall shares no edge with the floor
    b.tri(m, {10, 0, -10}, {10, 0, 10}, {12, 1, 0});  // a ramp off the floor's edge: not coplanar
    auto scene = sceneFrom(d, b);
    ShaftCuller sc(*scene);
    int pairs = 0, alone = 0;
    for (uint32_t t = 0; t < 8 * 8; ++t) {
        const ShaftCuller::Partner p = sc.partner(t);
        if (p.tri == ~0u) {
            ++alone;
            continue;
        }
        ++pairs;
        EXPECT_EQ(sc.partner(p.tri).tri, t) << "partners are mutual here";
        EXPECT_NE(p.tri, t);
    }
    EXPECT_EQ(pairs, 4) << "floor and wall halves";
}

// A culler over no triangles (a scene whose geometry is taken away before it is built): every
// hull is clear, and a column of receivers is proven visible whatever the light.
TEST(Shaft, NoTrianglesEveryHullClear) {
    TempDir d;
    GltfBuilder b;
    int m = b.addMaterial(GltfBuilder::Mat{});
    b.tri(m, {0, 0, 0}, {1, 0, 0}, {0, 1, 0});
    auto scene = sceneFrom(d, b);
    scene->positions.clear(), scene->normals.clear(), scene->uvs.clear(), scene->triMaterial.clear();
    ASSERT_EQ(scene->triangleCount(), 0u);
    ShaftCuller sc(*scene);
    const double axis[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    const double lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1}, apex[3] = {0.5, 3, 0.25};
    EXPECT_TRUE(sc.hullClear(axis, lo, hi, apex));
    std::vector<ReceiverPoint> rows(8);
    for (int i = 0; i < 8; ++i) rows[i] = ReceiverPoint{{float(i % 4), 0, float(i / 4)}, {0, 1, 0}};
    const ShaftCuller::Receivers r = sc.receivers(rows.data(), rows.size());
    const float light[3] = {0.5f, 2, 0.5f}, down[3] = {0, -1, 0}, none[3] = {0, 0, 0};
    EXPECT_EQ(sc.classify(r, light, down, true), ShaftCuller::kVisible);
    EXPECT_EQ(sc.classify(r, light, none, false), ShaftCuller::kVisible);
}
