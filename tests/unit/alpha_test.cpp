// Alpha-masked surfaces (README "Scenes"): glTF's alphaMode MASK (and BLEND, rendered as MASK).
// Rays pass through a masked surface where alpha < alphaCutoff, in every ray query; the shaft
// test never proves a column hidden behind one; a masked emitter emits where its surface is.
#include <cmath>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include "formats/files.h"
#include "gltf_builder.h"
#include "stages/complete-vis/shaft.h"
#include "stages/lib/pair_rays.h"
#include "stages/vplgen/vplgen.h"
#include "test_util.h"

using namespace amc;

namespace {

// A 2 x 2 RGBA checker (white; alpha 1 at texels (0, 0) and (1, 1), 0 at the others). Sampled
// bilinearly and repeating, its alpha is >= 0.5 exactly where the nearest texel's is 1: at uv
// with floor(2u) + floor(2v) even.
void writeChecker(const std::string& path) {
    const unsigned char px[16] = {255, 255, 255, 255, 255, 255, 255, 0, 255, 255, 255, 0, 255, 255, 255, 255};
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out);
    OIIO::ImageSpec spec(2, 2, 4, OIIO::TypeDesc::UINT8);
    ASSERT_TRUE(out->open(path, spec));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px));
    out->close();
}
bool checkerOpaque(float u, float v) { return (int(std::floor(2 * u)) + int(std::floor(2 * v))) % 2 == 0; }

// A unit quad at z = 0 over x, y in [0, 1] with uv = (x, y), of material m (its other settings as
// given), the checker as its base colour texture.
GltfBuilder sheet(const GltfBuilder::Mat& m) {
    GltfBuilder b;
    const int k = b.addMaterial(m);
    b.quadUV(k, {0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0}, {1, 0}, {1, 1}, {0, 1});
    return b;
}
GltfBuilder::Mat maskMat(const std::string& mode = "MASK", float cutoff = -1) {
    GltfBuilder::Mat m;
    m.alphaMode = mode;
    m.alphaCutoff = cutoff;
    m.baseColorImage = "checker.png";
    return m;
}

std::unique_ptr<Scene> load(const TempDir& d, const std::string& json) {
    writeChecker(d.path("checker.png"));
    writeFileText(d.path("scene.gltf"), json);
    SceneOptions so;
    so.requireCamera = false;
    so.requireLight = false;
    return loadScene(d.path("scene.gltf"), so);
}
std::string loadError(const TempDir& d, const std::string& json) {
    try {
        load(d, json);
    } catch (const std::exception& e) {
        return e.what();
    }
    return "(loaded)";
}

// For a grid of points of the sheet (away from the checker's edges), whether a ray down the z
// axis through each is stopped by it, through each ray query the stages use.
struct Through {
    std::vector<glm::vec2> uv;
    std::vector<uint8_t> hit, occluded, batch, packet, visible;
};
Through rays(const Scene& s) {
    Through t;
    for (int i = 0; i < 40; ++i)
        for (int k = 0; k < 40; ++k) {
            const float u = (i + 0.5f) / 40, v = (k + 0.5f) / 40;
            if (std::fabs(u - 0.5f) < 0.02f || std::fabs(v - 0.5f) < 0.02f) continue;
            t.uv.push_back({u, v});
        }
    const size_t n = t.uv.size();
    std::vector<glm::vec3> org(n), dir(n, glm::vec3(0, 0, -1));
    std::vector<float> tfar(n, 2.0f);
    for (size_t q = 0; q < n; ++q) {
        org[q] = glm::vec3(t.uv[q], 1.0f);
        t.hit.push_back(s.intersect(org[q], dir[q]).valid);
        t.occluded.push_back(s.occluded(org[q], dir[q], 2.0f));
        t.visible.push_back(!s.visible(org[q], glm::vec3(0, 0, 1), org[q] - glm::vec3(0, 0, 2), glm::vec3(0, 0, 1)));
    }
    t.batch.resize(n);
    s.occludedBatch(n, org.data(), dir.data(), tfar.data(), t.batch.data());
    for (size_t base = 0; base < n; base += 16) {  // the packets complete-vis fills itself
        alignas(64) Scene::RayPacket16 p{};
        alignas(64) int valid[16] = {};
        const size_t m = std::min<size_t>(16, n - base);
        for (size_t k = 0; k < m; ++k) {
            p.orgX[k] = org[base + k].x, p.orgY[k] = org[base + k].y, p.orgZ[k] = org[base + k].z;
            p.dirX[k] = 0, p.dirY[k] = 0, p.dirZ[k] = -1, p.tfar[k] = 2.0f, p.mask[k] = ~0u;
            valid[k] = -1;
        }
        s.occludedFirst(m, valid, p);
        for (size_t k = 0; k < m; ++k) t.packet.push_back(p.tfar[k] < 0.0f);
    }
    return t;
}

}  // namespace

TEST(Alpha, MaskedSurfaceLetsRaysThroughItsHoles) {
    TempDir d;
    auto s = load(d, sheet(maskMat()).json());
    EXPECT_EQ(s->maskedTriangles, 2u);
    const Through t = rays(*s);
    size_t open = 0;
    for (size_t q = 0; q < t.uv.size(); ++q) {
        const bool expect = checkerOpaque(t.uv[q].x, t.uv[q].y);
        open += !expect;
        EXPECT_EQ(bool(t.hit[q]), expect) << "intersect at uv " << t.uv[q].x << " " << t.uv[q].y;
        EXPECT_EQ(bool(t.occluded[q]), expect) << "occluded";
        EXPECT_EQ(bool(t.batch[q]), expect) << "occludedBatch";
        EXPECT_EQ(bool(t.packet[q]), expect) << "occludedFirst";
        EXPECT_EQ(bool(t.visible[q]), expect) << "visible";
    }
    EXPECT_EQ(open * 2, t.uv.size()) << "half the points lie over holes";
    // Two masked sheets, one above the other, the upper one's checker shifted by a quarter: a ray
    // passes only where both let it (a hit filtered out does not end the traversal).
    GltfBuilder two = sheet(maskMat());
    two.quadUV(0, {0, 0, 0.5f}, {1, 0, 0.5f}, {1, 1, 0.5f}, {0, 1, 0.5f}, {0.25f, 0}, {1.25f, 0}, {1.25f, 1}, {0.25f, 1});
    TempDir d2;
    auto s2 = load(d2, two.json());
    const Through t2 = rays(*s2);
    for (size_t q = 0; q < t2.uv.size(); ++q) {
        const bool expect = checkerOpaque(t2.uv[q].x, t2.uv[q].y) || checkerOpaque(t2.uv[q].x + 0.25f, t2.uv[q].y);
        EXPECT_EQ(bool(t2.hit[q]), expect);
        EXPECT_EQ(bool(t2.packet[q]), expect);
    }
}

// Masked and opaque triangles together (Embree's two geometries): a hit names the right
// triangle, the sheet's over its squares and the floor's below its holes.
TEST(Alpha, HitsNameTheirTriangleInAMixedScene) {
    TempDir d;
    GltfBuilder b;
    GltfBuilder::Mat floorMat;
    b.quad(b.addMaterial(floorMat), {-1, -1, -1}, {2, -1, -1}, {2, 2, -1}, {-1, 2, -1});
    const int k = b.addMaterial(maskMat());
    b.quadUV(k, {0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0}, {1, 0}, {1, 1}, {0, 1});
    auto s = load(d, b.json());
    ASSERT_EQ(s->maskedTriangles, 2u);
    size_t sheet = 0, below = 0;
    for (int i = 0; i < 20; ++i)
        for (int j = 0; j < 20; ++j) {
            const float u = (i + 0.5f) / 20, v = (j + 0.3f) / 20;
            const Hit h = s->intersect(glm::vec3(u, v, 1), glm::vec3(0, 0, -1));
            ASSERT_TRUE(h.valid);
            const bool onSheet = checkerOpaque(u, v);
            EXPECT_EQ(s->masked(h.triangle), onSheet);
            EXPECT_NEAR(h.t, onSheet ? 1.0f : 2.0f, 1e-5f);
            const SurfacePoint sp = s->surface(h.triangle, h.u, h.v);
            EXPECT_NEAR(sp.position.x, u, 1e-5f);
            EXPECT_NEAR(sp.position.y, v, 1e-5f);
            (onSheet ? sheet : below)++;
        }
    EXPECT_EQ(sheet, below);
}

TEST(Alpha, ModesCutoffsAndRefusals) {
    auto hits = [](const std::string& json) {
        TempDir d;
        auto s = load(d, json);
        const Through t = rays(*s);
        size_t n = 0;
        for (uint8_t h : t.hit) n += h;
        return std::make_pair(n, t.hit.size());
    };
    {  // OPAQUE (and no alphaMode at all): alpha is ignored
        GltfBuilder::Mat m = maskMat("OPAQUE");
        auto [n, all] = hits(sheet(m).json());
        EXPECT_EQ(n, all);
        m.alphaMode.clear();
        EXPECT_EQ(hits(sheet(m).json()).first, all);
    }
    {  // the factor alone: alpha 0.3 against the default cutoff 0.5, then against 0.2
        GltfBuilder::Mat m;
        m.alphaMode = "MASK";
        m.alpha = 0.3f;
        EXPECT_EQ(hits(sheet(m).json()).first, 0u);
        m.alphaCutoff = 0.2f;
        auto [n, all] = hits(sheet(m).json());
        EXPECT_EQ(n, all);
    }
    {  // the texture's alpha times the factor: 0.8 x alpha >= 0.4 where alpha >= 0.5, the checker's squares
        GltfBuilder::Mat m = maskMat("MASK", 0.4f);
        m.alpha = 0.8f;
        auto [n, all] = hits(sheet(m).json());
        EXPECT_EQ(2 * n, all);
        m.alpha = 0.3f;  // under the cutoff everywhere
        EXPECT_EQ(hits(sheet(m).json()).first, 0u);
    }
    {  // BLEND: rendered as MASK at 0.5, with a warning naming the material
        TempDir d;
        GltfBuilder::Mat m = maskMat("BLEND");
        m.alpha = 1;
        GltfBuilder b = sheet(m);
        auto s = load(d, b.json());
        EXPECT_EQ(s->maskedTriangles, 2u);
        ASSERT_EQ(s->warnings.size(), 1u);
        EXPECT_EQ(s->warnings[0], "material '0': alphaMode BLEND rendered as MASK with alphaCutoff 0.5 (visibility is 0 or 1)");
        auto [n, all] = hits(b.json());
        EXPECT_EQ(2 * n, all);
    }
    TempDir d;
    const std::string scene = d.path("scene.gltf") + ": ";
    std::string cutoff = sheet(maskMat("MASK", 0.25f)).json();
    cutoff.replace(cutoff.find("0.250000"), 8, "-1");
    EXPECT_EQ(loadError(d, cutoff), scene + "material '0': alphaCutoff must be a finite number of at least 0");
    EXPECT_EQ(loadError(d, sheet(maskMat("CUTOUT")).json()), scene + "material '0': unknown alphaMode 'CUTOUT' (OPAQUE, MASK or BLEND)");
}

// A sheet with holes between the receivers and the lights: the shaft test's hidden proof, which
// an opaque sheet gets, would be wrong. It may still prove a column visible past the sheet.
TEST(Alpha, ShaftTestNeverHidesBehindAMask) {
    std::vector<ReceiverPoint> rows;
    for (int i = 0; i < 8; ++i)
        for (int k = 0; k < 8; ++k) rows.push_back(ReceiverPoint{{0.3f + 0.05f * float(i), 0.3f + 0.05f * float(k), -1.0f}, {0, 0, 1}});
    auto seen = [&](const Scene& s, const float* lp) {
        size_t n = 0;
        for (const ReceiverPoint& p : rows) {
            AmcReceiver a{};
            AmcVpl v{};
            for (int c = 0; c < 3; ++c) a.pos[c] = p.pos[c], a.geomNormal[c] = p.geomNormal[c], v.pos[c] = lp[c];
            v.kind = AMC_VPL_POINT;
            n += pairVisible(s, a, v);
        }
        return n;
    };
    const float none[3] = {0, 0, 0};
    const float above[3] = {0.5f, 0.5f, 1.0f}, beside[3] = {1.6f, 0.5f, 1.0f}, aside[3] = {3.0f, 0.5f, 1.0f};
    for (bool masked : {false, true}) {
        TempDir d;
        GltfBuilder::Mat m = maskMat(masked ? "MASK" : "OPAQUE");
        GltfBuilder b;
        const int k = b.addMaterial(m);
        // A sheet of 4 x 4 checkers over x, y in [-1, 2] at z = 0: the receivers lie below its middle.
        b.quadUV(k, {-1, -1, 0}, {2, -1, 0}, {2, 2, 0}, {-1, 2, 0}, {0, 0}, {2, 0}, {2, 2}, {0, 2});
        auto s = load(d, b.json());
        ShaftCuller sc(*s);
        const ShaftCuller::Receivers r = sc.receivers(rows.data(), rows.size());
        // Lights whose rays cross the sheet across its diagonal (the hidden test needs both of its
        // triangles) and within one triangle, both over the corner of a checker square.
        for (const float* light : {above, beside}) {
            const auto proof = sc.classify(r, light, none, false);
            const size_t n = seen(*s, light);
            if (!masked) {
                EXPECT_EQ(proof, ShaftCuller::kHidden) << "an opaque sheet hides the light above it";
                EXPECT_EQ(n, 0u);
            } else {
                EXPECT_EQ(proof, ShaftCuller::kUnknown) << "some rays pass through the holes";
                EXPECT_GT(n, 0u);
                EXPECT_LT(n, rows.size());
            }
        }
        EXPECT_TRUE(sc.clear(r, aside, none, false) || seen(*s, aside) < rows.size());  // never a wrong proof
        if (sc.clear(r, aside, none, false)) {
            EXPECT_EQ(seen(*s, aside), rows.size());
        }
    }
}

// An emitter with holes emits from its surface only: about half the power of the same emitter
// whole, and no VPL where it has a hole.
TEST(Alpha, MaskedEmitterEmitsFromItsSurfaceOnly) {
    glm::dvec3 power[2];
    for (int masked = 0; masked < 2; ++masked) {
        TempDir d;
        GltfBuilder::Mat m = maskMat(masked ? "MASK" : "OPAQUE");
        m.emission = glm::vec3(2.0f);
        GltfBuilder b = sheet(m);
        GltfBuilder::Mat floorMat;
        b.quad(b.addMaterial(floorMat), {-2, -2, -1}, {3, -2, -1}, {3, 3, -1}, {-2, 3, -1});
        auto s = load(d, b.json());
        VplgenOptions o;
        o.count = 20000;
        o.maxDepth = 1;  // the emitter's own VPLs
        o.clamping = 0;
        const VplFile v = generateVpls(*s, o);
        power[masked] = glm::dvec3(0.0);
        for (const AmcVpl& x : v.vpls) {
            ASSERT_EQ(x.kind, uint32_t(AMC_VPL_AREA));
            power[masked] += glm::dvec3(x.power[0], x.power[1], x.power[2]);
            const bool nearEdge = std::fabs(x.pos[0] - 0.5f) < 1e-4f || std::fabs(x.pos[1] - 0.5f) < 1e-4f;
            if (masked && !nearEdge) {
                EXPECT_TRUE(checkerOpaque(x.pos[0], x.pos[1])) << "a VPL in a hole at " << x.pos[0] << " " << x.pos[1];
            }
        }
    }
    EXPECT_NEAR(power[1].x / power[0].x, 0.5, 0.02);
}

// COLOR_0 multiplies the base colour and the alpha (linear, interpolated over the triangle).
TEST(VertexColours, MultiplyTheBaseColourAndTheAlpha) {
    for (int comps : {4, 3}) {
        TempDir d;
        GltfBuilder::Mat m;
        m.base = glm::vec3(0.5f, 1.0f, 1.0f);
        m.alphaMode = "MASK";
        GltfBuilder b;
        const int k = b.addMaterial(m);
        b.tri(k, {0, 0, 0}, {1, 0, 0}, {0, 1, 0});
        b.colors[k] = {{1, 0, 0, 1}, {0, 1, 0, 1}, {0, 0, 1, 0}};
        b.colorComponents = comps;
        GltfBuilder::Mat plain;
        b.tri(b.addMaterial(plain), {2, 0, 0}, {3, 0, 0}, {2, 1, 0});  // no COLOR_0: white
        auto s = load(d, b.json());
        const uint32_t c = s->triMaterial[0] == 0 ? 0 : 1, p = 1 - c;  // the coloured triangle, the plain one
        const SurfacePoint sp = s->surface(c, 0.25f, 0.5f);  // weights 0.25, 0.25, 0.5
        EXPECT_NEAR(sp.albedo.x, 0.5f * 0.25f, 1e-6f);
        EXPECT_NEAR(sp.albedo.y, 0.25f, 1e-6f);
        EXPECT_NEAR(sp.albedo.z, 0.5f, 1e-6f);
        EXPECT_EQ(s->surface(p, 0.3f, 0.3f).albedo, glm::vec3(0.5f));  // the plain material: no COLOR_0, white
        // alpha 1 - (weight of the third vertex) when VEC4 (the mask keeps v <= 0.5), 1 when VEC3
        EXPECT_TRUE(s->opaqueAt(c, 0.25f, 0.4f));
        EXPECT_EQ(s->opaqueAt(c, 0.25f, 0.6f), comps == 3);
        EXPECT_TRUE(s->opaqueAt(p, 0.25f, 0.6f));
    }
    TempDir d;
    GltfBuilder b;
    const int k = b.addMaterial(GltfBuilder::Mat{});
    b.tri(k, {0, 0, 0}, {1, 0, 0}, {0, 1, 0});
    b.colors[k] = {{1, 1, 1, 1}, {1, 1, 1, 1}, {1, 1, 1, 1}};
    b.colorComponents = 2;
    EXPECT_EQ(loadError(d, b.json()), d.path("scene.gltf") + ": mesh '' primitive 0: accessor 1 has 2 components, expected 4");
}

// KHR_texture_transform moves where a texture is read: the mask's holes move with it.
TEST(TextureTransform, MovesTheTextureOverTheSurface) {
    auto opaqueWith = [](const std::string& extra, auto expect) {
        TempDir d;
        GltfBuilder::Mat m = maskMat();
        m.baseColorExtra = extra;
        GltfBuilder b = sheet(m);
        b.extensionsUsed += R"(,"KHR_texture_transform")";
        auto s = load(d, b.json());
        const Through t = rays(*s);
        size_t wrong = 0;
        for (size_t q = 0; q < t.uv.size(); ++q) {
            const glm::vec2 uv = t.uv[q];
            const glm::vec2 w = expect(uv);
            // away from the moved checker's edges (the sampled points avoid the unmoved ones only)
            const auto edge = [](float x) { const float f = x * 2 - std::floor(x * 2); return f < 0.02f || f > 0.98f; };
            if (edge(w.x) || edge(w.y)) continue;
            wrong += bool(t.hit[q]) != checkerOpaque(w.x, w.y);
        }
        return wrong;
    };
    const char* shift = R"(,"extensions":{"KHR_texture_transform":{"offset":[0.25,0]}})";
    EXPECT_EQ(opaqueWith(shift, [](glm::vec2 uv) { return uv + glm::vec2(0.25f, 0); }), 0u);
    EXPECT_GT(opaqueWith(shift, [](glm::vec2 uv) { return uv; }), 100u) << "the transform moves the holes";
    // The extension's example: the lower left quadrant, turned 90 degrees clockwise.
    const char* example = R"(,"extensions":{"KHR_texture_transform":{"offset":[0,1],"rotation":1.57079632679,"scale":[0.5,0.5]}})";
    EXPECT_EQ(opaqueWith(example, [](glm::vec2 uv) { return glm::vec2(0.5f * uv.y, 1 - 0.5f * uv.x); }), 0u);
    // A rotation the checker is not symmetric under: (c, s; -s, c), not its transpose.
    const char* turn = R"(,"extensions":{"KHR_texture_transform":{"rotation":0.3}})";
    const float c3 = std::cos(0.3f), s3 = std::sin(0.3f);
    EXPECT_EQ(opaqueWith(turn, [&](glm::vec2 uv) { return glm::vec2(c3 * uv.x + s3 * uv.y, -s3 * uv.x + c3 * uv.y); }), 0u);
    EXPECT_GT(opaqueWith(turn, [&](glm::vec2 uv) { return glm::vec2(c3 * uv.x - s3 * uv.y, s3 * uv.x + c3 * uv.y); }), 100u);
    const char* flipT = R"(,"extensions":{"KHR_texture_transform":{"offset":[0,1],"scale":[1,-1]}})";
    EXPECT_EQ(opaqueWith(flipT, [](glm::vec2 uv) { return glm::vec2(uv.x, 1 - uv.y); }), 0u);
    // TEXCOORD_1, here TEXCOORD_0 shifted by (0.25, 0), when the texture asks for it (texCoord 1,
    // or the extension's texCoord): the holes move with it, not with TEXCOORD_0.
    auto secondSet = [&](const std::string& extra, bool withTransform) {
        TempDir d;
        GltfBuilder::Mat m = maskMat();
        m.baseColorExtra = extra;
        GltfBuilder b = sheet(m);
        for (const glm::vec2& uv : b.uvs[0]) b.uvs1[0].push_back(uv + glm::vec2(0.25f, 0));
        if (withTransform) b.extensionsUsed += R"(,"KHR_texture_transform")";
        auto s = load(d, b.json());
        EXPECT_TRUE(s->warnings.empty()) << (s->warnings.empty() ? "" : s->warnings[0]);
        EXPECT_EQ(s->surface(0, 0.2f, 0.3f).uv, s->uvAt(0, 0.2f, 0.3f)) << "the surface's uv stays TEXCOORD_0";
        const Through t = rays(*s);
        size_t wrong = 0, checked = 0;
        for (size_t q = 0; q < t.uv.size(); ++q) {
            const glm::vec2 w = t.uv[q] + glm::vec2(0.25f, 0);
            const float f = w.x * 2 - std::floor(w.x * 2);
            if (f < 0.02f || f > 0.98f) continue;
            ++checked, wrong += bool(t.hit[q]) != checkerOpaque(w.x, w.y);
        }
        EXPECT_GT(checked, 1000u);
        return wrong;
    };
    EXPECT_EQ(secondSet(R"(,"texCoord":1)", false), 0u);
    EXPECT_EQ(secondSet(R"(,"extensions":{"KHR_texture_transform":{"texCoord":1}})", true), 0u);
    // A set past TEXCOORD_1: read from TEXCOORD_0, with a warning; a bad transform refused.
    TempDir d;
    GltfBuilder::Mat m = maskMat();
    m.baseColorExtra = R"(,"texCoord":2)";
    auto s = load(d, sheet(m).json());
    ASSERT_EQ(s->warnings.size(), 1u);
    EXPECT_EQ(s->warnings[0], "material '0': textures read from TEXCOORD_0 instead of a set past TEXCOORD_1: base colour (TEXCOORD_2)");
    EXPECT_TRUE(s->uvs1.empty()) << "no texture reads TEXCOORD_1: none kept";
    m.baseColorExtra = R"(,"extensions":{"KHR_texture_transform":{"offset":[0]}})";
    EXPECT_EQ(loadError(d, sheet(m).json()), d.path("scene.gltf") + ": material '0': KHR_texture_transform offset is not 2 numbers");
}

// An extension the file requires and the loader does not read is refused; one it only uses is
// named in a warning; the ones it reads load.
TEST(Extensions, RequiredOnesRefusedUsedOnesNamed) {
    TempDir d;
    GltfBuilder b = sheet(maskMat());
    b.extensionsUsed += R"(,"KHR_draco_mesh_compression","KHR_materials_clearcoat")";
    b.extensionsRequired = R"("KHR_draco_mesh_compression","KHR_texture_transform")";
    EXPECT_EQ(loadError(d, b.json()), d.path("scene.gltf") + ": requires extensions this renderer does not read: KHR_draco_mesh_compression");
    b.extensionsRequired = R"("KHR_texture_transform","KHR_mesh_quantization")";
    auto s = load(d, b.json());
    ASSERT_EQ(s->warnings.size(), 1u);
    EXPECT_EQ(s->warnings[0], "extensions not read (the scene is rendered without them): KHR_draco_mesh_compression, KHR_materials_clearcoat");
}

// KHR_mesh_quantization: positions as 16-bit integers, and normalized bytes, scaled by the node.
TEST(Extensions, QuantizedPositions) {
    TempDir d;
    // int16 (0, 0, 0), (100, 0, 0), (0, 100, 0), then normalized int8 (0, 0, 127), (127, 0, 127), (0, 127, 127)
    std::vector<uint8_t> buf;
    for (int16_t v : {0, 0, 0, 0, 100, 0, 0, 0, 0, 100, 0, 0}) buf.push_back(uint8_t(v & 0xff)), buf.push_back(uint8_t(v >> 8));
    for (int8_t v : {0, 0, 127, 0, 127, 0, 127, 0, 0, 127, 127, 0}) buf.push_back(uint8_t(v));
    const std::string json = std::string(R"({"asset":{"version":"2.0"},"extensionsUsed":["KHR_mesh_quantization"],)") +
                             R"("extensionsRequired":["KHR_mesh_quantization"],"scene":0,"scenes":[{"nodes":[0,1]}],)" +
                             R"("nodes":[{"mesh":0,"scale":[0.01,0.01,0.01]},{"mesh":1,"translation":[0,0,1]}],)" +
                             R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]},{"primitives":[{"attributes":{"POSITION":1}}]}],)" +
                             R"("accessors":[{"bufferView":0,"componentType":5122,"count":3,"type":"VEC3","min":[0,0,0],"max":[100,100,0]},)" +
                             R"({"bufferView":1,"componentType":5120,"normalized":true,"count":3,"type":"VEC3","min":[0,0,127],"max":[127,127,127]}],)" +
                             R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":24,"byteStride":8},{"buffer":0,"byteOffset":24,"byteLength":12,"byteStride":4}],)" +
                             R"("buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,)" + GltfBuilder::b64(buf) + R"("}]})";
    auto s = load(d, json);
    ASSERT_EQ(s->triangleCount(), 2u);
    std::vector<glm::vec3> want = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 2}, {1, 0, 2}, {0, 1, 2}};
    std::vector<glm::vec3> got(s->positions.begin(), s->positions.end());
    for (const glm::vec3& w : want) {
        bool found = false;
        for (const glm::vec3& g : got) found |= glm::length(g - w) < 1e-6f;
        EXPECT_TRUE(found) << w.x << " " << w.y << " " << w.z;
    }
    EXPECT_TRUE(s->warnings.empty());
}

// Sparse accessors (glTF 2.0, 3.6.2.3): a base of zeros (no buffer view) whose three vertices all
// come from the sparse values, and a base buffer view with one vertex replaced; byte and short
// indices. Refused by name: an index out of range, indices that do not increase, values past
// their buffer view.
TEST(Extensions, SparseAccessors) {
    TempDir d;
    std::vector<uint8_t> buf;
    auto floats = [&](std::initializer_list<float> v) {
        for (float f : v) {
            uint8_t b[4];
            memcpy(b, &f, 4);
            buf.insert(buf.end(), b, b + 4);
        }
    };
    floats({0, 0, 0, 1, 0, 0, 0, 1, 0});  // 0: the second triangle's base (36 bytes)
    floats({0, 0, 5, 1, 0, 5, 0, 1, 5});  // 36: the first one's sparse values
    floats({7, 7, 7});                    // 72: the second one's replaced vertex
    for (uint8_t i : {0, 1, 2}) buf.push_back(i);  // 84: byte indices 0, 1, 2
    buf.push_back(9);                                // 87: a byte index past the count
    for (uint16_t i : {2}) buf.push_back(uint8_t(i)), buf.push_back(uint8_t(i >> 8));  // 88: short index 2
    auto scene = [&](const std::string& sparse0, const std::string& sparse1) {
        return std::string(R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,1]}],)") +
               R"("nodes":[{"mesh":0},{"mesh":1}],)" +
               R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]},{"primitives":[{"attributes":{"POSITION":1}}]}],)" +
               R"("accessors":[{"componentType":5126,"count":3,"type":"VEC3","min":[0,0,5],"max":[1,1,5],"sparse":)" + sparse0 + "}," +
               R"({"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[7,7,7],"sparse":)" + sparse1 + "}]," +
               R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":36},)" +
               R"({"buffer":0,"byteOffset":72,"byteLength":12},{"buffer":0,"byteOffset":84,"byteLength":3},{"buffer":0,"byteOffset":88,"byteLength":2},)" +
               R"({"buffer":0,"byteOffset":87,"byteLength":1}],)" +
               R"("buffers":[{"byteLength":90,"uri":"data:application/octet-stream;base64,)" + GltfBuilder::b64(buf) + R"("}]})";
    };
    const std::string first = R"({"count":3,"indices":{"bufferView":3,"componentType":5121},"values":{"bufferView":1}})";
    const std::string second = R"({"count":1,"indices":{"bufferView":4,"componentType":5123},"values":{"bufferView":2}})";
    SceneOptions so;
    so.requireCamera = false;
    so.requireLight = false;
    writeFileText(d.path("sparse.gltf"), scene(first, second));
    auto s = loadScene(d.path("sparse.gltf"), so);
    ASSERT_EQ(s->triangleCount(), 2u);
    std::vector<glm::vec3> want = {{0, 0, 5}, {1, 0, 5}, {0, 1, 5}, {0, 0, 0}, {1, 0, 0}, {7, 7, 7}};
    for (const glm::vec3& w : want) {
        bool found = false;
        for (const glm::vec3& g : s->positions) found |= glm::length(g - w) < 1e-6f;
        EXPECT_TRUE(found) << w.x << " " << w.y << " " << w.z;
    }
    for (const glm::vec3& g : s->positions) EXPECT_GT(glm::length(g - glm::vec3(0, 1, 0)), 1e-6f) << "the replaced vertex is gone";
    auto refused = [&](const std::string& a, const std::string& b, const std::string& message) {
        writeFileText(d.path("bad.gltf"), scene(a, b));
        try {
            loadScene(d.path("bad.gltf"), so);
            ADD_FAILURE() << "loaded: " << message;
        } catch (const std::exception& e) {
            EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
        }
    };
    // index 2 of the second accessor read as a byte pair (2, 0): 2, then 0, which does not increase
    refused(first, R"({"count":2,"indices":{"bufferView":4,"componentType":5121},"values":{"bufferView":0}})",
            "accessor 1's sparse indices do not strictly increase");
    refused(first, R"({"count":1,"indices":{"bufferView":5,"componentType":5121},"values":{"bufferView":2}})",
            "accessor 1's sparse index 9 is out of range (count 3)");
    refused(first, R"({"count":3,"indices":{"bufferView":3,"componentType":5121},"values":{"bufferView":2}})",
            "accessor 1's sparse values runs past the end of its buffer view");
    refused(first, R"({"count":4,"indices":{"bufferView":3,"componentType":5121},"values":{"bufferView":0}})",
            "accessor 1 has a sparse count of 4 (1 to its count, 3)");
    refused(first, R"({"count":1,"indices":{"bufferView":4,"componentType":5126},"values":{"bufferView":2}})",
            "accessor 1's sparse indices are not unsigned integers");
}
