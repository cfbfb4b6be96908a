#include <array>

#include "records.h"

namespace amc {

constexpr uint32_t kReceiverChunk = fourcc("RCVA");

static Header receiverHeader(const ReceiverHeader& f, uint64_t count) {
    Header h = makeHeader(Kind::Receivers, f.info);
    h.meta["counts"] = {{"receivers", count}};
    h.meta["scene_id"] = idHex(f.sceneId);
    h.meta["width"] = f.width;
    h.meta["height"] = f.height;
    h.meta["spp"] = f.spp;
    h.meta["scene_center"] = f.sceneCenter;
    h.meta["scene_radius"] = f.sceneRadius;
    if (f.cropped()) h.meta["crop"] = {{"x", f.cropX}, {"y", f.cropY}, {"frame_width", f.frameWidth}, {"frame_height", f.frameHeight}};
    return h;
}

// Where the crop of a frameWidth x frameHeight image is wrong, what is wrong; else empty.
static std::string cropProblem(const ReceiverHeader& f) {
    if (!f.cropped()) return f.frameHeight || f.cropX || f.cropY ? "a crop without its frame" : "";
    if (f.frameWidth > 65536 || f.frameHeight < 1 || f.frameHeight > 65536) return "crop frame size is out of range";
    if (uint64_t(f.cropX) + f.width > f.frameWidth || uint64_t(f.cropY) + f.height > f.frameHeight)
        return "crop " + std::to_string(f.width) + " x " + std::to_string(f.height) + " at (" + std::to_string(f.cropX) + ", " +
               std::to_string(f.cropY) + ") does not lie inside its " + std::to_string(f.frameWidth) + " x " +
               std::to_string(f.frameHeight) + " frame";
    return "";
}

static void requireImageCount(const ReceiverHeader& f, uint64_t count) {
    if (uint64_t(f.width) * f.height * f.spp != count) throw std::logic_error("receiver count does not match width x height x spp");
    const std::string problem = cropProblem(f);
    if (!problem.empty()) throw std::logic_error("receiver header: " + problem);
}

ReceiverWriter::ReceiverWriter(const std::string& path, const ReceiverHeader& h, uint64_t count) : count_(count) {
    requireImageCount(h, count);
    w_.reset(new ContainerWriter(path, receiverHeader(h, count)));
}
ReceiverWriter::ReceiverWriter(FILE* stream, const std::string& name, const ReceiverHeader& h, uint64_t count) : count_(count) {
    requireImageCount(h, count);
    w_.reset(new ContainerWriter(stream, name, receiverHeader(h, count)));
}
ReceiverWriter::~ReceiverWriter() = default;

// Chunks of kRecordsPerChunk receivers, the last one shorter (as writeRecords cuts them): whole
// chunks straight from r, the rest held until the chunk fills.
void ReceiverWriter::write(const AmcReceiver* r, size_t n) {
    if (n > count_ - written_) throw std::logic_error("more receivers written than the header counts");
    written_ += n;
    while (n > 0) {
        if (pending_.empty() && n >= kRecordsPerChunk) {
            w_->writeChunk(kReceiverChunk, r, kRecordsPerChunk * sizeof(AmcReceiver));
            r += kRecordsPerChunk, n -= kRecordsPerChunk;
            continue;
        }
        const size_t take = std::min(n, kRecordsPerChunk - pending_.size());
        pending_.insert(pending_.end(), r, r + take);
        r += take, n -= take;
        if (pending_.size() == kRecordsPerChunk) {
            w_->writeChunk(kReceiverChunk, pending_.data(), pending_.size() * sizeof(AmcReceiver));
            pending_.clear();
        }
    }
}

void ReceiverWriter::finish() {
    if (written_ != count_) throw std::logic_error("receiver file finished before every receiver was written");
    if (!pending_.empty()) w_->writeChunk(kReceiverChunk, pending_.data(), pending_.size() * sizeof(AmcReceiver));
    pending_.clear();
    w_->finish();
}

void writeReceivers(const std::string& path, const ReceiverFile& f) {
    ReceiverWriter w(path, f, f.receivers.size());
    w.write(f.receivers.data(), f.receivers.size());
    w.finish();
}

void writeReceivers(FILE* stream, const std::string& name, const ReceiverFile& f) {
    ReceiverWriter w(stream, name, f, f.receivers.size());
    w.write(f.receivers.data(), f.receivers.size());
    w.finish();
}

namespace {

// The header of a receiver file, checked (everything of f but the receivers); returns the count.
uint64_t readReceiverHeader(ContainerReader& r, ReceiverHeader& f) {
    requireNoFlags(r);
    f.info = infoOf(r);
    f.sceneId = metaId(r, "scene_id");
    double w = metaNumber(r, "width"), h = metaNumber(r, "height"), s = metaNumber(r, "spp");
    if (w < 1 || h < 1 || s < 1 || w > 65536 || h > 65536 || s > 4096 || w != std::floor(w) || h != std::floor(h) ||
        s != std::floor(s))
        r.fail(40, "metadata image size or spp is out of range");
    f.width = uint32_t(w);
    f.height = uint32_t(h);
    f.spp = uint32_t(s);
    const Json& c = r.header().meta["scene_center"];
    if (!c.is_array() || c.size() != 3 || !c[0].is_number() || !c[1].is_number() || !c[2].is_number())
        r.fail(40, "metadata lacks 'scene_center'");
    for (int i = 0; i < 3; ++i) f.sceneCenter[i] = c[i].get<float>();
    f.sceneRadius = float(metaNumber(r, "scene_radius"));
    if (r.header().meta.contains("crop")) {
        const Json& crop = r.header().meta["crop"];
        uint32_t v[4] = {};
        const char* keys[4] = {"x", "y", "frame_width", "frame_height"};
        for (int i = 0; i < 4; ++i) {
            const Json* e = crop.is_object() && crop.contains(keys[i]) ? &crop[keys[i]] : nullptr;
            if (!e || !e->is_number_unsigned() || e->get<uint64_t>() > 65536)
                r.fail(40, std::string("metadata 'crop' lacks '") + keys[i] + "' (an integer from 0 to 65536)");
            v[i] = e->get<uint32_t>();
        }
        f.cropX = v[0], f.cropY = v[1], f.frameWidth = v[2], f.frameHeight = v[3];
        if (f.frameWidth < 1) r.fail(40, "crop frame size is out of range");
        const std::string problem = cropProblem(f);
        if (!problem.empty()) r.fail(40, "metadata " + problem);
    }
    uint64_t n = metaCount(r, "receivers");
    if (n != uint64_t(f.width) * f.height * f.spp)
        r.fail(40, "receiver count " + std::to_string(n) + " is not width x height x spp");
    return n;
}

static_assert(sizeof(AmcReceiver) == 128, "a receiver is 32 words");
// The words of a receiver that do not hold floats: flags, pixel and sample.
constexpr uint32_t kNotFloats = 1u << (offsetof(AmcReceiver, flags) / 4) | 1u << (offsetof(AmcReceiver, pixel) / 4) |
                                1u << (offsetof(AmcReceiver, sample) / 4);
struct FloatWords {  // 1 for the words that hold floats
    uint32_t bit[32];
    constexpr FloatWords() : bit() {
        for (uint32_t i = 0; i < 32; ++i) bit[i] = (kNotFloats >> i & 1u) ? 0u : 1u;
    }
};
constexpr FloatWords kIsFloat{};

// Checks one receiver of f's file (given its file offset); throws through r.fail.
class ReceiverCheck {
public:
    ReceiverCheck(const ContainerReader& r, const ReceiverHeader& f) : r_(r), pixels_(uint64_t(f.width) * f.height), spp_(f.spp) {}
    void operator()(const AmcReceiver& v, uint64_t at) const {
        // Every check at once, in a loop the compiler vectorizes; the ones below only for a bad record.
        uint32_t w[sizeof(AmcReceiver) / 4];
        memcpy(w, &v, sizeof w);
        uint32_t nonFinite = 0;
        for (uint32_t i = 0; i < 32; ++i) nonFinite |= ((w[i] & 0x7f800000u) == 0x7f800000u ? 1u : 0u) & kIsFloat.bit[i];
        if (!(nonFinite | (v.flags & ~AMC_RCV_BACKGROUND) | uint32_t(v.pixel >= pixels_) | uint32_t(v.sample >= spp_))) return;
        fail(v, at);
    }
private:
    [[noreturn]] void fail(const AmcReceiver& v, uint64_t at) const {
        if (v.flags & ~AMC_RCV_BACKGROUND) r_.fail(at + offsetof(AmcReceiver, flags), "unknown receiver flags");
        if (v.pixel >= pixels_) r_.fail(at + offsetof(AmcReceiver, pixel), "pixel index out of range");
        if (v.sample >= spp_) r_.fail(at + offsetof(AmcReceiver, sample), "sample index out of range");
        uint32_t w[sizeof(AmcReceiver) / 4];
        memcpy(w, &v, sizeof w);
        for (uint32_t i = 0; i < 32; ++i)  // a float word with an all-ones exponent: inf or NaN
            if (kIsFloat.bit[i] && (~w[i] & 0x7f800000u) == 0) r_.fail(at + 4 * i, "receiver holds a non-finite number");
        throw std::logic_error("ReceiverCheck: a bad receiver passed every check");
    }
    const ContainerReader& r_;
    uint64_t pixels_;
    uint32_t spp_;
};

// A receiver file read for one part of each receiver (Parts::*field, of T, taken by take), with
// every check readReceivers makes, a chunk at a time.
template <class Parts, class T>
Parts readParts(ContainerReader& r, std::vector<T> Parts::*field, void (*take)(const AmcReceiver&, T&)) {
    Parts p;
    const uint64_t n = readReceiverHeader(r, p);
    const ReceiverCheck check(r, p);
    std::vector<T>& out = p.*field;
    reserveOnHugePages(out, recordRoom<AmcReceiver>(r, n));
    visitRecords<AmcReceiver>(
        r, kReceiverChunk, n, "receivers", check, [&](uint64_t upTo) { resizeRecords(out, size_t(upTo)); },
        [&out, take](const AmcReceiver& v, uint64_t i) { take(v, out[size_t(i)]); });
    return p;
}
template <class Parts, class T>
Parts readParts(const std::string& path, FILE* stream, std::vector<T> Parts::*field, void (*take)(const AmcReceiver&, T&)) {
    ContainerReader r = stream ? ContainerReader(stream, path, Kind::Receivers) : ContainerReader(path, Kind::Receivers);
    return readParts(r, field, take);
}
// The same part of a file read in full.
template <class Parts, class T>
Parts partsOf(const ReceiverFile& f, std::vector<T> Parts::*field, void (*take)(const AmcReceiver&, T&)) {
    Parts p;
    static_cast<ReceiverHeader&>(p) = f;
    (p.*field).resize(f.receivers.size());
    for (size_t i = 0; i < f.receivers.size(); ++i) take(f.receivers[i], (p.*field)[i]);
    return p;
}

// Straight into place (a part built on the stack and copied would be stored in pieces and loaded
// whole, which stalls).
void takePoint(const AmcReceiver& v, ReceiverPoint& q) {
    memcpy(q.pos, v.pos, sizeof q.pos);
    memcpy(q.geomNormal, v.geomNormal, sizeof q.geomNormal);
}
void takeShape(const AmcReceiver& v, ReceiverShape& q) {
    memcpy(q.pos, v.pos, sizeof q.pos);
    memcpy(q.normal, v.normal, sizeof q.normal);
    q.flags = v.flags;
}
void takePixel(const AmcReceiver& v, ReceiverPixel& q) {
    q.pixel = v.pixel;
    memcpy(q.throughput, v.throughput, sizeof q.throughput);
    memcpy(q.emission, v.emission, sizeof q.emission);
}

}  // namespace

ReceiverFile readReceivers(ContainerReader& r) {
    ReceiverFile f;
    const uint64_t n = readReceiverHeader(r, f);
    f.receivers = readRecords<AmcReceiver>(r, kReceiverChunk, n, "receivers", ReceiverCheck(r, f));
    return f;
}

ReceiverPoints readReceiverPoints(const std::string& path) { return readParts(path, nullptr, &ReceiverPoints::points, takePoint); }
ReceiverPoints readReceiverPoints(FILE* stream, const std::string& name) {
    return readParts(name, stream, &ReceiverPoints::points, takePoint);
}
ReceiverPoints receiverPoints(const ReceiverFile& f) { return partsOf(f, &ReceiverPoints::points, takePoint); }

ReceiverShapes readReceiverShapes(const std::string& path) { return readParts(path, nullptr, &ReceiverShapes::shapes, takeShape); }
ReceiverShapes readReceiverShapes(FILE* stream, const std::string& name) {
    return readParts(name, stream, &ReceiverShapes::shapes, takeShape);
}
ReceiverShapes receiverShapes(const ReceiverFile& f) { return partsOf(f, &ReceiverShapes::shapes, takeShape); }

ReceiverPixels readReceiverPixels(const std::string& path) { return readParts(path, nullptr, &ReceiverPixels::pixels, takePixel); }
ReceiverPixels readReceiverPixels(FILE* stream, const std::string& name) {
    return readParts(name, stream, &ReceiverPixels::pixels, takePixel);
}
ReceiverPixels receiverPixels(const ReceiverFile& f) { return partsOf(f, &ReceiverPixels::pixels, takePixel); }

ReceiverFile readReceivers(FILE* stream, const std::string& name) {
    ContainerReader r(stream, name, Kind::Receivers);
    return readReceivers(r);
}

ReceiverFile readReceivers(const std::string& path) {
    ContainerReader r(path, Kind::Receivers);
    return readReceivers(r);
}

}  // namespace amc
