#include "container.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <atomic>
#include <csignal>
#include <fcntl.h>
#include <iterator>
#include <mutex>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <xxhash.h>

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the formats are little-endian; add byte swapping");

namespace amc {

namespace {

// Header layout (40 bytes), see formats/README.md.
constexpr uint8_t kMagic[8] = {0x89, 'A', 'M', 'C', '\r', '\n', 0x1a, '\n'};
constexpr size_t kHeaderBytes = 40;
constexpr uint64_t kHashSeed = 0x414d43u;  // "AMC"

std::string offsetMessage(const std::string& file, uint64_t offset, const std::string& problem) {
    return file + ": offset " + std::to_string(offset) + ": " + problem;
}

// A file read through a mapping that another program cuts short while it is read turns the next
// read past its new end into SIGBUS. The mappings in use and the temporary outputs being written
// are kept in fixed slots, so that a handler (which may only read memory and make system calls)
// can name the file in a one-line error, remove the partial outputs and exit 1. A SIGBUS at any
// other address is not ours: it goes to the action there was before (the default's core dump, a
// sanitizer's report).
constexpr int kGuardSlots = 64;
enum : int { kSlotFree = 0, kSlotMapping = 1, kSlotTemporary = 2 };
struct GuardSlot {
    std::atomic<int> kind{kSlotFree};  // published last, once the rest is filled in
    const uint8_t* start = nullptr;    // a mapping's bytes
    size_t size = 0;
    char path[4096];  // the mapped file's name, or the temporary file's path
};
GuardSlot gSlots[kGuardSlots];
std::mutex gGuardMutex;
struct sigaction gPreviousSigbus;

void writeAll(const char* s) {
    size_t n = strlen(s);
    while (n > 0) {
        const ssize_t w = write(2, s, n);
        if (w <= 0) return;
        s += w, n -= size_t(w);
    }
}

void onSigbus(int sig, siginfo_t* si, void*) {
    const uint8_t* at = static_cast<const uint8_t*>(si->si_addr);
    const char* name = nullptr;
    for (const GuardSlot& g : gSlots)
        if (g.kind.load(std::memory_order_acquire) == kSlotMapping && at >= g.start && at < g.start + g.size) {
            name = g.path;
            break;
        }
    if (!name) {
        sigaction(SIGBUS, &gPreviousSigbus, nullptr);
        if (si->si_code <= 0) raise(sig);  // sent by a process: delivered again, to the previous action
        return;  // a fault: the access runs again and faults to the previous action
    }
    for (const GuardSlot& g : gSlots)
        if (g.kind.load(std::memory_order_acquire) == kSlotTemporary) unlink(g.path);
    writeAll(program_invocation_short_name);
    writeAll(": error: ");
    writeAll(name);
    writeAll(": the file was cut short while it was read (changed by another program?)\n");
    _exit(1);
}

void installSigbusGuard() {
    static std::once_flag once;
    std::call_once(once, [] {
        struct sigaction sa;
        memset(&sa, 0, sizeof sa);
        sa.sa_sigaction = onSigbus;
        sa.sa_flags = SA_SIGINFO;
        sigemptyset(&sa.sa_mask);
        sigaction(SIGBUS, &sa, &gPreviousSigbus);
    });
}

// SIGINT, SIGTERM, SIGHUP and SIGPIPE end the program with no cleanup of their own: each
// temporary output is removed first, then the signal is delivered again to its previous action
// (the default: the program ends as it would have, with the signal's status).
constexpr int kEndSignals[] = {SIGINT, SIGTERM, SIGHUP, SIGPIPE};
struct sigaction gPreviousEnd[std::size(kEndSignals)];

void onEndSignal(int sig) {
    for (const GuardSlot& g : gSlots)
        if (g.kind.load(std::memory_order_acquire) == kSlotTemporary) unlink(g.path);
    for (size_t k = 0; k < std::size(kEndSignals); ++k)
        if (kEndSignals[k] == sig) sigaction(sig, &gPreviousEnd[k], nullptr);
    raise(sig);
}

void installEndGuard() {
    static std::once_flag once;
    std::call_once(once, [] {
        for (size_t k = 0; k < std::size(kEndSignals); ++k) {
            struct sigaction sa;
            memset(&sa, 0, sizeof sa);
            sigaction(kEndSignals[k], nullptr, &gPreviousEnd[k]);
            if (gPreviousEnd[k].sa_handler == SIG_IGN) continue;  // ignored (nohup): left so
            sa.sa_handler = onEndSignal;
            sigemptyset(&sa.sa_mask);
            sigaction(kEndSignals[k], &sa, nullptr);
        }
    });
}

// The slot now holding a mapping (start, size; path: the file's name) or a temporary output
// (path), or -1 when none is free or the path does not fit: then it is not guarded.
int guard(int kind, const std::string& path, const uint8_t* start = nullptr, size_t size = 0) {
    if (path.size() >= sizeof gSlots[0].path) return -1;
    if (kind == kSlotMapping) installSigbusGuard();
    if (kind == kSlotTemporary) installEndGuard();
    std::lock_guard<std::mutex> lock(gGuardMutex);
    for (int k = 0; k < kGuardSlots; ++k) {
        GuardSlot& g = gSlots[k];
        if (g.kind.load(std::memory_order_relaxed) != kSlotFree) continue;
        g.start = start, g.size = size;
        memcpy(g.path, path.c_str(), path.size() + 1);
        g.kind.store(kind, std::memory_order_release);
        return k;
    }
    return -1;
}
void unguard(int slot) {
    if (slot < 0) return;
    std::lock_guard<std::mutex> lock(gGuardMutex);
    gSlots[slot].kind.store(kSlotFree, std::memory_order_release);
}

struct Hasher {
    XXH64_state_t* s;
    explicit Hasher(void* p) : s(static_cast<XXH64_state_t*>(p)) {}
    void add(uint64_t v) { XXH64_update(s, &v, sizeof v); }
};

}  // namespace

TemporaryOutput::TemporaryOutput(const std::string& path) : slot_(guard(kSlotTemporary, path)) {}
TemporaryOutput::~TemporaryOutput() { unguard(slot_); }

FormatError::FormatError(const std::string& file, uint64_t offset, const std::string& problem)
    : std::runtime_error(offsetMessage(file, offset, problem)) {}
FormatError::FormatError(const std::string& file, const std::string& problem)
    : std::runtime_error(file + ": " + problem) {}
IoError::IoError(const std::string& file, const std::string& problem) : std::runtime_error(file + ": " + problem) {}

std::string fourccString(uint32_t tag) {
    std::string s;
    for (int i = 0; i < 4; ++i) {
        char c = char((tag >> (8 * i)) & 0xff);
        if (c >= 0x20 && c < 0x7f) s += c;
        else {
            char buf[8];
            snprintf(buf, sizeof buf, "\\x%02x", unsigned(uint8_t(c)));
            s += buf;
        }
    }
    return s;
}

const char* kindName(Kind k) {
    switch (k) {
    case Kind::Vpls: return "vpls";
    case Kind::Receivers: return "receivers";
    case Kind::Slices: return "slices";
    case Kind::Cuts: return "cuts";
    case Kind::Visibility: return "visibility";
    case Kind::Radiance: return "radiance";
    }
    return "unknown";
}

bool kindFromTag(uint32_t tag, Kind* out) {
    for (Kind k : {Kind::Vpls, Kind::Receivers, Kind::Slices, Kind::Cuts, Kind::Visibility, Kind::Radiance})
        if (uint32_t(k) == tag) {
            *out = k;
            return true;
        }
    return false;
}

uint64_t lineageId(Kind kind, const Json& parameters, const std::vector<uint64_t>& ids) {
    XXH64_state_t* s = XXH64_createState();
    XXH64_reset(s, kHashSeed);
    uint16_t v[2] = {kFormatMajor, kFormatMinor};
    XXH64_update(s, v, sizeof v);
    uint32_t k = uint32_t(kind);
    XXH64_update(s, &k, sizeof k);
    std::string p = parameters.dump();  // nlohmann::json objects keep keys sorted
    XXH64_update(s, p.data(), p.size());
    for (uint64_t id : ids) XXH64_update(s, &id, sizeof id);
    uint64_t h = XXH64_digest(s);
    XXH64_freeState(s);
    return h;
}

std::string idHex(uint64_t id) {
    char buf[17];
    snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(id));
    return buf;
}

Json makeMeta(const std::string& program, const Json& parameters, const std::vector<InputRef>& inputs) {
    Json in = Json::array();
    for (const auto& i : inputs) in.push_back({{"kind", i.kind}, {"id", idHex(i.id)}});
    return {{"program", program}, {"program_version", AMC_VERSION}, {"parameters", parameters}, {"inputs", in}};
}

std::vector<uint64_t> inputIds(const std::vector<InputRef>& inputs) {
    std::vector<uint64_t> ids;
    for (const auto& i : inputs) ids.push_back(i.id);
    return ids;
}

bool allFinite(const float* v, size_t n) {
    for (size_t i = 0; i < n; ++i)
        if (!std::isfinite(v[i])) return false;
    return true;
}

bool startsAsContainer(const std::string& path) {
    FILE* f = fopen(path.c_str(), "rb");
    if (!f) return false;
    uint8_t b[8];
    const size_t got = fread(b, 1, 8, f);
    fclose(f);
    return got == 8 && memcmp(b, kMagic, 8) == 0;
}

bool hugePagesAdvised() {
    const char* v = getenv("AMC_HUGE_PAGES");
    return v && (strcmp(v, "1") == 0 || strcmp(v, "on") == 0);
}

void adviseHugePages(const void* p, size_t bytes) {
#ifdef MADV_HUGEPAGE
    constexpr uintptr_t kHuge = uintptr_t(1) << 21, kLeast = uintptr_t(4) << 20;
    if (!p || bytes < kLeast || !hugePagesAdvised()) return;
    const uintptr_t first = (reinterpret_cast<uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
    const uintptr_t end = (reinterpret_cast<uintptr_t>(p) + bytes) & ~(kHuge - 1);
    if (end > first) madvise(reinterpret_cast<void*>(first), end - first, MADV_HUGEPAGE);  // refused advice changes nothing
#else
    (void)p, (void)bytes;
#endif
}

// A pipe's buffer raised to 1 MiB (Linux's default limit for any user; 64 KiB otherwise), so
// that a stage reading or writing a stream of hundreds of megabytes wakes the other end a
// sixteenth as often. Anything else (a file, a terminal), or a refusal, is left as it is.
namespace {
void widenPipe(int fd) {
#if defined(F_SETPIPE_SZ)
    struct stat st;
    if (fstat(fd, &st) == 0 && S_ISFIFO(st.st_mode) && fcntl(fd, F_GETPIPE_SZ) < (1 << 20)) (void)fcntl(fd, F_SETPIPE_SZ, 1 << 20);
#else
    (void)fd;
#endif
}
}  // namespace

// ---------------------------------------------------------------------------------------------
// Writer

ContainerWriter::ContainerWriter(const std::string& path, const Header& header) : path_(path) {
    if (path == "-") {
        f_ = stdout;
        name_ = "<stdout>";
    } else {
        name_ = path;
        tmpPath_ = path + ".tmp." + std::to_string(getpid());
        f_ = fopen(tmpPath_.c_str(), "wb");
        if (!f_) throw IoError(path, std::string("cannot create: ") + strerror(errno));
        owned_ = true;
        temporary_.emplace(tmpPath_);
    }
    try {
        begin(header);
    } catch (...) {
        release();
        throw;
    }
}

ContainerWriter::ContainerWriter(FILE* stream, const std::string& name, const Header& header)
    : name_(name), f_(stream) {
    try {
        begin(header);
    } catch (...) {
        release();
        throw;
    }
}

ContainerWriter::~ContainerWriter() { release(); }

void ContainerWriter::release() {
    if (owned_ && f_) fclose(f_);
    f_ = nullptr;
    if (!finished_ && !tmpPath_.empty()) unlink(tmpPath_.c_str());
    temporary_.reset();
    tmpPath_.clear();
    if (state_) XXH64_freeState(static_cast<XXH64_state_t*>(state_));
    state_ = nullptr;
}

void ContainerWriter::put(const void* data, size_t size) {
    if (size && fwrite(data, 1, size, f_) != size)
        throw IoError(path_.empty() || path_ == "-" ? name_ : path_, std::string("write failed: ") + strerror(errno));
    written_ += size;
}

void ContainerWriter::begin(const Header& h) {
    widenPipe(fileno(f_));
    state_ = XXH64_createState();
    XXH64_reset(static_cast<XXH64_state_t*>(state_), kHashSeed);
    std::string meta = h.meta.dump();
    if (meta.size() > kMaxMetadataBytes) throw IoError(name_, "metadata too large");
    uint8_t b[kHeaderBytes] = {};
    memcpy(b, kMagic, 8);
    uint32_t kind = uint32_t(h.kind), flags = h.flags, metaLen = uint32_t(meta.size());
    memcpy(b + 8, &kind, 4);
    memcpy(b + 12, &h.major, 2);
    memcpy(b + 14, &h.minor, 2);
    memcpy(b + 16, &flags, 4);
    memcpy(b + 20, &metaLen, 4);
    memcpy(b + 24, &h.id, 8);
    uint64_t hh = XXH64(b, 32, kHashSeed);
    memcpy(b + 32, &hh, 8);
    put(b, kHeaderBytes);
    put(meta.data(), meta.size());
    uint64_t mh = XXH64(meta.data(), meta.size(), kHashSeed);
    put(&mh, 8);
    Hasher st(state_);
    st.add(hh);
    st.add(mh);
}

void ContainerWriter::writeChunk(uint32_t tag, const void* data, size_t size) {
    if (finished_) throw std::logic_error("writeChunk after finish");
    if (tag == kTrailerTag) throw std::logic_error("chunk tag collides with the trailer");
    if (size > kMaxChunkBytes) throw IoError(name_, "chunk larger than 4 GiB");
    uint32_t reserved = 0;
    uint64_t sz = size;
    put(&tag, 4);
    put(&reserved, 4);
    put(&sz, 8);
    put(data, size);
    uint64_t h = XXH64(data, size, kHashSeed + chunks_);
    put(&h, 8);
    Hasher(state_).add(h);
    ++chunks_;
    // Streams are flushed per chunk, so a downstream stage sees each slice as it completes.
    if (!owned_ && fflush(f_) != 0) throw IoError(name_, std::string("write failed: ") + strerror(errno));
#ifdef __linux__
    // A file's pages are sent to the disk as it grows, so that finish()'s fsync has little left
    // to wait for (the write-back starts here and does not block).
    constexpr uint64_t kWriteBackStep = uint64_t(32) << 20;
    if (owned_ && written_ - flushed_ >= kWriteBackStep) {
        if (fflush(f_) != 0) throw IoError(path_, std::string("write failed: ") + strerror(errno));
        sync_file_range(fileno(f_), off64_t(flushed_), off64_t(written_ - flushed_), SYNC_FILE_RANGE_WRITE);
        flushed_ = written_;
    }
#endif
}

void ContainerWriter::finish() {
    Hasher st(state_);
    st.add(chunks_);
    uint64_t total = XXH64_digest(static_cast<XXH64_state_t*>(state_));
    uint32_t tag = kTrailerTag, reserved = 0;
    put(&tag, 4);
    put(&reserved, 4);
    put(&chunks_, 8);
    put(&total, 8);
    if (fflush(f_) != 0) throw IoError(owned_ ? path_ : name_, std::string("write failed: ") + strerror(errno));
    if (owned_) {
        if (fsync(fileno(f_)) != 0 && errno != EINVAL)
            throw IoError(path_, std::string("write failed: ") + strerror(errno));
        int rc = fclose(f_);
        f_ = nullptr;
        if (rc != 0) throw IoError(path_, std::string("write failed: ") + strerror(errno));
        if (rename(tmpPath_.c_str(), path_.c_str()) != 0)
            throw IoError(path_, std::string("cannot rename temporary file: ") + strerror(errno));
        temporary_.reset();  // renamed: no longer a partial output
    }
    finished_ = true;
}

// ---------------------------------------------------------------------------------------------
// Reader

ContainerReader::ContainerReader(const std::string& path, std::optional<Kind> expected) {
    if (path == "-") {
        f_ = stdin;
        name_ = "<stdin>";
    } else {
        name_ = path;
        f_ = fopen(path.c_str(), "rb");
        if (!f_) throw IoError(path, std::string("cannot open: ") + strerror(errno));
        owned_ = true;
        struct stat st;
        if (fstat(fileno(f_), &st) == 0) {
            if (S_ISDIR(st.st_mode)) {
                fclose(f_);
                f_ = nullptr;
                throw IoError(path, "is a directory");
            }
            if (S_ISREG(st.st_mode)) fileSize_ = st.st_size;
        }
        if (fileSize_ >= (int64_t(1) << 20)) {
            void* m = mmap(nullptr, size_t(fileSize_), PROT_READ, MAP_PRIVATE, fileno(f_), 0);
            if (m != MAP_FAILED) {  // else read as a stream
                map_ = static_cast<const uint8_t*>(m), mapSize_ = size_t(fileSize_);
                madvise(m, mapSize_, MADV_SEQUENTIAL);
                guard_ = guard(kSlotMapping, name_, map_, mapSize_);
            }
        }
    }
    try {
        begin(expected);
    } catch (...) {
        release();
        throw;
    }
}

ContainerReader::ContainerReader(FILE* stream, const std::string& name, std::optional<Kind> expected) : name_(name), f_(stream) {
    try {
        begin(expected);
    } catch (...) {
        release();
        throw;
    }
}

ContainerReader::~ContainerReader() { release(); }

void ContainerReader::release() {
    unguard(guard_);
    guard_ = -1;
    if (map_) munmap(const_cast<uint8_t*>(map_), mapSize_);
    map_ = nullptr;
    if (owned_ && f_) fclose(f_);
    f_ = nullptr;
    if (state_) XXH64_freeState(static_cast<XXH64_state_t*>(state_));
    state_ = nullptr;
}

void ContainerReader::fail(uint64_t offset, const std::string& problem) const { throw FormatError(name_, offset, problem); }

size_t ContainerReader::readSome(void* data, size_t size) {
    if (!map_) return size ? fread(data, 1, size, f_) : 0;
    const size_t got = offset_ < mapSize_ ? std::min<size_t>(size, mapSize_ - size_t(offset_)) : 0;
    if (got >= kPreadBytes) {
        // Through the kernel's copy, not the mapping: the first touch of each 4 KiB page of a
        // mapping costs more than copying it (on the test machine about 2.5 us a page: XXH64 of
        // a 246 MB file took 0.16 s through a fresh mapping, 0.065 s read into a reused buffer).
        // A short read (the file cut short meanwhile) falls back to the mapping, whose SIGBUS
        // guard reports it.
        size_t done = 0;
        while (done < got) {
            const ssize_t r = pread(fileno(f_), static_cast<uint8_t*>(data) + done, got - done, off_t(offset_ + done));
            if (r <= 0) break;
            done += size_t(r);
        }
        if (done == got) return got;
    }
    if (got) memcpy(data, map_ + offset_, got);
    return got;
}

void ContainerReader::get(void* data, size_t size, const char* what) {
    size_t got = readSome(data, size);
    if (got != size) {
        if (!map_ && ferror(f_)) fail(offset_ + got, std::string("read error in ") + what + ": " + strerror(errno));
        fail(offset_ + got, std::string("truncated: file ends inside the ") + what);
    }
    offset_ += size;
}

void ContainerReader::begin(std::optional<Kind> expected) {
    if (!map_) widenPipe(fileno(f_));
    state_ = XXH64_createState();
    XXH64_reset(static_cast<XXH64_state_t*>(state_), kHashSeed);
    uint8_t b[kHeaderBytes];
    // The magic first, alone, so that a file of another type gets "not an AMC file" and not "truncated".
    size_t got = readSome(b, 8);
    if (got < 8 ? memcmp(b, kMagic, got) != 0 : memcmp(b, kMagic, 8) != 0)
        fail(0, "not an intermediate file of this project (wrong magic)");
    if (got < 8) fail(got, "truncated: file ends inside the header");
    offset_ = 8;
    get(b + 8, kHeaderBytes - 8, "header");
    uint64_t hh, stored;
    hh = XXH64(b, 32, kHashSeed);
    memcpy(&stored, b + 32, 8);
    uint32_t kind, flags, metaLen;
    memcpy(&kind, b + 8, 4);
    memcpy(&header_.major, b + 12, 2);
    memcpy(&header_.minor, b + 14, 2);
    memcpy(&flags, b + 16, 4);
    memcpy(&metaLen, b + 20, 4);
    memcpy(&header_.id, b + 24, 8);
    if (hh != stored) fail(32, "header checksum mismatch");
    if (!kindFromTag(kind, &header_.kind)) fail(8, "unknown kind tag '" + fourccString(kind) + "'");
    if (expected && header_.kind != *expected)
        fail(8, std::string("wrong kind: this is a ") + kindName(header_.kind) + " file, expected " + kindName(*expected));
    if (header_.major != kFormatMajor)
        fail(12, "unsupported format version " + std::to_string(header_.major) + "." + std::to_string(header_.minor) +
                     " (this program reads " + std::to_string(kFormatMajor) + ".x)");
    header_.flags = flags;
    if (metaLen > kMaxMetadataBytes) fail(20, "metadata length " + std::to_string(metaLen) + " is implausible");
    if (fileSize_ >= 0 && uint64_t(fileSize_) < kHeaderBytes + uint64_t(metaLen) + 8)
        fail(20, "truncated: metadata length " + std::to_string(metaLen) + " exceeds the file size");
    std::string meta(metaLen, '\0');
    uint64_t metaOffset = offset_;
    get(meta.data(), metaLen, "metadata");
    get(&stored, 8, "metadata checksum");
    uint64_t mh = XXH64(meta.data(), meta.size(), kHashSeed);
    if (mh != stored) fail(offset_ - 8, "metadata checksum mismatch");
    try {
        header_.meta = Json::parse(meta);
    } catch (const std::exception& e) {
        fail(metaOffset, std::string("metadata is not valid JSON: ") + e.what());
    }
    if (!header_.meta.is_object()) fail(metaOffset, "metadata is not a JSON object");
    Hasher st(state_);
    st.add(hh);
    st.add(mh);
}

bool ContainerReader::next(Chunk& c) { return nextChunk(c, nullptr, false); }

bool ContainerReader::next(Chunk& c, const std::function<void*(uint32_t tag, uint64_t size)>& place) {
    return nextChunk(c, place ? &place : nullptr, false);
}

bool ContainerReader::nextView(Chunk& c) { return viewChunk(c, false); }

bool ContainerReader::nextViewDeferred(Chunk& c) { return viewChunk(c, true); }

uint64_t ContainerReader::checksumOf(const Chunk& c) { return XXH64(c.bytes(), size_t(c.size()), kHashSeed + c.index); }

void ContainerReader::acceptChecksum(uint64_t h) {
    if (!pending_) throw std::logic_error("ContainerReader::acceptChecksum: no checksum pending");
    pending_ = false;
    // Nothing is read while it is pending: the chunk is the last one, its checksum just behind offset_.
    verifyChecksum(h, pendingStored_, chunks_ - 1);
}

void ContainerReader::verifyChecksum(uint64_t h, uint64_t stored, uint64_t chunk) {
    if (h != stored) fail(offset_ - 8, "checksum mismatch in chunk " + std::to_string(chunk));
    Hasher(state_).add(h);
}

bool ContainerReader::viewChunk(Chunk& c, bool defer) {
    if (map_) {
        // The pages read so far (whole pages only) leave the process; the file stays cached.
        const size_t page = size_t(sysconf(_SC_PAGESIZE));
        const size_t upTo = std::min<size_t>(size_t(offset_), mapSize_) / page * page;
        if (upTo > viewed_) madvise(const_cast<uint8_t*>(map_) + viewed_, upTo - viewed_, MADV_DONTNEED);
        viewed_ = std::max(viewed_, upTo);
    }
    return nextChunk(c, nullptr, true, defer);
}

bool ContainerReader::nextChunk(Chunk& c, const std::function<void*(uint32_t tag, uint64_t size)>* place, bool view, bool defer) {
    if (pending_) throw std::logic_error("ContainerReader: the last chunk's checksum is not accepted yet");
    c.view = nullptr, c.viewSize = 0;
    if (done_) return false;
    uint64_t start = offset_;
    uint32_t tag, reserved;
    get(&tag, 4, "chunk header");
    get(&reserved, 4, "chunk header");
    if (reserved != 0) fail(start + 4, "reserved field is not zero");
    if (tag == kTrailerTag) {
        uint64_t count, total;
        get(&count, 8, "trailer");
        get(&total, 8, "trailer");
        if (count != chunks_)
            fail(start + 8, "trailer says " + std::to_string(count) + " chunks, file holds " + std::to_string(chunks_));
        Hasher st(state_);
        st.add(chunks_);
        if (XXH64_digest(static_cast<XXH64_state_t*>(state_)) != total) fail(start + 16, "trailer checksum mismatch");
        if (map_ ? offset_ < mapSize_ : fgetc(f_) != EOF) fail(offset_, "trailing bytes after the trailer");
        done_ = true;
        return false;
    }
    uint64_t size;
    get(&size, 8, "chunk header");
    if (size > kMaxChunkBytes) fail(start + 8, "chunk size " + std::to_string(size) + " is implausible");
    if (fileSize_ >= 0 && offset_ + size + 8 > uint64_t(fileSize_))
        fail(start + 8, "truncated: chunk size " + std::to_string(size) + " exceeds the file size");
    c.tag = tag;
    c.index = chunks_;
    c.offset = offset_;
    void* dst = place ? (*place)(tag, size) : nullptr;
    bool deferrable = false;  // the checksum may be left to the caller (nextViewDeferred)
    if (view && map_ && size < kPreadBytes) {
        c.data.clear();
        c.view = map_ + offset_, c.viewSize = size;  // within the file, checked above
        offset_ += size;
        deferrable = true;
    } else if (dst) {
        c.data.clear();
        get(dst, size, "chunk payload");
    } else if (fileSize_ >= 0) {
        // Into the chunk's own buffer, kept from the last call (a larger payload of a mapped file
        // too: readSome reads it with pread). A new buffer only when that one is too small.
        if (size > c.data.capacity()) c.data.clear();  // nothing to move over
        reserveOnHugePages(c.data, size_t(size));
        c.data.resize(size_t(size));
        get(c.data.data(), size_t(size), "chunk payload");
        deferrable = view && map_;
    } else {
        // A stream's size is unknown: grow the buffer as bytes arrive (doubling from 1 MiB), so a
        // corrupt size runs into the end of the data instead of allocating what it claims. The
        // room the buffer kept from the last call is used at once (resized from its last size,
        // so not cleared first): only what no earlier chunk needed is allocated.
        uint64_t got = std::min<uint64_t>(size, c.data.capacity());
        c.data.resize(size_t(got));
        get(c.data.data(), size_t(got), "chunk payload");
        while (got < size) {
            uint64_t step = std::min<uint64_t>(size - got, std::max<uint64_t>(uint64_t(1) << 20, got));
            c.data.resize(got + step);
            get(c.data.data() + got, step, "chunk payload");
            got += step;
        }
    }
    uint64_t stored;
    get(&stored, 8, "chunk checksum");
    if (defer && deferrable) {  // the caller checks it (acceptChecksum)
        pending_ = true, pendingStored_ = stored;
        ++chunks_;
        return true;
    }
    verifyChecksum(XXH64(c.view ? c.view : dst ? dst : c.data.data(), size, kHashSeed + chunks_), stored, chunks_);
    ++chunks_;
    return true;
}

void ByteReader::getBytes(void* p, size_t n, const char* what) {
    if (remaining() < n)
        fail(std::string("chunk too short for the ") + what + " (" + std::to_string(remaining()) + " bytes left, " +
             std::to_string(n) + " needed)");
    memcpy(p, c_.data.data() + pos_, n);
    pos_ += n;
}

void ByteReader::expectEnd(const char* what) {
    if (remaining() != 0) fail(std::to_string(remaining()) + " unexpected bytes after the " + what);
}

}  // namespace amc
