// libFuzzer target: the receivers readers (in full, and the points, shapes or pixels alone) on
// arbitrary bytes must throw a clean error or succeed, never crash.
#include <cstdio>
#include <exception>

#include "formats/files.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    for (int part = 0; part < 4; ++part) {
        FILE* f = size ? fmemopen(const_cast<uint8_t*>(data), size, "rb") : fopen("/dev/null", "rb");
        if (!f) return 0;
        try {
            if (part == 1) amc::readReceiverPoints(f, "<fuzz>");
            else if (part == 2) amc::readReceiverShapes(f, "<fuzz>");
            else if (part == 3) amc::readReceiverPixels(f, "<fuzz>");
            else amc::readReceivers(f, "<fuzz>");
        } catch (const std::exception&) {
        }
        fclose(f);
    }
    return 0;
}
