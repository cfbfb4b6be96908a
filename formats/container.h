// The container every intermediate file shares (formats/README.md has the byte layout):
// header, JSON metadata, a sequence of checksummed chunks, a trailer.
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <iterator>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace amc {

using Json = nlohmann::json;

// A file that cannot be read as what it claims to be. what() is the one-line message
// "FILE: offset N: problem" (offset omitted where it does not apply).
class FormatError : public std::runtime_error {
public:
    FormatError(const std::string& file, uint64_t offset, const std::string& problem);
    FormatError(const std::string& file, const std::string& problem);
};

// An input or output error that is not a format problem: missing file, full disk, ...
class IoError : public std::runtime_error {
public:
    IoError(const std::string& file, const std::string& problem);
};

constexpr uint16_t kFormatMajor = 1;
constexpr uint16_t kFormatMinor = 0;
constexpr uint64_t kMaxChunkBytes = uint64_t(1) << 32;  // 4 GiB
constexpr uint32_t kMaxMetadataBytes = 64u << 20;

// Kind tags, four ASCII characters stored little-endian.
constexpr uint32_t fourcc(const char (&s)[5]) {
    return uint32_t(uint8_t(s[0])) | uint32_t(uint8_t(s[1])) << 8 | uint32_t(uint8_t(s[2])) << 16 |
           uint32_t(uint8_t(s[3])) << 24;
}
std::string fourccString(uint32_t tag);

enum class Kind : uint32_t {
    Vpls = fourcc("VPLS"),
    Receivers = fourcc("RCVR"),
    Slices = fourcc("SLCS"),
    Cuts = fourcc("CUTS"),
    Visibility = fourcc("VISB"),
    Radiance = fourcc("RADI"),
};
const char* kindName(Kind k);                     // "vpls", "receivers", ...
bool kindFromTag(uint32_t tag, Kind* out);

constexpr uint32_t kTrailerTag = fourcc("END!");

// What a file says about itself, before its payload.
struct Header {
    Kind kind = Kind::Vpls;
    uint16_t major = kFormatMajor, minor = kFormatMinor;
    uint32_t flags = 0;
    uint64_t id = 0;  // lineage id
    Json meta = Json::object();
};

// Lineage id: xxHash64 over the format version, the kind, the parameters (canonical JSON,
// keys sorted) and the input ids in order.
uint64_t lineageId(Kind kind, const Json& parameters, const std::vector<uint64_t>& inputIds);
std::string idHex(uint64_t id);

// Builds the standard metadata block: program, version, parameters, inputs (kind + id hex).
struct InputRef {
    std::string kind;  // "vpls", "scene", ...
    uint64_t id;
};
Json makeMeta(const std::string& program, const Json& parameters, const std::vector<InputRef>& inputs);
std::vector<uint64_t> inputIds(const std::vector<InputRef>& inputs);

// A temporary output file (written, then renamed to its target) that is removed if the program
// is ended by SIGBUS on a mapped input, SIGINT, SIGTERM, SIGHUP or SIGPIPE while this object
// lives. ContainerWriter holds one for its temporary; other writers of a temporary file make
// their own.
class TemporaryOutput {
public:
    explicit TemporaryOutput(const std::string& path);
    ~TemporaryOutput();
    TemporaryOutput(const TemporaryOutput&) = delete;
    TemporaryOutput& operator=(const TemporaryOutput&) = delete;

private:
    int slot_;
};

// Writes a container. Path "-" is stdout; otherwise the bytes go to a temporary file beside
// the target that finish() renames into place. Destroyed without finish(), it removes the
// temporary, so a failed stage never leaves a file that looks complete.
class ContainerWriter {
public:
    ContainerWriter(const std::string& path, const Header& header);
    ContainerWriter(FILE* stream, const std::string& name, const Header& header);  // not owned
    ~ContainerWriter();
    ContainerWriter(const ContainerWriter&) = delete;
    ContainerWriter& operator=(const ContainerWriter&) = delete;

    void writeChunk(uint32_t tag, const void* data, size_t size);
    void writeChunk(uint32_t tag, const std::vector<uint8_t>& bytes) { writeChunk(tag, bytes.data(), bytes.size()); }
    void finish();  // trailer, flush, rename
    uint64_t chunkCount() const { return chunks_; }
    const std::string& name() const { return name_; }

private:
    void begin(const Header& header);
    void release();
    void put(const void* data, size_t size);
    std::string path_, tmpPath_, name_;
    std::optional<TemporaryOutput> temporary_;  // removed on SIGBUS and the ending signals until renamed
    FILE* f_ = nullptr;
    bool owned_ = false, finished_ = false;
    uint64_t chunks_ = 0;
    uint64_t written_ = 0, flushed_ = 0;  // bytes put, and bytes handed to the kernel for write-back
    void* state_ = nullptr;  // running XXH64 state over the structure hashes
};

struct Chunk {
    uint32_t tag = 0;
    uint64_t index = 0;   // position in the file, from 0
    uint64_t offset = 0;  // byte offset of the payload in the file
    std::vector<uint8_t> data;
    // Set by ContainerReader::nextView on a mapped file, for a payload under
    // ContainerReader::kPreadBytes: the payload in the mapping (data is then empty). bytes() and
    // size() give the payload either way.
    const uint8_t* view = nullptr;
    uint64_t viewSize = 0;
    const uint8_t* bytes() const { return view ? view : data.data(); }
    uint64_t size() const { return view ? viewSize : uint64_t(data.size()); }
};

// Reads a container one chunk at a time. Path "-" is stdin. Every problem throws FormatError
// naming the file and the byte offset.
class ContainerReader {
public:
    // expected: the kind the caller needs; nullopt accepts any kind (inspect).
    ContainerReader(const std::string& path, std::optional<Kind> expected);
    ContainerReader(FILE* stream, const std::string& name, std::optional<Kind> expected);  // not owned
    ~ContainerReader();
    ContainerReader(const ContainerReader&) = delete;
    ContainerReader& operator=(const ContainerReader&) = delete;

    const Header& header() const { return header_; }
    // Next chunk, or false once the trailer has been read and verified.
    bool next(Chunk& chunk);
    // The same, but place(tag, size) may name where the payload goes: then it is read there (and
    // checksummed there) and chunk.data is left empty; nullptr reads it into chunk.data. Lets a
    // reader fill its records in place, with no copy.
    bool next(Chunk& chunk, const std::function<void*(uint32_t tag, uint64_t size)>& place);
    // The same as next(chunk), but where the file is mapped in memory (a regular file of 1 MiB or
    // more) a payload under kPreadBytes is not copied: chunk.view points into the mapping, valid
    // until the next call. A larger one is read into chunk.data, whose buffer is kept from call to
    // call (a chunk passed again reuses it). Elsewhere chunk.data holds it, as next gives it.
    bool nextView(Chunk& chunk);
    static constexpr size_t kPreadBytes = size_t(64) << 10;
    // The same, but a payload from a mapped file is not checksummed here (from a stream it is, as
    // nextView does): the caller computes checksumOf(chunk), on any thread, and hands it to
    // acceptChecksum before it reads on, so that the check runs beside the payload's other uses.
    // Until the checksum is accepted the payload is unverified.
    bool nextViewDeferred(Chunk& chunk);
    static uint64_t checksumOf(const Chunk& chunk);
    // Throws "checksum mismatch" (as the reader would have) when h is not the stored checksum.
    void acceptChecksum(uint64_t h);
    bool checksumPending() const { return pending_; }
    // Bytes left in the file after the current offset; -1 when unknown (a stream).
    int64_t bytesLeft() const { return fileSize_ >= 0 ? fileSize_ - int64_t(offset_) : -1; }
    const std::string& name() const { return name_; }
    [[noreturn]] void fail(uint64_t offset, const std::string& problem) const;
    uint64_t offset() const { return offset_; }

private:
    void begin(std::optional<Kind> expected);
    void release();
    void get(void* data, size_t size, const char* what);
    // Up to size bytes at the current offset; the count read. From a mapped file, kPreadBytes or
    // more are read with pread (the kernel's copy), fewer copied from the mapping.
    size_t readSome(void* data, size_t size);
    bool nextChunk(Chunk& chunk, const std::function<void*(uint32_t tag, uint64_t size)>* place, bool view, bool defer = false);
    bool viewChunk(Chunk& chunk, bool defer);  // nextView, its checksum deferred or not
    // h, the payload's checksum, against the stored one (chunk: its index, offset_ just past it).
    void verifyChecksum(uint64_t h, uint64_t stored, uint64_t chunk);
    std::string name_;
    // A regular file is mapped read-only: small payloads are used in place, large ones copied out
    // by pread (readSome). The stages replace their outputs by renaming, so a
    // rerun does not change a file being read; a file cut short in place by another program
    // meanwhile gets a one-line error from the SIGBUS guard (container.cpp), which removes the
    // partial outputs and exits 1.
    const uint8_t* map_ = nullptr;
    int guard_ = -1;  // the mapping's slot in the SIGBUS guard
    size_t mapSize_ = 0;
    size_t viewed_ = 0;  // the mapping's bytes up to here are read: their pages can go
    FILE* f_ = nullptr;
    bool owned_ = false, done_ = false;
    uint64_t offset_ = 0, chunks_ = 0;
    int64_t fileSize_ = -1;  // known for regular files: bounds chunk sizes before allocation
    Header header_;
    void* state_ = nullptr;
    // A deferred checksum (nextViewDeferred): the last chunk's stored checksum.
    bool pending_ = false;
    uint64_t pendingStored_ = 0;
};

// Little helpers for building and parsing payloads.
class ByteWriter {
public:
    template <class T> void put(const T& v) { putBytes(&v, sizeof(T)); }
    void putBytes(const void* p, size_t n) {
        auto* b = static_cast<const uint8_t*>(p);
        bytes.insert(bytes.end(), b, b + n);
    }
    std::vector<uint8_t> bytes;
};

class ByteReader {
public:
    ByteReader(const ContainerReader& r, const Chunk& c) : r_(r), c_(c) {}
    template <class T> T get(const char* what) {
        T v;
        getBytes(&v, sizeof(T), what);
        return v;
    }
    void getBytes(void* p, size_t n, const char* what);
    size_t remaining() const { return c_.data.size() - pos_; }
    uint64_t offset() const { return c_.offset + pos_; }
    void expectEnd(const char* what);
    [[noreturn]] void fail(const std::string& problem) const { r_.fail(offset(), problem); }

private:
    const ContainerReader& r_;
    const Chunk& c_;
    size_t pos_ = 0;
};

bool allFinite(const float* v, size_t n);
// Whether the file at path (not "-") begins as a container does (its magic), without reading on.
bool startsAsContainer(const std::string& path);

// Asks the kernel to back the whole 2 MiB pages of [p, p + bytes) with transparent huge pages,
// where it takes such advice (Linux, THP in "madvise" mode or "always"): a large buffer reserved
// but not yet written then takes a 512th of the page faults when it is filled. Advice only: the
// contents and every result are the same whether or not it is taken. Buffers under 4 MiB are
// left alone (a huge page there would mostly hold nothing). Only with AMC_HUGE_PAGES=1 (or on) in
// the environment (hugePagesAdvised): on virtual machines whose memory is backed as it is first
// touched, a huge page's first touch costs more than the page faults it saves.
void adviseHugePages(const void* p, size_t bytes);
bool hugePagesAdvised();
// Room for n elements in v, as reserve gives it, but a new buffer is advised onto huge pages
// before anything is written to it (v's elements moved over).
template <class T> void reserveOnHugePages(std::vector<T>& v, size_t n) {
    if (n <= v.capacity()) return;
    std::vector<T> grown;
    grown.reserve(n);
    adviseHugePages(grown.data(), n * sizeof(T));
    grown.insert(grown.end(), std::make_move_iterator(v.begin()), std::make_move_iterator(v.end()));
    v.swap(grown);
}

}  // namespace amc
