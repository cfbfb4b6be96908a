#pragma once

#include <string>

#include "../../formats/files.h"

namespace amc {

// Everything inspect prints for one file: kind, version, id, inputs, program, parameters,
// counts (walked from the payload, so every check of the file's reader runs) and metadata.
Json inspectFile(const std::string& path);
std::string inspectText(const Json& report);

// Fraction of entries that differ between two visibility files of the same slices and cuts:
// {"mismatch_fraction": f, "entries": n, "mismatches": m, "slices": [{"slice", "mismatch_fraction"}...]}.
Json diffVisibility(const std::string& a, const std::string& b);

}  // namespace amc
