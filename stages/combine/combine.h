// combine: pixels from receivers and their radiance.
#pragma once

#include <string>
#include <vector>

#include "../../formats/files.h"

namespace amc {

struct Image {
    uint32_t width = 0, height = 0;
    std::vector<float> rgb;  // linear, row-major, 3 floats a pixel
    // A window of a larger image (a crop's receivers; an EXR's data window inside its display
    // window): the pixels start at (x, y) of a frameWidth x frameHeight frame. frameWidth 0: the
    // image is the whole frame.
    uint32_t x = 0, y = 0, frameWidth = 0, frameHeight = 0;
    bool window() const { return frameWidth > 0; }
    // Further channels of the EXR after R, G, B (combine --aovs): extraNames.size() floats a pixel.
    std::vector<std::string> extraNames;
    std::vector<float> extra;
};

// Pixel = mean over its samples of (throughput x radiance + emission seen).
Image combineImage(const ReceiverPixels& receivers, const RadianceFile& radiance);
Image combineImage(const ReceiverFile& receivers, const RadianceFile& radiance);  // the same, of a file read in full

// The receivers' attributes as img's extra channels (combine --aovs), each the mean over the
// pixel's samples, a background sample counting 0: albedo.{R,G,B} (the path's throughput times
// the base colour it reached), N.{X,Y,Z} (the shading normal, toward the viewer), P.{X,Y,Z} (the
// position), emission.{R,G,B} (the emission seen along the camera path, part of R, G, B too) and
// coverage (the share of the samples that reached a surface).
void addAovs(Image& img, const ReceiverFile& receivers);

// Linear float RGB EXR; attributes become header attributes "amc:<key>". A window's pixels are
// the file's data window inside a display window of its frame.
void writeExr(const std::string& path, const Image& img, const Json& attributes);
// A linear value as an 8-bit sRGB code, clamped to [0, 1].
uint8_t srgbByte(float linear);
// sRGB PNG, clamped, after scaling by 2^exposure.
void writePng(const std::string& path, const Image& img, float exposure);
// An image as float RGB: OpenEXR (R, G, B by name; else Y; else its first three channels; a
// data window inside a display window from (0, 0) gives x, y and the frame), or what stb_image
// reads (PNG, JPEG, HDR, BMP, GIF, PSD, PNM, TGA: 8-bit values as v / 255, 16-bit as v / 65535,
// HDR as they are, grey in all three). Anything else is an IoError naming path.
Image readImage(const std::string& path);
// What an image file's header says (inspect IMAGE): its format ("openexr", "png", "jpeg", "hdr",
// ... from its first bytes), size, channel names, pixel type ("float", "half", "uint" for an
// EXR's channels, several joined by ","; "uint8", "uint16" or "float" otherwise), its window, and
// an EXR's Software attribute and its "amc:" attributes (their names without the prefix).
struct ImageInfo {
    std::string format, pixelType;
    uint32_t width = 0, height = 0;
    std::vector<std::string> channels;
    uint32_t x = 0, y = 0, frameWidth = 0, frameHeight = 0;  // frameWidth 0: no window
    Json attributes = Json::object();
};
ImageInfo describeImage(const std::string& path);
// Whether the file begins as an image readImage reads (or, for TGA, is named so).
bool looksLikeImage(const std::string& path);
// Refuses (UsageError), before any work, an image output whose name the writers cannot take:
// with exr, a name ending in .exr (writeExr) passes; with eightBit, one ending in .png, .jpg,
// .jpeg, .bmp or .tga (writeRgb8, writePng); inspect --diff-image writes either.
void requireImageName(const std::string& path, bool exr, bool eightBit);
// 8-bit RGB pixels, row-major, written as they are (no transfer curve), in the format the
// extension names (.png, .jpg, .bmp, .tga); through a temporary file renamed at the end.
void writeRgb8(const std::string& path, uint32_t width, uint32_t height, const std::vector<uint8_t>& rgb);

// An image against a reference, as the paper measures it.
struct ImageError {
    double rmse = 0;      // RMSE of the images raised to 1/2.2 (negative values clamped to 0)
    double relMse = 0;    // mean over pixels and channels of (a - b)^2 / (b^2 + 0.01), linear values
    double maxError = 0;  // largest |a - b| of one channel, linear
    double meanError = 0; // mean |a - b|, linear
};
ImageError compareImages(const Image& image, const Image& reference);  // sizes must match
// The part of `whole` that `window` covers: its own pixels when the two are the same size, else
// those of window's place in the frame, when window is a window of a frame of whole's size (or
// of whole's own frame) and lies inside whole. Anything else is an IoError naming wholePath.
Image windowOf(const Image& whole, const Image& window, const std::string& wholePath, const std::string& windowPath);
// |a^(1/2.2) - b^(1/2.2)| per channel: the error the RMSE measures.
Image differenceImage(const Image& image, const Image& reference);

}  // namespace amc
