#pragma once

#include <string>

#include "../../formats/files.h"

namespace amc {

// Everything inspect prints for one file: kind, version, id, inputs, program, parameters,
// counts (walked from the payload, so every check of the file's reader runs) and metadata.
Json inspectFile(const std::string& path);
std::string inspectText(const Json& report);

}  // namespace amc
