#include "combine.h"

#include <cmath>
#include <cstdio>
#include <unistd.h>

#include <OpenImageIO/imageio.h>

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

// Writes through a temporary file beside the target, renamed at the end.
void writeImage(const std::string& path, const OIIO::ImageSpec& spec, const void* data, OIIO::TypeDesc type) {
    std::string ext = path.substr(path.find_last_of('.') == std::string::npos ? path.size() : path.find_last_of('.'));
    std::string tmp = path + ".tmp." + std::to_string(getpid()) + ext;
    const TemporaryOutput guard(tmp);
    auto out = OIIO::ImageOutput::create(path);
    if (!out) throw IoError(path, "cannot write this image format: " + OIIO::geterror());
    if (!out->open(tmp, spec)) throw IoError(path, "cannot create: " + out->geterror());
    bool ok = out->write_image(type, data);
    ok = out->close() && ok;
    if (!ok) {
        unlink(tmp.c_str());
        throw IoError(path, "write failed: " + out->geterror());
    }
    if (rename(tmp.c_str(), path.c_str()) != 0) {
        unlink(tmp.c_str());
        throw IoError(path, "cannot rename temporary file");
    }
}

}  // namespace

void writeExr(const std::string& path, const Image& img, const Json& attributes) {
    const size_t extra = img.extraNames.size(), channels = 3 + extra, pixels = size_t(img.width) * img.height;
    if (img.extra.size() != pixels * extra) throw std::logic_error("writeExr: extra channels of the wrong size");
    OIIO::ImageSpec spec(int(img.width), int(img.height), int(channels), OIIO::TypeDesc::FLOAT);
    std::vector<float> interleaved;
    if (extra > 0) {
        spec.channelnames = {"R", "G", "B"};
        spec.channelnames.insert(spec.channelnames.end(), img.extraNames.begin(), img.extraNames.end());
        interleaved.resize(pixels * channels);
        for (size_t p = 0; p < pixels; ++p) {
            std::copy_n(&img.rgb[p * 3], 3, &interleaved[p * channels]);
            std::copy_n(&img.extra[p * extra], extra, &interleaved[p * channels + 3]);
        }
    }
    if (img.window()) {
        spec.x = int(img.x), spec.y = int(img.y);
        spec.full_x = 0, spec.full_y = 0, spec.full_width = int(img.frameWidth), spec.full_height = int(img.frameHeight);
    }
    spec.attribute("compression", "zip");
    spec.attribute("Software", "amc " AMC_VERSION);
    spec.attribute("DateTime", "");  // no wall-clock date: the same inputs give the same file
    for (auto it = attributes.begin(); it != attributes.end(); ++it) {
        std::string key = "amc:" + it.key();
        const Json& v = it.value();
        if (v.is_number_integer()) spec.attribute(key, int(v.get<int64_t>()));
        else if (v.is_number()) spec.attribute(key, v.get<float>());
        else if (v.is_string()) spec.attribute(key, v.get<std::string>());
        else spec.attribute(key, v.dump());
    }
    writeImage(path, spec, extra > 0 ? interleaved.data() : img.rgb.data(), OIIO::TypeDesc::FLOAT);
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
    OIIO::ImageSpec spec(int(img.width), int(img.height), 3, OIIO::TypeDesc::UINT8);
    writeImage(path, spec, px.data(), OIIO::TypeDesc::UINT8);
}

void writeRgb8(const std::string& path, uint32_t width, uint32_t height, const std::vector<uint8_t>& rgb) {
    OIIO::ImageSpec spec(int(width), int(height), 3, OIIO::TypeDesc::UINT8);
    writeImage(path, spec, rgb.data(), OIIO::TypeDesc::UINT8);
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

Image readImage(const std::string& path) {
    auto in = OIIO::ImageInput::open(path);
    if (!in) throw IoError(path, "cannot read image: " + OIIO::geterror());
    const OIIO::ImageSpec& spec = in->spec();
    if (spec.nchannels < 3) throw IoError(path, "image has fewer than 3 channels");
    Image img;
    img.width = uint32_t(spec.width);
    img.height = uint32_t(spec.height);
    if (spec.x != spec.full_x || spec.y != spec.full_y || spec.width != spec.full_width || spec.height != spec.full_height) {
        if (spec.full_x != 0 || spec.full_y != 0 || spec.x < 0 || spec.y < 0 || spec.full_width < 1 || spec.full_height < 1 ||
            int64_t(spec.x) + spec.width > spec.full_width || int64_t(spec.y) + spec.height > spec.full_height)
            throw IoError(path, "its data window does not lie inside a display window from (0, 0)");
        img.x = uint32_t(spec.x), img.y = uint32_t(spec.y);
        img.frameWidth = uint32_t(spec.full_width), img.frameHeight = uint32_t(spec.full_height);
    }
    std::vector<float> all(size_t(spec.width) * spec.height * spec.nchannels);
    if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, all.data())) throw IoError(path, "cannot read image: " + in->geterror());
    // R, G and B by name where the file has them all (an EXR with further channels), else the first three.
    int at[3] = {spec.channelindex("R"), spec.channelindex("G"), spec.channelindex("B")};
    if (at[0] < 0 || at[1] < 0 || at[2] < 0) at[0] = 0, at[1] = 1, at[2] = 2;
    img.rgb.resize(size_t(spec.width) * spec.height * 3);
    for (size_t p = 0; p < size_t(spec.width) * spec.height; ++p)
        for (int c = 0; c < 3; ++c) img.rgb[p * 3 + c] = all[p * spec.nchannels + at[c]];
    return img;
}

}  // namespace amc
