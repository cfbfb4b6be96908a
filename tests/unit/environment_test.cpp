// Environments and directional lights (README "Environments and directional lights"): the
// latitude-longitude lookup and its frame, the distant lights vplgen makes, and renders with
// known answers.
#include <cmath>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include "gltf_builder.h"
#include "render_util.h"
#include "stages/combine/combine.h"
#include "stages/lib/cli.h"
#include "stages/receivergen/receivergen.h"
#include "stages/reference/reference.h"
#include "stages/vplgen/vplgen.h"
#include "test_util.h"

using namespace amc;

namespace {

constexpr double kPi = 3.14159265358979;

// A W x H RGB image at path, texel (x, y) = f(x, y), row 0 at the top: float (.exr, .hdr) or
// 8-bit (.png, the values written as they are, 0-255 mapped to 0-1).
template <class F>
void writeSky(const std::string& path, int W, int H, F f) {
    std::vector<float> px(size_t(W) * H * 3);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            glm::vec3 c = f(x, y);
            for (int k = 0; k < 3; ++k) px[(size_t(y) * W + x) * 3 + k] = c[k];
        }
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out);
    const bool png = path.size() > 4 && path.compare(path.size() - 4, 4, ".png") == 0;
    OIIO::ImageSpec spec(W, H, 3, png ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::FLOAT);
    ASSERT_TRUE(out->open(path, spec));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
    out->close();
}

float srgbDecode(float c) { return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f); }

// A 4 x 4 diffuse floor (albedo 0.5, Lambert) at y = 0, seen from 1 above, looking down.
GltfBuilder floorScene() {
    GltfBuilder b;
    GltfBuilder::Mat m;
    m.base = glm::vec3(0.5f);
    m.specular = 0.0f;
    b.quad(b.addMaterial(m), glm::vec3(-2, 0, -2), glm::vec3(-2, 0, 2), glm::vec3(2, 0, 2), glm::vec3(2, 0, -2));
    b.camPos = glm::vec3(0.0f, 1.0f, 0.0f);
    b.camRot = glm::vec4(-0.70710678f, 0.0f, 0.0f, 0.70710678f);  // -z turned to -y
    return b;
}

std::string environment(const std::string& emission, const std::string& more = "") {
    return R"({"yocto_environments":[{"emission":)" + emission + more + "}]}";
}

std::unique_ptr<Scene> load(const TempDir& d, const GltfBuilder& b) {
    writeFileText(d.path("scene.gltf"), b.json());
    return loadScene(d.path("scene.gltf"));
}

std::string loadError(const TempDir& d, const GltfBuilder& b) {
    try {
        load(d, b);
    } catch (const std::exception& e) {
        return e.what();
    }
    return "(loaded)";
}

}  // namespace

// yocto's convention: l = the direction in the frame's axes, u = atan2(l.z, l.x) / 2 pi,
// v = acos(l.y) / pi, row 0 at the top; the bilinear lookup gives each texel's value at its centre.
TEST(Environment, LookupFollowsTheLatitudeLongitudeAndTheFrame) {
    TempDir d;
    const int W = 8, H = 4;
    auto texel = [](int x, int y) { return glm::vec3(1.0f + x, 1.0f + y, 0.5f); };
    writeSky(d.path("sky.exr"), W, H, texel);
    GltfBuilder b = floorScene();
    b.sceneExtras = environment("[2,2,2]", R"(,"emission_tex_uri":"sky.exr")");
    auto s = load(d, b);
    ASSERT_EQ(s->environments.size(), 1u);
    const Environment& e = s->environments[0];
    auto near = [](glm::vec2 a, glm::vec2 c) { return std::fabs(a.x - c.x) < 1e-6f && std::fabs(a.y - c.y) < 1e-6f; };
    EXPECT_TRUE(near(e.uv(glm::vec3(1, 0, 0)), {0.0f, 0.5f}));
    EXPECT_TRUE(near(e.uv(glm::vec3(0, 0, 1)), {0.25f, 0.5f}));
    EXPECT_TRUE(near(e.uv(glm::vec3(-1, 0, 0)), {0.5f, 0.5f}));
    EXPECT_TRUE(near(e.uv(glm::vec3(0, 0, -1)), {0.75f, 0.5f}));
    EXPECT_NEAR(e.uv(glm::vec3(0, 1, 0)).y, 0.0f, 1e-6f);
    EXPECT_NEAR(e.uv(glm::vec3(0, -1, 0)).y, 1.0f, 1e-6f);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            glm::vec3 w = e.direction(glm::vec2((x + 0.5f) / W, (y + 0.5f) / H));
            glm::vec3 got = s->environmentRadiance(w), want = 2.0f * texel(x, y);
            for (int k = 0; k < 3; ++k) EXPECT_NEAR(got[k], want[k], 1e-4f) << "texel " << x << ", " << y;
        }

    // The classroom's frame, half a turn about +y: world +x is the frame's -x.
    b.sceneExtras = environment("[1,1,1]", R"(,"emission_tex_uri":"sky.exr","frame":[-1,0,0, 0,1,0, 0,0,-1, 0,0,0])");
    auto t = load(d, b);
    EXPECT_TRUE(near(t->environments[0].uv(glm::vec3(1, 0, 0)), {0.5f, 0.5f}));
    EXPECT_TRUE(near(t->environments[0].uv(glm::vec3(0, 0, 1)), {0.75f, 0.5f}));
    EXPECT_NE(s->id, t->id) << "the frame is part of the scene's content";

    // Loaded without decoding the texture (complete-vis, reference): the same id, and no radiance.
    SceneOptions undecoded;
    undecoded.environmentTextures = false;
    auto u = loadScene(d.path("scene.gltf"), undecoded);
    EXPECT_EQ(u->id, t->id);
    ASSERT_EQ(u->environments.size(), 1u);
    EXPECT_EQ(u->environments[0].texture.width, 0);
    EXPECT_THROW(u->environmentRadiance(glm::vec3(0, 1, 0)), std::logic_error);

    // Another texture file with the same scene file: another scene id.
    writeSky(d.path("sky.exr"), W, H, [&](int x, int y) { return texel(x, y) + 1.0f; });
    EXPECT_NE(load(d, b)->id, t->id);
    EXPECT_NE(loadScene(d.path("scene.gltf"), undecoded)->id, t->id);

    // The same texture as Radiance HDR (linear, exact for these values), and as an 8-bit PNG
    // (sRGB-encoded: decoded to linear).
    writeSky(d.path("sky.hdr"), W, H, texel);
    b.sceneExtras = environment("[2,2,2]", R"(,"emission_tex_uri":"sky.hdr")");
    auto h = load(d, b);
    EXPECT_EQ(h->environments[0].texture.texels, e.texture.texels);
    writeSky(d.path("sky.png"), W, H, [](int x, int y) { return glm::vec3(x * 30 / 255.0f, y * 60 / 255.0f, 128 / 255.0f); });
    b.sceneExtras = environment("[1,1,1]", R"(,"emission_tex_uri":"sky.png")");
    auto g = load(d, b);
    const Texture& gt = g->environments[0].texture;
    ASSERT_EQ(gt.width, W);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const glm::vec4 c = gt.texels[size_t(y) * W + x];
            EXPECT_NEAR(c.r, srgbDecode(x * 30 / 255.0f), 1e-6f);
            EXPECT_NEAR(c.g, srgbDecode(y * 60 / 255.0f), 1e-6f);
            EXPECT_NEAR(c.b, srgbDecode(128 / 255.0f), 1e-6f);
        }
}

TEST(Environment, BadEnvironmentsGetClearErrors) {
    TempDir d;
    GltfBuilder b = floorScene();
    const std::string scene = d.path("scene.gltf");
    b.sceneExtras = environment("[1,1,1]", R"(,"emission_tex_uri":"none.hdr")");
    std::string e = loadError(d, b);
    EXPECT_NE(e.find(scene + ": environment texture '" + d.path("none.hdr") + "' cannot be read"), std::string::npos) << e;
    for (const char* name : {"junk.exr", "junk.hdr", "junk.png"}) {  // not images: OpenEXR's and stb_image's refusals
        writeFileText(d.path(name), "not an image at all");
        b.sceneExtras = environment("[1,1,1]", std::string(R"(,"emission_tex_uri":")") + name + "\"");
        e = loadError(d, b);
        EXPECT_EQ(e.find(scene + ": environment texture '" + d.path(name) + "' cannot be read: "), 0u) << e;
        EXPECT_EQ(e.find('\n'), std::string::npos) << e;
    }
    b.sceneExtras = environment("[1,-1,1]");
    EXPECT_EQ(loadError(d, b), scene + ": yocto_environments[0].emission is negative");
    b.sceneExtras = environment("[1,1]");
    EXPECT_EQ(loadError(d, b), scene + ": yocto_environments[0].emission is not three finite numbers");
    b.sceneExtras = environment("[1,1,1]", R"(,"frame":[2,0,0, 0,1,0, 0,0,1, 0,0,0])");
    EXPECT_EQ(loadError(d, b), scene + ": yocto_environments[0].frame is not a rotation");
    b.sceneExtras = environment("[1,1,1]", R"(,"emission_tex":3)");
    EXPECT_EQ(loadError(d, b), scene + ": yocto_environments[0] has an emission_tex but no emission_tex_uri naming its file");
    b.sceneExtras = R"({"yocto_environments":5})";
    EXPECT_EQ(loadError(d, b), scene + ": yocto_environments is not an array");
    writeSky(d.path("bad.exr"), 2, 2, [](int x, int) { return glm::vec3(x ? NAN : 1.0f); });
    b.sceneExtras = environment("[1,1,1]", R"(,"emission_tex_uri":"bad.exr")");
    EXPECT_EQ(loadError(d, b), scene + ": environment texture '" + d.path("bad.exr") + "': pixel 1 is negative or not finite");
    // An environment is a light source: a scene with nothing else loads.
    b.sceneExtras = environment("[1,1,1]");
    EXPECT_EQ(loadError(d, b), "(loaded)");
    b.sceneExtras = environment("[0,0,0]");
    EXPECT_NE(loadError(d, b).find("no light source"), std::string::npos);
}

// Each sky sample is a distant light, a point light 1e4 scene radii out along its direction,
// whose irradiance over the scene (its power / d^2) is L / pdf / paths: together they carry the
// radiance's integral over the sphere. Upper half 1, lower half 0 (the bilinear ramp at the
// horizon is symmetric about it): 2 pi.
TEST(Environment, SkySamplesCarryTheSkysIntegral) {
    TempDir d;
    writeSky(d.path("sky.exr"), 64, 32, [](int, int y) { return glm::vec3(y < 16 ? 1.0f : 0.0f); });
    GltfBuilder b = floorScene();
    b.sceneExtras = environment("[1,0.5,0.25]", R"(,"emission_tex_uri":"sky.exr")");
    auto s = load(d, b);
    gVerbosity = 0;
    VplgenOptions vo;
    vo.count = 20000;
    VplFile v = generateVpls(*s, vo);
    glm::dvec3 sum(0.0);
    size_t sky = 0;
    for (const AmcVpl& x : v.vpls) {
        if (x.kind != AMC_VPL_DISTANT) continue;
        ++sky;
        glm::dvec3 p(x.pos[0], x.pos[1], x.pos[2]);
        glm::dvec3 off = p - glm::dvec3(s->sphereCenter);
        double d2 = glm::dot(off, off);
        EXPECT_NEAR(std::sqrt(d2), 1e4 * s->sphereRadius, 0.1 * s->sphereRadius);  // float positions
        // None from the black half but for half a texel row below the horizon, where the
        // bilinear lookup still reads the row above.
        EXPECT_GT(off.y, -std::sin(kPi / 64) * std::sqrt(d2)) << "a direction from the black half";
        sum += glm::dvec3(x.power[0], x.power[1], x.power[2]) / d2;
    }
    EXPECT_GT(sky, 1000u);
    EXPECT_NEAR(sum.x, 2 * kPi, 0.01 * 2 * kPi);
    EXPECT_NEAR(sum.y, 0.5 * 2 * kPi, 0.01 * kPi);
    EXPECT_NEAR(sum.z, 0.25 * 2 * kPi, 0.005 * kPi);
}

// A diffuse floor under a sky of constant radiance L: irradiance pi L, radiance 0.5 L (the floor's
// own bounces light nothing of it). Under the half-white texture: 0.5 x the emission. Every
// pixel sees the floor.
TEST(Environment, FloorUnderASkyReflectsHalfOfIt) {
    TempDir d;
    gVerbosity = 0;
    GltfBuilder b = floorScene();
    b.sceneExtras = environment("[1,0.5,0.25]");
    auto s = load(d, b);
    glm::dvec3 m = meanPixel(renderBruteForce(*s, 100000, 16));
    EXPECT_NEAR(m.x, 0.5, 0.01);
    EXPECT_NEAR(m.y, 0.25, 0.005);
    EXPECT_NEAR(m.z, 0.125, 0.0025);

    writeSky(d.path("sky.exr"), 64, 32, [](int, int y) { return glm::vec3(y < 16 ? 1.0f : 0.0f); });
    b.sceneExtras = environment("[2,2,2]", R"(,"emission_tex_uri":"sky.exr")");
    auto t = load(d, b);
    glm::dvec3 n = meanPixel(renderBruteForce(*t, 50000, 16));
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(n[k], 1.0, 0.01);
}

// A directional light (KHR_lights_punctual) of intensity E = 2, 60 degrees from the vertical,
// over the floor: irradiance E cos 60, radiance 0.5 / pi x 2 x 0.5 on every pixel. Its light
// comes from one direction: no noise, one distant light a path.
TEST(Environment, FloorUnderADirectionalLight) {
    TempDir d;
    gVerbosity = 0;
    GltfBuilder b = floorScene();
    b.lights = R"({"type":"directional","intensity":2})";
    b.lightPos = {glm::vec3(0.0f, 5.0f, 0.0f)};
    b.lightRot = {glm::vec4(-0.25881905f, 0.0f, 0.0f, 0.96592583f)};  // -z turned 30 degrees down about x: (0, -0.5, -0.866)
    auto s = load(d, b);
    ASSERT_EQ(s->lights.size(), 1u);
    EXPECT_NEAR(s->lights[0].direction.y, -0.5f, 1e-6f);
    VplgenOptions vo;
    vo.count = 2000;
    VplFile v = generateVpls(*s, vo);
    size_t distant = 0;
    for (const AmcVpl& x : v.vpls) distant += x.kind == AMC_VPL_DISTANT;
    EXPECT_EQ(distant, v.paths);
    glm::dvec3 m = meanPixel(renderBruteForce(*s, 2000, 16));
    const double want = 0.5 / kPi * 2 * 0.5;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(m[k], want, 0.002 * want);
}

// A camera ray that leaves the scene sees the sky: looking up from under nothing, every pixel is
// the environment's radiance in its direction.
TEST(Environment, BackgroundPixelsSeeTheSky) {
    TempDir d;
    gVerbosity = 0;
    GltfBuilder b = floorScene();
    b.camPos = glm::vec3(0.0f, 0.5f, 0.0f);
    b.camRot = glm::vec4(0.70710678f, 0.0f, 0.0f, 0.70710678f);  // -z turned to +y
    b.sceneExtras = environment("[3,2,1]");
    auto s = load(d, b);
    ReceivergenOptions ro;
    ro.width = ro.height = 4;
    ro.spp = 1;
    ReceiverFile r = generateReceivers(*s, ro);
    for (const AmcReceiver& x : r.receivers) {
        EXPECT_TRUE(x.flags & AMC_RCV_BACKGROUND);
        EXPECT_EQ(glm::vec3(x.emission[0], x.emission[1], x.emission[2]), glm::vec3(3, 2, 1));
    }
}
