// Checks that a stage's inputs belong together, with a message naming both files and the
// stage to rerun.
#pragma once

#include <string>

#include "../../formats/container.h"

namespace amc {

inline void requireSameId(uint64_t expected, const std::string& expectedFrom, uint64_t actual, const std::string& file,
                          const std::string& what, const std::string& rerun) {
    if (expected == actual) return;
    throw IoError(file, "not made from " + expectedFrom + " (" + what + ": id " + idHex(actual) + ", expected " + idHex(expected) +
                            "); rerun " + rerun);
}

}  // namespace amc
