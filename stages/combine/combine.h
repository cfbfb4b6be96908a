// combine: pixels from receivers and their radiance.
#pragma once

#include <string>
#include <vector>

#include "../../formats/files.h"

namespace amc {

struct Image {
    uint32_t width = 0, height = 0;
    std::vector<float> rgb;  // linear, row-major, 3 floats a pixel
};

// Pixel = mean over its samples of (throughput x radiance + emission seen).
Image combineImage(const ReceiverFile& receivers, const RadianceFile& radiance);

// Linear float RGB EXR; attributes become header attributes "amc:<key>".
void writeExr(const std::string& path, const Image& img, const Json& attributes);
// sRGB PNG, clamped, after scaling by 2^exposure.
void writePng(const std::string& path, const Image& img, float exposure);
Image readImage(const std::string& path);  // any format OpenImageIO reads, as linear RGB

}  // namespace amc
