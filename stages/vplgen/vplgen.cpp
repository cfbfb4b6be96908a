#include "vplgen.h"

#include <algorithm>
#include <atomic>
#include <cstring>

#include <tbb/parallel_for.h>

#include "../../kernels/estimator.h"
#include "../lib/bsdf_host.h"
#include "../lib/cli.h"
#include "../lib/resources.h"
#include "../lib/sampling.h"

namespace amc {

namespace {

// Emitters: emissive triangles (one entry per emitting side), punctual lights and
// environments, picked in proportion to their flux.
enum class EmitterType { Triangle, Punctual, Environment };
struct Emitter {
    EmitterType type;
    uint32_t index;  // triangle, light or environment
    float side;      // +1 front face, -1 back face (double-sided emitters)
};

// Directions from an environment (README "Environments and directional lights"): a texel in proportion to the largest
// luminance its bilinear lookup reads (the texel and its eight neighbours, so that no direction
// with light has no density) times its solid angle, then a point of the texel uniformly in
// (u, v); a constant environment, uniformly over the sphere.
struct EnvironmentSampler {
    Distribution1D texels;
    glm::dvec3 integral{0.0};  // the radiance's integral over the sphere (texel by texel)
    // A direction toward the sky and its density (per steradian); 0 where there is none.
    glm::vec3 sample(const Environment& e, float u0, float u1, float u2, float& pdf) const {
        const Texture& t = e.texture;
        if (t.width == 0) {
            pdf = float(1.0 / (4 * 3.14159265358979));
            return sampleUniformSphere(u1, u2);
        }
        const size_t k = texels.sample(u0);
        const glm::vec2 uv((float(k % size_t(t.width)) + u1) / float(t.width), (float(k / size_t(t.width)) + u2) / float(t.height));
        const double st = std::sin(3.14159265358979 * double(uv.y));
        pdf = st > 1e-7 ? float(texels.pmf(k) * double(t.width) * t.height / (2 * 3.14159265358979 * 3.14159265358979 * st)) : 0.0f;
        return e.direction(uv);
    }
};

EnvironmentSampler environmentSampler(const Environment& e) {
    EnvironmentSampler s;
    const Texture& t = e.texture;
    const double pi = 3.14159265358979;
    if (t.width == 0) {
        s.integral = glm::dvec3(e.emission) * (4 * pi);
        return s;
    }
    const int W = t.width, H = t.height;
    std::vector<double> lum(size_t(W) * H), w(size_t(W) * H);
    for (size_t p = 0; p < lum.size(); ++p) lum[p] = luminance(e.emission * glm::vec3(t.texels[p]));
    for (int y = 0; y < H; ++y) {
        const double band = (std::cos(pi * y / H) - std::cos(pi * (y + 1) / H)) * 2 * pi / W;  // a texel's solid angle
        for (int x = 0; x < W; ++x) {
            double most = 0;
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx)
                    most = std::max(most, lum[size_t(std::clamp(y + dy, 0, H - 1)) * W + size_t((x + dx + W) % W)]);
            w[size_t(y) * W + x] = most * band;
            s.integral += glm::dvec3(e.emission * glm::vec3(t.texels[size_t(y) * W + x])) * band;
        }
    }
    s.texels = Distribution1D(w);
    return s;
}

// Mean emitted radiance of a triangle: exact without a texture, 16 stratified samples with one.
glm::vec3 meanEmission(const Scene& s, uint32_t tri) {
    const Material& m = s.materials[s.triMaterial[tri]];
    if (m.emissiveTexture < 0) return m.emission;
    glm::vec3 sum(0.0f);
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            glm::vec2 b = sampleTriangle((i + 0.5f) / 4, (j + 0.5f) / 4);
            sum += s.surface(tri, b.x, b.y).emission;
        }
    return sum / 16.0f;
}

float coneSolidAngle(float cosOuter) { return 6.28318530718f * (1.0f - cosOuter); }

struct EmitterSet {
    std::vector<Emitter> list;
    std::vector<glm::dvec3> flux;
    Distribution1D dist;
    std::vector<EnvironmentSampler> environments;  // one per scene environment
};

// How far out a distant light's point light lies: this many scene radii from the scene's
// centre, so that its direction varies by under 1e-4 radians over the scene and its 1/d^2 by
// under 0.02 % from its value at the centre.
constexpr float kDistantLight = 1e4f;

// Light from infinitely far away in direction w (unit, toward the light) of irradiance E across
// the scene (divided by the emitter's probability already): its VPL, a point light far out along
// w whose I / d^2 over the scene is E (README "Environments and directional lights"), and its path's start: along -w
// from a uniform point of the bounding sphere's disc across w, just outside the sphere, carrying
// E pi R^2 (L cos / (pdf_A pdf_w p_e), pdf_A = 1 / (pi R^2)).
void distantLight(const Scene& s, glm::vec3 w, glm::vec3 E, Rng& rng, std::vector<AmcVpl>& out, glm::vec3& origin, glm::vec3& dir,
                  glm::vec3& beta) {
    const float R = s.sphereRadius, D = kDistantLight * R;
    AmcVpl v;
    memset(&v, 0, sizeof v);
    v.kind = AMC_VPL_DISTANT;
    store3(v.pos, s.sphereCenter + D * w);
    store3(v.power, E * (D * D));
    out.push_back(v);
    const glm::vec2 disc = sampleUniformDisc(rng.uniform(), rng.uniform());
    origin = s.sphereCenter + R * (1.001f * w + frameToWorld(glm::vec3(disc.x, disc.y, 0.0f), w));
    dir = -w;
    beta = E * (3.14159265f * R * R);
}

EmitterSet buildEmitters(const Scene& s) {
    EmitterSet e;
    std::vector<double> w;
    for (uint32_t t : s.emissiveTriangles) {
        double area = s.triangleArea(t);
        if (!(area > 0)) continue;
        glm::dvec3 f = glm::dvec3(meanEmission(s, t)) * area * 3.14159265358979;
        int sides = s.materials[s.triMaterial[t]].doubleSided ? 2 : 1;
        for (int k = 0; k < sides; ++k) {
            e.list.push_back({EmitterType::Triangle, t, k == 0 ? 1.0f : -1.0f});
            e.flux.push_back(f);
            w.push_back(luminance(glm::vec3(f)));
        }
    }
    const double disc = 3.14159265358979 * double(s.sphereRadius) * s.sphereRadius;
    for (uint32_t i = 0; i < s.lights.size(); ++i) {
        const PunctualLight& L = s.lights[i];
        double omega = L.type == PunctualType::Point ? 4 * 3.14159265358979 : coneSolidAngle(L.cosOuter);
        // spots: an upper bound, the falloff is sampled; directional lights: their irradiance
        // through the disc of the bounding sphere
        glm::dvec3 f = glm::dvec3(L.intensity) * (L.type == PunctualType::Directional ? disc : omega);
        e.list.push_back({EmitterType::Punctual, i, 1.0f});
        e.flux.push_back(f);
        w.push_back(luminance(glm::vec3(f)));
    }
    // An environment's flux into the scene: through the disc of the bounding sphere, pi R^2 times
    // the radiance's integral over the sphere of directions.
    for (uint32_t i = 0; i < s.environments.size(); ++i) {
        e.environments.push_back(environmentSampler(s.environments[i]));
        glm::dvec3 f = e.environments.back().integral * disc;
        e.list.push_back({EmitterType::Environment, i, 1.0f});
        e.flux.push_back(f);
        w.push_back(luminance(glm::vec3(f)));
    }
    e.dist = Distribution1D(w);
    return e;
}

// One light path; its VPLs are appended to out with unnormalised power (divided by the path count later).
void tracePath(const Scene& s, const EmitterSet& em, const VplgenOptions& o, uint64_t pathIndex, std::vector<AmcVpl>& out) {
    Rng rng(o.seed, pathIndex);
    size_t ei = em.dist.sample(rng.uniform());
    const Emitter& e = em.list[ei];
    float pe = float(em.dist.pmf(ei));
    AmcVpl v;
    memset(&v, 0, sizeof v);
    glm::vec3 origin, dir, beta, originNormal(0.0f);  // no normal: the path does not leave a surface
    if (e.type == EmitterType::Environment) {
        // A direction w toward the sky, whose light L(w) / pdf(w) is a distant light's irradiance.
        const Environment& env = s.environments[e.index];
        float pdf = 0;
        glm::vec3 w = em.environments[e.index].sample(env, rng.uniform(), rng.uniform(), rng.uniform(), pdf);
        glm::vec3 L = env.radiance(w);
        if (!(pdf > 0) || !(std::max({L.x, L.y, L.z}) > 0)) return;
        distantLight(s, w, L / (pdf * pe), rng, out, origin, dir, beta);
    } else if (e.type == EmitterType::Punctual && s.lights[e.index].type == PunctualType::Directional) {
        const PunctualLight& L = s.lights[e.index];
        distantLight(s, -L.direction, L.intensity / pe, rng, out, origin, dir, beta);
    } else if (e.type == EmitterType::Triangle) {
        glm::vec2 b = sampleTriangle(rng.uniform(), rng.uniform());
        // An alpha-masked emitter emits where its surface exists: a point in a hole starts no
        // path (the emitter's flux, and so the estimate, counts the whole triangle).
        if (!s.opaqueAt(e.index, b.x, b.y)) return;
        SurfacePoint sp = s.surface(e.index, b.x, b.y);
        glm::vec3 n = sp.geomNormal * e.side;
        glm::vec3 P = sp.emission * (3.14159265f * s.triangleArea(e.index) / pe);
        v.kind = AMC_VPL_AREA;
        store3(v.pos, sp.position);
        store3(v.normal, n);
        store3(v.power, P);
        store3(v.win, n);
        store3(v.albedo, sp.albedo);
        v.roughness = sp.roughness;
        v.metallic = sp.metallic;
        v.specular = sp.specular;
        out.push_back(v);
        origin = sp.position;
        originNormal = n;
        dir = sampleCosineHemisphere(n, rng.uniform(), rng.uniform());
        beta = P;  // L cos / (pdf_A pdf_w) = L pi A / p_e
    } else {
        const PunctualLight& L = s.lights[e.index];
        v.kind = L.type == PunctualType::Point ? AMC_VPL_POINT : AMC_VPL_SPOT;
        store3(v.pos, L.position);
        store3(v.normal, L.type == PunctualType::Spot ? L.direction : glm::vec3(0.0f));
        store3(v.power, L.intensity / pe);
        v.cosInner = L.cosInner;
        v.cosOuter = L.cosOuter;
        out.push_back(v);
        origin = L.position;
        if (L.type == PunctualType::Point) {
            dir = sampleUniformSphere(rng.uniform(), rng.uniform());
            beta = L.intensity * (4.0f * 3.14159265f / pe);
        } else {
            dir = sampleUniformCone(L.direction, L.cosOuter, rng.uniform(), rng.uniform());
            float fall = amcSpotFalloff(glm::dot(dir, L.direction), L.cosInner, L.cosOuter);
            beta = L.intensity * (fall * coneSolidAngle(L.cosOuter) / pe);
        }
    }
    int depth = 0;
    const int maxVertices = 4 * o.maxDepth + 16;  // delta bounces included
    glm::vec3 medium(0.0f);  // the absorption where the path runs (inside a KHR_materials_volume glass)
    for (int vertex = 0; vertex < maxVertices && depth + 1 < o.maxDepth; ++vertex) {
        glm::vec3 start = glm::dot(originNormal, originNormal) > 0 ? s.offset(origin, originNormal, dir) : origin;
        Hit h = s.intersect(start, dir);
        if (!h.valid) break;
        absorb(beta, medium, h.t);
        SurfacePoint sp = s.surface(h.triangle, h.u, h.v);
        glm::vec3 win = -dir;
        if (isDeltaSurface(sp)) {
            dir = deltaBounce(win, sp.geomNormal, sp.albedo, sp.transmission, sp.ior, rng.uniform(), beta);
            medium = mediumAfter(win, dir, sp.geomNormal, sp.attenuation, medium);
            origin = sp.position;
            originNormal = sp.geomNormal;
            continue;
        }
        glm::vec3 ng, ns;
        normalsToward(sp, win, ng, ns);
        ++depth;
        memset(&v, 0, sizeof v);
        v.kind = AMC_VPL_SURFACE;
        v.depth = uint32_t(depth);
        store3(v.pos, sp.position);
        store3(v.normal, ns);
        store3(v.power, beta);
        store3(v.win, win);
        store3(v.albedo, sp.albedo);
        v.roughness = sp.roughness;
        v.metallic = sp.metallic;
        v.specular = sp.specular;
        out.push_back(v);
        if (depth + 1 >= o.maxDepth) break;
        AmcMaterial m = makeMaterial(sp.albedo, sp.roughness, sp.metallic, sp.specular);
        AmcV3 wi;
        float pdf = amcBsdfSample(m, toC(ns), toC(win), rng.uniform(), rng.uniform(), rng.uniform(), &wi);
        if (!(pdf > 0)) break;
        glm::vec3 nd = toGlm(wi);
        if (glm::dot(nd, ng) <= 0) break;  // below the geometric surface
        glm::vec3 f = toGlm(amcBsdfEval(m, toC(ns), toC(win), wi));
        beta *= f * (std::fabs(glm::dot(nd, ns)) / pdf);
        // Russian roulette after the first bounce.
        float q = std::min(0.95f, std::max({sp.albedo.x, sp.albedo.y, sp.albedo.z}));
        if (rng.uniform() >= q) break;
        beta /= q;
        if (!(std::max({beta.x, beta.y, beta.z}) > 0) || !std::isfinite(beta.x + beta.y + beta.z)) break;
        origin = sp.position;
        originNormal = ng;
        dir = nd;
    }
}

// d_min from probe rays around a subset of the VPLs (README "Clamping").
float clampDistance(const Scene& s, const std::vector<AmcVpl>& vpls, const VplgenOptions& o, double* meanNear, double* meanFar) {
    *meanNear = *meanFar = 0;
    if (o.clamping <= 0 || vpls.empty()) return 0.0f;
    uint32_t n = uint32_t(std::min<size_t>(vpls.size(), o.probeVpls));
    std::vector<double> nearD(n, -1), farD(n, -1);
    tbb::parallel_for(uint32_t(0), n, [&](uint32_t k) {
        size_t idx = size_t(k) * vpls.size() / n;
        const AmcVpl& v = vpls[idx];
        Rng rng(o.seed ^ 0x636c616d70ull, idx);
        glm::vec3 p = load3(v.pos), nrm = load3(v.normal);
        if (v.kind == AMC_VPL_DISTANT) return;  // far outside the scene: its distances are no VPL's
        bool oriented = v.kind == AMC_VPL_AREA || v.kind == AMC_VPL_SURFACE;
        float lo = 1e30f, hi = -1.0f;
        for (int r = 0; r < o.probeRays; ++r) {
            glm::vec3 d = oriented ? sampleCosineHemisphere(nrm, rng.uniform(), rng.uniform()) : sampleUniformSphere(rng.uniform(), rng.uniform());
            Hit h = s.intersect(oriented ? s.offset(p, nrm, d) : p, d);
            if (!h.valid) continue;
            lo = std::min(lo, h.t);
            hi = std::max(hi, h.t);
        }
        if (hi >= 0) {
            nearD[k] = lo;
            farD[k] = hi;
        }
    });
    double sn = 0, sf = 0;
    size_t c = 0;
    for (uint32_t k = 0; k < n; ++k)
        if (farD[k] >= 0) {
            sn += nearD[k];
            sf += farD[k];
            ++c;
        }
    if (!c) return 0.0f;
    sn /= double(c);
    sf /= double(c);
    *meanNear = sn;
    *meanFar = sf;
    return float(sn + o.clamping * (sf - sn));
}

}  // namespace

Json vplgenParameters(const VplgenOptions& o) {
    Json p = {{"count", o.count}, {"max_depth", o.maxDepth}, {"clamping", o.clamping}, {"seed", o.seed},
              {"probe_rays", o.probeRays}, {"probe_vpls", o.probeVpls}};
    if (o.minDepth > 0) p["min_depth"] = o.minDepth;  // absent at 0: the same ids as before
    return p;
}

glm::dvec3 emittedPower(const Scene& scene) {
    EmitterSet e = buildEmitters(scene);
    glm::dvec3 sum(0.0);
    for (const auto& f : e.flux) sum += f;
    return sum;
}

VplFile generateVpls(const Scene& scene, const VplgenOptions& o) {
    if (o.count == 0) throw UsageError("--count must be at least 1");
    if (o.maxDepth < 1) throw UsageError("--max-depth must be at least 1");
    if (o.minDepth < 0 || o.minDepth >= o.maxDepth)
        throw UsageError("--min-depth " + std::to_string(o.minDepth) + " leaves no VPL: it must be below --max-depth (" +
                         std::to_string(o.maxDepth) + ")");
    requireMemory(double(o.count) * sizeof(AmcVpl) * 2.2, "--count VPLs");
    EmitterSet em = buildEmitters(scene);
    if (em.dist.total() <= 0) throw IoError(scene.path, "the light sources emit no power");
    std::vector<AmcVpl> vpls;
    vpls.reserve(o.count);
    uint64_t paths = 0;
    Progress progress("light paths", o.count);
    // Batches of paths traced in parallel, each path with its own random stream, concatenated in
    // path order: the result is the same on any thread count.
    while (vpls.size() < o.count) {
        double perPath = paths ? double(vpls.size()) / double(paths) : 1.0;
        uint64_t batch = std::max<uint64_t>(256, uint64_t(double(o.count - vpls.size()) / std::max(perPath, 0.05) * 1.05));
        batch = std::min<uint64_t>(batch, 1u << 22);
        std::vector<std::vector<AmcVpl>> per(batch);
        tbb::parallel_for(uint64_t(0), batch, [&](uint64_t i) {
            tracePath(scene, em, o, paths + i, per[i]);
            if (o.minDepth > 0)  // the path's shallower VPLs left out; the path still counts
                per[i].erase(std::remove_if(per[i].begin(), per[i].end(), [&](const AmcVpl& v) { return int(v.depth) < o.minDepth; }),
                             per[i].end());
        });
        for (uint64_t i = 0; i < batch && vpls.size() < o.count; ++i) {
            ++paths;
            size_t take = std::min<size_t>(per[i].size(), o.count - vpls.size());
            vpls.insert(vpls.end(), per[i].begin(), per[i].begin() + take);
            progress.add(take);
        }
        if (paths > 1000 * o.count + 1000000)
            throw IoError(scene.path, o.minDepth > 0 ? "light paths leave no VPLs at depth " + std::to_string(o.minDepth) + " or deeper"
                                                     : std::string("light paths leave no VPLs (is every emitter facing away from all geometry?)"));
    }
    progress.done();
    float inv = 1.0f / float(paths);
    for (auto& v : vpls)
        for (float& p : v.power) p *= inv;
    VplFile f;
    f.sceneId = scene.id;
    f.paths = paths;
    double meanNear, meanFar;
    f.clampDistance = clampDistance(scene, vpls, o, &meanNear, &meanFar);
    f.vpls = std::move(vpls);
    Json params = vplgenParameters(o);
    std::vector<InputRef> inputs = {{"scene", scene.id}};
    f.info.id = lineageId(Kind::Vpls, params, inputIds(inputs));
    f.info.meta = makeMeta("vplgen", params, inputs);
    f.info.meta["clamp_mean_near"] = meanNear;
    f.info.meta["clamp_mean_far"] = meanFar;
    return f;
}

}  // namespace amc
