#include "records.h"

namespace amc {

constexpr uint32_t kSliceChunk = fourcc("SLCE");

// Per-slice chunk: centroid, meanNormal, bmin, bmax (12 floats), u32 count, u32 indices[count].
static Header sliceHeader(const SliceFile& f) {
    Header h = makeHeader(Kind::Slices, f.info);
    uint64_t total = 0;
    for (const auto& s : f.slices) total += s.receivers.size();
    h.meta["counts"] = {{"slices", f.slices.size()}, {"receivers", total}, {"receiver_file_count", f.receiverCount}};
    h.meta["receivers_id"] = idHex(f.receiversId);
    return h;
}

static void writeBody(ContainerWriter& w, const SliceFile& f) {
    for (const auto& s : f.slices) {
        ByteWriter b;
        for (const auto* a : {&s.centroid, &s.meanNormal, &s.bmin, &s.bmax}) b.putBytes(a->data(), 12);
        b.put(uint32_t(s.receivers.size()));
        b.putBytes(s.receivers.data(), s.receivers.size() * 4);
        w.writeChunk(kSliceChunk, b.bytes);
    }
    w.finish();
}

void writeSlices(const std::string& path, const SliceFile& f) {
    ContainerWriter w(path, sliceHeader(f));
    writeBody(w, f);
}

void writeSlices(FILE* stream, const std::string& name, const SliceFile& f) {
    ContainerWriter w(stream, name, sliceHeader(f));
    writeBody(w, f);
}

SliceFile readSlices(ContainerReader& r) {
    requireNoFlags(r);
    SliceFile f;
    f.info = infoOf(r);
    f.receiversId = metaId(r, "receivers_id");
    f.receiverCount = metaCount(r, "receiver_file_count");
    uint64_t n = metaCount(r, "slices"), total = metaCount(r, "receivers");
    if (total > f.receiverCount) r.fail(40, "slices hold more receivers than the receiver file");
    if (n > total) r.fail(40, "more slices than receivers");
    std::vector<uint8_t> seen(f.receiverCount, 0);
    uint64_t sum = 0;
    for (uint64_t i = 0; i < n; ++i) {
        Chunk c = expectChunk(r, kSliceChunk, "slice");
        ByteReader b(r, c);
        Slice s;
        for (auto* a : {&s.centroid, &s.meanNormal, &s.bmin, &s.bmax}) {
            b.getBytes(a->data(), 12, "slice bounds");
            if (!allFinite(a->data(), 3)) b.fail("slice bounds are not finite");
        }
        uint32_t count = b.get<uint32_t>("receiver count");
        if (count == 0 || uint64_t(count) * 4 != b.remaining())
            b.fail("receiver count " + std::to_string(count) + " does not fit the chunk size");
        sum += count;
        if (sum > total) b.fail("slices hold more receivers than the metadata says");
        s.receivers.resize(count);
        uint64_t at = b.offset();
        b.getBytes(s.receivers.data(), size_t(count) * 4, "receiver indices");
        for (uint32_t k = 0; k < count; ++k) {
            uint32_t idx = s.receivers[k];
            if (idx >= f.receiverCount)
                r.fail(at + 4 * k, "receiver index " + std::to_string(idx) + " out of range (" +
                                       std::to_string(f.receiverCount) + " receivers)");
            if (seen[idx]) r.fail(at + 4 * k, "receiver " + std::to_string(idx) + " appears in two slices");
            seen[idx] = 1;
        }
        f.slices.push_back(std::move(s));
    }
    if (sum != total) r.fail(r.offset(), "slices hold fewer receivers than the metadata says");
    expectEndOfFile(r);
    return f;
}

SliceFile readSlices(FILE* stream, const std::string& name) {
    ContainerReader r(stream, name, Kind::Slices);
    return readSlices(r);
}

SliceFile readSlices(const std::string& path) {
    ContainerReader r(path, Kind::Slices);
    return readSlices(r);
}

}  // namespace amc
