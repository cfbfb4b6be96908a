#pragma once

#include <functional>
#include <string>
#include <vector>

#include "../../formats/files.h"

namespace amc {

// Everything inspect prints for one file: kind, version, id, inputs, program, parameters,
// counts (walked from the payload, so every check of the file's reader runs) and metadata.
// An image (a file that is no container and that readImage reads: combine's EXR, a PNG) gets
// kind "image": its format, size, channels, window, the amc: attributes combine wrote (the
// radiance and receivers it came from, the parameters, the stages' seconds) and the statistics
// of its R, G and B (mean, min, max, values that are not finite).
Json inspectFile(const std::string& path);
std::string inspectText(const Json& report);

// Each slice's statistics of a visibility file, in slice order: the keys of the file's totals
// (visibilityTotals) for the slice alone, columns_proven and columns_traced_rest always, and
// "slice", "rows", "cols", "final_alpha".
Json visibilitySlices(const std::string& path);
std::string visibilitySlicesText(const Json& slices);

// Fraction of entries that differ between two visibility files of the same slices and cuts:
// {"mismatch_fraction": f, "entries": n, "mismatches": m, "rows_differing": rows (receivers of a
// slice) with some entry that differs, "slices": [{"slice", "mismatch_fraction", "mismatches"}...]}.
// perSlice (when given): each slice of a, and per row its entries that differ.
Json diffVisibility(const std::string& a, const std::string& b,
                    const std::function<void(const SliceVisibility&, const std::vector<uint32_t>&)>& perSlice = {});

}  // namespace amc
