#include "receivergen.h"

#include <cmath>
#include <cstring>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>

#include <functional>
#include <memory>

#include "../lib/bsdf_host.h"
#include "../lib/cli.h"
#include "../lib/resources.h"
#include "../lib/sampling.h"

namespace amc {

Json receivergenParameters(const ReceivergenOptions& o) {
    Json p = {{"width", o.width}, {"height", o.height}, {"spp", o.spp}, {"max_specular", o.maxSpecular}, {"seed", o.seed}};
    if (o.cropWidth > 0) p["crop"] = {o.cropX, o.cropY, o.cropWidth, o.cropHeight};  // absent without: the same ids as before
    return p;
}

void resolveImageSize(const Scene& s, ReceivergenOptions& o) {
    float aspect = s.camera.aspect > 0 ? s.camera.aspect : 4.0f / 3.0f;
    if (o.width == 0 && o.height == 0 && s.filmWidth > 0 && s.filmHeight > 0) {
        o.width = uint32_t(s.filmWidth);
        o.height = uint32_t(s.filmHeight);
    }
    if (o.width == 0 && o.height == 0) o.width = 640;
    if (o.height == 0) o.height = std::max(1u, uint32_t(std::lround(o.width / aspect)));
    if (o.width == 0) o.width = std::max(1u, uint32_t(std::lround(o.height * aspect)));
}

namespace {

// The receiver of pixel (x, y) of the o.width x o.height image, stored as pixel `pixel` (its
// index in the file's image: the crop's, when there is one). Its random numbers follow from its
// place in the whole image, so that a crop holds the whole image's receivers.
AmcReceiver tracePixelSample(const Scene& s, const ReceivergenOptions& o, uint32_t k, uint32_t x, uint32_t y, uint32_t sample,
                             uint32_t pixel) {
    AmcReceiver r;
    memset(&r, 0, sizeof r);
    r.pixel = pixel;
    r.sample = sample;
    Rng rng(o.seed, (uint64_t(y) * o.width + x) * o.spp + sample);
    float u = (x + (float(sample % k) + 0.5f) / float(k)) / float(o.width);
    float v = (y + (float(sample / k) + 0.5f) / float(k)) / float(o.height);
    const Camera& c = s.camera;
    float aspect = float(o.width) / float(o.height);
    glm::vec3 dir, origin;
    if (c.orthographic) {  // parallel rays from the image's point on the camera's plane
        dir = c.forward;
        origin = c.position + (2 * u - 1) * c.ymag * aspect * c.right + (1 - 2 * v) * c.ymag * c.up;
    } else {
        float th = std::tan(0.5f * c.yfov);
        dir = glm::normalize(c.forward + (2 * u - 1) * th * aspect * c.right + (1 - 2 * v) * th * c.up);
        origin = c.position;
    }
    glm::vec3 originNormal(0.0f);
    glm::vec3 throughput(1.0f), emission(0.0f), medium(0.0f);  // medium: the absorption where the ray runs
    for (int bounce = 0; bounce <= o.maxSpecular; ++bounce) {
        glm::vec3 start = glm::dot(originNormal, originNormal) > 0 ? s.offset(origin, originNormal, dir) : origin;
        Hit h = s.intersect(start, dir);
        if (!h.valid) {  // leaves the scene: the environments' light
            emission += throughput * s.environmentRadiance(dir);
            break;
        }
        absorb(throughput, medium, h.t);
        SurfacePoint sp = s.surface(h.triangle, h.u, h.v);
        glm::vec3 wo = -dir;
        emission += throughput * s.emitted(sp, wo);
        if (isDeltaSurface(sp)) {
            dir = deltaBounce(wo, sp.geomNormal, sp.albedo, sp.transmission, sp.ior, rng.uniform(), throughput);
            medium = mediumAfter(wo, dir, sp.geomNormal, sp.attenuation, medium);
            origin = sp.position;
            originNormal = sp.geomNormal;
            continue;
        }
        glm::vec3 ng, ns;
        normalsToward(sp, wo, ng, ns);
        store3(r.pos, sp.position);
        store3(r.normal, ns);
        store3(r.geomNormal, ng);
        store3(r.wo, wo);
        store3(r.albedo, sp.albedo);
        r.roughness = sp.roughness;
        r.metallic = sp.metallic;
        r.specular = sp.specular;
        store3(r.throughput, throughput);
        store3(r.emission, emission);
        return r;
    }
    // Missed the scene (the sky seen), or too many specular bounces: a background receiver that keeps the emission seen.
    r.flags = AMC_RCV_BACKGROUND;
    store3(r.pos, origin);
    store3(r.wo, -dir);
    store3(r.emission, emission);
    return r;
}

}  // namespace

ReceiverHeader receiverHeader(const Scene& s, ReceivergenOptions& o) {
    resolveImageSize(s, o);
    uint32_t k = uint32_t(std::lround(std::sqrt(double(o.spp))));
    if (o.spp == 0 || k * k != o.spp) throw UsageError("--spp must be a perfect square (1, 4, 9, 16, ...)");
    if (!s.hasCamera) throw IoError(s.path, "no camera");
    const bool crop = o.cropWidth > 0 || o.cropHeight > 0;
    if (crop && (o.cropWidth == 0 || o.cropHeight == 0 || uint64_t(o.cropX) + o.cropWidth > o.width ||
                 uint64_t(o.cropY) + o.cropHeight > o.height))
        throw UsageError("--crop " + std::to_string(o.cropX) + " " + std::to_string(o.cropY) + " " + std::to_string(o.cropWidth) +
                         " " + std::to_string(o.cropHeight) + " does not lie inside the " + std::to_string(o.width) + " x " +
                         std::to_string(o.height) + " image (X Y WIDTH HEIGHT, in pixels from the top left; WIDTH and HEIGHT at least 1)");
    ReceiverHeader f;
    f.width = crop ? o.cropWidth : o.width;
    f.height = crop ? o.cropHeight : o.height;
    if (uint64_t(f.width) * f.height * o.spp > (uint64_t(1) << 31)) throw UsageError("too many receivers (width x height x spp above 2^31)");
    if (crop) f.frameWidth = o.width, f.frameHeight = o.height, f.cropX = o.cropX, f.cropY = o.cropY;
    f.spp = o.spp;
    f.sceneId = s.id;
    f.sceneCenter = {s.sphereCenter.x, s.sphereCenter.y, s.sphereCenter.z};
    f.sceneRadius = s.sphereRadius;
    Json params = receivergenParameters(o);
    params["camera"] = s.camera.name;
    std::vector<InputRef> inputs = {{"scene", s.id}};
    f.info.id = lineageId(Kind::Receivers, params, inputIds(inputs));
    f.info.meta = makeMeta("receivergen", params, inputs);
    return f;
}

void traceReceivers(const Scene& s, const ReceiverHeader& h, const ReceivergenOptions& o,
                    const std::function<void(const AmcReceiver*, size_t)>& sink) {
    const uint32_t k = uint32_t(std::lround(std::sqrt(double(h.spp))));
    const uint64_t total = uint64_t(h.width) * h.height * h.spp, perRow = uint64_t(h.width) * h.spp;
    const uint64_t blocks = (total + kReceiverBlock - 1) / kReceiverBlock;
    Progress progress("camera rays", total);
    // Blocks in file order: each traced by every thread, handed to sink in order while the next
    // ones are traced. A receiver depends on its pixel and sample alone, so the blocks, and their
    // order, change nothing but the memory held.
    uint64_t next = 0;
    // At most kInFlight blocks are in the pipeline at once, so that block b may reuse the buffer
    // of block b - kInFlight, done by then: the buffers' pages are touched once.
    constexpr size_t kInFlight = 3;
    std::vector<AmcReceiver> buffers[kInFlight];
    tbb::parallel_pipeline(
        kInFlight,
        tbb::make_filter<void, uint64_t>(tbb::filter_mode::serial_in_order,
                                         [&](tbb::flow_control& fc) -> uint64_t {
                                             if (next < blocks) return next++;
                                             fc.stop();
                                             return 0;
                                         }) &
            tbb::make_filter<uint64_t, uint64_t>(
                tbb::filter_mode::parallel,
                [&](uint64_t b) {
                    const uint64_t first = b * kReceiverBlock, n = std::min<uint64_t>(kReceiverBlock, total - first);
                    std::vector<AmcReceiver>& block = buffers[b % kInFlight];
                    block.resize(n);
                    tbb::parallel_for(tbb::blocked_range<uint64_t>(0, n, 256), [&](const tbb::blocked_range<uint64_t>& range) {
                        for (uint64_t q = range.begin(); q < range.end(); ++q) {
                            const uint64_t i = first + q;
                            const uint32_t x = uint32_t(i % perRow / h.spp), y = uint32_t(i / perRow);
                            block[q] = tracePixelSample(s, o, k, h.cropX + x, h.cropY + y, uint32_t(i % h.spp), y * h.width + x);
                        }
                    });
                    return b;
                }) &
            tbb::make_filter<uint64_t, void>(tbb::filter_mode::serial_in_order, [&](uint64_t b) {
                const std::vector<AmcReceiver>& block = buffers[b % kInFlight];
                sink(block.data(), block.size());
                progress.add(block.size());
            }));
    progress.done();
}

ReceiverFile generateReceivers(const Scene& s, const ReceivergenOptions& opt) {
    ReceivergenOptions o = opt;
    ReceiverFile f;
    static_cast<ReceiverHeader&>(f) = receiverHeader(s, o);
    const size_t total = size_t(f.width) * f.height * f.spp;
    requireMemory(double(total) * sizeof(AmcReceiver), "--width x --height x --spp receivers");
    reserveOnHugePages(f.receivers, total);
    traceReceivers(s, f, o, [&](const AmcReceiver* r, size_t n) { f.receivers.insert(f.receivers.end(), r, r + n); });
    return f;
}

ReceiverHeader writeGeneratedReceivers(const Scene& s, const ReceivergenOptions& opt, const std::string& path) {
    ReceivergenOptions o = opt;
    const ReceiverHeader h = receiverHeader(s, o);
    const uint64_t count = uint64_t(h.width) * h.height * h.spp;
    requireDisk(double(count) * sizeof(AmcReceiver), path, "--width x --height x --spp receivers");
    ReceiverWriter w(path, h, count);
    traceReceivers(s, h, o, [&](const AmcReceiver* r, size_t n) { w.write(r, n); });
    w.finish();
    return h;
}

}  // namespace amc
