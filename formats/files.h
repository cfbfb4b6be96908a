// One reader/writer pair per file kind, on top of the container (container.h).
// Byte layouts: formats/README.md.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "container.h"
#include "../kernels/types.h"

namespace amc {

// What every file carries beside its payload. On write, meta holds program, program_version,
// parameters and inputs (makeMeta); the writer adds "counts" and the kind's own keys.
struct FileInfo {
    uint64_t id = 0;
    Json meta = Json::object();
    std::string name;  // the path read from, for messages
};

// Metadata accessors that turn a missing or mistyped key into a FormatError.
double metaNumber(const ContainerReader& r, const char* key);
uint64_t metaCount(const ContainerReader& r, const char* key);
uint64_t metaId(const ContainerReader& r, const char* key);  // a hex id string

// ---- VPLs ('VPLS'): chunks 'VPLA' of AmcVpl records.
struct VplFile {
    FileInfo info;
    uint64_t sceneId = 0;
    float clampDistance = 0;  // d_min; 0: clamping off
    uint64_t paths = 0;       // light paths traced
    std::vector<AmcVpl> vpls;
};
void writeVpls(FILE* stream, const std::string& name, const VplFile& f);  // a pipe or stdout
void writeVpls(const std::string& path, const VplFile& f);
VplFile readVpls(ContainerReader& r);
VplFile readVpls(FILE* stream, const std::string& name);
VplFile readVpls(const std::string& path);

// ---- Receivers ('RCVR'): chunks 'RCVA' of AmcReceiver records, pixel-major.
struct ReceiverHeader {  // everything of a receiver file but its records
    FileInfo info;
    uint64_t sceneId = 0;
    uint32_t width = 0, height = 0, spp = 0;
    std::array<float, 3> sceneCenter{};  // bounding sphere of the scene
    float sceneRadius = 0;
    // A crop (receivergen --crop): the width x height pixels from (cropX, cropY) of a frameWidth x
    // frameHeight image, pixel indices counted inside the crop. frameWidth 0: the whole image.
    uint32_t frameWidth = 0, frameHeight = 0, cropX = 0, cropY = 0;
    bool cropped() const { return frameWidth > 0; }
};
struct ReceiverFile : ReceiverHeader {
    std::vector<AmcReceiver> receivers;  // width * height * spp
};
void writeReceivers(FILE* stream, const std::string& name, const ReceiverFile& f);  // a pipe or stdout
void writeReceivers(const std::string& path, const ReceiverFile& f);
// Streaming writer (receivergen): the header, for `count` receivers in all, is written at
// construction; write() takes the receivers in file order, any number at a time, and each full
// chunk goes out as it fills; finish() once all `count` are written. The bytes are those
// writeReceivers writes for the same receivers. More than `count`, or finish() before, is a
// logic error.
class ReceiverWriter {
public:
    ReceiverWriter(const std::string& path, const ReceiverHeader& h, uint64_t count);
    ReceiverWriter(FILE* stream, const std::string& name, const ReceiverHeader& h, uint64_t count);
    ~ReceiverWriter();
    void write(const AmcReceiver* r, size_t n);
    void finish();
private:
    std::unique_ptr<ContainerWriter> w_;
    std::vector<AmcReceiver> pending_;  // the start of a chunk not full yet
    uint64_t count_, written_ = 0;
};
ReceiverFile readReceivers(ContainerReader& r);
ReceiverFile readReceivers(FILE* stream, const std::string& name);
ReceiverFile readReceivers(const std::string& path);
// A receiver file read for part of each record alone, with every check readReceivers makes, a
// chunk at a time: the whole records are never held, and no pass is made over memory that only
// the part would later read. Path "-" is stdin. Each has a second form: the part of a file read
// in full.
// What tracing needs of a receiver (complete-vis): its position and geometric normal (24 of its
// 128 bytes).
struct ReceiverPoint {
    float pos[3], geomNormal[3];
};
struct ReceiverPoints : ReceiverHeader {
    std::vector<ReceiverPoint> points;  // in the file's order
};
ReceiverPoints readReceiverPoints(const std::string& path);
ReceiverPoints readReceiverPoints(FILE* stream, const std::string& name);
ReceiverPoints receiverPoints(const ReceiverFile& f);
// What slicing and clustering read: the position, shading normal and flags (28 bytes).
struct ReceiverShape {
    float pos[3], normal[3];
    uint32_t flags;
};
struct ReceiverShapes : ReceiverHeader {
    std::vector<ReceiverShape> shapes;
};
ReceiverShapes readReceiverShapes(const std::string& path);
ReceiverShapes readReceiverShapes(FILE* stream, const std::string& name);
ReceiverShapes receiverShapes(const ReceiverFile& f);
// What combine reads: the pixel, path throughput and emission seen (28 bytes).
struct ReceiverPixel {
    uint32_t pixel;
    float throughput[3], emission[3];
};
struct ReceiverPixels : ReceiverHeader {
    std::vector<ReceiverPixel> pixels;
};
ReceiverPixels readReceiverPixels(const std::string& path);
ReceiverPixels readReceiverPixels(FILE* stream, const std::string& name);
ReceiverPixels receiverPixels(const ReceiverFile& f);

// ---- Slices ('SLCS'): one chunk 'SLCE' per slice.
struct Slice {
    std::array<float, 3> centroid{}, meanNormal{}, bmin{}, bmax{};
    std::vector<uint32_t> receivers;  // indices into the receiver file, in spatially coherent order
};
struct SliceFile {
    FileInfo info;
    uint64_t receiversId = 0;
    uint64_t receiverCount = 0;  // of the receiver file: bounds the indices
    std::vector<Slice> slices;
};
void writeSlices(FILE* stream, const std::string& name, const SliceFile& f);  // a pipe or stdout
void writeSlices(const std::string& path, const SliceFile& f);
SliceFile readSlices(ContainerReader& r);
SliceFile readSlices(FILE* stream, const std::string& name);
SliceFile readSlices(const std::string& path);

// ---- Cuts ('CUTS'): chunk 'TREE' (AmcLightNode[]), chunk 'VORD' (u32 VPL order of the
// leaves), then one chunk 'CUTE' per slice (u32 node ids). A cluster's representative and
// total intensity are its node's.
struct CutFile {
    FileInfo info;
    uint64_t vplsId = 0, slicesId = 0;
    uint64_t vplCount = 0;
    std::vector<AmcLightNode> nodes;  // nodes[0] is the root
    std::vector<uint32_t> vplOrder;   // node.firstVpl/vplCount index this
    std::vector<std::vector<uint32_t>> cuts;  // per slice
};
void writeCuts(FILE* stream, const std::string& name, const CutFile& f);  // a pipe or stdout
void writeCuts(const std::string& path, const CutFile& f);
CutFile readCuts(ContainerReader& r);
CutFile readCuts(FILE* stream, const std::string& name);
CutFile readCuts(const std::string& path);

// ---- Visibility ('VISB'): one chunk 'VSLC' per slice, in slice order, written as slices
// complete so that a pipe streams them.
struct SliceStats {
    uint64_t raysSampled = 0, raysVerification = 0, raysFull = 0;
    uint32_t columnsFull = 0, matches = 0, verificationFailures = 0;
    float finalAlpha = 0;
    uint32_t columnsProven = 0;  // proven constant with no ray traced (bamc's shaft test): all 1s or all 0s
    // Columns bamc traced fully once the slice gave up completing (complete-vis --trace-rest), of
    // columnsFull; a slice with any has a final alpha of 1.
    uint32_t columnsTracedRest = 0;
    uint64_t rays() const { return raysSampled + raysVerification + raysFull; }
};
// n entries of 0 or 1 (each byte's low bit) into bits, entry i at bit i % 64 of words[i / 64]
// (ceil(n / 64) words, 0 past the last entry); 8 entries a multiply.
void packBits(const uint8_t* bytes, uint32_t n, uint64_t* words);

struct SliceVisibility {
    uint32_t slice = 0, rows = 0, cols = 0;
    SliceStats stats;
    std::vector<uint32_t> receivers;  // the receiver index of each row (the slice's order)
    std::vector<uint64_t> bits;  // column-major: column j's rows in words [j*W, (j+1)*W), W = ceil(rows/64)
    std::vector<uint64_t> mask;  // same layout, traced entries; empty when not kept
    // Columns that are another column of the slice, or its complement, or constant (bamc's
    // verified matches): refs[j] = kColumnStored, kColumnZeros (every entry 0), kColumnOnes
    // (every entry 1), or the column j copies (an index of a stored column) with
    // kColumnComplement set when it is the complement. Empty: every column stored. bits always
    // holds every column in full; the file stores a referring column as its reference alone.
    static constexpr uint32_t kColumnStored = 0xffffffffu, kColumnComplement = 0x80000000u, kColumnZeros = 0x7ffffffeu,
                              kColumnOnes = 0x7fffffffu;
    std::vector<uint32_t> refs;
    static bool constantRef(uint32_t ref) { return ref == kColumnZeros || ref == kColumnOnes; }
    // The words of the column `ref` names (a stored column as it is or complemented, or a
    // constant), nothing set past the last row, into out (wordsPerColumn() words).
    void referredColumn(uint32_t ref, uint64_t* out) const;
    // Column j made the column `ref` names, and refs[j] = ref where refs are kept.
    void setColumnFrom(uint32_t j, uint32_t ref);
    uint32_t wordsPerColumn() const { return (rows + 63) / 64; }
    bool get(uint32_t row, uint32_t col) const {
        return (bits[size_t(col) * wordsPerColumn() + row / 64] >> (row % 64)) & 1u;
    }
    void set(uint32_t row, uint32_t col, bool v) {
        uint64_t& w = bits[size_t(col) * wordsPerColumn() + row / 64];
        uint64_t m = uint64_t(1) << (row % 64);
        w = v ? (w | m) : (w & ~m);
    }
    // Column col's entries from one byte per row (0 or 1).
    void setColumn(uint32_t col, const uint8_t* values) { packBits(values, rows, bits.data() + size_t(col) * wordsPerColumn()); }
    void resize(uint32_t r, uint32_t c, bool withMask);
    // Marks every entry of column `col` traced (when the mask is kept).
    void maskColumn(uint32_t col) {
        if (mask.empty()) return;
        const uint32_t W = wordsPerColumn();
        std::fill(mask.begin() + ptrdiff_t(size_t(col) * W), mask.begin() + ptrdiff_t(size_t(col) * W + W), ~uint64_t(0));
        if (rows % 64) mask[size_t(col) * W + W - 1] = (uint64_t(1) << (rows % 64)) - 1;
    }
};
struct VisibilityInfo {
    FileInfo info;
    uint64_t cutsId = 0, receiversId = 0;
    uint64_t sliceCount = 0;
    uint64_t receiverCount = 0;  // of the receiver file: bounds the row indices
    std::string method;
};
// Streaming writer: the header is written at construction (totals go to the metadata,
// which is known up front only for the counts; per-slice statistics live in the chunks).
class VisibilityWriter {
public:
    VisibilityWriter(const std::string& path, const VisibilityInfo& v);
    VisibilityWriter(FILE* stream, const std::string& name, const VisibilityInfo& v);
    void write(const SliceVisibility& s);
    void finish();  // writes the totals chunk, then the trailer
private:
    std::unique_ptr<ContainerWriter> w_;
    uint64_t sliceCount_, written_ = 0;
    SliceStats total_;
    uint64_t entries_ = 0;
};
// The totals a visibility file ends with (chunk 'VSUM'): rays_traced, rays_sampled,
// rays_verification, rays_full, entries, sample_fraction (= rays_traced / entries),
// columns_full, matches, verification_failures.
Json visibilityTotals(const SliceStats& total, uint64_t entries);
class VisibilityReader {
public:
    explicit VisibilityReader(const std::string& path);
    VisibilityReader(FILE* stream, const std::string& name);
    explicit VisibilityReader(std::unique_ptr<ContainerReader> opened);  // header already read
    const VisibilityInfo& info() const { return info_; }
    bool next(SliceVisibility& s);  // false after the last slice (totals and trailer verified)
    const Json& totals() const { return totals_; }  // once next() has returned false
private:
    void begin();
    std::unique_ptr<ContainerReader> r_;
    VisibilityInfo info_;
    uint64_t read_ = 0;
    SliceStats sum_;
    uint64_t entries_ = 0;
    Json totals_ = Json::object();
};

// ---- Radiance ('RADI'): chunks 'RADA' of float RGB per receiver.
struct RadianceFile {
    FileInfo info;
    uint64_t receiversId = 0;
    std::vector<std::array<float, 3>> radiance;
};
void writeRadiance(FILE* stream, const std::string& name, const RadianceFile& f);  // a pipe or stdout
void writeRadiance(const std::string& path, const RadianceFile& f);
RadianceFile readRadiance(ContainerReader& r);
RadianceFile readRadiance(FILE* stream, const std::string& name);
RadianceFile readRadiance(const std::string& path);

// The header a writer of this kind starts with: id and metadata from info.
Header makeHeader(Kind kind, const FileInfo& info);

// Summary of any file for inspect: kind-specific counts, read by walking every chunk, so
// that a damaged file is reported exactly as the stage reading it would.
Json summarize(const std::string& path, Header* header);

}  // namespace amc
