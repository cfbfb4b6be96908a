#include <algorithm>
#include <cstring>

#include "records.h"

namespace amc {

constexpr uint32_t kVisChunk = fourcc("VSLC");
constexpr uint32_t kTotalsChunk = fourcc("VSUM");

Json visibilityTotals(const SliceStats& t, uint64_t entries) {
    Json j = {{"rays_traced", t.rays()}, {"rays_sampled", t.raysSampled}, {"rays_verification", t.raysVerification},
            {"rays_full", t.raysFull}, {"entries", entries}, {"sample_fraction", entries ? double(t.rays()) / double(entries) : 0.0},
            {"columns_full", t.columnsFull}, {"matches", t.matches}, {"verification_failures", t.verificationFailures}};
    if (t.columnsProven) j["columns_proven"] = t.columnsProven;  // only where a slice has the field
    if (t.columnsTracedRest) j["columns_traced_rest"] = t.columnsTracedRest;  // the same
    return j;
}

static void accumulate(SliceStats& sum, const SliceStats& s) {
    sum.raysSampled += s.raysSampled;
    sum.raysVerification += s.raysVerification;
    sum.raysFull += s.raysFull;
    sum.columnsFull += s.columnsFull;
    sum.matches += s.matches;
    sum.verificationFailures += s.verificationFailures;
    sum.columnsProven += s.columnsProven;
    sum.columnsTracedRest += s.columnsTracedRest;
}
constexpr uint32_t kSliceHasMask = 1, kSliceHasRefs = 2, kSliceHasProven = 4, kSliceHasTracedRest = 8;

// Per-slice chunk: u32 slice, rows, cols, flags; u64 raysSampled, raysVerification, raysFull;
// u32 columnsFull, matches, verificationFailures; f32 finalAlpha; if flags&4, u32 columnsProven and
// u32 0; if flags&8, u32 columnsTracedRest and u32 0; u32 receivers[rows] (+ u32 0 when rows is
// odd, keeping the words 8-byte aligned); if flags&2, u32 refs[cols] (+ u32 0 when cols is odd);
// u64 bits[stored*W] (every column, or with refs only the stored ones, in column order);
// u64 mask[cols*W] if flags&1.
constexpr size_t kVisHeadBytes = 16 + 24 + 16;

void packBits(const uint8_t* bytes, uint32_t n, uint64_t* words) {
    std::fill(words, words + (n + 63) / 64, 0);
    uint32_t i = 0;
    for (; i + 8 <= n; i += 8) {
        uint64_t x;
        memcpy(&x, bytes + i, 8);
        // Byte t's low bit to bit t: each lands in the product's top byte, with no carry from the others.
        words[i / 64] |= (((x & 0x0101010101010101ull) * 0x0102040810204080ull) >> 56) << (i % 64);
    }
    for (; i < n; ++i) words[i / 64] |= uint64_t(bytes[i] & 1u) << (i % 64);
}

void SliceVisibility::resize(uint32_t r, uint32_t c, bool withMask) {
    rows = r;
    receivers.assign(r, 0);
    cols = c;
    bits.assign(size_t(c) * wordsPerColumn(), 0);
    mask.assign(withMask ? bits.size() : 0, 0);
    refs.clear();
}

void SliceVisibility::referredColumn(uint32_t ref, uint64_t* out) const {
    const uint32_t W = wordsPerColumn();
    if (W == 0) return;
    // Each word stored once (the last one masked before it is stored: reading it back right
    // after the store would wait for it).
    const uint64_t last = rows % 64 ? (uint64_t(1) << (rows % 64)) - 1 : ~uint64_t(0);
    if (constantRef(ref)) {
        const uint64_t c = ref == kColumnOnes ? ~uint64_t(0) : 0;
        for (uint32_t w = 0; w + 1 < W; ++w) out[w] = c;
        out[W - 1] = c & last;
    } else {
        const uint64_t flip = ref & kColumnComplement ? ~uint64_t(0) : 0;
        const uint64_t* q = bits.data() + size_t(ref & ~kColumnComplement) * W;
        for (uint32_t w = 0; w + 1 < W; ++w) out[w] = q[w] ^ flip;
        out[W - 1] = (q[W - 1] ^ flip) & last;
    }
}

void SliceVisibility::setColumnFrom(uint32_t j, uint32_t ref) {
    referredColumn(ref, bits.data() + size_t(j) * wordsPerColumn());
    if (!refs.empty()) refs[j] = ref;
}

static Header visHeader(const VisibilityInfo& v) {
    Header h = makeHeader(Kind::Visibility, v.info);
    h.meta["counts"] = {{"slices", v.sliceCount}, {"receiver_file_count", v.receiverCount}};
    h.meta["cuts_id"] = idHex(v.cutsId);
    h.meta["receivers_id"] = idHex(v.receiversId);
    h.meta["method"] = v.method;
    return h;
}

VisibilityWriter::VisibilityWriter(const std::string& path, const VisibilityInfo& v)
    : w_(new ContainerWriter(path, visHeader(v))), sliceCount_(v.sliceCount) {}
VisibilityWriter::VisibilityWriter(FILE* stream, const std::string& name, const VisibilityInfo& v)
    : w_(new ContainerWriter(stream, name, visHeader(v))), sliceCount_(v.sliceCount) {}

void VisibilityWriter::write(const SliceVisibility& s) {
    if (s.slice != written_) throw std::logic_error("visibility slices must be written in order");
    const uint32_t W = s.wordsPerColumn();
    size_t words = size_t(s.cols) * W;
    if (s.bits.size() != words || (!s.mask.empty() && s.mask.size() != words) || s.receivers.size() != s.rows ||
        (!s.refs.empty() && s.refs.size() != s.cols))
        throw std::logic_error("visibility bit matrix has the wrong size");
    if (!s.refs.empty() && s.cols >= SliceVisibility::kColumnZeros) throw std::logic_error("too many columns for column references");
    // Proven columns are constant, held as references to a constant column (what the reader checks).
    if (s.stats.columnsProven &&
        (s.refs.empty() || uint64_t(std::count_if(s.refs.begin(), s.refs.end(), SliceVisibility::constantRef)) < s.stats.columnsProven))
        throw std::logic_error("more columns proven constant than columns referring to a constant column");
    if (s.stats.columnsTracedRest > s.stats.columnsFull || (s.stats.columnsTracedRest && s.stats.finalAlpha != 1.0f))
        throw std::logic_error("columns traced after giving up must be fully traced ones of a slice whose final alpha is 1");
    // A reference must name a stored column (or a constant) and hold its words exactly.
    const uint64_t last = s.rows % 64 ? (uint64_t(1) << (s.rows % 64)) - 1 : ~uint64_t(0);
    for (uint32_t j = 0; j < s.refs.size(); ++j) {
        const uint32_t ref = s.refs[j];
        if (ref == SliceVisibility::kColumnStored) continue;
        const bool constant = SliceVisibility::constantRef(ref);
        const uint32_t src = ref & ~SliceVisibility::kColumnComplement;
        if (!constant && (src >= s.cols || s.refs[src] != SliceVisibility::kColumnStored))
            throw std::logic_error("visibility column reference does not name a stored column");
        if (W == 0) continue;  // no rows: nothing to compare
        // The column against the one it names (as referredColumn gives it), a word at a time:
        // the stored column's words (none for a constant), flipped for a complement or the
        // column of 1s.
        const uint64_t* a = s.bits.data() + size_t(j) * W;
        const uint64_t* q = constant ? nullptr : s.bits.data() + size_t(src) * W;
        const bool flipped = constant ? ref == SliceVisibility::kColumnOnes : (ref & SliceVisibility::kColumnComplement) != 0;
        const uint64_t flip = flipped ? ~uint64_t(0) : 0;
        auto named = [q, flip](uint32_t w) { return (q ? q[w] : 0) ^ flip; };
        uint64_t diff = (a[W - 1] ^ named(W - 1)) & last;
        for (uint32_t w = 0; w + 1 < W; ++w) diff |= a[w] ^ named(w);
        if (diff) throw std::logic_error("visibility column differs from the column it refers to");
    }
    ByteWriter b;
    b.put(s.slice);
    b.put(s.rows);
    b.put(s.cols);
    b.put(uint32_t((s.mask.empty() ? 0 : kSliceHasMask) | (s.refs.empty() ? 0 : kSliceHasRefs) |
                   (s.stats.columnsProven ? kSliceHasProven : 0) | (s.stats.columnsTracedRest ? kSliceHasTracedRest : 0)));
    b.put(s.stats.raysSampled);
    b.put(s.stats.raysVerification);
    b.put(s.stats.raysFull);
    b.put(s.stats.columnsFull);
    b.put(s.stats.matches);
    b.put(s.stats.verificationFailures);
    b.put(s.stats.finalAlpha);
    if (s.stats.columnsProven) {
        b.put(s.stats.columnsProven);
        b.put(uint32_t(0));
    }
    if (s.stats.columnsTracedRest) {
        b.put(s.stats.columnsTracedRest);
        b.put(uint32_t(0));
    }
    b.putBytes(s.receivers.data(), s.receivers.size() * 4);
    if (s.rows % 2) b.put(uint32_t(0));
    if (s.refs.empty()) {
        b.putBytes(s.bits.data(), words * 8);
    } else {
        b.putBytes(s.refs.data(), s.refs.size() * 4);
        if (s.cols % 2) b.put(uint32_t(0));
        for (uint32_t j = 0; j < s.cols;) {  // runs of stored columns, one copy each
            uint32_t e = j;
            while (e < s.cols && s.refs[e] == SliceVisibility::kColumnStored) ++e;
            if (e > j) b.putBytes(s.bits.data() + size_t(j) * W, size_t(e - j) * W * 8);
            j = e + 1;
        }
    }
    if (!s.mask.empty()) b.putBytes(s.mask.data(), words * 8);
    w_->writeChunk(kVisChunk, b.bytes);
    accumulate(total_, s.stats);
    entries_ += uint64_t(s.rows) * s.cols;
    ++written_;
}

void VisibilityWriter::finish() {
    if (written_ != sliceCount_) throw std::logic_error("visibility file finished before every slice was written");
    std::string t = visibilityTotals(total_, entries_).dump();
    w_->writeChunk(kTotalsChunk, t.data(), t.size());
    w_->finish();
}

VisibilityReader::VisibilityReader(const std::string& path) : r_(new ContainerReader(path, Kind::Visibility)) { begin(); }
VisibilityReader::VisibilityReader(FILE* stream, const std::string& name)
    : r_(new ContainerReader(stream, name, Kind::Visibility)) {
    begin();
}

VisibilityReader::VisibilityReader(std::unique_ptr<ContainerReader> opened) : r_(std::move(opened)) {
    if (r_->header().kind != Kind::Visibility) r_->fail(8, "wrong kind: expected visibility");
    begin();
}

void VisibilityReader::begin() {
    requireNoFlags(*r_);
    info_.info = infoOf(*r_);
    info_.cutsId = metaId(*r_, "cuts_id");
    info_.receiversId = metaId(*r_, "receivers_id");
    info_.sliceCount = metaCount(*r_, "slices");
    info_.receiverCount = metaCount(*r_, "receiver_file_count");
    const Json& m = r_->header().meta;
    if (!m.contains("method") || !m["method"].is_string()) r_->fail(40, "metadata lacks 'method'");
    info_.method = m["method"].get<std::string>();
}

bool VisibilityReader::next(SliceVisibility& s) {
    ContainerReader& r = *r_;
    if (read_ > info_.sliceCount) return false;
    if (read_ == info_.sliceCount) {
        Chunk t = expectChunk(r, kTotalsChunk, "totals");
        Json expected = visibilityTotals(sum_, entries_);
        try {
            totals_ = Json::parse(std::string(t.data.begin(), t.data.end()));
        } catch (const std::exception& e) {
            r.fail(t.offset, std::string("totals are not valid JSON: ") + e.what());
        }
        if (totals_ != expected) r.fail(t.offset, "totals do not match the slices' statistics");
        expectEndOfFile(r);
        ++read_;
        return false;
    }
    Chunk c = expectChunk(r, kVisChunk, "slice visibility");
    ByteReader b(r, c);
    s.slice = b.get<uint32_t>("slice index");
    if (s.slice != read_) r.fail(c.offset, "slice index " + std::to_string(s.slice) + ", expected " + std::to_string(read_));
    s.rows = b.get<uint32_t>("row count");
    s.cols = b.get<uint32_t>("column count");
    uint32_t flags = b.get<uint32_t>("flags");
    if (flags & ~(kSliceHasMask | kSliceHasRefs | kSliceHasProven | kSliceHasTracedRest)) r.fail(c.offset + 12, "unknown slice flags");
    s.stats.raysSampled = b.get<uint64_t>("statistics");
    s.stats.raysVerification = b.get<uint64_t>("statistics");
    s.stats.raysFull = b.get<uint64_t>("statistics");
    s.stats.columnsFull = b.get<uint32_t>("statistics");
    s.stats.matches = b.get<uint32_t>("statistics");
    s.stats.verificationFailures = b.get<uint32_t>("statistics");
    s.stats.finalAlpha = b.get<float>("statistics");
    s.stats.columnsProven = 0;
    if (flags & kSliceHasProven) {
        s.stats.columnsProven = b.get<uint32_t>("statistics");
        if (b.get<uint32_t>("statistics") != 0) r.fail(c.offset + 60, "nonzero padding after the proven column count");
        if (s.stats.columnsProven == 0 || s.stats.columnsProven > s.cols)
            r.fail(c.offset + 56, "proven column count " + std::to_string(s.stats.columnsProven) + " out of [1, cols]");
    }
    s.stats.columnsTracedRest = 0;
    if (flags & kSliceHasTracedRest) {
        const uint64_t at = b.offset();
        s.stats.columnsTracedRest = b.get<uint32_t>("statistics");
        if (b.get<uint32_t>("statistics") != 0) r.fail(at + 4, "nonzero padding after the count of columns traced after giving up");
        if (s.stats.columnsTracedRest == 0 || s.stats.columnsTracedRest > s.stats.columnsFull)
            r.fail(at, "count of columns traced after giving up " + std::to_string(s.stats.columnsTracedRest) +
                           " out of [1, fully traced columns " + std::to_string(s.stats.columnsFull) + "]");
        if (s.stats.finalAlpha != 1.0f) r.fail(c.offset + 52, "a slice that gave up completing has a final alpha other than 1");
    }
    uint64_t entries = uint64_t(s.rows) * s.cols;
    if (s.rows == 0 || s.cols == 0) r.fail(c.offset + 4, "empty slice matrix");
    if (s.stats.rays() > entries + uint64_t(s.rows) * s.cols)
        r.fail(c.offset + 16, "more rays traced than twice the entries");
    if (!std::isfinite(s.stats.finalAlpha) || s.stats.finalAlpha < 0 || s.stats.finalAlpha > 1)
        r.fail(c.offset + 52, "final alpha out of [0, 1]");
    const uint64_t W = (uint64_t(s.rows) + 63) / 64;
    uint64_t words = uint64_t(s.cols) * W;
    uint64_t rowBytes = (uint64_t(s.rows) + (s.rows % 2)) * 4;
    uint64_t refBytes = (flags & kSliceHasRefs) ? (uint64_t(s.cols) + (s.cols % 2)) * 4 : 0;
    if (b.remaining() < rowBytes + refBytes)
        r.fail(c.offset - 8, "chunk size does not fit a " + std::to_string(s.rows) + " x " + std::to_string(s.cols) + " matrix");
    s.receivers.resize(s.rows);
    uint64_t rowsAt = b.offset();
    b.getBytes(s.receivers.data(), size_t(s.rows) * 4, "receiver indices");
    if (s.rows % 2 && b.get<uint32_t>("padding") != 0) r.fail(b.offset() - 4, "padding is not zero");
    if (info_.receiverCount)
        for (uint32_t k = 0; k < s.rows; ++k)
            if (s.receivers[k] >= info_.receiverCount) r.fail(rowsAt + 4 * k, "receiver index out of range");
    // Column references: each names a stored column (never one that refers itself).
    s.refs.clear();
    uint64_t stored = s.cols;
    uint32_t constant = 0;  // columns referring to a constant column
    if (flags & kSliceHasRefs) {
        s.refs.resize(s.cols);
        const uint64_t refsAt = b.offset();
        b.getBytes(s.refs.data(), size_t(s.cols) * 4, "column references");
        if (s.cols % 2 && b.get<uint32_t>("padding") != 0) r.fail(b.offset() - 4, "padding is not zero");
        stored = 0;
        for (uint32_t j = 0; j < s.cols; ++j) {
            const uint32_t ref = s.refs[j];
            if (ref == SliceVisibility::kColumnStored) {
                ++stored;
                continue;
            }
            constant += SliceVisibility::constantRef(ref);
            if (SliceVisibility::constantRef(ref)) continue;
            const uint32_t src = ref & ~SliceVisibility::kColumnComplement;
            if (src >= s.cols) r.fail(refsAt + 4 * j, "column " + std::to_string(j) + " refers to column " + std::to_string(src) + " of " + std::to_string(s.cols));
            if (s.refs[src] != SliceVisibility::kColumnStored)
                r.fail(refsAt + 4 * j, "column " + std::to_string(j) + " refers to column " + std::to_string(src) + ", which is not stored");
        }
    }
    // A proven column is constant, which bamc stores as a reference to a constant column.
    if (s.stats.columnsProven > constant)
        r.fail(c.offset + 56, std::to_string(s.stats.columnsProven) + " columns proven constant but " + std::to_string(constant) +
                                  " constant columns");
    uint64_t need = stored * W * 8 + ((flags & kSliceHasMask) ? words * 8 : 0);
    if (b.remaining() != need)
        r.fail(c.offset - 8, "chunk size does not fit a " + std::to_string(s.rows) + " x " + std::to_string(s.cols) + " matrix" +
                                 (s.refs.empty() ? std::string() : " of " + std::to_string(stored) + " stored columns"));
    s.bits.resize(words);
    uint64_t at = b.offset();
    if (s.refs.empty()) {
        b.getBytes(s.bits.data(), words * 8, "bits");
    } else {
        for (uint32_t j = 0; j < s.cols; ++j)
            if (s.refs[j] == SliceVisibility::kColumnStored) b.getBytes(s.bits.data() + size_t(j) * W, size_t(W) * 8, "bits");
    }
    s.mask.clear();
    if (flags & kSliceHasMask) {
        s.mask.resize(words);
        b.getBytes(s.mask.data(), words * 8, "sample mask");
    }
    // Padding bits past the last row of each column must be zero: a reader that counts bits relies on it.
    if (s.rows % 64) {
        uint64_t pad = ~((uint64_t(1) << (s.rows % 64)) - 1);
        uint64_t pos = 0;  // the column's place among the stored ones
        for (uint32_t j = 0; j < s.cols; ++j) {
            size_t k = size_t(j) * W + W - 1;
            const bool isStored = s.refs.empty() || s.refs[j] == SliceVisibility::kColumnStored;
            if (isStored && (s.bits[k] & pad)) r.fail(at + 8 * (pos * W + W - 1), "padding bits past the last row are set");
            if (!s.mask.empty() && (s.mask[k] & pad)) r.fail(at + stored * W * 8 + 8 * k, "padding bits past the last row are set");
            pos += isStored;
        }
    }
    // The referring columns, from the stored ones.
    for (uint32_t j = 0; j < s.refs.size(); ++j)
        if (s.refs[j] != SliceVisibility::kColumnStored) s.setColumnFrom(j, s.refs[j]);
    accumulate(sum_, s.stats);
    entries_ += uint64_t(s.rows) * s.cols;
    ++read_;
    return true;
}

}  // namespace amc
