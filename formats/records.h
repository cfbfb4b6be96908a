// Internals shared by the per-kind readers and writers.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>

#include "background.h"
#include "files.h"

namespace amc {

void requireNoFlags(const ContainerReader& r);
FileInfo infoOf(const ContainerReader& r);
void expectEndOfFile(ContainerReader& r);
Chunk expectChunk(ContainerReader& r, uint32_t tag, const char* what);

constexpr size_t kRecordsPerChunk = 65536;

// How many records of `count` to make room for up front: no more than the file can hold (a
// corrupt count allocates nothing it claims), 16 chunks' worth for a stream.
template <class T> size_t recordRoom(const ContainerReader& r, uint64_t count) {
    const int64_t left = r.bytesLeft();
    return size_t(std::min<uint64_t>(count, left >= 0 ? uint64_t(left) / sizeof(T) : uint64_t(kRecordsPerChunk) * 16));
}

// v resized to n; past its room (a stream, whose size bounds no reservation), into a buffer of
// twice the room, on huge pages like the first (reserveOnHugePages).
template <class T> void resizeRecords(std::vector<T>& v, size_t n) {
    if (n > v.capacity()) reserveOnHugePages(v, std::max(n, 2 * v.capacity()));
    v.resize(n);
}

// The records in chunk c, of which `seen` came before: throws unless c is a chunk of them
// that fits the count.
template <class T>
size_t recordsIn(const ContainerReader& r, const Chunk& c, uint32_t tag, uint64_t seen, uint64_t count, const char* what) {
    if (c.tag != tag) r.fail(c.offset - 16, "unexpected chunk '" + fourccString(c.tag) + "' among the " + what);
    if (c.size() % sizeof(T) != 0)
        r.fail(c.offset - 8, "chunk size " + std::to_string(c.size()) + " is not a whole number of " + what);
    const size_t n = size_t(c.size() / sizeof(T));
    if (n == 0 || n > kRecordsPerChunk || seen + n > count)
        r.fail(c.offset - 8, "chunk of " + std::to_string(n) + " " + what + " does not fit the count " + std::to_string(count));
    return n;
}

// Fixed-size records split over chunks of kRecordsPerChunk.
template <class T> void writeRecords(ContainerWriter& w, uint32_t tag, const std::vector<T>& v) {
    for (size_t i = 0; i < v.size(); i += kRecordsPerChunk) {
        size_t n = std::min(kRecordsPerChunk, v.size() - i);
        w.writeChunk(tag, v.data() + i, n * sizeof(T));
    }
}

// Reads `count` records; `check` validates one record (given its file offset) and throws
// through r.fail on a bad value. Well-formed chunks are read straight into the result (room for
// all records is reserved up front, bounded by what the file can hold); any other chunk goes
// through a buffer and gets its error below.
template <class T, class Check>
std::vector<T> readRecords(ContainerReader& r, uint32_t tag, uint64_t count, const char* what, Check check) {
    std::vector<T> v;
    reserveOnHugePages(v, recordRoom<T>(r, count));
    Chunk c;
    uint64_t placed = 0;  // records of the current chunk read in place
    auto place = [&](uint32_t t, uint64_t size) -> void* {
        placed = 0;
        if (t != tag || size == 0 || size % sizeof(T) != 0) return nullptr;
        uint64_t n = size / sizeof(T);
        if (n > kRecordsPerChunk || v.size() + n > count) return nullptr;
        placed = n;
        resizeRecords(v, v.size() + size_t(n));
        return v.data() + (v.size() - n);
    };
    while (v.size() < count) {
        const uint64_t at = r.offset();
        const size_t base = v.size();
        if (!r.next(c, place))
            r.fail(at, "file holds " + std::to_string(v.size()) + " " + what + ", metadata says " + std::to_string(count));
        if (placed == 0) {
            const size_t n = recordsIn<T>(r, c, tag, v.size(), count, what);
            resizeRecords(v, base + n);
            memcpy(v.data() + base, c.data.data(), n * sizeof(T));
        }
        for (size_t i = base; i < v.size(); ++i) check(v[i], c.offset + (i - base) * sizeof(T));
    }
    expectEndOfFile(r);
    return v;
}

// Reads `count` records chunk by chunk, checks each (as readRecords) and hands it to
// visit(record, index): for a reader that keeps only part of each record. Errors come in file
// order, as a reader of one chunk at a time would give them: a chunk's bad checksum, then its
// bad record, before anything wrong with the records or chunks after it. visit may run on two
// threads at once, for different indices (each thread's in increasing order); `reserve(n)` is
// called (with no visit running) before the records up to index n are visited.
//
// A mapped file's chunks are used in place: each chunk's checksum is computed as a second task
// (background.h: on a second thread where the arena has one free) while its records are checked
// and visited, and the chunk is accepted only when both are done. A stream's are read into two
// buffers: while one chunk is checked and visited as a second task, the next is read and its
// checksum verified.
template <class T, class Check, class Reserve, class Visit>
void visitRecords(ContainerReader& r, uint32_t tag, uint64_t count, const char* what, Check check, Reserve reserve, Visit visit) {
    Chunk chunks[2];
    std::optional<Background<void>> pending;  // the previous chunk's checks and visits
    auto settle = [&] {
        if (!pending) return;
        // Dropped even when get() throws: the catch below settles again, and must not take the
        // same task twice (a second get() would report it cancelled, not its error).
        struct Reset {
            std::optional<Background<void>>& p;
            ~Reset() { p.reset(); }
        } reset{pending};
        pending->get();  // rethrows its error
    };
    auto run = [&check, &visit](const Chunk& c, size_t from, size_t to, uint64_t base) {
        for (size_t i = from; i < to; ++i) {
            T v;
            memcpy(&v, c.bytes() + i * sizeof(T), sizeof(T));
            check(v, c.offset + i * sizeof(T));
            visit(v, base + i);
        }
    };
    uint64_t seen = 0;
    try {
        for (int k = 0; seen < count; ++k) {
            Chunk& c = chunks[k % 2];  // the buffer the chunk before last used: settled
            const uint64_t at = r.offset();
            if (!r.nextViewDeferred(c))
                r.fail(at, "file holds " + std::to_string(seen) + " " + what + ", metadata says " + std::to_string(count));
            size_t n;
            try {
                n = recordsIn<T>(r, c, tag, seen, count, what);
            } catch (...) {
                if (r.checksumPending()) r.acceptChecksum(ContainerReader::checksumOf(c));  // a bad checksum first
                throw;
            }
            settle();
            reserve(seen + n);
            if (r.checksumPending()) {
                Background<uint64_t> sum([&c] { return ContainerReader::checksumOf(c); });
                std::exception_ptr bad;
                try {
                    run(c, 0, n, seen);
                } catch (...) {
                    bad = std::current_exception();
                }
                r.acceptChecksum(sum.get());  // a bad checksum before a bad record
                if (bad) std::rethrow_exception(bad);
            } else {
                pending.emplace([&run, &c, n, base = seen] { run(c, 0, n, base); });
            }
            seen += n;
        }
        settle();
    } catch (...) {
        settle();  // an earlier chunk's error comes first
        throw;
    }
    expectEndOfFile(r);
}

}  // namespace amc
