// End-to-end brute-force renders of scenes with known answers.
#include <cmath>
#include <cstring>
#include <map>

#include <gtest/gtest.h>
#include <OpenImageIO/imageio.h>
#include <tbb/global_control.h>

#include "gltf_builder.h"
#include "stages/lib/cli.h"
#include "stages/combine/combine.h"
#include "stages/receivergen/receivergen.h"
#include "stages/reference/reference.h"
#include "stages/vplgen/vplgen.h"
#include "test_util.h"

using namespace amc;

namespace {

Image renderBruteForce(const Scene& s, uint64_t vpls, uint32_t w, uint32_t h, uint32_t spp, float clamping, uint64_t seed = 1) {
    VplgenOptions vo;
    vo.count = vpls;
    vo.clamping = clamping;
    vo.seed = seed;
    ReceivergenOptions ro;
    ro.width = w;
    ro.height = h;
    ro.spp = spp;
    VplFile v = generateVpls(s, vo);
    ReceiverFile r = generateReceivers(s, ro);
    RadianceFile rad = renderReference(s, v, r);
    return combineImage(r, rad);
}

std::unique_ptr<Scene> sceneFrom(const TempDir& d, const GltfBuilder& b) {
    writeFileText(d.path("scene.gltf"), b.json());
    return loadScene(d.path("scene.gltf"));
}

// A closed diffuse box, albedo 0.5 (pure Lambert), emitting Le = 1 from every surface, the
// camera inside.
std::unique_ptr<Scene> furnaceScene(const TempDir& d) {
    GltfBuilder b;
    GltfBuilder::Mat m;
    m.base = glm::vec3(0.5f);
    m.emission = glm::vec3(1.0f);
    m.specular = 0.0f;
    b.boxInward(b.addMaterial(m), glm::vec3(-1), glm::vec3(1));
    b.camPos = glm::vec3(0.0f, 0.0f, 0.5f);
    return sceneFrom(d, b);
}

}  // namespace

// The furnace, clamping off: radiance Le / (1 - 0.5) everywhere.
TEST(Render, FurnaceBox) {
    TempDir d;
    auto s = furnaceScene(d);
    gVerbosity = 0;
    Image img = renderBruteForce(*s, 100000, 16, 16, 1, 0.0f);
    double mean = 0;
    std::vector<float> px;
    for (size_t p = 0; p < img.rgb.size(); p += 3) {
        float l = (img.rgb[p] + img.rgb[p + 1] + img.rgb[p + 2]) / 3;
        mean += l;
        px.push_back(l);
    }
    mean /= px.size();
    EXPECT_NEAR(mean, 2.0, 0.02) << "furnace mean";
    size_t within = 0;
    for (float l : px) within += std::fabs(l - 2.0f) < 0.1f ? 1 : 0;
    EXPECT_GE(double(within) / px.size(), 0.95) << "pixels within 5 %";
}

// The same furnace, its light split by the VPLs' depth: --max-depth 1 keeps the light reflected
// once off the emitting surfaces (0.5 Le), --min-depth 1 every later bounce (0.5^2 / (1 - 0.5) Le
// = 0.5 Le); each image adds the emission seen (Le): 1.5 either way, the whole 2. Every light path
// still counts in the VPLs' power, so neither half is rescaled.
TEST(Render, FurnaceBoxLightSplitByDepth) {
    TempDir d;
    auto s = furnaceScene(d);
    gVerbosity = 0;
    ReceivergenOptions ro;
    ro.width = 16, ro.height = 16, ro.spp = 1;
    const ReceiverFile r = generateReceivers(*s, ro);
    auto mean = [&](int minDepth, int maxDepth, uint64_t* shallowest) {
        VplgenOptions vo;
        vo.count = 100000, vo.clamping = 0, vo.minDepth = minDepth, vo.maxDepth = maxDepth;
        const VplFile v = generateVpls(*s, vo);
        *shallowest = ~uint64_t(0);
        for (const AmcVpl& q : v.vpls) *shallowest = std::min<uint64_t>(*shallowest, q.depth);
        EXPECT_EQ(v.info.meta["parameters"].contains("min_depth"), minDepth > 0);
        const Image img = combineImage(r, renderReference(*s, v, r));
        double sum = 0;
        for (float c : img.rgb) sum += c;
        return sum / double(img.rgb.size());
    };
    uint64_t shallowest = 0;
    EXPECT_NEAR(mean(0, 1, &shallowest), 1.5, 0.02) << "the first bounce";
    EXPECT_EQ(shallowest, 0u);
    EXPECT_NEAR(mean(1, 10, &shallowest), 1.5, 0.02) << "the later bounces";
    EXPECT_EQ(shallowest, 1u);
    EXPECT_NEAR(mean(2, 3, &shallowest), 1.125, 0.02) << "the third bounce alone: 1 + 0.5^3";
    EXPECT_EQ(shallowest, 2u);
    VplgenOptions bad;
    bad.minDepth = 10;
    EXPECT_THROW(generateVpls(*s, bad), UsageError);
}

// A point light of intensity pi at the centre of a closed diffuse sphere of radius 1, albedo
// 0.5: direct radiance 0.5, with interreflections 1.
TEST(Render, PointLightInSphere) {
    TempDir d;
    GltfBuilder b;
    GltfBuilder::Mat m;
    m.base = glm::vec3(0.5f);
    m.specular = 0.0f;
    b.sphereInward(b.addMaterial(m), glm::vec3(0.0f), 1.0f, 96, 48);
    b.lights = R"({"type":"point","intensity":3.14159265})";
    b.lightPos = {glm::vec3(0.0f)};
    b.camPos = glm::vec3(0.0f, 0.0f, 0.0f);
    auto s = sceneFrom(d, b);
    gVerbosity = 0;
    Image img = renderBruteForce(*s, 20000, 16, 16, 1, 0.0f);
    double mean = 0;
    for (float v : img.rgb) mean += v;
    mean /= img.rgb.size();
    EXPECT_NEAR(mean, 1.0, 0.03);

    Image direct = renderBruteForce(*s, 20000, 16, 16, 1, 0.0f);  // same seed, same image
    EXPECT_EQ(direct.rgb, img.rgb);
    // Direct part alone: only the depth-0 VPLs.
    VplgenOptions vo;
    vo.count = 5000;
    vo.maxDepth = 1;
    vo.clamping = 0;
    ReceivergenOptions ro;
    ro.width = ro.height = 8;
    ro.spp = 1;
    VplFile v = generateVpls(*s, vo);
    ReceiverFile r = generateReceivers(*s, ro);
    Image dimg = combineImage(r, renderReference(*s, v, r));
    double dm = 0;
    for (float x : dimg.rgb) dm += x;
    EXPECT_NEAR(dm / dimg.rgb.size(), 0.5, 0.01);
}

// The depth-0 VPLs carry the scene's emitted power: the Cornell box light is 130 x 105 with
// radiance (17, 12, 4), flux pi A L.
TEST(Render, DepthZeroVplsCarryTheEmittedPower) {
    auto s = loadScene("scenes/cornell-box.gltf");
    gVerbosity = 0;
    VplgenOptions vo;
    vo.count = 20000;
    VplFile v = generateVpls(*s, vo);
    glm::dvec3 sum(0.0);
    for (const auto& x : v.vpls)
        if (x.depth == 0) sum += glm::dvec3(x.power[0], x.power[1], x.power[2]);
    const double A = 130.0 * 105.0, pi = 3.14159265358979;
    EXPECT_NEAR(sum.x, pi * A * 17, 0.01 * pi * A * 17);
    EXPECT_NEAR(sum.y, pi * A * 12, 0.01 * pi * A * 12);
    EXPECT_NEAR(sum.z, pi * A * 4, 0.01 * pi * A * 4);
    EXPECT_EQ(v.vpls.size(), 20000u);
    EXPECT_GT(v.clampDistance, 0.0f);
}

TEST(Render, CornellBoxWallsAndThreadIndependence) {
    auto s = loadScene("scenes/cornell-box.gltf");
    gVerbosity = 0;
    Image a, b;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        a = renderBruteForce(*s, 1000, 64, 48, 1, 0.1f);
    }
    {
        tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
        b = renderBruteForce(*s, 1000, 64, 48, 1, 0.1f);
    }
    EXPECT_EQ(a.rgb, b.rgb) << "image depends on the thread count";
    // Left wall (red) spans about x 8..13, right wall (green) x 51..56 of 64, at mid height.
    auto at = [&](int x, int y, int c) { return a.rgb[(size_t(y) * 64 + x) * 3 + c]; };
    for (int y = 18; y < 30; ++y) {
        EXPECT_GT(at(10, y, 0), 2 * at(10, y, 1)) << "left wall not red at y " << y;
        EXPECT_GT(at(10, y, 0), 2 * at(10, y, 2));
        EXPECT_GT(at(54, y, 1), 1.5f * at(54, y, 0)) << "right wall not green at y " << y;
        EXPECT_GT(at(54, y, 1), 1.5f * at(54, y, 2));
    }
}

// receivergen writes its receivers as it traces them, a block at a time: the file is the one the
// whole in-memory file gives, byte for byte, on 1 and 2 threads. 200 x 150 x 4 = 120 000
// receivers: a full block and chunk, then a shorter one.
TEST(Receivergen, StreamedFileIsTheWholeFileOnAnyThreadCount) {
    auto s = loadScene("scenes/cornell-box.gltf");
    gVerbosity = 0;
    TempDir d;
    ReceivergenOptions o;
    o.width = 200;
    o.height = 150;
    o.spp = 4;
    const ReceiverFile whole = generateReceivers(*s, o);
    ASSERT_EQ(whole.receivers.size(), 120000u);
    ASSERT_GT(whole.receivers.size(), kReceiverBlock);
    writeReceivers(d.path("whole.rcv"), whole);
    const std::vector<uint8_t> expected = readFileBytes(d.path("whole.rcv"));
    for (int threads : {1, 2}) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
        writeGeneratedReceivers(*s, o, d.path("streamed.rcv"));
        EXPECT_EQ(readFileBytes(d.path("streamed.rcv")), expected) << threads << " thread(s)";
    }
    // The writer takes the receivers in pieces of any size, across its chunks.
    {
        ReceiverWriter w(d.path("pieces.rcv"), whole, whole.receivers.size());
        size_t at = 0;
        for (size_t n : {size_t(1), size_t(70000), size_t(65535), size_t(3)}) {
            n = std::min(n, whole.receivers.size() - at);
            w.write(whole.receivers.data() + at, n);
            at += n;
        }
        w.write(whole.receivers.data() + at, whole.receivers.size() - at);
        w.finish();
    }
    EXPECT_EQ(readFileBytes(d.path("pieces.rcv")), expected);
    // Too many receivers, or too few, are the caller's error, and leave no file.
    {
        ReceiverWriter w(d.path("short.rcv"), whole, whole.receivers.size());
        w.write(whole.receivers.data(), 10);
        EXPECT_THROW(w.finish(), std::logic_error);
        EXPECT_THROW(w.write(whole.receivers.data(), whole.receivers.size()), std::logic_error);
    }
    EXPECT_FALSE(fileExists(d.path("short.rcv")));
    EXPECT_THROW(ReceiverWriter(d.path("bad.rcv"), whole, whole.receivers.size() + 1), std::logic_error);
}

// An orthographic camera (glTF's xmag, ymag) looking straight down at a floor: parallel rays
// from its plane, each pixel's receiver below its point of the image, ymag above and below the
// centre and ymag x the image's aspect across; xmag / ymag the aspect when no size is given.
// Without a size or with both, a perspective camera's receivers would spread from one point.
TEST(Receivergen, OrthographicCameraCastsParallelRays) {
    TempDir d;
    GltfBuilder b;
    GltfBuilder::Mat floor, light;
    floor.base = glm::vec3(0.5f);
    light.emission = glm::vec3(1.0f);
    const int mf = b.addMaterial(floor), ml = b.addMaterial(light);
    b.quad(mf, glm::vec3(-4, 0, -4), glm::vec3(-4, 0, 4), glm::vec3(4, 0, 4), glm::vec3(4, 0, -4));  // y = 0, facing up
    b.quad(ml, glm::vec3(-1, 5, -1), glm::vec3(1, 5, -1), glm::vec3(1, 5, 1), glm::vec3(-1, 5, 1));
    b.camPos = glm::vec3(0.5f, 2.0f, -0.25f);
    const float h = std::sqrt(0.5f);
    b.camRot = glm::vec4(-h, 0, 0, h);  // -90 degrees about x: forward -y, up -z, right +x
    b.orthoXmag = 0.6f, b.orthoYmag = 0.3f;
    auto s = sceneFrom(d, b);
    ASSERT_TRUE(s->camera.orthographic);
    gVerbosity = 0;
    ReceivergenOptions ro;
    ro.width = 16;  // aspect 2: 0.3 x 2 = 0.6 across the centre either way
    ro.height = 8;
    ro.spp = 4;
    const ReceiverFile r = generateReceivers(*s, ro);
    ASSERT_EQ(r.receivers.size(), size_t(16 * 8 * 4));
    for (const AmcReceiver& q : r.receivers) {
        ASSERT_FALSE(q.flags & AMC_RCV_BACKGROUND);
        const uint32_t x = q.pixel % 16, y = q.pixel / 16;
        const float u = (x + (q.sample % 2 + 0.5f) / 2) / 16, v = (y + (q.sample / 2 + 0.5f) / 2) / 8;
        EXPECT_NEAR(q.pos[0], 0.5f + (2 * u - 1) * 0.3f * 2, 1e-5f) << q.pixel;
        EXPECT_NEAR(q.pos[1], 0.0f, 1e-5f);
        EXPECT_NEAR(q.pos[2], -0.25f - (1 - 2 * v) * 0.3f, 1e-5f) << q.pixel;  // image up is -z
        EXPECT_NEAR(q.wo[0], 0.0f, 1e-6f);
        EXPECT_NEAR(q.wo[1], 1.0f, 1e-6f);  // every ray straight down
        EXPECT_NEAR(q.wo[2], 0.0f, 1e-6f);
    }
    ReceivergenOptions unsized;
    resolveImageSize(*s, unsized);
    EXPECT_EQ(unsized.width, 640u);
    EXPECT_EQ(unsized.height, 320u);  // xmag / ymag = 2

    GltfBuilder bad = b;
    bad.orthoYmag = 0.0f;
    writeFileText(d.path("bad.gltf"), bad.json());
    try {
        loadScene(d.path("bad.gltf"));
        ADD_FAILURE() << "an orthographic camera of ymag 0 loaded";
    } catch (const std::exception& e) {
        EXPECT_NE(std::string(e.what()).find("has an invalid xmag or ymag"), std::string::npos) << e.what();
    }
}

// combine --aovs: the EXR's further channels are the means of the receivers' attributes over
// each pixel's samples (a background sample counting 0, but for the emission it saw), read back
// by name; R, G, B are the image's without them, and readImage finds them among the others.
TEST(Combine, AovsArePixelMeansOfTheReceivers) {
    ReceiverFile r;
    r.info.id = 7;
    r.width = 2, r.height = 1, r.spp = 2;
    r.receivers.resize(4);
    memset(r.receivers.data(), 0, r.receivers.size() * sizeof(AmcReceiver));
    auto set3 = [](float* v, float a, float b, float c) { v[0] = a, v[1] = b, v[2] = c; };
    for (uint32_t i = 0; i < 4; ++i) r.receivers[i].pixel = i / 2, r.receivers[i].sample = i % 2;
    AmcReceiver& a = r.receivers[0];  // pixel 0: a surface and the background
    set3(a.albedo, 0.5f, 0.25f, 1.0f), set3(a.throughput, 1, 1, 0.5f), set3(a.normal, 0, 0, 1), set3(a.pos, 1, 2, 3);
    set3(a.emission, 0.1f, 0, 0);
    AmcReceiver& bg = r.receivers[1];
    bg.flags = AMC_RCV_BACKGROUND;
    set3(bg.emission, 0, 0.2f, 0), set3(bg.pos, 9, 9, 9), set3(bg.albedo, 1, 1, 1);
    for (int k : {2, 3}) {  // pixel 1: two surfaces
        AmcReceiver& q = r.receivers[k];
        set3(q.albedo, 0.2f * k, 0.1f, 0.3f), set3(q.throughput, 1, 1, 1), set3(q.normal, k == 2 ? 1.0f : 0.0f, k == 3 ? 1.0f : 0.0f, 0);
        set3(q.pos, float(k), -float(k), 0.5f);
    }
    RadianceFile rad;
    rad.radiance = {{1, 2, 3}, {0, 0, 0}, {0.5f, 0.5f, 0.5f}, {1.5f, 0, 0}};
    Image img = combineImage(r, rad);
    const std::vector<float> rgb = img.rgb;
    addAovs(img, r);
    TempDir d;
    writeExr(d.path("aov.exr"), img, Json::object());
    auto in = OIIO::ImageInput::open(d.path("aov.exr"));
    ASSERT_TRUE(in);
    const OIIO::ImageSpec& spec = in->spec();
    ASSERT_EQ(spec.nchannels, 16);
    std::vector<float> all(size_t(2) * spec.nchannels);
    ASSERT_TRUE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, all.data()));
    auto channel = [&](const std::string& name, int pixel) {
        const int c = spec.channelindex(name);
        EXPECT_GE(c, 0) << name;
        return c < 0 ? -1.0f : all[size_t(pixel) * spec.nchannels + c];
    };
    const std::map<std::string, std::array<float, 2>> expected = {
        {"albedo.R", {0.25f, 0.5f}}, {"albedo.G", {0.125f, 0.1f}}, {"albedo.B", {0.25f, 0.3f}}, {"N.X", {0, 0.5f}},
        {"N.Y", {0, 0.5f}},          {"N.Z", {0.5f, 0}},           {"P.X", {0.5f, 2.5f}},       {"P.Y", {1, -2.5f}},
        {"P.Z", {1.5f, 0.5f}},       {"emission.R", {0.05f, 0}},   {"emission.G", {0.1f, 0}},   {"emission.B", {0, 0}},
        {"coverage", {0.5f, 1}},     {"R", {rgb[0], rgb[3]}},      {"G", {rgb[1], rgb[4]}},     {"B", {rgb[2], rgb[5]}}};
    for (const auto& [name, v] : expected)
        for (int p = 0; p < 2; ++p) EXPECT_FLOAT_EQ(channel(name, p), v[p]) << name << " of pixel " << p;
    EXPECT_FLOAT_EQ(rgb[0], (1 * 1 + 0.1f + 0) / 2.0f);  // throughput x radiance + emission, over the samples
    EXPECT_FLOAT_EQ(rgb[1], (2 * 1 + 0.2f) / 2.0f);
    EXPECT_EQ(readImage(d.path("aov.exr")).rgb, rgb);
}

// receivergen --crop: the window's receivers are those of the whole image there, byte for byte
// but their pixel index (counted inside the crop). Glass makes each camera path a random choice
// (reflected to a wall behind the camera or refracted to one ahead), drawn from the receiver's
// place in the whole image, so a crop that drew them from its own pixel indices would differ.
// The file keeps the crop (its frame and origin), streamed or written whole; a window that does
// not lie inside the image is refused.
TEST(Receivergen, CropHoldsTheWholeImagesReceivers) {
    GltfBuilder b;
    GltfBuilder::Mat glass, wall;
    glass.base = glm::vec3(1.0f);
    glass.extensionsExtra = R"(,"KHR_materials_transmission":{"transmissionFactor":1})";
    wall.base = glm::vec3(0.5f);
    wall.emission = glm::vec3(1.0f);
    const int mg = b.addMaterial(glass), mw = b.addMaterial(wall);
    b.quad(mg, glm::vec3(-4, -4, -1), glm::vec3(4, -4, -1), glm::vec3(4, 4, -1), glm::vec3(-4, 4, -1));
    b.quad(mw, glm::vec3(-8, -8, -3), glm::vec3(8, -8, -3), glm::vec3(8, 8, -3), glm::vec3(-8, 8, -3));  // ahead, facing +z
    b.quad(mw, glm::vec3(-8, -8, 1), glm::vec3(-8, 8, 1), glm::vec3(8, 8, 1), glm::vec3(8, -8, 1));      // behind, facing -z
    b.yfov = 0.2f;
    b.extensionsUsed += R"(,"KHR_materials_transmission")";
    TempDir d;
    auto s = sceneFrom(d, b);
    gVerbosity = 0;
    ReceivergenOptions o;
    o.width = 24, o.height = 18, o.spp = 4;
    const ReceiverFile whole = generateReceivers(*s, o);
    EXPECT_FALSE(whole.cropped());
    EXPECT_FALSE(whole.info.meta["parameters"].contains("crop"));
    ReceivergenOptions c = o;
    c.cropX = 5, c.cropY = 3, c.cropWidth = 11, c.cropHeight = 7;
    const ReceiverFile crop = generateReceivers(*s, c);
    EXPECT_EQ(crop.width, 11u);
    EXPECT_EQ(crop.height, 7u);
    EXPECT_EQ(crop.spp, 4u);
    EXPECT_EQ(crop.frameWidth, 24u);
    EXPECT_EQ(crop.frameHeight, 18u);
    EXPECT_EQ(crop.cropX, 5u);
    EXPECT_EQ(crop.cropY, 3u);
    EXPECT_EQ(crop.info.meta["parameters"]["crop"], Json({5, 3, 11, 7}));
    EXPECT_NE(crop.info.id, whole.info.id);
    ASSERT_EQ(crop.receivers.size(), size_t(11 * 7 * 4));
    size_t behind = 0;
    for (uint32_t y = 0; y < 7; ++y)
        for (uint32_t x = 0; x < 11; ++x)
            for (uint32_t k = 0; k < 4; ++k) {
                const AmcReceiver& a = crop.receivers[(size_t(y) * 11 + x) * 4 + k];
                AmcReceiver w = whole.receivers[(size_t(y + 3) * 24 + x + 5) * 4 + k];
                EXPECT_EQ(a.pixel, y * 11 + x);
                w.pixel = a.pixel;
                EXPECT_EQ(0, memcmp(&a, &w, sizeof a)) << "pixel (" << x << ", " << y << ") sample " << k;
                behind += a.pos[2] > 0;
            }
    EXPECT_GT(behind, 0u) << "no camera path reflected";
    EXPECT_LT(behind, crop.receivers.size()) << "no camera path refracted";
    // The file keeps the crop, and the streamed file is the whole one.
    writeReceivers(d.path("crop.rcv"), crop);
    const ReceiverFile back = readReceivers(d.path("crop.rcv"));
    EXPECT_EQ(back.frameWidth, 24u);
    EXPECT_EQ(back.frameHeight, 18u);
    EXPECT_EQ(back.cropX, 5u);
    EXPECT_EQ(back.cropY, 3u);
    EXPECT_EQ(readReceiverPixels(d.path("crop.rcv")).cropX, 5u);
    writeGeneratedReceivers(*s, c, d.path("streamed.rcv"));
    EXPECT_EQ(readFileBytes(d.path("streamed.rcv")), readFileBytes(d.path("crop.rcv")));
    // Windows past the image's edge, or empty, are refused.
    for (std::array<uint32_t, 4> bad : {std::array<uint32_t, 4>{14, 3, 11, 7}, std::array<uint32_t, 4>{5, 12, 11, 7},
                                        std::array<uint32_t, 4>{0, 0, 0, 7}, std::array<uint32_t, 4>{0, 0, 5, 0}}) {
        ReceivergenOptions e = o;
        e.cropX = bad[0], e.cropY = bad[1], e.cropWidth = bad[2], e.cropHeight = bad[3];
        EXPECT_THROW(generateReceivers(*s, e), UsageError) << bad[0] << " " << bad[1] << " " << bad[2] << " " << bad[3];
    }
}

// KHR_materials_volume: light crossing a glass slab loses exp(-sigma d), sigma = -ln(colour) /
// attenuationDistance. The camera looks straight through a slab of thickness 0.5 at an emissive
// wall; with the same seed the paths are the same with and without the volume, so each receiver
// that went straight through sees exactly exp(-sigma 0.5) of the emission (the ray offsets aside),
// one reflected inside twice more; the VPLs past the slab are dimmed the same way; bad values are
// refused.
TEST(Receivergen, GlassVolumeAbsorbsAlongThePathInside) {
    auto build = [](const std::string& volume) {
        GltfBuilder b;
        GltfBuilder::Mat glass, wall;
        glass.base = glm::vec3(1.0f);
        glass.extensionsExtra = R"(,"KHR_materials_transmission":{"transmissionFactor":1})" + volume;
        wall.base = glm::vec3(0.0f);
        wall.emission = glm::vec3(1.0f);
        wall.specular = 0;
        const int mg = b.addMaterial(glass), mw = b.addMaterial(wall);
        // the slab's two faces, z = -1 facing the camera (+z) and z = -1.5 facing away (-z): the
        // view (yfov 0.2) sees nothing past them
        b.quad(mg, glm::vec3(-4, -4, -1), glm::vec3(4, -4, -1), glm::vec3(4, 4, -1), glm::vec3(-4, 4, -1));
        b.quad(mg, glm::vec3(-4, -4, -1.5f), glm::vec3(-4, 4, -1.5f), glm::vec3(4, 4, -1.5f), glm::vec3(4, -4, -1.5f));
        b.quad(mw, glm::vec3(-8, -8, -3), glm::vec3(8, -8, -3), glm::vec3(8, 8, -3), glm::vec3(-8, 8, -3));  // facing +z
        GltfBuilder::Mat back;  // behind the camera, facing the wall: its VPLs' light crossed the slab
        back.specular = 0;
        const int mb = b.addMaterial(back);
        b.quad(mb, glm::vec3(-8, -8, 1), glm::vec3(-8, 8, 1), glm::vec3(8, 8, 1), glm::vec3(8, -8, 1));
        b.yfov = 0.2f;
        b.extensionsUsed += R"(,"KHR_materials_transmission","KHR_materials_volume")";
        return b;
    };
    const float colour = 0.4f, distance = 2.0f, d = 0.5f;
    const double expected = std::exp(-(-std::log(double(colour)) / distance) * d);
    TempDir t;
    gVerbosity = 0;
    ReceivergenOptions ro;
    ro.width = 8, ro.height = 8, ro.spp = 4;
    auto plain = sceneFrom(t, build(""));
    const ReceiverFile a = generateReceivers(*plain, ro);
    writeFileText(t.path("v.gltf"), build(R"(,"KHR_materials_volume":{"attenuationColor":[0.4,0.4,0.4],"attenuationDistance":2})").json());
    auto vol = loadScene(t.path("v.gltf"));
    EXPECT_TRUE(vol->warnings.empty()) << (vol->warnings.empty() ? "" : vol->warnings[0]);
    const ReceiverFile b = generateReceivers(*vol, ro);
    ASSERT_EQ(a.receivers.size(), b.receivers.size());
    size_t straight = 0;
    for (size_t i = 0; i < a.receivers.size(); ++i) {
        const float ea = a.receivers[i].emission[0], eb = b.receivers[i].emission[0];
        if (ea <= 0) continue;  // reflected off the slab: the wall never seen
        const double ratio = eb / ea;
        if (std::fabs(ratio - expected) < 2e-3 * expected) ++straight;
        else EXPECT_NEAR(ratio, std::pow(expected, 3), 2e-3 * std::pow(expected, 3)) << "receiver " << i;
    }
    EXPECT_GT(straight, a.receivers.size() * 8 / 10);
    // The light paths are the same too. A first-bounce VPL on the back wall keeps its power when
    // its path went round the slab; through it, the path inside is d / cos(refracted angle), from
    // d (straight through) to d / cos(asin(1 / 1.5)) (the critical angle), so it keeps
    // exp(-sigma d) to exp(-sigma d)^1.342 of it.
    VplgenOptions vo;
    vo.count = 2000;
    const VplFile va = generateVpls(*plain, vo), vb = generateVpls(*vol, vo);
    ASSERT_EQ(va.vpls.size(), vb.vpls.size());
    const double steepest = std::pow(expected, 1.0 / std::cos(std::asin(1.0 / 1.5)));
    size_t around = 0, through = 0;
    for (size_t i = 0; i < va.vpls.size(); ++i) {
        ASSERT_EQ(va.vpls[i].pos[2], vb.vpls[i].pos[2]) << "VPL " << i << ": the paths differ";
        if (va.vpls[i].depth != 1 || std::fabs(va.vpls[i].pos[2] - 1.0f) > 1e-4f) continue;
        const double ratio = double(vb.vpls[i].power[0]) / va.vpls[i].power[0];
        if (std::fabs(ratio - 1) < 1e-6) ++around;
        else if (ratio <= expected * (1 + 2e-3) && ratio >= steepest * (1 - 2e-3)) ++through;
        else EXPECT_LT(ratio, steepest) << "VPL " << i << ": more than one crossing, or none counted";
    }
    EXPECT_GT(around, 50u);
    EXPECT_GT(through, 50u);
    // Refused by name: a distance of 0, a colour past 1.
    for (const std::string& bad : {std::string(R"(,"KHR_materials_volume":{"attenuationDistance":0})"),
                                   std::string(R"(,"KHR_materials_volume":{"attenuationColor":[1.5,1,1]})")}) {
        writeFileText(t.path("bad.gltf"), build(bad).json());
        try {
            loadScene(t.path("bad.gltf"));
            ADD_FAILURE() << "loaded " << bad;
        } catch (const std::exception& e) {
            EXPECT_NE(std::string(e.what()).find("KHR_materials_volume attenuation"), std::string::npos) << e.what();
        }
    }
}
