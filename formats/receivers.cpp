#include <array>

#include "records.h"

namespace amc {

static Header receiverHeader(const ReceiverFile& f);

constexpr uint32_t kReceiverChunk = fourcc("RCVA");

static Header receiverHeader(const ReceiverFile& f) {
    Header h = makeHeader(Kind::Receivers, f.info);
    h.meta["counts"] = {{"receivers", f.receivers.size()}};
    h.meta["scene_id"] = idHex(f.sceneId);
    h.meta["width"] = f.width;
    h.meta["height"] = f.height;
    h.meta["spp"] = f.spp;
    h.meta["scene_center"] = f.sceneCenter;
    h.meta["scene_radius"] = f.sceneRadius;
    return h;
}

static void writeBody(ContainerWriter& w, const ReceiverFile& f) {
    writeRecords(w, kReceiverChunk, f.receivers);
    w.finish();
}

void writeReceivers(const std::string& path, const ReceiverFile& f) {
    if (uint64_t(f.width) * f.height * f.spp != f.receivers.size())
        throw std::logic_error("receiver count does not match width x height x spp");
    ContainerWriter w(path, receiverHeader(f));
    writeBody(w, f);
}

void writeReceivers(FILE* stream, const std::string& name, const ReceiverFile& f) {
    ContainerWriter w(stream, name, receiverHeader(f));
    writeBody(w, f);
}

ReceiverFile readReceivers(ContainerReader& r) {
    requireNoFlags(r);
    ReceiverFile f;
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
    uint64_t n = metaCount(r, "receivers");
    if (n != uint64_t(f.width) * f.height * f.spp)
        r.fail(40, "receiver count " + std::to_string(n) + " is not width x height x spp");
    uint64_t pixels = uint64_t(f.width) * f.height;
    // The 32-bit words of a receiver that hold floats (all but flags, pixel and sample).
    static const std::array<uint32_t, sizeof(AmcReceiver) / 4> floatWord = [] {
        std::array<uint32_t, sizeof(AmcReceiver) / 4> m;
        m.fill(1);
        m[offsetof(AmcReceiver, flags) / 4] = m[offsetof(AmcReceiver, pixel) / 4] = m[offsetof(AmcReceiver, sample) / 4] = 0;
        return m;
    }();
    f.receivers = readRecords<AmcReceiver>(r, kReceiverChunk, n, "receivers", [&](const AmcReceiver& v, uint64_t at) {
        if (v.flags & ~AMC_RCV_BACKGROUND) r.fail(at + offsetof(AmcReceiver, flags), "unknown receiver flags");
        if (v.pixel >= pixels) r.fail(at + offsetof(AmcReceiver, pixel), "pixel index out of range");
        if (v.sample >= f.spp) r.fail(at + offsetof(AmcReceiver, sample), "sample index out of range");
        uint32_t w[sizeof(AmcReceiver) / 4];
        memcpy(w, &v, sizeof w);
        uint32_t bad = 0;  // any float word with an all-ones exponent (inf or NaN); no branch per word
        for (size_t i = 0; i < floatWord.size(); ++i) bad |= uint32_t((w[i] & 0x7f800000u) == 0x7f800000u) & floatWord[i];
        if (bad)
            for (size_t i = 0; i < floatWord.size(); ++i)
                if (floatWord[i] && (w[i] & 0x7f800000u) == 0x7f800000u) r.fail(at + i * 4, "receiver holds a non-finite number");
    });
    return f;
}

ReceiverFile readReceivers(FILE* stream, const std::string& name) {
    ContainerReader r(stream, name, Kind::Receivers);
    return readReceivers(r);
}

ReceiverFile readReceivers(const std::string& path) {
    ContainerReader r(path, Kind::Receivers);
    return readReceivers(r);
}

}  // namespace amc
