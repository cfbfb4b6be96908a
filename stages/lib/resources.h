// Up-front memory and disk checks: parameters that would need more memory than the machine has,
// or an output larger than its disk's free space, are refused with the estimate, before any work
// (README "Bad input").
#pragma once

#include <cstdint>
#include <string>
#include <sys/statvfs.h>
#include <unistd.h>

#include "cli.h"

namespace amc {

inline uint64_t availableMemoryBytes() {
    long pages = sysconf(_SC_AVPHYS_PAGES), size = sysconf(_SC_PAGESIZE);
    return pages > 0 && size > 0 ? uint64_t(pages) * uint64_t(size) : ~uint64_t(0);
}

inline std::string gib(double bytes) {
    char b[32];
    snprintf(b, sizeof b, "%.2f GiB", bytes / double(1ull << 30));
    return b;
}

// Throws a usage error when `bytes` exceed the available memory.
inline void requireMemory(double bytes, const std::string& what) {
    double avail = double(availableMemoryBytes());
    if (bytes > avail)
        throw UsageError(what + " needs about " + gib(bytes) + " of memory, " + gib(avail) + " is available");
}

// The space free to this user on the file system that would hold path (its folder); ~0 when it
// cannot be told (the folder is checked for existence elsewhere).
inline uint64_t freeDiskBytes(const std::string& path) {
    const size_t slash = path.find_last_of('/');
    const std::string dir = slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
    struct statvfs st;
    if (statvfs(dir.c_str(), &st) != 0) return ~uint64_t(0);
    return uint64_t(st.f_bavail) * uint64_t(st.f_frsize);
}

// Throws a usage error when a file of `bytes` written to path would not fit on its file system
// (path "-", a stream, is not checked).
inline void requireDisk(double bytes, const std::string& path, const std::string& what) {
    if (path == "-") return;
    const double free = double(freeDiskBytes(path));
    if (bytes > free)
        throw UsageError(what + " need about " + gib(bytes) + " of disk for " + path + ", " + gib(free) + " is free");
}

}  // namespace amc
