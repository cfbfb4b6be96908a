#include "combine.h"

#include "../lib/cli.h"
#include "../lib/images.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <sstream>
#include <set>
#include <cstdio>
#include <unistd.h>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfDoubleAttribute.h>
#include <OpenEXR/IexBaseExc.h>
#include <stb_image.h>
#include <stb_image_write.h>

namespace amc {

Image combineImage(const ReceiverFile& rcv, const RadianceFile& rad) { return combineImage(receiverPixels(rcv), rad); }

Image combineImage(const ReceiverPixels& rcv, const RadianceFile& rad) {
    if (rad.radiance.size() != rcv.pixels.size())
        throw IoError(rad.info.name, "holds " + std::to_string(rad.radiance.size()) + " radiance values for " +
                                         std::to_string(rcv.pixels.size()) + " receivers");
    Image img;
    img.width = rcv.width;
    img.height = rcv.height;
    if (rcv.cropped()) img.x = rcv.cropX, img.y = rcv.cropY, img.frameWidth = rcv.frameWidth, img.frameHeight = rcv.frameHeight;
    img.rgb.assign(size_t(img.width) * img.height * 3, 0.0f);
    std::vector<double> acc(img.rgb.size(), 0.0);
    for (size_t i = 0; i < rcv.pixels.size(); ++i) {
        const ReceiverPixel& r = rcv.pixels[i];
        size_t p = size_t(r.pixel) * 3;
        for (int c = 0; c < 3; ++c) acc[p + c] += double(r.throughput[c]) * rad.radiance[i][c] + r.emission[c];
    }
    for (size_t k = 0; k < acc.size(); ++k) img.rgb[k] = float(acc[k] / rcv.spp);
    return img;
}

void addAovs(Image& img, const ReceiverFile& rcv) {
    static const char* const kNames[] = {"albedo.R", "albedo.G", "albedo.B", "N.X", "N.Y", "N.Z", "P.X", "P.Y",
                                         "P.Z", "emission.R", "emission.G", "emission.B", "coverage"};
    constexpr size_t n = sizeof kNames / sizeof kNames[0];
    if (size_t(img.width) * img.height != size_t(rcv.width) * rcv.height) throw std::logic_error("addAovs: the image is not the receivers'");
    std::vector<double> acc(size_t(img.width) * img.height * n, 0.0);
    for (const AmcReceiver& r : rcv.receivers) {
        double* a = &acc[size_t(r.pixel) * n];
        for (int c = 0; c < 3; ++c) a[9 + c] += r.emission[c];
        if (r.flags & AMC_RCV_BACKGROUND) continue;
        for (int c = 0; c < 3; ++c) {
            a[c] += double(r.throughput[c]) * r.albedo[c];
            a[3 + c] += r.normal[c];
            a[6 + c] += r.pos[c];
        }
        a[12] += 1;
    }
    img.extraNames.assign(kNames, kNames + n);
    img.extra.resize(acc.size());
    for (size_t k = 0; k < acc.size(); ++k) img.extra[k] = float(acc[k] / rcv.spp);
}

namespace {

std::string extensionOf(const std::string& path) {
    const size_t dot = path.find_last_of('.'), slash = path.find_last_of('/');
    std::string e = dot == std::string::npos || (slash != std::string::npos && dot < slash) ? "" : path.substr(dot);
    for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
    return e;
}

bool eightBitExtension(const std::string& e) { return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".bmp" || e == ".tga"; }

// Writes through a temporary file beside the target (its extension kept), renamed at the end;
// write(tmp) writes the file and throws on failure.
void writeThroughTemporary(const std::string& path, const std::function<void(const std::string&)>& write) {
    const std::string tmp = path + ".tmp." + std::to_string(getpid()) + extensionOf(path);
    const TemporaryOutput guard(tmp);
    try {
        write(tmp);
    } catch (...) {
        unlink(tmp.c_str());
        throw;
    }
    if (rename(tmp.c_str(), path.c_str()) != 0) {
        unlink(tmp.c_str());
        throw IoError(path, "cannot rename temporary file");
    }
}

// 8-bit RGB through stb_image_write, in the format the extension names.
void writeRgb8File(const std::string& path, uint32_t width, uint32_t height, const uint8_t* rgb) {
    const std::string ext = extensionOf(path);
    if (!eightBitExtension(ext)) throw IoError(path, "an 8-bit image's name must end in .png, .jpg, .bmp or .tga");
    writeThroughTemporary(path, [&](const std::string& tmp) {
        const int w = int(width), h = int(height);
        const int ok = ext == ".png"   ? stbi_write_png(tmp.c_str(), w, h, 3, rgb, w * 3)
                       : ext == ".bmp" ? stbi_write_bmp(tmp.c_str(), w, h, 3, rgb)
                       : ext == ".tga" ? stbi_write_tga(tmp.c_str(), w, h, 3, rgb)
                                       : stbi_write_jpg(tmp.c_str(), w, h, 3, rgb, 95);
        if (!ok) throw IoError(path, std::string("write failed: ") + strerror(errno));
    });
}

}  // namespace

void requireImageName(const std::string& path, bool exr, bool eightBit) {
    const std::string e = extensionOf(path);
    if ((exr && e == ".exr") || (eightBit && eightBitExtension(e))) return;
    throw UsageError(path + ": " + (exr && eightBit ? "an image's name must end in .exr, .png, .jpg, .bmp or .tga"
                                    : exr          ? "an EXR image's name must end in .exr"
                                                   : "an 8-bit image's name must end in .png, .jpg, .bmp or .tga"));
}

void writeExr(const std::string& path, const Image& img, const Json& attributes) {
    const size_t extra = img.extraNames.size(), channels = 3 + extra, pixels = size_t(img.width) * img.height;
    if (img.extra.size() != pixels * extra) throw std::logic_error("writeExr: extra channels of the wrong size");
    if (extensionOf(path) != ".exr") throw IoError(path, "an EXR image's name must end in .exr");
    const int x0 = int(img.x), y0 = int(img.y);
    const Imath::Box2i data(Imath::V2i(x0, y0), Imath::V2i(x0 + int(img.width) - 1, y0 + int(img.height) - 1));
    const Imath::Box2i display = img.window() ? Imath::Box2i(Imath::V2i(0, 0), Imath::V2i(int(img.frameWidth) - 1, int(img.frameHeight) - 1)) : data;
    Imf::Header header(display, data);
    header.compression() = Imf::ZIP_COMPRESSION;
    header.insert("Software", Imf::StringAttribute("amc " AMC_VERSION));  // no date: the same inputs give the same file
    for (auto it = attributes.begin(); it != attributes.end(); ++it) {
        const std::string key = "amc:" + it.key();
        const Json& v = it.value();
        if (v.is_number_integer()) header.insert(key, Imf::IntAttribute(int(v.get<int64_t>())));
        else if (v.is_number()) header.insert(key, Imf::FloatAttribute(v.get<float>()));
        else if (v.is_string()) header.insert(key, Imf::StringAttribute(v.get<std::string>()));
        else header.insert(key, Imf::StringAttribute(v.dump()));
    }
    std::vector<std::string> names = {"R", "G", "B"};
    names.insert(names.end(), img.extraNames.begin(), img.extraNames.end());
    for (const std::string& n : names) header.channels().insert(n, Imf::Channel(Imf::FLOAT));
    writeThroughTemporary(path, [&](const std::string& tmp) {
        try {
            Imf::FrameBuffer fb;
            // Slices' base pointers are those of pixel (0, 0) of the display window.
            const ptrdiff_t origin = ptrdiff_t(y0) * ptrdiff_t(img.width) + x0;
            for (size_t c = 0; c < channels; ++c) {
                const bool rgb = c < 3;
                const float* base = rgb ? img.rgb.data() + c : img.extra.data() + (c - 3);
                const size_t stride = rgb ? 3 : extra;
                fb.insert(names[c], Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(base - origin * ptrdiff_t(stride))),
                                               sizeof(float) * stride, sizeof(float) * stride * img.width));
            }
            Imf::OutputFile out(tmp.c_str(), header);
            out.setFrameBuffer(fb);
            out.writePixels(int(img.height));
        } catch (const Iex::BaseExc& e) {
            throw IoError(path, std::string("write failed: ") + e.what());
        }
    });
}

uint8_t srgbByte(float linear) {
    float c = std::min(std::max(linear, 0.0f), 1.0f);
    float s = c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
    return uint8_t(std::lround(s * 255.0f));
}

void writePng(const std::string& path, const Image& img, float exposure) {
    float scale = std::exp2(exposure);
    std::vector<uint8_t> px(img.rgb.size());
    for (size_t i = 0; i < px.size(); ++i) px[i] = srgbByte(img.rgb[i] * scale);
    writeRgb8File(path, img.width, img.height, px.data());
}

void writeRgb8(const std::string& path, uint32_t width, uint32_t height, const std::vector<uint8_t>& rgb) {
    if (rgb.size() != size_t(width) * height * 3) throw std::logic_error("writeRgb8: not width x height x 3 bytes");
    writeRgb8File(path, width, height, rgb.data());
}

Image windowOf(const Image& whole, const Image& window, const std::string& wholePath, const std::string& windowPath) {
    if (whole.width == window.width && whole.height == window.height) return whole;
    const uint32_t fw = whole.window() ? whole.frameWidth : whole.width, fh = whole.window() ? whole.frameHeight : whole.height;
    const auto size = [](uint32_t w, uint32_t h) { return std::to_string(w) + "x" + std::to_string(h); };
    if (!window.window() || window.frameWidth != fw || window.frameHeight != fh)
        throw IoError(wholePath, "is " + size(whole.width, whole.height) + ", " + windowPath + " is " + size(window.width, window.height) +
                                     (window.window() ? " of a " + size(window.frameWidth, window.frameHeight) + " frame" : ""));
    if (window.x < whole.x || window.y < whole.y || window.x + window.width > whole.x + whole.width ||
        window.y + window.height > whole.y + whole.height)
        throw IoError(wholePath, "does not hold all of " + windowPath + "'s window (" + size(window.width, window.height) + " at " +
                                     std::to_string(window.x) + ", " + std::to_string(window.y) + ")");
    Image w = window;
    for (uint32_t y = 0; y < w.height; ++y)
        for (uint32_t x = 0; x < w.width; ++x)
            for (int c = 0; c < 3; ++c)
                w.rgb[(size_t(y) * w.width + x) * 3 + c] =
                    whole.rgb[(size_t(window.y - whole.y + y) * whole.width + (window.x - whole.x + x)) * 3 + c];
    return w;
}

static double gammaOf(float v) { return std::pow(std::max(0.0, double(v)), 1.0 / 2.2); }

ImageError compareImages(const Image& a, const Image& b) {
    if (a.width != b.width || a.height != b.height) throw std::invalid_argument("images of different sizes");
    ImageError e;
    double se = 0, rel = 0, abs = 0;
    for (size_t i = 0; i < a.rgb.size(); ++i) {
        double g = gammaOf(a.rgb[i]) - gammaOf(b.rgb[i]);
        double d = double(a.rgb[i]) - double(b.rgb[i]);
        se += g * g;
        rel += d * d / (double(b.rgb[i]) * b.rgb[i] + 0.01);
        abs += std::fabs(d);
        e.maxError = std::max(e.maxError, std::fabs(d));
    }
    double n = a.rgb.empty() ? 1.0 : double(a.rgb.size());
    e.rmse = std::sqrt(se / n);
    e.relMse = rel / n;
    e.meanError = abs / n;
    return e;
}

Image differenceImage(const Image& a, const Image& b) {
    if (a.width != b.width || a.height != b.height) throw std::invalid_argument("images of different sizes");
    Image d = a;
    for (size_t i = 0; i < d.rgb.size(); ++i) d.rgb[i] = float(std::fabs(gammaOf(a.rgb[i]) - gammaOf(b.rgb[i])));
    return d;
}

namespace {

enum class ImageFormat { None, Exr, Png, Jpeg, Hdr, Bmp, Gif, Psd, Pnm, Tga };

// The format an image file's first bytes (or, for TGA, which has no signature, its name) say.
ImageFormat formatOf(const std::string& path) {
    FILE* f = fopen(path.c_str(), "rb");
    if (!f) return ImageFormat::None;
    unsigned char b[4] = {};
    const size_t n = fread(b, 1, 4, f);
    fclose(f);
    if (n == 4 && b[0] == 0x76 && b[1] == 0x2f && b[2] == 0x31 && b[3] == 0x01) return ImageFormat::Exr;
    if (n == 4 && b[0] == 0x89 && b[1] == 'P' && b[2] == 'N' && b[3] == 'G') return ImageFormat::Png;
    if (n >= 3 && b[0] == 0xff && b[1] == 0xd8 && b[2] == 0xff) return ImageFormat::Jpeg;
    if (n >= 2 && b[0] == '#' && b[1] == '?') return ImageFormat::Hdr;
    if (n >= 2 && b[0] == 'B' && b[1] == 'M') return ImageFormat::Bmp;
    if (n == 4 && b[0] == 'G' && b[1] == 'I' && b[2] == 'F' && b[3] == '8') return ImageFormat::Gif;
    if (n == 4 && b[0] == '8' && b[1] == 'B' && b[2] == 'P' && b[3] == 'S') return ImageFormat::Psd;
    if (n >= 2 && b[0] == 'P' && (b[1] == '5' || b[1] == '6')) return ImageFormat::Pnm;
    if (extensionOf(path) == ".tga") return ImageFormat::Tga;
    return ImageFormat::None;
}

const char* formatName(ImageFormat f) {
    switch (f) {
    case ImageFormat::Exr: return "openexr";
    case ImageFormat::Png: return "png";
    case ImageFormat::Jpeg: return "jpeg";
    case ImageFormat::Hdr: return "hdr";
    case ImageFormat::Bmp: return "bmp";
    case ImageFormat::Gif: return "gif";
    case ImageFormat::Psd: return "psd";
    case ImageFormat::Pnm: return "pnm";
    case ImageFormat::Tga: return "tga";
    case ImageFormat::None: break;
    }
    return "none";
}

[[noreturn]] void notAnImage(const std::string& path) {
    FILE* f = fopen(path.c_str(), "rb");
    if (!f) throw IoError(path, std::string("cannot open: ") + strerror(errno));
    fclose(f);
    throw IoError(path, "cannot read image: not OpenEXR, nor an image stb_image reads (PNG, JPEG, HDR, BMP, GIF, PSD, PNM, TGA)");
}

// Runs read (of path, an EXR): OpenEXR's exceptions become one line naming path.
template <class F> void readingExr(const std::string& path, F&& read) {
    try {
        read();
    } catch (const IoError&) {
        throw;
    } catch (const std::exception& e) {
        std::string why = e.what();
        std::replace(why.begin(), why.end(), '\n', ' ');
        throw IoError(path, "cannot read image: " + why);
    }
}

// An EXR's windows in Image's terms (x, y, frame), checked: the data window (w x h from (dx,
// dy)) inside a display window from (0, 0); false when the two are the same.
bool exrWindow(const std::string& path, int dx, int dy, int w, int h, int displayX, int displayY, int displayW, int displayH,
               uint32_t& x, uint32_t& y, uint32_t& fw, uint32_t& fh) {
    if (w <= 0 || h <= 0) throw IoError(path, "its data window holds no pixel");
    if (dx == displayX && dy == displayY && w == displayW && h == displayH) return false;
    if (displayX != 0 || displayY != 0 || dx < 0 || dy < 0 || int64_t(dx) + w > displayW || int64_t(dy) + h > displayH)
        throw IoError(path, "its data window does not lie inside a display window from (0, 0)");
    x = uint32_t(dx), y = uint32_t(dy);
    fw = uint32_t(displayW), fh = uint32_t(displayH);
    return true;
}

}  // namespace

Image readImage(const std::string& path) {
    const ImageFormat format = formatOf(path);
    if (format == ImageFormat::None) notAnImage(path);
    std::ifstream in(path, std::ios::binary);
    std::ostringstream bytes;
    bytes << in.rdbuf();
    if (!in) throw IoError(path, std::string("cannot read: ") + strerror(errno));
    DecodedImage d;
    try {
        d = decodeImage(path, bytes.str(), format == ImageFormat::Exr);
    } catch (const std::exception& e) {
        throw IoError(path, std::string("cannot read image: ") + e.what());
    }
    Image img;
    exrWindow(path, d.dataX, d.dataY, d.width, d.height, d.displayX, d.displayY, d.displayWidth, d.displayHeight, img.x, img.y,
              img.frameWidth, img.frameHeight);
    img.width = uint32_t(d.width), img.height = uint32_t(d.height);
    img.rgb = std::move(d.rgb);
    return img;
}

bool looksLikeImage(const std::string& path) { return formatOf(path) != ImageFormat::None; }

ImageInfo describeImage(const std::string& path) {
    const ImageFormat format = formatOf(path);
    if (format == ImageFormat::None) notAnImage(path);
    ImageInfo info;
    info.format = formatName(format);
    if (format == ImageFormat::Exr) {
        readingExr(path, [&] {
            Imf::InputFile in(path.c_str());
            const Imf::Header& h = in.header();
            const Imath::Box2i dw = h.dataWindow(), disp = h.displayWindow();
            exrWindow(path, dw.min.x, dw.min.y, dw.max.x - dw.min.x + 1, dw.max.y - dw.min.y + 1, disp.min.x, disp.min.y,
                      disp.max.x - disp.min.x + 1, disp.max.y - disp.min.y + 1, info.x, info.y, info.frameWidth, info.frameHeight);
            info.width = uint32_t(dw.max.x - dw.min.x + 1), info.height = uint32_t(dw.max.y - dw.min.y + 1);
            std::set<std::string> types;
            for (auto it = h.channels().begin(); it != h.channels().end(); ++it) {
                info.channels.push_back(it.name());
                const Imf::PixelType t = it.channel().type;
                types.insert(t == Imf::HALF ? "half" : t == Imf::FLOAT ? "float" : "uint");
            }
            for (const std::string& t : types) info.pixelType += (info.pixelType.empty() ? "" : ",") + t;
            // R, G, B and A first, as viewers list them; the others in the file's (alphabetical) order.
            std::stable_sort(info.channels.begin(), info.channels.end(), [](const std::string& a, const std::string& b) {
                static const std::string order = "RGBA";
                auto rank = [](const std::string& c) { return c.size() == 1 && order.find(c[0]) != std::string::npos ? order.find(c[0]) : order.size(); };
                return rank(a) < rank(b);
            });
            for (auto it = h.begin(); it != h.end(); ++it) {
                const std::string name = it.name();
                if (name.rfind("amc:", 0) != 0 && name != "Software") continue;
                const std::string key = name.rfind("amc:", 0) == 0 ? name.substr(4) : name;
                if (auto* a = dynamic_cast<const Imf::StringAttribute*>(&it.attribute())) info.attributes[key] = a->value();
                else if (auto* i = dynamic_cast<const Imf::IntAttribute*>(&it.attribute())) info.attributes[key] = i->value();
                else if (auto* f = dynamic_cast<const Imf::FloatAttribute*>(&it.attribute())) {
                    char digits[32];  // the float's own digits, not its double's
                    snprintf(digits, sizeof digits, "%.7g", double(f->value()));
                    info.attributes[key] = std::strtod(digits, nullptr);
                } else if (auto* d = dynamic_cast<const Imf::DoubleAttribute*>(&it.attribute())) info.attributes[key] = d->value();
            }
        });
        return info;
    }
    int w = 0, h = 0, n = 0;
    if (!stbi_info(path.c_str(), &w, &h, &n)) throw IoError(path, std::string("cannot read image: ") + stbi_failure_reason());
    info.width = uint32_t(w), info.height = uint32_t(h);
    static const std::vector<std::string> kChannels[] = {{"Y"}, {"Y", "A"}, {"R", "G", "B"}, {"R", "G", "B", "A"}};
    info.channels = kChannels[std::min(std::max(n, 1), 4) - 1];
    info.pixelType = stbi_is_hdr(path.c_str()) ? "float" : stbi_is_16_bit(path.c_str()) ? "uint16" : "uint8";
    return info;
}

}  // namespace amc
