// Normal maps (README "Scenes"): glTF's normalTexture and its scale, in the tangent frame of the
// TANGENT attribute or, without one, of the triangle's UV layout; and a render whose answer
// follows from the mapped normal alone.
#include <cmath>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include "gltf_builder.h"
#include "render_util.h"
#include "stages/lib/cli.h"
#include "test_util.h"

using namespace amc;

namespace {

constexpr double kPi = 3.14159265358979;

// A 2 x 2 image of one 8-bit RGB texel: the tangent-space normal n (unit) as glTF stores it,
// (n + 1) / 2; returns the normal the texel decodes to, 2 texel - 1 (8-bit rounding included).
glm::vec3 writeNormal(const std::string& path, glm::vec3 n) {
    unsigned char px[12];
    glm::vec3 decoded;
    for (int k = 0; k < 3; ++k) {
        const int c = int(std::lround((n[k] + 1) * 0.5f * 255));
        decoded[k] = 2 * (c / 255.0f) - 1;
        for (int t = 0; t < 4; ++t) px[3 * t + k] = (unsigned char)c;
    }
    auto out = OIIO::ImageOutput::create(path);
    EXPECT_TRUE(out);
    OIIO::ImageSpec spec(2, 2, 3, OIIO::TypeDesc::UINT8);
    EXPECT_TRUE(out->open(path, spec));
    EXPECT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px));
    out->close();
    return decoded;
}

std::unique_ptr<Scene> load(const TempDir& d, const GltfBuilder& b) {
    writeFileText(d.path("scene.gltf"), b.json());
    SceneOptions so;
    so.requireCamera = false;
    so.requireLight = false;
    return loadScene(d.path("scene.gltf"), so);
}

// The shading normal at the middle of a unit quad at z = 0 facing +z, its UVs at the corners
// (0, 0), (1, 0), (1, 1), (0, 1) as given, the normal texture holding tangent-space normal n.
// uv1: TEXCOORD_1's corners too, which the normal texture then reads (texCoord 1).
glm::vec3 mappedAt(glm::vec3 n, const glm::vec2 (&uv)[4], float scale = 1, const glm::vec4* tangent = nullptr, glm::vec3* decoded = nullptr,
                   bool mirrored = false, const glm::vec2 (*uv1)[4] = nullptr) {
    TempDir d;
    const glm::vec3 c = writeNormal(d.path("n.png"), n);
    if (decoded) *decoded = c;
    GltfBuilder b;
    GltfBuilder::Mat m;
    m.normalImage = "n.png";
    m.normalScale = scale;
    if (uv1) m.normalExtra = R"(,"texCoord":1)";
    const int k = b.addMaterial(m);
    b.quadUV(k, {0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, uv[0], uv[1], uv[2], uv[3]);
    if (uv1) b.uvs1[k] = {(*uv1)[0], (*uv1)[1], (*uv1)[2], (*uv1)[0], (*uv1)[2], (*uv1)[3]};
    if (tangent) b.setTangents(k, *tangent);
    if (mirrored) b.meshScale = glm::vec3(-1, 1, 1);
    auto s = load(d, b);
    return s->surface(0, 0.25f, 0.5f).normal;
}

void expectNear(glm::vec3 a, glm::vec3 b, const char* what) {
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(a[k], b[k], 1e-5f) << what << ": (" << a.x << ", " << a.y << ", " << a.z << ")";
}

}  // namespace

TEST(NormalMap, ShadingNormalFollowsTheTangentFrame) {
    const float s45 = std::sqrt(0.5f);
    // glTF's usual layout: u along +x, v down the image (along -y). T = +x, B = cross(N, T) = +y.
    const glm::vec2 usual[4] = {{0, 1}, {1, 1}, {1, 0}, {0, 0}};
    glm::vec3 c;
    glm::vec3 got = mappedAt({s45, 0, s45}, usual, 1, nullptr, &c);
    expectNear(got, glm::normalize(glm::vec3(c.x, c.y, c.z)), "tilted toward +u");
    EXPECT_GT(got.x, 0.7f);
    got = mappedAt({0, s45, s45}, usual, 1, nullptr, &c);
    expectNear(got, glm::normalize(glm::vec3(c.x, c.y, c.z)), "tilted toward -v (green up)");
    EXPECT_GT(got.y, 0.7f);
    // Mirrored in u: T = -x, and the handedness keeps B toward decreasing v, +y.
    const glm::vec2 mirrored[4] = {{1, 1}, {0, 1}, {0, 0}, {1, 0}};
    got = mappedAt({s45, 0, s45}, mirrored, 1, nullptr, &c);
    expectNear(got, glm::normalize(glm::vec3(-c.x, c.y, c.z)), "mirrored layout, toward +u");
    got = mappedAt({0, s45, s45}, mirrored, 1, nullptr, &c);
    expectNear(got, glm::normalize(glm::vec3(-c.x, c.y, c.z)), "mirrored layout, toward -v");
    // The scale multiplies x and y.
    got = mappedAt({s45, 0, s45}, usual, 0.5f, nullptr, &c);
    expectNear(got, glm::normalize(glm::vec3(0.5f * c.x, 0.5f * c.y, c.z)), "scale 0.5");
    // TANGENT given: it decides, whatever the UVs (here none: all zero). T = +y: B = cross(N, T)
    // w = -x, or +x with w = -1.
    const glm::vec2 none[4] = {{0, 0}, {0, 0}, {0, 0}, {0, 0}};
    const glm::vec4 ty(0, 1, 0, 1), tyFlip(0, 1, 0, -1);
    got = mappedAt({s45, 0, s45}, none, 1, &ty, &c);
    expectNear(got, glm::normalize(glm::vec3(-c.y, c.x, c.z)), "TANGENT +y");
    EXPECT_GT(got.y, 0.7f);
    got = mappedAt({0, s45, s45}, none, 1, &tyFlip, &c);
    expectNear(got, glm::normalize(glm::vec3(c.y, c.x, c.z)), "TANGENT +y, w = -1");
    EXPECT_GT(got.x, 0.7f);
    // The quad mirrored by its node (x -> -x): T = -x, and the bitangent still +y, whether from
    // the UVs or from TANGENT (whose handedness the mirror flips).
    const glm::vec4 tx(1, 0, 0, 1);
    for (const glm::vec4* t : {static_cast<const glm::vec4*>(nullptr), &tx}) {
        got = mappedAt({0, s45, s45}, t ? none : usual, 1, t, &c, true);
        expectNear(got, glm::normalize(glm::vec3(0, c.y, c.z) - glm::vec3(c.x, 0, 0)), t ? "mirrored node, TANGENT" : "mirrored node, UVs");
        EXPECT_GT(got.y, 0.7f);
        got = mappedAt({s45, 0, s45}, t ? none : usual, 1, t, &c, true);
        EXPECT_LT(got.x, -0.7f);
    }
    // No UV layout and no TANGENT: the interpolated normal, unchanged.
    expectNear(mappedAt({s45, 0, s45}, none), glm::vec3(0, 0, 1), "no tangent frame");
    // A normal texture of TEXCOORD_1: its frame comes from that set (here the mirrored layout,
    // TEXCOORD_0 none at all, then the other way round).
    got = mappedAt({s45, 0, s45}, none, 1, nullptr, &c, false, &mirrored);
    expectNear(got, glm::normalize(glm::vec3(-c.x, c.y, c.z)), "TEXCOORD_1's mirrored layout");
    expectNear(mappedAt({s45, 0, s45}, usual, 1, nullptr, nullptr, false, &none), glm::vec3(0, 0, 1), "TEXCOORD_1 without a layout");
    // The flat normal (0, 0, 1) leaves the normal as it is, up to the texel's rounding.
    got = mappedAt({0, 0, 1}, usual, 1, nullptr, &c);
    expectNear(got, glm::normalize(c), "flat");
}

// A diffuse floor (albedo 0.5) under a directional light from straight above (irradiance 2), its
// normal map tilted 45 degrees: the floor's radiance is 0.5 / pi x 2 x cos 45, not 0.5 / pi x 2.
TEST(NormalMap, TiltedFloorUnderTheSunShadesWithTheMappedNormal) {
    TempDir d;
    gVerbosity = 0;
    const float s45 = std::sqrt(0.5f);
    const glm::vec3 c = writeNormal(d.path("n.png"), {s45, 0, s45});
    GltfBuilder b;
    GltfBuilder::Mat m;
    m.base = glm::vec3(0.5f);
    m.specular = 0.0f;
    m.normalImage = "n.png";
    b.quadUV(b.addMaterial(m), {-2, 0, -2}, {-2, 0, 2}, {2, 0, 2}, {2, 0, -2}, {0, 0}, {0, 1}, {1, 1}, {1, 0});
    b.camPos = glm::vec3(0.0f, 1.0f, 0.0f);
    b.camRot = glm::vec4(-0.70710678f, 0.0f, 0.0f, 0.70710678f);  // -z turned to -y
    b.lights = R"({"type":"directional","intensity":2})";
    b.lightPos = {glm::vec3(0.0f, 5.0f, 0.0f)};
    b.lightRot = {glm::vec4(-0.70710678f, 0.0f, 0.0f, 0.70710678f)};  // -z turned to -y: straight down
    writeFileText(d.path("scene.gltf"), b.json());
    auto s = loadScene(d.path("scene.gltf"));
    const glm::vec3 ns = s->surface(0, 0.3f, 0.3f).normal;
    const double cosine = ns.y;
    EXPECT_NEAR(cosine, c.z / glm::length(c), 1e-5);
    EXPECT_NEAR(cosine, s45, 0.01);
    const glm::dvec3 mean = meanPixel(renderBruteForce(*s, 2000, 16));
    const double want = 0.5 / kPi * 2 * cosine;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(mean[k], want, 0.002 * want);
}
