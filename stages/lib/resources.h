// Up-front memory checks: parameters that would need more memory than the machine has are
// refused with the estimate, before any work (README "Bad input").
#pragma once

#include <cstdint>
#include <string>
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

}  // namespace amc
