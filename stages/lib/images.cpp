#include "images.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <stb_image.h>

namespace amc {

namespace {

// A file's bytes, in memory, as OpenEXR reads a stream.
class MemoryStream : public Imf::IStream {
public:
    MemoryStream(const std::string& name, const std::string& bytes) : Imf::IStream(name.c_str()), b_(bytes) {}
    bool read(char c[], int n) override {
        if (n < 0 || uint64_t(n) > b_.size() - at_) throw std::runtime_error("unexpected end of file");
        memcpy(c, b_.data() + at_, size_t(n));
        at_ += uint64_t(n);
        return at_ < b_.size();
    }
    uint64_t tellg() override { return at_; }
    void seekg(uint64_t pos) override { at_ = std::min<uint64_t>(pos, b_.size()); }
private:
    const std::string& b_;
    uint64_t at_ = 0;
};

void decodeExr(const std::string& name, const std::string& bytes, DecodedImage& d) {
    MemoryStream stream(name, bytes);
    Imf::InputFile in(stream, 1);
    const Imath::Box2i dw = in.header().dataWindow(), disp = in.header().displayWindow();
    d.width = dw.max.x - dw.min.x + 1;
    d.height = dw.max.y - dw.min.y + 1;
    if (d.width <= 0 || d.height <= 0) throw std::runtime_error("no pixels");
    d.dataX = dw.min.x, d.dataY = dw.min.y;
    d.displayX = disp.min.x, d.displayY = disp.min.y;
    d.displayWidth = disp.max.x - disp.min.x + 1, d.displayHeight = disp.max.y - disp.min.y + 1;
    const Imf::ChannelList& ch = in.header().channels();
    std::vector<std::string> names = {"R", "G", "B"};
    if (!ch.findChannel("R") && !ch.findChannel("G") && !ch.findChannel("B")) {
        if (ch.findChannel("Y")) names = {"Y"};
        else {
            names.clear();
            for (auto it = ch.begin(); it != ch.end() && names.size() < 3; ++it) names.push_back(it.name());
            if (names.size() < 3) throw std::runtime_error("fewer than 3 channels, and none of R, G, B or Y");
        }
    }
    d.rgb.assign(size_t(d.width) * d.height * 3, 0.0f);
    Imf::FrameBuffer fb;
    const size_t xs = 3 * sizeof(float), ys = xs * size_t(d.width);
    char* base = reinterpret_cast<char*>(d.rgb.data()) - ptrdiff_t(dw.min.x) * ptrdiff_t(xs) - ptrdiff_t(dw.min.y) * ptrdiff_t(ys);
    for (size_t k = 0; k < names.size(); ++k) fb.insert(names[k], Imf::Slice(Imf::FLOAT, base + k * sizeof(float), xs, ys, 1, 1, 0.0));
    in.setFrameBuffer(fb);
    in.readPixels(dw.min.y, dw.max.y);
    if (names.size() == 1)
        for (size_t p = 0; p < d.rgb.size(); p += 3) d.rgb[p + 1] = d.rgb[p + 2] = d.rgb[p];
}

void decodeStb(const std::string& bytes, DecodedImage& d) {
    if (bytes.size() > size_t(std::numeric_limits<int>::max())) throw std::runtime_error("larger than 2 GiB");
    const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
    const int size = int(bytes.size());
    int w = 0, h = 0, n = 0;
    if (stbi_is_hdr_from_memory(data, size)) {
        float* p = stbi_loadf_from_memory(data, size, &w, &h, &n, 3);
        if (!p) throw std::runtime_error(stbi_failure_reason());
        d.rgb.assign(p, p + size_t(w) * h * 3);
        stbi_image_free(p);
    } else {
        stbi_us* p = stbi_load_16_from_memory(data, size, &w, &h, &n, 3);
        if (!p) throw std::runtime_error(stbi_failure_reason());
        d.rgb.resize(size_t(w) * h * 3);
        for (size_t k = 0; k < d.rgb.size(); ++k) d.rgb[k] = p[k] / 65535.0f;
        stbi_image_free(p);
        d.encoded = true;
    }
    if (w <= 0 || h <= 0) throw std::runtime_error("no pixels");
    d.width = w, d.height = h;
    d.displayWidth = w, d.displayHeight = h;
}

}  // namespace

DecodedImage decodeImage(const std::string& name, const std::string& bytes, bool exr) {
    DecodedImage d;
    try {
        if (exr) decodeExr(name, bytes, d);
        else decodeStb(bytes, d);
    } catch (const std::exception& e) {
        std::string why = e.what();
        std::replace(why.begin(), why.end(), '\n', ' ');
        throw std::runtime_error(why);
    }
    return d;
}

}  // namespace amc
