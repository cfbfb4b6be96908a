// The data contract: every kind round-trips through a file and a pipe with every field
// compared; truncation at every byte and a flipped bit in each region are rejected.
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <functional>
#include <random>
#include <regex>
#include <thread>
#include <unistd.h>

#include <gtest/gtest.h>
#include <sys/mman.h>

#include "formats/files.h"
#include "test_util.h"

using namespace amc;

namespace {

template <class T> void fillRandom(T& v, std::mt19937& rng) {
    // Random finite floats in every float slot; integer slots are fixed up by the caller.
    float* f = reinterpret_cast<float*>(&v);
    std::uniform_real_distribution<float> u(0.0f, 10.0f);
    for (size_t i = 0; i < sizeof(T) / 4; ++i) f[i] = u(rng);
}

FileInfo testInfo(const char* program) {
    FileInfo i;
    i.id = 0x0123456789abcdefull;
    i.meta = makeMeta(program, {{"alpha", 0.025}, {"count", 3}}, {{"scene", 42}});
    return i;
}

VplFile sampleVpls(size_t n) {
    std::mt19937 rng(1);
    VplFile f;
    f.info = testInfo("vplgen");
    f.sceneId = 0xfeedu;
    f.clampDistance = 1.5f;
    f.paths = 7;
    f.vpls.resize(n);
    for (size_t i = 0; i < n; ++i) {
        fillRandom(f.vpls[i], rng);
        f.vpls[i].kind = uint32_t(i % 4);
        f.vpls[i].depth = uint32_t(i);
        memset(f.vpls[i].pad, 0, sizeof f.vpls[i].pad);
    }
    return f;
}

ReceiverFile sampleReceivers() {
    std::mt19937 rng(2);
    ReceiverFile f;
    f.info = testInfo("receivergen");
    f.sceneId = 0xfeedu;
    f.width = 2;
    f.height = 1;
    f.spp = 2;
    f.sceneCenter = {1, 2, 3};
    f.sceneRadius = 4;
    f.receivers.resize(4);
    for (size_t i = 0; i < 4; ++i) {
        fillRandom(f.receivers[i], rng);
        f.receivers[i].flags = i == 3 ? AMC_RCV_BACKGROUND : 0;
        f.receivers[i].pixel = uint32_t(i / 2);
        f.receivers[i].sample = uint32_t(i % 2);
    }
    return f;
}

// 300 x 300 x 2 = 180000 random receivers: three chunks, the last one partial.
ReceiverFile bigReceivers(uint32_t seed) {
    ReceiverFile big = sampleReceivers();
    big.width = 300;
    big.height = 300;
    big.receivers.resize(size_t(big.width) * big.height * big.spp);
    std::mt19937 rng(seed);
    for (size_t i = 0; i < big.receivers.size(); ++i) {
        fillRandom(big.receivers[i], rng);
        big.receivers[i].flags = 0;
        big.receivers[i].pixel = uint32_t(i / 2);
        big.receivers[i].sample = uint32_t(i % 2);
    }
    return big;
}

SliceFile sampleSlices() {
    SliceFile f;
    f.info = testInfo("slice");
    f.receiversId = 0xabcu;
    f.receiverCount = 6;
    Slice a, b;
    a.centroid = {1, 2, 3};
    a.meanNormal = {0, 1, 0};
    a.bmin = {0, 0, 0};
    a.bmax = {2, 3, 4};
    a.receivers = {4, 0, 2};
    b.centroid = {5, 6, 7};
    b.meanNormal = {0, 0, 1};
    b.bmin = {-1, -1, -1};
    b.bmax = {1, 1, 1};
    b.receivers = {1, 5};
    f.slices = {a, b};
    return f;
}

CutFile sampleCuts() {
    std::mt19937 rng(3);
    CutFile f;
    f.info = testInfo("cluster");
    f.vplsId = 0x111u;
    f.slicesId = 0x222u;
    f.vplCount = 2;
    f.nodes.resize(3);
    for (auto& n : f.nodes) {
        fillRandom(n, rng);
        n.repKind = AMC_VPL_SURFACE;
        n.pad0 = 0;
    }
    f.nodes[0].child0 = 1;
    f.nodes[0].child1 = 2;
    f.nodes[0].firstVpl = 0;
    f.nodes[0].vplCount = 2;
    f.nodes[0].representative = 1;
    for (uint32_t k = 1; k < 3; ++k) {
        f.nodes[k].child0 = f.nodes[k].child1 = AMC_NO_CHILD;
        f.nodes[k].firstVpl = k - 1;
        f.nodes[k].vplCount = 1;
        f.nodes[k].representative = k - 1;
    }
    f.vplOrder = {1, 0};
    f.cuts = {{0}, {1, 2}};
    return f;
}

VisibilityInfo sampleVisInfo() {
    VisibilityInfo v;
    v.info = testInfo("complete-vis");
    v.cutsId = 0x333u;
    v.receiversId = 0x444u;
    v.sliceCount = 2;
    v.receiverCount = 100;
    v.method = "bamc";
    return v;
}

std::vector<SliceVisibility> sampleVis() {
    std::mt19937 rng(4);
    std::vector<SliceVisibility> out(2);
    out[0].resize(70, 3, true);  // rows past one word: padding checked
    out[1].resize(5, 2, false);
    for (uint32_t s = 0; s < 2; ++s) {
        SliceVisibility& v = out[s];
        v.slice = s;
        for (uint32_t i = 0; i < v.rows; ++i) v.receivers[i] = (i * 7 + s) % 100;
        for (uint32_t j = 0; j < v.cols; ++j)
            for (uint32_t i = 0; i < v.rows; ++i) {
                v.set(i, j, rng() & 1);
                if (!v.mask.empty() && (rng() & 1)) v.mask[size_t(j) * v.wordsPerColumn() + i / 64] |= uint64_t(1) << (i % 64);
            }
        v.stats = s == 0 ? SliceStats{10, 3, 70, 1, 2, 0, 0.05f} : SliceStats{3, 1, 5, 1, 0, 1, 0.075f};
    }
    // Column references: slice 0's column 2 the complement of column 0 (an odd count of refs:
    // padded), slice 1's column 1 a copy of column 0.
    const uint32_t W0 = out[0].wordsPerColumn();
    for (uint32_t w = 0; w < W0; ++w) out[0].bits[2 * W0 + w] = ~out[0].bits[w];
    out[0].bits[2 * W0 + W0 - 1] &= (uint64_t(1) << (70 % 64)) - 1;
    out[0].refs = {SliceVisibility::kColumnStored, SliceVisibility::kColumnStored, 0 | SliceVisibility::kColumnComplement};
    out[1].bits[1] = out[1].bits[0];
    out[1].refs = {SliceVisibility::kColumnStored, 0};
    return out;
}

// A visibility file of one slice chunk written byte by byte (so that the reader's own checks,
// not the writer's, meet a bad chunk): rows x cols, the given refs (none: every column stored)
// and `stored` columns of words (all bits 0). proven >= 0: the proven column count follows
// (flag bit 2), then provenPad. rest >= 0: the count of columns traced after giving up follows
// (flag bit 3), then restPad; columnsFull and alpha are the slice's statistics.
struct RawRest {
    int rest = -1;
    uint32_t restPad = 0, columnsFull = 0;
    float alpha = 0;
};
void writeRawVis(const std::string& path, uint32_t rows, uint32_t cols, const std::vector<uint32_t>& refs, uint32_t stored,
                 int proven = -1, uint32_t provenPad = 0, RawRest rr = {}) {
    VisibilityInfo v = sampleVisInfo();
    v.sliceCount = 1;
    Header h = makeHeader(Kind::Visibility, v.info);
    h.meta["counts"] = {{"slices", 1}, {"receiver_file_count", v.receiverCount}};
    h.meta["cuts_id"] = idHex(v.cutsId);
    h.meta["receivers_id"] = idHex(v.receiversId);
    h.meta["method"] = v.method;
    ByteWriter b;
    b.put(uint32_t(0));
    b.put(rows);
    b.put(cols);
    b.put(uint32_t((refs.empty() ? 0 : 2) | (proven >= 0 ? 4 : 0) | (rr.rest >= 0 ? 8 : 0)));
    for (int k = 0; k < 3; ++k) b.put(uint64_t(0));
    b.put(rr.columnsFull);
    for (int k = 0; k < 2; ++k) b.put(uint32_t(0));
    b.put(rr.alpha);
    if (proven >= 0) {
        b.put(uint32_t(proven));
        b.put(provenPad);
    }
    if (rr.rest >= 0) {
        b.put(uint32_t(rr.rest));
        b.put(rr.restPad);
    }
    for (uint32_t i = 0; i < rows + rows % 2; ++i) b.put(uint32_t(0));
    for (uint32_t r : refs) b.put(r);
    if (refs.size() % 2) b.put(uint32_t(0));
    for (uint32_t k = 0; k < stored * ((rows + 63) / 64); ++k) b.put(uint64_t(0));
    ContainerWriter w(path, h);
    w.writeChunk(fourcc("VSLC"), b.bytes.data(), b.bytes.size());
    SliceStats st;
    st.columnsProven = proven > 0 ? uint32_t(proven) : 0;
    st.columnsFull = rr.columnsFull;
    st.columnsTracedRest = rr.rest > 0 ? uint32_t(rr.rest) : 0;
    const std::string t = visibilityTotals(st, uint64_t(rows) * cols).dump();
    w.writeChunk(fourcc("VSUM"), t.data(), t.size());
    w.finish();
}

// What reading every slice of a visibility file throws: the error's message, or "" when it reads.
std::string visReadError(const std::string& path) {
    try {
        VisibilityReader r(path);
        SliceVisibility x;
        while (r.next(x)) {
        }
    } catch (const FormatError& e) {
        return std::string(e.what());
    }
    return std::string();
}

// n slices of 70 rows and 4 columns, each column stored (refs kept), entry (3, 0) set.
std::vector<SliceVisibility> smallReferringSlices(uint32_t n) {
    std::vector<SliceVisibility> in(n);
    for (uint32_t s = 0; s < n; ++s) {
        SliceVisibility& v = in[s];
        v.slice = s;
        v.resize(70, 4, false);
        v.receivers.assign(70, s);
        v.refs.assign(4, SliceVisibility::kColumnStored);
        v.set(3, 0, true);
    }
    return in;
}

RadianceFile sampleRadiance() {
    RadianceFile f;
    f.info = testInfo("reference");
    f.receiversId = 0x555u;
    f.radiance = {{{0.5f, 1.0f, 2.0f}}, {{0, 0, 0}}, {{3, 2, 1}}};
    return f;
}

void expectSameInfo(const FileInfo& a, const FileInfo& b) {
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.meta["program"], b.meta["program"]);
    EXPECT_EQ(a.meta["parameters"], b.meta["parameters"]);
    EXPECT_EQ(a.meta["inputs"], b.meta["inputs"]);
}

template <class T> void expectSameBytes(const std::vector<T>& a, const std::vector<T>& b) {
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(0, memcmp(a.data(), b.data(), a.size() * sizeof(T)));
}

void compare(const VplFile& a, const VplFile& b) {
    expectSameInfo(a.info, b.info);
    EXPECT_EQ(a.sceneId, b.sceneId);
    EXPECT_EQ(a.clampDistance, b.clampDistance);
    EXPECT_EQ(a.paths, b.paths);
    expectSameBytes(a.vpls, b.vpls);
}
void compare(const ReceiverFile& a, const ReceiverFile& b) {
    expectSameInfo(a.info, b.info);
    EXPECT_EQ(a.sceneId, b.sceneId);
    EXPECT_EQ(a.width, b.width);
    EXPECT_EQ(a.height, b.height);
    EXPECT_EQ(a.spp, b.spp);
    EXPECT_EQ(a.sceneCenter, b.sceneCenter);
    EXPECT_EQ(a.sceneRadius, b.sceneRadius);
    EXPECT_EQ(a.frameWidth, b.frameWidth);
    EXPECT_EQ(a.frameHeight, b.frameHeight);
    EXPECT_EQ(a.cropX, b.cropX);
    EXPECT_EQ(a.cropY, b.cropY);
    expectSameBytes(a.receivers, b.receivers);
}
void compare(const SliceFile& a, const SliceFile& b) {
    expectSameInfo(a.info, b.info);
    EXPECT_EQ(a.receiversId, b.receiversId);
    EXPECT_EQ(a.receiverCount, b.receiverCount);
    ASSERT_EQ(a.slices.size(), b.slices.size());
    for (size_t i = 0; i < a.slices.size(); ++i) {
        EXPECT_EQ(a.slices[i].centroid, b.slices[i].centroid);
        EXPECT_EQ(a.slices[i].meanNormal, b.slices[i].meanNormal);
        EXPECT_EQ(a.slices[i].bmin, b.slices[i].bmin);
        EXPECT_EQ(a.slices[i].bmax, b.slices[i].bmax);
        EXPECT_EQ(a.slices[i].receivers, b.slices[i].receivers);
    }
}
void compare(const CutFile& a, const CutFile& b) {
    expectSameInfo(a.info, b.info);
    EXPECT_EQ(a.vplsId, b.vplsId);
    EXPECT_EQ(a.slicesId, b.slicesId);
    EXPECT_EQ(a.vplCount, b.vplCount);
    expectSameBytes(a.nodes, b.nodes);
    EXPECT_EQ(a.vplOrder, b.vplOrder);
    EXPECT_EQ(a.cuts, b.cuts);
}
void compare(const RadianceFile& a, const RadianceFile& b) {
    expectSameInfo(a.info, b.info);
    EXPECT_EQ(a.receiversId, b.receiversId);
    EXPECT_EQ(a.radiance, b.radiance);
}

// Writes through `write(FILE*)` on one end of a pipe in a thread, reads through `read(FILE*)` on the other.
template <class R> R throughPipe(const std::function<void(FILE*)>& write, const std::function<R(FILE*)>& read) {
    int fds[2];
    EXPECT_EQ(0, pipe(fds));
    FILE* w = fdopen(fds[1], "wb");
    FILE* r = fdopen(fds[0], "rb");
    std::thread t([&] {
        write(w);
        fclose(w);
    });
    R out = read(r);
    t.join();
    fclose(r);
    return out;
}

struct KindCase {
    const char* name;
    std::function<void(const std::string&)> writeFile;
    std::function<void(FILE*)> readStream;  // reads everything, throws on any problem
};

void readAllVis(FILE* f) {
    VisibilityReader r(f, "<mem>");
    SliceVisibility s;
    while (r.next(s)) {
    }
}

std::vector<KindCase> allKinds() {
    return {
        {"vpls", [](const std::string& p) { writeVpls(p, sampleVpls(3)); }, [](FILE* f) { readVpls(f, "<mem>"); }},
        {"receivers", [](const std::string& p) { writeReceivers(p, sampleReceivers()); },
         [](FILE* f) { readReceivers(f, "<mem>"); }},
        {"receiver points", [](const std::string& p) { writeReceivers(p, sampleReceivers()); },
         [](FILE* f) { readReceiverPoints(f, "<mem>"); }},
        {"receiver shapes", [](const std::string& p) { writeReceivers(p, sampleReceivers()); },
         [](FILE* f) { readReceiverShapes(f, "<mem>"); }},
        {"receiver pixels", [](const std::string& p) { writeReceivers(p, sampleReceivers()); },
         [](FILE* f) { readReceiverPixels(f, "<mem>"); }},
        {"slices", [](const std::string& p) { writeSlices(p, sampleSlices()); }, [](FILE* f) { readSlices(f, "<mem>"); }},
        {"cuts", [](const std::string& p) { writeCuts(p, sampleCuts()); }, [](FILE* f) { readCuts(f, "<mem>"); }},
        {"visibility",
         [](const std::string& p) {
             VisibilityWriter w(p, sampleVisInfo());
             for (const auto& s : sampleVis()) w.write(s);
             w.finish();
         },
         readAllVis},
        {"radiance", [](const std::string& p) { writeRadiance(p, sampleRadiance()); }, [](FILE* f) { readRadiance(f, "<mem>"); }},
    };
}

// Reads `bytes` through a memory stream (no file size known: the streaming path).
void readBytes(const KindCase& k, std::vector<uint8_t> bytes) {
    if (bytes.empty()) bytes.push_back(0), bytes.pop_back();
    FILE* f = bytes.empty() ? fopen("/dev/null", "rb") : fmemopen(bytes.data(), bytes.size(), "rb");
    ASSERT_NE(f, nullptr);
    struct Closer { FILE* f; ~Closer() { fclose(f); } } c{f};
    k.readStream(f);
}

}  // namespace

// A column packed from one byte per row reads back entry for entry, with nothing set past the
// last row (the words' unused bits are 0) and the other columns untouched; sizes with partial
// bytes and words.
TEST(Formats, SetColumnPacksEachRowsBit) {
    std::mt19937 rng(5);
    for (uint32_t rows : {1u, 7u, 8u, 63u, 64u, 65u, 130u, 1000u}) {
        SliceVisibility v;
        v.resize(rows, 3, false);
        std::fill(v.bits.begin(), v.bits.end(), ~uint64_t(0));
        std::vector<uint8_t> col(rows);
        for (uint8_t& b : col) b = uint8_t(rng() & 1) | uint8_t(rng() & 0xfe);  // only the low bit counts
        v.setColumn(1, col.data());
        const uint32_t W = v.wordsPerColumn();
        for (uint32_t i = 0; i < rows; ++i) {
            ASSERT_EQ(v.get(i, 1), bool(col[i] & 1)) << rows << " rows, row " << i;
            ASSERT_TRUE(v.get(i, 0) && v.get(i, 2));
        }
        if (rows % 64) {
            EXPECT_EQ(v.bits[W + W - 1] >> (rows % 64), 0u) << rows << " rows: bits past the last row";
        }
    }
}

TEST(Formats, VplsRoundTripFileAndPipe) {
    TempDir d;
    VplFile a = sampleVpls(70000);  // more than one chunk
    writeVpls(d.path("a.vpl"), a);
    compare(a, readVpls(d.path("a.vpl")));
    VplFile b = throughPipe<VplFile>([&](FILE* w) { writeVpls(w, "<pipe>", a); }, [](FILE* r) { return readVpls(r, "<pipe>"); });
    compare(a, b);
}

// A stage writing or reading a pipe raises its buffer to 1 MiB (fewer wake-ups of the other end
// for streams of hundreds of megabytes); the bytes are those of the round trip above.
TEST(Formats, StreamsRaiseAPipesBufferTo1MiB) {
    long most = 0;
    if (FILE* f = fopen("/proc/sys/fs/pipe-max-size", "r")) {
        if (fscanf(f, "%ld", &most) != 1) most = 0;
        fclose(f);
    }
    if (most < (1 << 20) && geteuid() != 0) GTEST_SKIP() << "pipes are limited to " << most << " bytes here";
    const VplFile a = sampleVpls(3);  // a file smaller than any pipe's buffer: written with no reader
    int w[2], r[2];
    ASSERT_EQ(0, pipe(w));
    ASSERT_EQ(0, pipe(r));
    ASSERT_LT(fcntl(w[1], F_GETPIPE_SZ), 1 << 20);
    ASSERT_LT(fcntl(r[0], F_GETPIPE_SZ), 1 << 20);
    FILE* out = fdopen(w[1], "wb");
    writeVpls(out, "<pipe>", a);
    EXPECT_EQ(1 << 20, fcntl(w[1], F_GETPIPE_SZ));
    fclose(out);
    // The bytes written, passed on into the second pipe by hand, which the reader then widens.
    std::vector<uint8_t> bytes(1 << 16);
    ssize_t n = 0;
    for (ssize_t got; (got = read(w[0], bytes.data() + n, bytes.size() - size_t(n))) > 0;) n += got;
    close(w[0]);
    ASSERT_GT(n, 0);
    ASSERT_EQ(n, write(r[1], bytes.data(), size_t(n)));
    close(r[1]);
    FILE* in = fdopen(r[0], "rb");
    compare(a, readVpls(in, "<pipe>"));
    EXPECT_EQ(1 << 20, fcntl(r[0], F_GETPIPE_SZ));
    fclose(in);
}

TEST(Formats, ReceiversRoundTripFileAndPipe) {
    TempDir d;
    ReceiverFile a = sampleReceivers();
    writeReceivers(d.path("a.rcv"), a);
    compare(a, readReceivers(d.path("a.rcv")));
    compare(a, throughPipe<ReceiverFile>([&](FILE* w) { writeReceivers(w, "<pipe>", a); },
                                         [](FILE* r) { return readReceivers(r, "<pipe>"); }));
}

// The shapes reader (slice's and cluster's) keeps each receiver's position, shading normal and
// flags, and the header's ids and scene radius, from a file (mapped, several chunks), a pipe, or
// a file read in full.
TEST(Formats, ReceiverShapesAreTheReceiversPositionsNormalsAndFlags) {
    TempDir d;
    ReceiverFile big = bigReceivers(3);
    for (size_t i = 0; i < big.receivers.size(); i += 7) big.receivers[i].flags = AMC_RCV_BACKGROUND;
    writeReceivers(d.path("big.rcv"), big);
    auto expectShapes = [&](const ReceiverShapes& s, const char* how) {
        EXPECT_EQ(s.info.id, big.info.id) << how;
        EXPECT_EQ(s.sceneId, big.sceneId) << how;
        EXPECT_EQ(s.sceneRadius, big.sceneRadius) << how;
        ASSERT_EQ(s.shapes.size(), big.receivers.size()) << how;
        for (size_t i = 0; i < big.receivers.size(); ++i) {
            const AmcReceiver& r = big.receivers[i];
            ASSERT_EQ(0, memcmp(s.shapes[i].pos, r.pos, sizeof r.pos)) << how << " " << i;
            ASSERT_EQ(0, memcmp(s.shapes[i].normal, r.normal, sizeof r.normal)) << how << " " << i;
            ASSERT_EQ(s.shapes[i].flags, r.flags) << how << " " << i;
        }
    };
    expectShapes(readReceiverShapes(d.path("big.rcv")), "file");
    expectShapes(throughPipe<ReceiverShapes>([&](FILE* w) { writeReceivers(w, "<pipe>", big); },
                                             [](FILE* r) { return readReceiverShapes(r, "<pipe>"); }),
                 "pipe");
    expectShapes(receiverShapes(big), "in memory");
}

// The pixels reader (combine's) keeps each receiver's pixel, throughput and emission, and the
// header's id and image size, the same three ways.
TEST(Formats, ReceiverPixelsAreTheReceiversPixelsThroughputsAndEmission) {
    TempDir d;
    const ReceiverFile big = bigReceivers(4);
    writeReceivers(d.path("big.rcv"), big);
    auto expectPixels = [&](const ReceiverPixels& p, const char* how) {
        EXPECT_EQ(p.info.id, big.info.id) << how;
        EXPECT_EQ(p.width, big.width) << how;
        EXPECT_EQ(p.height, big.height) << how;
        EXPECT_EQ(p.spp, big.spp) << how;
        ASSERT_EQ(p.pixels.size(), big.receivers.size()) << how;
        for (size_t i = 0; i < big.receivers.size(); ++i) {
            const AmcReceiver& r = big.receivers[i];
            ASSERT_EQ(p.pixels[i].pixel, r.pixel) << how << " " << i;
            ASSERT_EQ(0, memcmp(p.pixels[i].throughput, r.throughput, sizeof r.throughput)) << how << " " << i;
            ASSERT_EQ(0, memcmp(p.pixels[i].emission, r.emission, sizeof r.emission)) << how << " " << i;
        }
    };
    expectPixels(readReceiverPixels(d.path("big.rcv")), "file");
    expectPixels(throughPipe<ReceiverPixels>([&](FILE* w) { writeReceivers(w, "<pipe>", big); },
                                             [](FILE* r) { return readReceiverPixels(r, "<pipe>"); }),
                 "pipe");
    expectPixels(receiverPixels(big), "in memory");
}

namespace {

// The transparent huge pages mode (/sys/kernel/mm/transparent_hugepage/enabled: the word in
// brackets), "" where the kernel does not say.
std::string hugePageMode() {
    std::ifstream in("/sys/kernel/mm/transparent_hugepage/enabled");
    std::string line;
    std::getline(in, line);
    const size_t a = line.find('['), b = line.find(']');
    return a != std::string::npos && b > a ? line.substr(a + 1, b - a - 1) : "";
}

// What /proc/self/smaps says of the mapping that holds the first whole 2 MiB page at or after p
// (the advice splits a buffer's mapping there): its kB of huge pages (AnonHugePages) and whether
// it carries the huge-page advice (VmFlags "hg"); kb -1 when no mapping holds it.
struct HugePageState {
    long kb = -1;
    bool advised = false;
};
HugePageState hugePageState(const void* p) {
    std::ifstream in("/proc/self/smaps");
    const uintptr_t huge = uintptr_t(1) << 21, at = (reinterpret_cast<uintptr_t>(p) + huge - 1) & ~(huge - 1);
    bool inside = false;
    HugePageState st;
    for (std::string line; std::getline(in, line);) {
        unsigned long lo, hi;
        if (sscanf(line.c_str(), "%lx-%lx ", &lo, &hi) == 2 && line.find(':') > line.find(' ')) inside = at >= lo && at < hi;
        else if (inside && line.rfind("AnonHugePages:", 0) == 0) st.kb = std::stol(line.substr(14));
        else if (inside && line.rfind("VmFlags:", 0) == 0) st.advised = (line + " ").find(" hg ") != std::string::npos;
    }
    return st;
}

}  // namespace

// With AMC_HUGE_PAGES=1, a large buffer the readers reserve is advised onto huge pages
// (formats/container.h), which the kernel takes in "madvise" mode; the records read into it are
// the ones written. Without it (the default), or with 0 or off, nothing is advised.
TEST(Formats, LargeReadBuffersAreAdvisedOntoHugePages) {
    setenv("AMC_HUGE_PAGES", "1", 1);
    adviseHugePages(nullptr, size_t(64) << 20);  // nothing to advise: no effect
    std::vector<uint32_t> small(1000, 7);
    reserveOnHugePages(small, 2000);  // under 4 MiB: a plain reserve, the elements kept
    EXPECT_EQ(small, std::vector<uint32_t>(1000, 7));
    EXPECT_GE(small.capacity(), 2000u);
    TempDir d;
    const ReceiverFile big = bigReceivers(11);  // 23 MB of records, 4.3 MB of points
    writeReceivers(d.path("big.rcv"), big);
    const ReceiverFile f = readReceivers(d.path("big.rcv"));
    ASSERT_EQ(f.receivers.size(), big.receivers.size());
    EXPECT_EQ(0, memcmp(f.receivers.data(), big.receivers.data(), big.receivers.size() * sizeof(AmcReceiver)));
    const ReceiverPoints p = readReceiverPoints(d.path("big.rcv"));
    ASSERT_EQ(p.points.size(), big.receivers.size());
    for (size_t i = 0; i < p.points.size(); i += 997)
        EXPECT_EQ(0, memcmp(p.points[i].pos, big.receivers[i].pos, sizeof p.points[i].pos)) << i;
    unsetenv("AMC_HUGE_PAGES");
    const std::string mode = hugePageMode();
    if (mode != "madvise" && mode != "always") GTEST_SKIP() << "transparent huge pages are '" << mode << "' here";
    // The buffer's whole huge pages carry the advice. Whether the kernel backs them with huge pages
    // depends on what memory it has free and unfragmented (a loaded machine may have none), so that
    // is reported, not required.
    const HugePageState st = hugePageState(f.receivers.data());
    ASSERT_GE(st.kb, 0) << "no mapping holds the buffer";
    EXPECT_TRUE(st.advised) << "the 23 MB buffer's mapping lacks the huge-page advice (VmFlags hg)";
    if (st.kb == 0) std::printf("note: the kernel backed the advised buffer with small pages (no huge page free, mode %s)\n", mode.c_str());
    // Unset (the default), 0 or off: no advice, the same records. The advice is checked on a
    // fresh mapping of its own: a buffer from malloc may reuse heap memory advised before.
    const size_t bytes = size_t(16) << 20;
    void* fresh = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    ASSERT_NE(fresh, MAP_FAILED);
    for (const char* off : {"", "0", "off"}) {
        if (*off) setenv("AMC_HUGE_PAGES", off, 1);
        else unsetenv("AMC_HUGE_PAGES");
        EXPECT_FALSE(hugePagesAdvised()) << "AMC_HUGE_PAGES='" << off << "'";
        adviseHugePages(fresh, bytes);
        EXPECT_FALSE(hugePageState(fresh).advised) << "AMC_HUGE_PAGES='" << off << "': the mapping was advised";
        const ReceiverFile g = readReceivers(d.path("big.rcv"));
        EXPECT_EQ(0, memcmp(g.receivers.data(), big.receivers.data(), big.receivers.size() * sizeof(AmcReceiver)));
    }
    setenv("AMC_HUGE_PAGES", "on", 1);
    EXPECT_TRUE(hugePagesAdvised());
    adviseHugePages(fresh, bytes);
    EXPECT_TRUE(hugePageState(fresh).advised) << "the fresh mapping lacks the advice with AMC_HUGE_PAGES=on";
    unsetenv("AMC_HUGE_PAGES");
    munmap(fresh, bytes);
}

TEST(Formats, SlicesRoundTripFileAndPipe) {
    TempDir d;
    SliceFile a = sampleSlices();
    writeSlices(d.path("a.slc"), a);
    compare(a, readSlices(d.path("a.slc")));
    compare(a, throughPipe<SliceFile>([&](FILE* w) { writeSlices(w, "<pipe>", a); }, [](FILE* r) { return readSlices(r, "<pipe>"); }));
}

TEST(Formats, CutsRoundTripFileAndPipe) {
    TempDir d;
    CutFile a = sampleCuts();
    writeCuts(d.path("a.cut"), a);
    compare(a, readCuts(d.path("a.cut")));
    compare(a, throughPipe<CutFile>([&](FILE* w) { writeCuts(w, "<pipe>", a); }, [](FILE* r) { return readCuts(r, "<pipe>"); }));
}

TEST(Formats, RadianceRoundTripFileAndPipe) {
    TempDir d;
    RadianceFile a = sampleRadiance();
    writeRadiance(d.path("a.rad"), a);
    compare(a, readRadiance(d.path("a.rad")));
    compare(a, throughPipe<RadianceFile>([&](FILE* w) { writeRadiance(w, "<pipe>", a); },
                                         [](FILE* r) { return readRadiance(r, "<pipe>"); }));
}

TEST(Formats, VisibilityRoundTripFileAndPipeSliceBySlice) {
    TempDir d;
    auto slices = sampleVis();
    VisibilityInfo info = sampleVisInfo();
    auto check = [&](VisibilityReader& r) {
        expectSameInfo(info.info, r.info().info);
        EXPECT_EQ(info.cutsId, r.info().cutsId);
        EXPECT_EQ(info.receiversId, r.info().receiversId);
        EXPECT_EQ(info.method, r.info().method);
        SliceVisibility s;
        for (const auto& e : slices) {
            ASSERT_TRUE(r.next(s));
            EXPECT_EQ(e.slice, s.slice);
            EXPECT_EQ(e.rows, s.rows);
            EXPECT_EQ(e.cols, s.cols);
            EXPECT_EQ(e.bits, s.bits);
            EXPECT_EQ(e.receivers, s.receivers);
            EXPECT_EQ(e.mask, s.mask);
            EXPECT_EQ(e.refs, s.refs);
            EXPECT_EQ(e.stats.raysSampled, s.stats.raysSampled);
            EXPECT_EQ(e.stats.raysVerification, s.stats.raysVerification);
            EXPECT_EQ(e.stats.raysFull, s.stats.raysFull);
            EXPECT_EQ(e.stats.columnsFull, s.stats.columnsFull);
            EXPECT_EQ(e.stats.matches, s.stats.matches);
            EXPECT_EQ(e.stats.verificationFailures, s.stats.verificationFailures);
            EXPECT_EQ(e.stats.finalAlpha, s.stats.finalAlpha);
        }
        EXPECT_FALSE(r.next(s));
    };
    {
        VisibilityWriter w(d.path("a.vis"), info);
        for (const auto& s : slices) w.write(s);
        w.finish();
    }
    VisibilityReader r(d.path("a.vis"));
    check(r);
    throughPipe<int>(
        [&](FILE* f) {
            VisibilityWriter w(f, "<pipe>", info);
            for (const auto& s : slices) w.write(s);
            w.finish();
        },
        [&](FILE* f) {
            VisibilityReader pr(f, "<pipe>");
            check(pr);
            return 0;
        });
}

// A column stored as a reference takes 4 bytes instead of its words and reads back in full; the
// writer refuses references that do not hold (wrong bits, a column that is not stored, a
// reference out of range) and the reader refuses them too, naming the column.
TEST(Formats, VisibilityColumnReferences) {
    TempDir d;
    auto slices = sampleVis();
    VisibilityInfo info = sampleVisInfo();
    auto write = [&](const std::string& name, const std::vector<SliceVisibility>& ss) {
        VisibilityWriter w(d.path(name), info);
        for (const auto& s : ss) w.write(s);
        w.finish();
    };
    write("refs.vis", slices);
    auto dense = slices;
    for (auto& s : dense) s.refs.clear();
    write("dense.vis", dense);
    EXPECT_EQ(readFileBytes(d.path("dense.vis")).size() - readFileBytes(d.path("refs.vis")).size(),
              (2 * 8 - 3 * 4 - 4) + (1 * 8 - 2 * 4)) << "each reference saves its words, less its 4 bytes (and padding)";
    VisibilityReader r(d.path("refs.vis"));
    SliceVisibility s;
    ASSERT_TRUE(r.next(s));
    for (uint32_t i = 0; i < s.rows; ++i) ASSERT_NE(s.get(i, 2), s.get(i, 0)) << "row " << i;
    EXPECT_EQ(s.bits, slices[0].bits);

    auto refused = [&](std::vector<SliceVisibility> ss, const char* what) {
        VisibilityWriter w(d.path("bad.vis"), info);
        EXPECT_THROW(w.write(ss[0]), std::logic_error) << what;
    };
    auto bad = slices;
    bad[0].set(5, 2, bad[0].get(5, 0));  // no longer the complement
    refused(bad, "bits differ");
    bad = slices;
    bad[0].refs[1] = 2;  // refers to a column that refers
    refused(bad, "not stored");
    bad = slices;
    bad[0].refs[2] = 3;
    refused(bad, "out of range");
    bad = slices;
    bad[0].refs.pop_back();
    refused(bad, "wrong size");
    bad = slices;
    bad[0].refs[2] = SliceVisibility::kColumnOnes;  // column 2 is not all 1s
    refused(bad, "not constant");

    // Constant columns: a reference alone, read back as every row 1 (or 0) and nothing past the last row.
    {
        SliceVisibility c;
        c.resize(70, 3, false);
        for (uint32_t i = 0; i < 70; ++i) c.set(i, 0, i % 3 == 0), c.set(i, 1, true);
        c.refs = {SliceVisibility::kColumnStored, SliceVisibility::kColumnOnes, SliceVisibility::kColumnZeros};
        VisibilityInfo one = info;
        one.sliceCount = 1;
        {
            VisibilityWriter w(d.path("const.vis"), one);
            w.write(c);
            w.finish();
        }
        VisibilityReader cr(d.path("const.vis"));
        SliceVisibility x;
        ASSERT_TRUE(cr.next(x));
        EXPECT_EQ(x.bits, c.bits);
        EXPECT_EQ(x.bits[3], (uint64_t(1) << 6) - 1) << "column 1's last word: rows 64-69 only";
        EXPECT_EQ(x.refs, c.refs);
    }

    auto readError = [&](uint32_t rows, uint32_t cols, const std::vector<uint32_t>& refs, uint32_t stored) {
        writeRawVis(d.path("raw.vis"), rows, cols, refs, stored);
        return visReadError(d.path("raw.vis"));
    };
    const uint32_t S = SliceVisibility::kColumnStored;
    EXPECT_EQ(readError(10, 3, {S, 0, 0 | SliceVisibility::kColumnComplement}, 1), "") << "a well-formed file";
    EXPECT_EQ(readError(10, 3, {SliceVisibility::kColumnOnes, S, SliceVisibility::kColumnZeros}, 1), "") << "constant columns";
    EXPECT_NE(readError(10, 3, {SliceVisibility::kColumnZeros | SliceVisibility::kColumnComplement, S, S}, 2).find("refers to column"),
              std::string::npos) << "no complement of a constant";
    const std::string range = readError(10, 3, {S, 7, S}, 2);
    EXPECT_NE(range.find("column 1 refers to column 7 of 3"), std::string::npos) << range;
    EXPECT_NE(range.find("raw.vis"), std::string::npos) << "names the file: " << range;
    EXPECT_NE(readError(10, 3, {S, 2, 0}, 1).find("column 1 refers to column 2, which is not stored"), std::string::npos);
    EXPECT_NE(readError(10, 3, {S, 0, S}, 3).find("of 2 stored columns"), std::string::npos) << "words for a referring column";
}

// bamc's proven columns (flag bit 2): the count round-trips and reaches the totals; the writer and
// the reader refuse more proven columns than columns of 1s, a zero count, and nonzero padding.
TEST(Formats, VisibilityProvenColumns) {
    TempDir d;
    VisibilityInfo info = sampleVisInfo();
    info.sliceCount = 2;
    std::vector<SliceVisibility> in = smallReferringSlices(2);
    for (uint32_t s = 0; s < 2; ++s) {
        SliceVisibility& v = in[s];
        v.setColumnFrom(1, SliceVisibility::kColumnOnes);
        v.setColumnFrom(2, SliceVisibility::kColumnOnes);
        v.stats.columnsProven = s == 0 ? 2 : 0;  // slice 1: a constant match, nothing proven
        v.stats.matches = s == 0 ? 0 : 2;
    }
    {
        VisibilityWriter w(d.path("p.vis"), info);
        for (const auto& v : in) w.write(v);
        w.finish();
    }
    VisibilityReader r(d.path("p.vis"));
    SliceVisibility x;
    for (uint32_t s = 0; s < 2; ++s) {
        ASSERT_TRUE(r.next(x));
        EXPECT_EQ(x.stats.columnsProven, in[s].stats.columnsProven);
        EXPECT_EQ(x.bits, in[s].bits);
    }
    EXPECT_FALSE(r.next(x));
    EXPECT_EQ(r.totals().at("columns_proven"), 2);
    {
        // A slice without the field reads as none proven, and its totals hold no key.
        VisibilityWriter w(d.path("n.vis"), info);
        for (auto v : in) {
            v.stats.columnsProven = 0;
            w.write(v);
        }
        w.finish();
        VisibilityReader rn(d.path("n.vis"));
        while (rn.next(x)) EXPECT_EQ(x.stats.columnsProven, 0u);
        EXPECT_FALSE(rn.totals().contains("columns_proven"));
    }
    SliceVisibility bad = in[0];
    bad.stats.columnsProven = 3;
    VisibilityWriter w(d.path("bad.vis"), info);
    EXPECT_THROW(w.write(bad), std::logic_error) << "3 proven, 2 constant columns";
    bad.refs.clear();
    bad.stats.columnsProven = 1;
    EXPECT_THROW(w.write(bad), std::logic_error) << "proven without references";

    auto readError = [&](const std::vector<uint32_t>& refs, uint32_t stored, int proven, uint32_t pad) {
        writeRawVis(d.path("raw.vis"), 10, 3, refs, stored, proven, pad);
        return visReadError(d.path("raw.vis"));
    };
    const uint32_t S = SliceVisibility::kColumnStored, O = SliceVisibility::kColumnOnes;
    EXPECT_EQ(readError({O, S, O}, 1, 2, 0), "") << "a well-formed file";
    const std::string more = readError({O, S, S}, 2, 2, 0);
    EXPECT_NE(more.find("2 columns proven constant but 1 constant columns"), std::string::npos) << more;
    EXPECT_NE(more.find("raw.vis"), std::string::npos) << more;
    EXPECT_NE(readError({O, S, S}, 2, 0, 0).find("proven column count 0"), std::string::npos);
    EXPECT_NE(readError({O, S, S}, 2, 1, 7).find("nonzero padding"), std::string::npos);
    EXPECT_NE(readError({}, 3, 1, 0).find("columns proven constant but 0"), std::string::npos) << "proven without references";
    EXPECT_EQ(readError({SliceVisibility::kColumnZeros, S, O}, 1, 2, 0), "") << "proven hidden and visible";
}

// The count of columns a slice traced fully after giving up completing (complete-vis
// --trace-rest): kept through a write and a read, with or without proven columns beside it; in
// the totals and inspect's counts only where some slice has it; files without it unchanged; the
// writer and the reader refuse more than the fully traced columns, a final alpha other than 1, a
// zero count with the flag, and nonzero padding.
TEST(Formats, VisibilityColumnsTracedRest) {
    TempDir d;
    VisibilityInfo info = sampleVisInfo();
    info.sliceCount = 3;
    std::vector<SliceVisibility> in = smallReferringSlices(3);
    for (uint32_t s = 0; s < 3; ++s) {
        SliceVisibility& v = in[s];
        v.stats.columnsFull = 4;
        v.stats.raysFull = 280;
        v.stats.finalAlpha = 1.0f;
    }
    in[0].stats.columnsTracedRest = 3;  // gave up after its first column
    in[1].setColumnFrom(1, SliceVisibility::kColumnOnes);
    in[1].stats.columnsProven = 1, in[1].stats.columnsFull = 3, in[1].stats.raysFull = 210;
    in[1].stats.columnsTracedRest = 2;  // a proven column beside it
    in[2].stats.finalAlpha = 0.05f;     // completed as usual
    auto writeAll = [&](const std::string& path, const std::vector<SliceVisibility>& slices) {
        VisibilityWriter w(path, info);
        for (const auto& v : slices) w.write(v);
        w.finish();
    };
    writeAll(d.path("r.vis"), in);
    VisibilityReader r(d.path("r.vis"));
    SliceVisibility x;
    for (uint32_t s = 0; s < 3; ++s) {
        ASSERT_TRUE(r.next(x));
        EXPECT_EQ(x.stats.columnsTracedRest, in[s].stats.columnsTracedRest) << s;
        EXPECT_EQ(x.stats.columnsProven, in[s].stats.columnsProven) << s;
        EXPECT_EQ(x.stats.columnsFull, in[s].stats.columnsFull) << s;
        EXPECT_EQ(x.bits, in[s].bits) << s;
    }
    EXPECT_FALSE(r.next(x));
    EXPECT_EQ(r.totals().at("columns_traced_rest"), 5);
    Header h;
    Json sum = summarize(d.path("r.vis"), &h);
    EXPECT_EQ(sum.at("slices_traced_rest"), 2);
    EXPECT_EQ(sum.at("columns_traced_rest"), 5);

    // Without any, the totals hold no key and each slice's chunk is 8 bytes shorter: the file as before.
    std::vector<SliceVisibility> none = in;
    for (auto& v : none) v.stats.columnsTracedRest = 0;
    writeAll(d.path("n.vis"), none);
    VisibilityReader rn(d.path("n.vis"));
    while (rn.next(x)) EXPECT_EQ(x.stats.columnsTracedRest, 0u);
    EXPECT_FALSE(rn.totals().contains("columns_traced_rest"));
    EXPECT_EQ(summarize(d.path("n.vis"), &h).at("slices_traced_rest"), 0);
    // The two files differ by the two slices' counts (8 bytes each) and the totals' key alone.
    const size_t key = std::string(",\"columns_traced_rest\":5").size();
    EXPECT_EQ(readFileBytes(d.path("r.vis")).size(), readFileBytes(d.path("n.vis")).size() + 2 * 8 + key);

    SliceVisibility bad = in[0];
    VisibilityWriter w(d.path("bad.vis"), info);
    bad.stats.columnsTracedRest = 5;
    EXPECT_THROW(w.write(bad), std::logic_error) << "5 traced after giving up of 4 traced fully";
    bad.stats.columnsTracedRest = 3, bad.stats.finalAlpha = 0.5f;
    EXPECT_THROW(w.write(bad), std::logic_error) << "gave up, but a final alpha of 0.5";

    auto readError = [&](int proven, RawRest rr) {
        writeRawVis(d.path("raw.vis"), 10, 3, {SliceVisibility::kColumnOnes, SliceVisibility::kColumnStored, SliceVisibility::kColumnStored},
                    2, proven, 0, rr);
        return visReadError(d.path("raw.vis"));
    };
    EXPECT_EQ(readError(-1, {2, 0, 2, 1.0f}), "") << "a well-formed slice";
    EXPECT_EQ(readError(1, {2, 0, 2, 1.0f}), "") << "with a proven column before the count";
    const std::string more = readError(-1, {3, 0, 2, 1.0f});
    EXPECT_NE(more.find("count of columns traced after giving up 3 out of [1, fully traced columns 2]"), std::string::npos) << more;
    EXPECT_NE(more.find("raw.vis"), std::string::npos) << more;
    EXPECT_NE(readError(1, {0, 0, 2, 1.0f}).find("count of columns traced after giving up 0"), std::string::npos);
    EXPECT_NE(readError(-1, {1, 9, 2, 1.0f}).find("nonzero padding after the count of columns traced after giving up"),
              std::string::npos);
    EXPECT_NE(readError(-1, {1, 0, 2, 0.5f}).find("gave up completing has a final alpha other than 1"), std::string::npos);
}

TEST(Formats, TruncationAtEveryByteIsRejected) {
    TempDir d;
    for (const auto& k : allKinds()) {
        std::string p = d.path(std::string(k.name) + ".bin");
        k.writeFile(p);
        std::vector<uint8_t> bytes = readFileBytes(p);
        ASSERT_GT(bytes.size(), 64u) << k.name;
        EXPECT_NO_THROW(readBytes(k, bytes)) << k.name;
        for (size_t n = 0; n < bytes.size(); ++n) {
            std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + n);
            EXPECT_THROW(readBytes(k, cut), FormatError) << k.name << " truncated to " << n << " bytes";
            // The same through a real file, where the size is known up front.
            std::string t = d.path("trunc");
            writeFileBytes(t, cut);
            FILE* f = fopen(t.c_str(), "rb");
            EXPECT_THROW(k.readStream(f), FormatError) << k.name << " file truncated to " << n << " bytes";
            fclose(f);
        }
    }
}

// A regular file of 1 MiB or more is read through a mapping of it: cut anywhere, or with a bit
// flipped in its trailer, it is refused with the same error by the reader of whole records and
// by the points reader (as a stream of it is, with the stream's errors).
TEST(Formats, MappedFilesCutOrDamagedAreRefused) {
    TempDir d;
    const std::string good = d.path("big.rcv");
    writeReceivers(good, bigReceivers(7));
    const std::vector<uint8_t> bytes = readFileBytes(good);
    ASSERT_GT(bytes.size(), size_t(4) << 20);
    auto errors = [&](const std::string& path) {
        std::string byPath, byStream, pointsByPath, pointsByStream;
        auto catchIt = [](const std::function<void()>& f) {
            try {
                f();
            } catch (const FormatError& e) {
                return std::string(e.what());
            }
            return std::string();
        };
        byPath = catchIt([&] { readReceivers(path); });
        pointsByPath = catchIt([&] { readReceiverPoints(path); });
        EXPECT_EQ(byPath, catchIt([&] { readReceiverShapes(path); })) << path;
        EXPECT_EQ(byPath, catchIt([&] { readReceiverPixels(path); })) << path;
        FILE* f = fopen(path.c_str(), "rb");
        byStream = catchIt([&] { readReceivers(f, path); });
        rewind(f);
        pointsByStream = catchIt([&] { readReceiverPoints(f, path); });
        rewind(f);
        EXPECT_EQ(byStream, catchIt([&] { readReceiverShapes(f, path); })) << path;
        rewind(f);
        EXPECT_EQ(byStream, catchIt([&] { readReceiverPixels(f, path); })) << path;
        fclose(f);
        EXPECT_EQ(byPath, pointsByPath) << path;
        EXPECT_EQ(byStream, pointsByStream) << path;
        EXPECT_EQ(byPath.empty(), byStream.empty()) << path;
        return byPath;
    };
    EXPECT_EQ(errors(good), "");
    const size_t n = bytes.size();
    for (size_t cut : {size_t(8), size_t(60), size_t(1) << 20, n / 2, n / 2 + 3, n - 30, n - 16, n - 9, n - 1}) {
        writeFileBytes(d.path("cut.rcv"), std::vector<uint8_t>(bytes.begin(), bytes.begin() + ptrdiff_t(cut)));
        const std::string e = errors(d.path("cut.rcv"));
        EXPECT_NE(e.find("cut.rcv"), std::string::npos) << cut << ": " << e;
        EXPECT_NE(e.find("truncated"), std::string::npos) << cut << ": " << e;
    }
    std::vector<uint8_t> flipped = bytes;
    flipped[n - 3] ^= 0x10;  // the trailer's checksum
    writeFileBytes(d.path("flip.rcv"), flipped);
    EXPECT_NE(errors(d.path("flip.rcv")).find("trailer checksum mismatch"), std::string::npos);
}

TEST(Formats, FlippedBitInEachRegionIsRejected) {
    TempDir d;
    for (const auto& k : allKinds()) {
        std::string p = d.path(std::string(k.name) + ".bin");
        k.writeFile(p);
        std::vector<uint8_t> bytes = readFileBytes(p);
        // Regions: header [0,40), metadata, each chunk (header, payload, checksum), trailer (last 24 bytes).
        uint32_t metaLen;
        memcpy(&metaLen, bytes.data() + 20, 4);
        std::vector<std::pair<size_t, std::string>> where = {{9, "kind"}, {13, "version"}, {17, "flags"}, {26, "id"},
                                                             {35, "header checksum"}, {40 + metaLen / 2, "metadata"},
                                                             {40 + metaLen + 3, "metadata checksum"}};
        size_t pos = 40 + metaLen + 8;
        int chunk = 0;
        while (pos + 24 <= bytes.size() - 24) {
            uint64_t size;
            memcpy(&size, bytes.data() + pos + 8, 8);
            where.push_back({pos + 1, "chunk " + std::to_string(chunk) + " tag"});
            where.push_back({pos + 9, "chunk " + std::to_string(chunk) + " size"});
            if (size) where.push_back({pos + 16 + size / 2, "chunk " + std::to_string(chunk) + " payload"});
            where.push_back({pos + 16 + size + 2, "chunk " + std::to_string(chunk) + " checksum"});
            pos += 16 + size + 8;
            ++chunk;
        }
        ASSERT_EQ(pos, bytes.size() - 24) << k.name << ": chunk walk did not land on the trailer";
        for (size_t o : {size_t(0), size_t(5), size_t(8), size_t(12), size_t(18)})
            where.push_back({bytes.size() - 24 + o, "trailer"});
        for (const auto& [offset, region] : where)
            for (int bit : {0, 3, 7}) {
                std::vector<uint8_t> bad = bytes;
                bad[offset] ^= uint8_t(1u << bit);
                EXPECT_THROW(readBytes(k, bad), FormatError) << k.name << ": bit " << bit << " flipped in " << region;
            }
    }
}

TEST(Formats, ErrorsNameFileOffsetAndProblem) {
    TempDir d;
    std::string p = d.path("v.vpl");
    writeVpls(p, sampleVpls(2));
    try {
        readReceivers(p);
        FAIL() << "wrong kind accepted";
    } catch (const FormatError& e) {
        EXPECT_EQ(std::string(e.what()), p + ": offset 8: wrong kind: this is a vpls file, expected receivers");
    }
    writeFileBytes(d.path("text"), std::vector<uint8_t>{'h', 'e', 'l', 'l', 'o', ' ', 'w', 'o', 'r', 'l', 'd', '\n'});
    try {
        readVpls(d.path("text"));
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("wrong magic"), std::string::npos) << e.what();
    }
    EXPECT_THROW(readVpls(d.path("missing")), IoError);
}

TEST(Formats, NewerMajorVersionAndUnknownFlagsAreRefused) {
    TempDir d;
    VplFile v = sampleVpls(1);
    Header h = makeHeader(Kind::Vpls, v.info);
    h.major = 2;
    {
        ContainerWriter w(d.path("v2"), h);
        w.finish();
    }
    try {
        readVpls(d.path("v2"));
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("unsupported format version 2.0"), std::string::npos) << e.what();
    }
    h.major = kFormatMajor;
    h.flags = 4;
    h.meta["counts"] = {{"vpls", 0}, {"paths", 0}};
    h.meta["scene_id"] = idHex(1);
    h.meta["clamp_distance"] = 0;
    {
        ContainerWriter w(d.path("flags"), h);
        w.finish();
    }
    try {
        readVpls(d.path("flags"));
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("unknown flags"), std::string::npos) << e.what();
    }
}

TEST(Formats, NonFiniteAndOutOfRangeValuesAreRefused) {
    TempDir d;
    VplFile v = sampleVpls(2);
    v.vpls[1].power[1] = std::numeric_limits<float>::quiet_NaN();
    writeVpls(d.path("nan.vpl"), v);
    EXPECT_THROW(readVpls(d.path("nan.vpl")), FormatError);

    SliceFile s = sampleSlices();
    s.slices[1].receivers[0] = 99;  // out of range
    writeSlices(d.path("oor.slc"), s);
    try {
        readSlices(d.path("oor.slc"));
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("receiver index 99 out of range"), std::string::npos) << e.what();
    }

    CutFile c = sampleCuts();
    c.cuts[1][0] = 17;
    writeCuts(d.path("oor.cut"), c);
    EXPECT_THROW(readCuts(d.path("oor.cut")), FormatError);

    ReceiverFile r = sampleReceivers();
    r.receivers[2].pixel = 5;
    writeReceivers(d.path("oor.rcv"), r);
    EXPECT_THROW(readReceivers(d.path("oor.rcv")), FormatError);
}

// Receivers are read in place and checked a word at a time: every float word of a record is
// checked, the error names that word's offset, and the integer words are not taken for floats.
TEST(Formats, ReceiverNonFiniteWordIsFoundAtItsOffset) {
    TempDir d;
    const size_t words = sizeof(AmcReceiver) / 4;
    auto offsetOf = [](const std::string& msg) {
        size_t at = msg.find("offset ");
        return at == std::string::npos ? int64_t(-1) : int64_t(std::stoll(msg.substr(at + 7)));
    };
    ReceiverFile big = bigReceivers(5);
    writeReceivers(d.path("big.rcv"), big);
    compare(big, readReceivers(d.path("big.rcv")));
    // The points alone (complete-vis's read): each receiver's position and geometric normal.
    const ReceiverPoints pts = readReceiverPoints(d.path("big.rcv"));
    EXPECT_EQ(pts.info.id, big.info.id);
    EXPECT_EQ(pts.sceneId, big.sceneId);
    ASSERT_EQ(pts.points.size(), big.receivers.size());
    for (size_t i = 0; i < big.receivers.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            ASSERT_EQ(pts.points[i].pos[c], big.receivers[i].pos[c]) << i;
            ASSERT_EQ(pts.points[i].geomNormal[c], big.receivers[i].geomNormal[c]) << i;
        }
    int64_t first = -1;
    const size_t k = 150001;  // a record of the third chunk
    for (size_t w = 0; w < words; ++w) {
        size_t o = w * 4;
        if (o == offsetof(AmcReceiver, flags) || o == offsetof(AmcReceiver, pixel) || o == offsetof(AmcReceiver, sample)) continue;
        ReceiverFile bad = big;
        float x = w % 2 ? std::numeric_limits<float>::infinity() : -std::numeric_limits<float>::quiet_NaN();
        memcpy(reinterpret_cast<char*>(&bad.receivers[k]) + o, &x, 4);
        writeReceivers(d.path("bad.rcv"), bad);
        std::string full;
        try {
            readReceivers(d.path("bad.rcv"));
            ADD_FAILURE() << "word " << w << " not checked";
        } catch (const FormatError& e) {
            full = e.what();
            EXPECT_NE(full.find("non-finite"), std::string::npos) << full;
            if (first < 0) first = offsetOf(full) - int64_t(o);
            EXPECT_EQ(offsetOf(full), first + int64_t(o)) << "word " << w << ": " << full;
        }
        try {  // the points reader checks every word too, with the same message
            readReceiverPoints(d.path("bad.rcv"));
            ADD_FAILURE() << "word " << w << " not checked when reading points";
        } catch (const FormatError& e) {
            EXPECT_EQ(std::string(e.what()), full);
        }
    }
    // Bad integer words: the same messages from either reader.
    for (int field = 0; field < 3; ++field) {
        ReceiverFile bad = big;
        if (field == 0) bad.receivers[k].flags = 8;
        if (field == 1) bad.receivers[k].pixel = big.width * big.height;
        if (field == 2) bad.receivers[k].sample = big.spp;
        writeReceivers(d.path("bad.rcv"), bad);
        std::string full, points;
        try {
            readReceivers(d.path("bad.rcv"));
        } catch (const FormatError& e) {
            full = e.what();
        }
        try {
            readReceiverPoints(d.path("bad.rcv"));
        } catch (const FormatError& e) {
            points = e.what();
        }
        EXPECT_FALSE(full.empty()) << "field " << field;
        EXPECT_EQ(points, full) << "field " << field;
    }
    // Largest finite floats pass.
    ReceiverFile edge = sampleReceivers();
    edge.receivers[1].pos[0] = std::numeric_limits<float>::max();
    edge.receivers[1].pad2[3] = -std::numeric_limits<float>::max();
    writeReceivers(d.path("edge.rcv"), edge);
    compare(edge, readReceivers(d.path("edge.rcv")));
}

// A crop's receivers (receivergen --crop) keep their window's place in the whole image: the
// frame and origin round-trip, every partial reader sees them, and the writer refuses a crop
// that does not fit its frame. The reader refuses, by name, a crop's metadata that is
// incomplete or does not fit (the window past the frame, a frame of 0).
TEST(Formats, ReceiverCropRoundTripsAndMustLieInsideItsFrame) {
    TempDir d;
    ReceiverFile f = sampleReceivers();  // 2 x 1 pixels
    f.frameWidth = 5, f.frameHeight = 3, f.cropX = 3, f.cropY = 2;
    writeReceivers(d.path("crop.rcv"), f);
    const ReceiverFile back = readReceivers(d.path("crop.rcv"));
    compare(f, back);
    const ReceiverPoints points = readReceiverPoints(d.path("crop.rcv"));
    const ReceiverPixels pixels = readReceiverPixels(d.path("crop.rcv"));
    const ReceiverShapes shapes = readReceiverShapes(d.path("crop.rcv"));
    for (const ReceiverHeader* h : {static_cast<const ReceiverHeader*>(&back), static_cast<const ReceiverHeader*>(&points),
                                    static_cast<const ReceiverHeader*>(&pixels), static_cast<const ReceiverHeader*>(&shapes)}) {
        EXPECT_EQ(h->frameWidth, 5u);
        EXPECT_EQ(h->frameHeight, 3u);
        EXPECT_EQ(h->cropX, 3u);
        EXPECT_EQ(h->cropY, 2u);
    }
    writeReceivers(d.path("whole.rcv"), sampleReceivers());
    EXPECT_FALSE(readReceivers(d.path("whole.rcv")).cropped());
    ReceiverFile past = f;
    past.cropX = 4;  // 4 + 2 > 5
    EXPECT_THROW(writeReceivers(d.path("past.rcv"), past), std::logic_error);
    EXPECT_FALSE(fileExists(d.path("past.rcv")));

    auto refused = [&](const Json& crop, const std::string& why) {
        Header h = makeHeader(Kind::Receivers, f.info);
        h.meta["counts"] = {{"receivers", 4}};
        h.meta["scene_id"] = idHex(f.sceneId);
        h.meta["width"] = 2;
        h.meta["height"] = 1;
        h.meta["spp"] = 2;
        h.meta["scene_center"] = {1, 2, 3};
        h.meta["scene_radius"] = 4;
        h.meta["crop"] = crop;
        {
            ContainerWriter w(d.path("bad.rcv"), h);
            w.writeChunk(fourcc("RCVA"), f.receivers.data(), f.receivers.size() * sizeof(AmcReceiver));
            w.finish();
        }
        try {
            readReceiverPixels(d.path("bad.rcv"));
            ADD_FAILURE() << "read a crop of " << crop.dump();
        } catch (const FormatError& e) {
            EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
        }
    };
    refused({{"x", 4}, {"y", 2}, {"frame_width", 5}, {"frame_height", 3}}, "metadata crop 2 x 1 at (4, 2) does not lie inside its 5 x 3 frame");
    refused({{"x", 0}, {"y", 3}, {"frame_width", 5}, {"frame_height", 3}}, "does not lie inside its 5 x 3 frame");
    refused({{"x", 0}, {"y", 0}, {"frame_width", 0}, {"frame_height", 3}}, "crop frame size is out of range");
    refused({{"x", 0}, {"frame_width", 5}, {"frame_height", 3}}, "metadata 'crop' lacks 'y'");
    refused({{"x", -1}, {"y", 0}, {"frame_width", 5}, {"frame_height", 3}}, "metadata 'crop' lacks 'x'");
    refused(Json::array({1, 2}), "metadata 'crop' lacks 'x'");
}

// The points reader checks one chunk while it reads the next: its errors still come in file
// order. A bad record in the first chunk is reported before one in the second, before a
// truncation in the third, and before a damaged checksum of the second.
TEST(Formats, ReceiverPointErrorsComeInFileOrder) {
    TempDir d;
    ReceiverFile big = bigReceivers(6);
    auto error = [&](const std::string& path) {
        try {
            readReceiverPoints(path);
        } catch (const FormatError& e) {
            return std::string(e.what());
        }
        return std::string();
    };
    ReceiverFile bad = big;
    bad.receivers[70000].sample = 5;  // second chunk
    writeReceivers(d.path("second.rcv"), bad);
    const std::string second = error(d.path("second.rcv"));
    EXPECT_NE(second.find("sample index out of range"), std::string::npos) << second;
    bad.receivers[100].pixel = 1u << 30;  // first chunk too
    writeReceivers(d.path("both.rcv"), bad);
    const std::string both = error(d.path("both.rcv"));
    EXPECT_NE(both.find("pixel index out of range"), std::string::npos) << both;
    // The second chunk's bad record (checked while the third is read), then the file cut inside
    // the third chunk: the bad record.
    std::vector<uint8_t> bytes = readFileBytes(d.path("second.rcv"));
    bytes.resize(bytes.size() - 1000);
    writeFileBytes(d.path("cut.rcv"), bytes);
    EXPECT_EQ(error(d.path("cut.rcv")), std::regex_replace(second, std::regex("second\\.rcv"), "cut.rcv"));
    // A good first chunk, the second's checksum damaged: the checksum error, at the second chunk.
    writeReceivers(d.path("good.rcv"), big);
    bytes = readFileBytes(d.path("good.rcv"));
    const size_t inSecond = bytes.size() / 2;  // well inside the second of three chunks
    bytes[inSecond] ^= 1;
    writeFileBytes(d.path("flip.rcv"), bytes);
    const std::string flip = error(d.path("flip.rcv"));
    EXPECT_NE(flip.find("checksum mismatch in chunk 1"), std::string::npos) << flip;
    EXPECT_EQ(readReceiverPoints(d.path("good.rcv")).points.size(), big.receivers.size());
    // A mapped chunk's checksum is computed while its records are checked: a damaged chunk is
    // refused for its checksum even where the damage also makes a bad record, or where its tag
    // is damaged too (as a reader that checksums first would).
    bytes = readFileBytes(d.path("second.rcv"));
    bytes[inSecond] ^= 1;
    writeFileBytes(d.path("flip-bad.rcv"), bytes);
    const std::string flipBad = error(d.path("flip-bad.rcv"));
    EXPECT_NE(flipBad.find("checksum mismatch in chunk 1"), std::string::npos) << flipBad;
    uint32_t metaLen;
    memcpy(&metaLen, bytes.data() + 20, 4);
    const size_t firstChunk = 40 + size_t(metaLen) + 8;
    uint64_t firstSize;
    memcpy(&firstSize, bytes.data() + firstChunk + 8, 8);
    const size_t secondChunk = firstChunk + 16 + size_t(firstSize) + 8;
    ASSERT_LT(secondChunk, inSecond);
    bytes[secondChunk] ^= 1;  // its tag
    writeFileBytes(d.path("flip-tag.rcv"), bytes);
    const std::string flipTag = error(d.path("flip-tag.rcv"));
    EXPECT_NE(flipTag.find("checksum mismatch in chunk 1"), std::string::npos) << flipTag;
    bytes = readFileBytes(d.path("good.rcv"));
    bytes[secondChunk] ^= 1;  // the tag alone
    writeFileBytes(d.path("tag.rcv"), bytes);
    const std::string tagOnly = error(d.path("tag.rcv"));
    EXPECT_NE(tagOnly.find("unexpected chunk"), std::string::npos) << tagOnly;
    // A mapped file's chunk is checked beside its checksum: a bad record late in the chunk alone
    // is found, and one early in it comes before it. Read as a stream (one chunk checked while
    // the next is read), the same errors.
    auto streamError = [&](const std::string& path) {
        FILE* f = fopen(path.c_str(), "rb");
        EXPECT_TRUE(f != nullptr);
        std::string e;
        try {
            readReceiverPoints(f, path);
        } catch (const FormatError& err) {
            e = err.what();
        }
        fclose(f);
        return e;
    };
    ReceiverFile halves = big;
    halves.receivers[65536 + 60000].flags = 4;  // the second chunk's second half
    writeReceivers(d.path("late.rcv"), halves);
    const std::string late = error(d.path("late.rcv"));
    EXPECT_NE(late.find("unknown receiver flags"), std::string::npos) << late;
    EXPECT_EQ(streamError(d.path("late.rcv")), late);
    halves.receivers[65536 + 10].pos[1] = std::numeric_limits<float>::infinity();  // its first half too
    writeReceivers(d.path("early.rcv"), halves);
    const std::string early = error(d.path("early.rcv"));
    EXPECT_NE(early.find("non-finite"), std::string::npos) << early;
    EXPECT_EQ(streamError(d.path("early.rcv")), early);
    // Bytes after the trailer of a mapped file.
    bytes = readFileBytes(d.path("good.rcv"));
    bytes.push_back(0);
    writeFileBytes(d.path("trailing.rcv"), bytes);
    const std::string trailing = error(d.path("trailing.rcv"));
    EXPECT_NE(trailing.find("trailing bytes"), std::string::npos) << trailing;
    EXPECT_EQ(streamError(d.path("trailing.rcv")), trailing);
}

TEST(Formats, CountsThatDoNotFitTheSizeAreRefused) {
    TempDir d;
    VplFile v = sampleVpls(3);
    Header h = makeHeader(Kind::Vpls, v.info);
    h.meta["counts"] = {{"vpls", 4}, {"paths", 1}};  // one more than stored
    h.meta["scene_id"] = idHex(1);
    h.meta["clamp_distance"] = 0;
    {
        ContainerWriter w(d.path("short.vpl"), h);
        w.writeChunk(fourcc("VPLA"), v.vpls.data(), v.vpls.size() * sizeof(AmcVpl));
        w.finish();
    }
    try {
        readVpls(d.path("short.vpl"));
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("file holds 3 VPLs, metadata says 4"), std::string::npos) << e.what();
    }
    {
        ContainerWriter w(d.path("ragged.vpl"), h);
        w.writeChunk(fourcc("VPLA"), v.vpls.data(), v.vpls.size() * sizeof(AmcVpl) - 4);
        w.finish();
    }
    EXPECT_THROW(readVpls(d.path("ragged.vpl")), FormatError);
}

TEST(Formats, WriterLeavesNoFileWhenNotFinished) {
    TempDir d;
    {
        ContainerWriter w(d.path("x.vpl"), makeHeader(Kind::Vpls, testInfo("t")));
        w.writeChunk(fourcc("VPLA"), "abcd", 4);
        // destroyed without finish(), as when a stage throws
    }
    EXPECT_FALSE(fileExists(d.path("x.vpl")));
    EXPECT_TRUE(listDir(d.dir).empty()) << "temporary file left behind";
}

TEST(Formats, LineageIdDependsOnParametersAndInputs) {
    uint64_t a = lineageId(Kind::Vpls, {{"count", 10}}, {1, 2});
    EXPECT_EQ(a, lineageId(Kind::Vpls, {{"count", 10}}, {1, 2}));
    EXPECT_NE(a, lineageId(Kind::Vpls, {{"count", 11}}, {1, 2}));
    EXPECT_NE(a, lineageId(Kind::Vpls, {{"count", 10}}, {2, 1}));
    EXPECT_NE(a, lineageId(Kind::Receivers, {{"count", 10}}, {1, 2}));
    // Key order does not matter: parameters are hashed in canonical (sorted) form.
    Json p1 = Json::object(), p2 = Json::object();
    p1["a"] = 1;
    p1["b"] = 2;
    p2["b"] = 2;
    p2["a"] = 1;
    EXPECT_EQ(lineageId(Kind::Vpls, p1, {}), lineageId(Kind::Vpls, p2, {}));
}

// A mapped input cut short by another program while it is read: instead of dying of SIGBUS, the
// program prints one line naming the file, removes the partial output it was writing, and exits
// with status 1. (A death test: the reading runs in a child process.)
TEST(FormatsDeathTest, MappedFileCutShortWhileReadIsRefused) {
    TempDir d;
    const std::string path = d.path("big.rcv"), out = d.path("out.vis");
    writeReceivers(path, bigReceivers(3));
    ASSERT_GT(readFileBytes(path).size(), size_t(1) << 20);  // mapped
    EXPECT_EXIT(
        {
            ContainerReader r(path, Kind::Receivers);
            VisibilityWriter w(out, VisibilityInfo{});  // a partial output, open while reading
            if (truncate(path.c_str(), 4096) != 0) _exit(3);
            readReceivers(r);
            _exit(4);  // not reached: the read must fail
        },
        ::testing::ExitedWithCode(1), "error: " + path + ": the file was cut short while it was read");
    // Nothing of the output is left (its temporary file removed), and the file is cut indeed.
    EXPECT_EQ(system(("ls '" + d.dir + "' | grep -q out.vis").c_str()) == 0, false);
    EXPECT_THROW(readReceivers(path), FormatError);
}
