// libFuzzer target: the visibility reader, slice by slice, on arbitrary bytes.
#include <cstdio>
#include <exception>

#include "formats/files.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    FILE* f = size ? fmemopen(const_cast<uint8_t*>(data), size, "rb") : fopen("/dev/null", "rb");
    if (!f) return 0;
    try {
        amc::VisibilityReader r(f, "<fuzz>");
        amc::SliceVisibility s;
        while (r.next(s)) {
        }
    } catch (const std::exception&) {
    }
    fclose(f);
    return 0;
}
