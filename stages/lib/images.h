// Float RGB images decoded from a file's bytes, for every reader of images: the scene's
// environment textures (scene.cpp) and combine's and inspect's readImage. OpenEXR through its
// own library, everything else through stb_image; not through OpenImageIO, whose hundreds of
// libraries cost every program that links it 0.2-0.3 s and 130 MB at start.
#pragma once

#include <string>
#include <vector>

namespace amc {

struct DecodedImage {
    int width = 0, height = 0;
    std::vector<float> rgb;  // 3 floats a pixel, row 0 at the top
    // 8- or 16-bit values, read as v / 255 or v / 65535 (sRGB-encoded where the format says so,
    // as PNG and JPEG do); false for OpenEXR and Radiance HDR, which hold linear floats.
    bool encoded = false;
    // OpenEXR's windows: the pixels are its data window, from (dataX, dataY), inside the display
    // window of displayWidth x displayHeight from (displayX, displayY). Elsewhere the data window
    // is the display window, from (0, 0).
    int dataX = 0, dataY = 0, displayX = 0, displayY = 0, displayWidth = 0, displayHeight = 0;
};

// bytes: a file's contents; exr: read them as OpenEXR (R, G and B by name where any of them is
// there, a missing one reading 0; else a grey Y in all three; else the first three channels in
// the file's order), otherwise as any image stb_image reads (PNG, JPEG, HDR, BMP, GIF, PSD, PNM,
// TGA; grey in all three). Throws std::runtime_error with the reason, on one line.
DecodedImage decodeImage(const std::string& name, const std::string& bytes, bool exr);

}  // namespace amc
