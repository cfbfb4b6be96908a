// glTF loading: the shipped scenes load with the geometry their files hold; bad scenes get
// one clear error each.
#include <cmath>
#include <cstring>
#include <random>

#include <gtest/gtest.h>

#include "formats/container.h"
#include "stages/lib/scene.h"
#include <tiny_gltf.h>
#include "gltf_builder.h"
#include "test_util.h"

using namespace amc;

namespace {

std::string base64(const std::vector<uint8_t>& in) { return GltfBuilder::b64(in); }

// A one-triangle scene; the fields let each test break one thing.
struct MiniScene {
    std::vector<float> positions = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    std::vector<uint32_t> indices = {0, 1, 2};
    int bufferLengthDelta = 0;  // declared byteLength minus actual
    int indexCount = 3;
    bool emissive = true, camera = true;
    std::vector<std::string> extraNodes;  // appended after the mesh and camera nodes
    std::string lights;                   // KHR_lights_punctual "lights" array
    std::string json() const {
        std::vector<uint8_t> bytes(positions.size() * 4 + indices.size() * 4);
        memcpy(bytes.data(), positions.data(), positions.size() * 4);
        memcpy(bytes.data() + positions.size() * 4, indices.data(), indices.size() * 4);
        std::string s = R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0)" + std::string(camera ? ",1" : "");
        for (size_t i = 0; i < extraNodes.size(); ++i) s += "," + std::to_string(2 + i);
        s += "]}],";
        if (!lights.empty()) s += R"("extensions":{"KHR_lights_punctual":{"lights":)" + lights + "}},";
        s += R"("nodes":[{"mesh":0},{"camera":0,"translation":[0,0,5]})";
        for (const auto& n : extraNodes) s += "," + n;
        s += "],";
        s += R"("cameras":[{"type":"perspective","perspective":{"yfov":0.8,"aspectRatio":1.5,"znear":0.1}}],)";
        s += R"("meshes":[{"name":"tri","primitives":[{"attributes":{"POSITION":0},"indices":1,"material":0}]}],)";
        s += std::string(R"("materials":[{"pbrMetallicRoughness":{"baseColorFactor":[0.5,0.5,0.5,1]},"emissiveFactor":)") +
             (emissive ? "[1,1,1]" : "[0,0,0]") + "}],";
        s += R"("accessors":[{"bufferView":0,"componentType":5126,"count":)" + std::to_string(positions.size() / 3) +
             R"(,"type":"VEC3"},{"bufferView":1,"componentType":5125,"count":)" + std::to_string(indexCount) +
             R"(,"type":"SCALAR"}],)";
        s += R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":)" + std::to_string(positions.size() * 4) +
             R"(},{"buffer":0,"byteOffset":)" + std::to_string(positions.size() * 4) + R"(,"byteLength":)" +
             std::to_string(indices.size() * 4) + "}],";
        s += R"("buffers":[{"byteLength":)" + std::to_string(int(bytes.size()) + bufferLengthDelta) +
             R"(,"uri":"data:application/octet-stream;base64,)" + base64(bytes) + R"("}]})";
        return s;
    }
};

std::string loadError(const std::string& path, const SceneOptions& o = {}) {
    try {
        loadScene(path, o);
    } catch (const std::exception& e) {
        return e.what();
    }
    return "(loaded)";
}

#define EXPECT_CONTAINS(hay, needle) EXPECT_NE(std::string(hay).find(needle), std::string::npos) << (hay)

}  // namespace

TEST(Scene, CornellBoxMatchesThePaper) {
    auto s = loadScene("scenes/cornell-box.gltf");
    EXPECT_EQ(s->triangleCount(), 38u);
    ASSERT_EQ(s->emissiveTriangles.size(), 2u);
    float area = 0;
    for (uint32_t t : s->emissiveTriangles) {
        area += s->triangleArea(t);
        glm::vec3 e = s->materials[s->triMaterial[t]].emission;
        EXPECT_NEAR(e.x, 17.0f, 1e-4f);
        EXPECT_NEAR(e.y, 12.0f, 1e-4f);
        EXPECT_NEAR(e.z, 4.0f, 1e-4f);
    }
    EXPECT_NEAR(area, 130.0f * 105.0f, 0.5f);
    ASSERT_TRUE(s->hasCamera);
    EXPECT_NEAR(s->camera.position.x, 278.0f, 1e-3f);
    EXPECT_NEAR(s->camera.position.y, 273.0f, 1e-3f);
    EXPECT_NEAR(s->camera.position.z, -800.0f, 1e-3f);
    EXPECT_NEAR(s->camera.forward.z, 1.0f, 1e-5f);
    EXPECT_NEAR(s->camera.up.y, 1.0f, 1e-5f);
    EXPECT_EQ(s->filmWidth, 800);
    EXPECT_EQ(s->filmHeight, 600);
    EXPECT_TRUE(s->lights.empty());
    // The light faces down (its front face emits toward the floor).
    SurfacePoint sp = s->surface(s->emissiveTriangles[0], 0.3f, 0.3f);
    EXPECT_GT(glm::length(s->emitted(sp, glm::vec3(0, -1, 0))), 0.0f);
    EXPECT_EQ(glm::length(s->emitted(sp, glm::vec3(0, 1, 0))), 0.0f);
}

TEST(Scene, CornellBoxRaysHitWhatTheGeometrySays) {
    auto s = loadScene("scenes/cornell-box.gltf");
    // Straight down from the box's centre below the light: the floor at y = 0 unless a box is in the way.
    Hit h = s->intersect(glm::vec3(150, 500, 450), glm::vec3(0, -1, 0));
    ASSERT_TRUE(h.valid);
    EXPECT_NEAR(h.t, 500.0f, 0.1f);
    // Down onto the small box (top at y = 165).
    h = s->intersect(glm::vec3(186, 500, 168), glm::vec3(0, -1, 0));
    ASSERT_TRUE(h.valid);
    EXPECT_NEAR(h.t, 500.0f - 165.0f, 0.1f);
    EXPECT_FALSE(s->visible(glm::vec3(186, 100, 168), glm::vec3(0), glm::vec3(186, 500, 168), glm::vec3(0)));
    EXPECT_TRUE(s->visible(glm::vec3(150, 0, 450), glm::vec3(0, 1, 0), glm::vec3(150, 548.8f, 450), glm::vec3(0, -1, 0)));
}

// occludedFirst traces a packet's first m lanes through an 8-wide packet when m <= 8: for every
// m, each of those lanes must come out as the 16-wide packet says, and no lane from m on may be
// traced. Segments between random points of the Cornell box, some through its boxes.
TEST(Scene, FirstLanesOfAPacketAreTracedAsTheWholePacket) {
    auto s = loadScene("scenes/cornell-box.gltf");
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    size_t blocked = 0, lanes = 0;
    for (int packet = 0; packet < 200; ++packet) {
        alignas(64) Scene::RayPacket16 p;
        for (int k = 0; k < 16; ++k) {
            glm::vec3 a(u(rng) * 550, u(rng) * 540 + 1, u(rng) * 550), b(u(rng) * 550, u(rng) * 540 + 1, u(rng) * 550);
            glm::vec3 d = b - a;
            float len = glm::length(d);
            p.orgX[k] = a.x, p.orgY[k] = a.y, p.orgZ[k] = a.z;
            p.dirX[k] = d.x / len, p.dirY[k] = d.y / len, p.dirZ[k] = d.z / len;
            p.tnear[k] = 0.0f, p.tfar[k] = len, p.time[k] = 0.0f, p.mask[k] = ~0u, p.id[k] = 0, p.flags[k] = 0;
        }
        alignas(64) int valid[16];
        for (int k = 0; k < 16; ++k) valid[k] = -1;
        alignas(64) Scene::RayPacket16 whole = p;
        s->occluded16(valid, whole);
        for (size_t m = 1; m <= 16; ++m) {
            alignas(64) int v[16];
            for (size_t k = 0; k < 16; ++k) v[k] = k < m ? -1 : 0;
            alignas(64) Scene::RayPacket16 q = p;
            s->occludedFirst(m, v, q);
            for (size_t k = 0; k < 16; ++k) {
                if (k < m) ASSERT_EQ(q.tfar[k] < 0, whole.tfar[k] < 0) << "packet " << packet << " m " << m << " lane " << k;
                else ASSERT_EQ(q.tfar[k], p.tfar[k]) << "lane " << k << " past m " << m << " was traced";
            }
        }
        for (int k = 0; k < 16; ++k) blocked += whole.tfar[k] < 0;
        lanes += 16;
    }
    EXPECT_GT(blocked, lanes / 20);  // both outcomes occur
    EXPECT_LT(blocked, lanes - lanes / 20);
}

TEST(Scene, ShippedScenesLoadWithTheirFilesCounts) {
    // Counts of the files themselves: TRIANGLES primitives under the default scene, and those
    // whose material has a non-zero emissiveFactor.
    auto c = loadScene("scenes/classroom/classroom.gltf");
    EXPECT_EQ(c->triangleCount(), 103848u);
    EXPECT_EQ(c->emissiveTriangles.size(), 16u);
    EXPECT_TRUE(c->hasCamera);
    EXPECT_FALSE(c->textures.empty());
    // Its sky: an environment in the scene's extras, a 512 x 256 latitude-longitude HDR, turned
    // half a turn about +y.
    EXPECT_TRUE(c->warnings.empty());
    ASSERT_EQ(c->environments.size(), 1u);
    EXPECT_EQ(c->environments[0].texture.width, 512);
    EXPECT_EQ(c->environments[0].texture.height, 256);
    EXPECT_NEAR(c->environments[0].frame[0].x, -1.0f, 1e-6f);
    EXPECT_NEAR(c->environments[0].frame[2].z, -1.0f, 1e-6f);
    EXPECT_EQ(c->environmentRadiance(glm::vec3(0, -1, 0)), glm::vec3(0.0f)) << "the texture's lower half is black";
    auto m = loadScene("scenes/modern-hall/modern-hall.gltf");
    EXPECT_TRUE(m->warnings.empty());
    EXPECT_EQ(m->triangleCount(), 31247u);
    EXPECT_EQ(m->emissiveTriangles.size(), 336u);
    bool glass = false;
    for (const auto& mat : m->materials) glass |= mat.transmission > 0.5f && std::fabs(mat.ior - 1.5f) < 1e-6f;
    EXPECT_TRUE(glass) << "KHR_materials_transmission not read";
}

TEST(Scene, IdIsTheContent) {
    TempDir d;
    MiniScene a;
    writeFileText(d.path("a.gltf"), a.json());
    writeFileText(d.path("b.gltf"), a.json());
    MiniScene b;
    b.positions[0] = 0.5f;
    writeFileText(d.path("c.gltf"), b.json());
    EXPECT_EQ(loadScene(d.path("a.gltf"))->id, loadScene(d.path("b.gltf"))->id);
    EXPECT_NE(loadScene(d.path("a.gltf"))->id, loadScene(d.path("c.gltf"))->id);
}

TEST(Scene, BadScenesGetClearErrors) {
    TempDir d;
    auto write = [&](const std::string& name, const std::string& text) {
        writeFileText(d.path(name), text);
        return d.path(name);
    };
    EXPECT_CONTAINS(loadError(d.path("missing.gltf")), d.path("missing.gltf") + ": cannot open");
    std::string broken = write("broken.gltf", "{\"asset\": {\"version\": \"2.0\"}, ");
    EXPECT_CONTAINS(loadError(broken), broken + ": ");
    EXPECT_NE(loadError(broken), "(loaded)");

    MiniScene good;
    EXPECT_EQ(loadError(write("good.gltf", good.json())), "(loaded)");

    MiniScene shortBuf;
    shortBuf.bufferLengthDelta = 40;  // declares more bytes than the data holds
    EXPECT_NE(loadError(write("short.gltf", shortBuf.json())), "(loaded)");

    std::string missingBuf = good.json();
    size_t at = missingBuf.find("data:application");
    missingBuf = missingBuf.substr(0, at) + "nothere.bin\"}]}";
    EXPECT_CONTAINS(loadError(write("nobuf.gltf", missingBuf)), "nothere.bin");

    MiniScene oor;
    oor.indices = {0, 1, 7};
    EXPECT_CONTAINS(loadError(write("oor.gltf", oor.json())), "index 7 out of range");

    MiniScene longAcc;
    longAcc.indexCount = 30;  // accessor runs past its buffer view
    EXPECT_CONTAINS(loadError(write("acc.gltf", longAcc.json())), "runs past the end");

    MiniScene nan;
    nan.positions[4] = std::nanf("");
    EXPECT_CONTAINS(loadError(write("nan.gltf", nan.json())), "NaN or infinite position");
    MiniScene inf;
    inf.positions[2] = INFINITY;
    EXPECT_CONTAINS(loadError(write("inf.gltf", inf.json())), "NaN or infinite position");
    // Finite but beyond float ray tracing (a radius whose square overflows; once, an abort in
    // Embree's ray check): refused with the reach.
    MiniScene far;
    far.positions[0] = 4.3e22f;
    EXPECT_CONTAINS(loadError(write("far.gltf", far.json())), "positions reach 4.3e+22, after the node transforms (at most 1e+12 in any coordinate)");
    MiniScene edge;
    edge.positions[0] = 9e11f;  // within the limit: loads, and its rays are valid
    {
        SceneOptions so;
        so.requireCamera = false;
        so.requireLight = false;
        auto sc = loadScene(write("edge.gltf", edge.json()), so);
        EXPECT_TRUE(std::isfinite(sc->sphereRadius) && std::isfinite(sc->rayEpsilon));
        EXPECT_FALSE(sc->occluded(sc->sphereCenter + glm::vec3(0, 0, 2 * sc->sphereRadius), glm::vec3(1, 0, 0), 10.0f));
    }

    std::string empty = write("empty.gltf", R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[]}]})");
    EXPECT_CONTAINS(loadError(empty), "no geometry");

    MiniScene dark;
    dark.emissive = false;
    EXPECT_CONTAINS(loadError(write("dark.gltf", dark.json())), "no light source");

    MiniScene nocam;
    nocam.camera = false;
    std::string nc = write("nocam.gltf", nocam.json());
    EXPECT_CONTAINS(loadError(nc), "no camera in the scene");
    SceneOptions noCamNeeded;
    noCamNeeded.requireCamera = false;
    EXPECT_EQ(loadError(nc, noCamNeeded), "(loaded)");
    SceneOptions named;
    named.camera = "overview";
    EXPECT_CONTAINS(loadError(write("good2.gltf", good.json()), named), "no camera named 'overview'");
}

TEST(Scene, PunctualLights) {
    TempDir d;
    MiniScene base;
    base.emissive = false;
    base.lights = R"([{"type":"point","color":[1,0.5,0.25],"intensity":4},)"
                  R"({"type":"spot","intensity":2,"spot":{"innerConeAngle":0.2,"outerConeAngle":0.5}}])";
    base.extraNodes = {R"({"translation":[1,2,3],"extensions":{"KHR_lights_punctual":{"light":0}}})",
                       R"({"rotation":[0.7071068,0,0,0.7071068],"extensions":{"KHR_lights_punctual":{"light":1}}})"};
    writeFileText(d.path("lights.gltf"), base.json());
    auto s = loadScene(d.path("lights.gltf"));
    ASSERT_EQ(s->lights.size(), 2u);
    const PunctualLight* point = nullptr;
    const PunctualLight* spot = nullptr;
    for (const auto& l : s->lights) (l.type == PunctualType::Point ? point : spot) = &l;
    ASSERT_TRUE(point && spot);
    EXPECT_NEAR(point->position.y, 2.0f, 1e-6f);
    EXPECT_NEAR(point->intensity.y, 2.0f, 1e-6f);
    EXPECT_NEAR(spot->cosOuter, std::cos(0.5f), 1e-6f);
    // Rotated +90 degrees about x: the spot's -z axis points along +y.
    EXPECT_NEAR(spot->direction.y, 1.0f, 1e-5f);

    // A directional light: its direction of travel is the node's -z, its intensity the
    // irradiance it gives (README "Environments and directional lights").
    MiniScene dir = base;
    dir.lights = R"([{"type":"directional","name":"sun","color":[1,1,0.5],"intensity":3},{"type":"point"}])";
    writeFileText(d.path("dir.gltf"), dir.json());
    auto ds = loadScene(d.path("dir.gltf"));
    ASSERT_EQ(ds->lights.size(), 2u);
    const PunctualLight& sun = ds->lights[0].type == PunctualType::Directional ? ds->lights[0] : ds->lights[1];
    ASSERT_EQ(sun.type, PunctualType::Directional);
    EXPECT_NEAR(sun.intensity.z, 1.5f, 1e-6f);
    EXPECT_NEAR(sun.direction.z, -1.0f, 1e-6f);
    // It has no position: its node's translation (1, 2, 3) is no part of the scene's bounds
    // (which would widen the ray offset and move the distant lights out), the point light's is.
    EXPECT_EQ(ds->boundsMin, glm::vec3(0.0f));
    EXPECT_EQ(ds->boundsMax, glm::vec3(1.0f, 1.0f, 0.0f));
    MiniScene flat = dir;
    flat.extraNodes[0] = R"({"scale":[1,1,0],"extensions":{"KHR_lights_punctual":{"light":0}}})";
    writeFileText(d.path("flat.gltf"), flat.json());
    EXPECT_CONTAINS(loadError(d.path("flat.gltf")), "light 'sun' has no direction");
    MiniScene bad = base;
    bad.lights = R"([{"type":"area","name":"panel"},{"type":"point"}])";
    writeFileText(d.path("bad.gltf"), bad.json());
    EXPECT_CONTAINS(loadError(d.path("bad.gltf")), "light 'panel' has unknown type 'area'");
}

TEST(Scene, GlbLoadsLikeGltfAndOtherModesAreCounted) {
    TempDir d;
    MiniScene s;
    writeFileText(d.path("a.gltf"), s.json());
    tinygltf::TinyGLTF io;
    tinygltf::Model m;
    std::string err, warn;
    ASSERT_TRUE(io.LoadASCIIFromFile(&m, &err, &warn, d.path("a.gltf"))) << err;
    // A second primitive of mode LINES: skipped, and counted.
    tinygltf::Primitive lines = m.meshes[0].primitives[0];
    lines.mode = TINYGLTF_MODE_LINE;
    m.meshes[0].primitives.push_back(lines);
    ASSERT_TRUE(io.WriteGltfSceneToFile(&m, d.path("a.glb"), true, true, false, true));
    auto g = loadScene(d.path("a.glb"));
    EXPECT_EQ(g->triangleCount(), 1u);
    EXPECT_EQ(g->skippedPrimitives, 1u);
    ASSERT_EQ(g->warnings.size(), 1u);
    EXPECT_CONTAINS(g->warnings[0], "1 primitive(s) not of mode TRIANGLES skipped");
    auto a = loadScene(d.path("a.gltf"));
    EXPECT_EQ(a->positions, g->positions);
}
