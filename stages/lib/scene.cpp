#include "scene.h"

#include <algorithm>
#include <cstdio>
#include <cstddef>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <sys/stat.h>

#include <embree3/rtcore.h>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <tiny_gltf.h>
#include <xxhash.h>

#include "../../formats/container.h"
#include "bsdf_host.h"
#include "images.h"

namespace amc {

namespace {

[[noreturn]] void sceneError(const std::string& path, const std::string& problem) { throw IoError(path, problem); }

float srgbToLinear(float c) { return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f); }

glm::mat4 nodeMatrix(const tinygltf::Node& n) {
    if (n.matrix.size() == 16) {
        glm::mat4 m;
        for (int i = 0; i < 16; ++i) glm::value_ptr(m)[i] = float(n.matrix[i]);  // column-major in both
        return m;
    }
    glm::mat4 m(1.0f);
    if (n.translation.size() == 3)
        m = glm::translate(m, glm::vec3(float(n.translation[0]), float(n.translation[1]), float(n.translation[2])));
    if (n.rotation.size() == 4) {
        glm::quat q(float(n.rotation[3]), float(n.rotation[0]), float(n.rotation[1]), float(n.rotation[2]));
        m = m * glm::mat4_cast(q);
    }
    if (n.scale.size() == 3) m = glm::scale(m, glm::vec3(float(n.scale[0]), float(n.scale[1]), float(n.scale[2])));
    return m;
}

// Reads accessor elements as floats (positions, normals, UVs), with every bound checked.
class AccessorReader {
public:
    AccessorReader(const std::string& path, const tinygltf::Model& m, int index, int components, const char* what)
        : path_(path), what_(what) {
        if (index < 0 || size_t(index) >= m.accessors.size()) fail("accessor index " + std::to_string(index) + " out of range");
        const tinygltf::Accessor& a = m.accessors[index];
        acc_ = &a;
        count_ = a.count;
        int nc = tinygltf::GetNumComponentsInType(a.type);
        if (nc != components) fail("accessor " + std::to_string(index) + " has " + std::to_string(nc) + " components, expected " + std::to_string(components));
        comps_ = nc;
        ctype_ = a.componentType;
        csize_ = tinygltf::GetComponentSizeInBytes(uint32_t(ctype_));
        if (csize_ <= 0) fail("accessor " + std::to_string(index) + " has an unknown component type");
        const std::string name = "accessor " + std::to_string(index);
        const size_t elem = size_t(csize_) * size_t(comps_);
        if (a.bufferView < 0 && !a.sparse.isSparse) fail(name + " has no buffer view");
        if (a.bufferView >= 0) {
            const tinygltf::BufferView& bv = view(m, a.bufferView, name);
            stride_ = bv.byteStride ? bv.byteStride : elem;
            if (stride_ < elem) fail("buffer view " + std::to_string(a.bufferView) + " stride is smaller than an element");
            base_ = bytes(m, a.bufferView, a.byteOffset, count_ ? uint64_t(stride_) * (count_ - 1) + elem : 0, name);
        }
        if (a.sparse.isSparse) densify(m, a, elem, name);
    }
    AccessorReader(const AccessorReader&) = delete;  // base_ may point into dense_
    AccessorReader& operator=(const AccessorReader&) = delete;
    size_t count() const { return count_; }
    float get(size_t i, int c) const {
        const unsigned char* p = base_ + i * stride_ + size_t(c) * csize_;
        switch (ctype_) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: { float f; memcpy(&f, p, 4); return f; }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return acc_->normalized ? *p / 255.0f : float(*p);
        case TINYGLTF_COMPONENT_TYPE_BYTE: return acc_->normalized ? std::max(int8_t(*p) / 127.0f, -1.0f) : float(int8_t(*p));
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { uint16_t s; memcpy(&s, p, 2); return acc_->normalized ? s / 65535.0f : float(s); }
        case TINYGLTF_COMPONENT_TYPE_SHORT: { int16_t s; memcpy(&s, p, 2); return acc_->normalized ? std::max(s / 32767.0f, -1.0f) : float(s); }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: { uint32_t s; memcpy(&s, p, 4); return float(s); }
        default: fail("unsupported component type");
        }
    }
    uint32_t index(size_t i) const {
        const unsigned char* p = base_ + i * stride_;
        switch (ctype_) {
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return *p;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { uint16_t s; memcpy(&s, p, 2); return s; }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: { uint32_t s; memcpy(&s, p, 4); return s; }
        default: fail("index accessor has a non-integer component type");
        }
    }
    [[noreturn]] void fail(const std::string& problem) const { sceneError(path_, std::string(what_) + ": " + problem); }

private:
    const tinygltf::BufferView& view(const tinygltf::Model& m, int index, const std::string& user) const {
        if (index < 0 || size_t(index) >= m.bufferViews.size()) fail(user + " names buffer view " + std::to_string(index) + ", out of range");
        const tinygltf::BufferView& bv = m.bufferViews[size_t(index)];
        if (bv.buffer < 0 || size_t(bv.buffer) >= m.buffers.size()) fail("buffer view " + std::to_string(index) + " names a missing buffer");
        if (uint64_t(bv.byteOffset) + bv.byteLength > m.buffers[size_t(bv.buffer)].data.size())
            fail("buffer view " + std::to_string(index) + " runs past the end of buffer " + std::to_string(bv.buffer) + " (" +
                 std::to_string(m.buffers[size_t(bv.buffer)].data.size()) + " bytes; buffer missing or short)");
        return bv;
    }
    // The bytes [offset, offset + length) of buffer view `index`, checked to lie inside it.
    const unsigned char* bytes(const tinygltf::Model& m, int index, uint64_t offset, uint64_t length, const std::string& user) const {
        const tinygltf::BufferView& bv = view(m, index, user);
        if (offset + length > bv.byteLength) fail(user + " runs past the end of its buffer view");
        return m.buffers[size_t(bv.buffer)].data.data() + bv.byteOffset + offset;
    }
    // A sparse accessor made dense (glTF 2.0, 3.6.2.3): the elements of its buffer view, or zeros
    // without one, then each sparse index's element replaced by its value (indices strictly
    // increasing, each below count; values tightly packed).
    void densify(const tinygltf::Model& m, const tinygltf::Accessor& a, size_t elem, const std::string& name) {
        const size_t n = size_t(a.sparse.count);
        if (a.sparse.count < 1 || n > count_)
            fail(name + " has a sparse count of " + std::to_string(a.sparse.count) + " (1 to its count, " + std::to_string(count_) + ")");
        dense_.assign(count_ * elem, 0);
        for (size_t i = 0; base_ && i < count_; ++i) memcpy(dense_.data() + i * elem, base_ + i * stride_, elem);
        const int itype = a.sparse.indices.componentType;
        const size_t isize = itype == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ? 1 : itype == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ? 2
                           : itype == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT ? 4 : 0;
        if (isize == 0) fail(name + "'s sparse indices are not unsigned integers");
        const unsigned char* idx = bytes(m, a.sparse.indices.bufferView, uint64_t(std::max(0, a.sparse.indices.byteOffset)), n * isize,
                                         name + "'s sparse indices");
        const unsigned char* val = bytes(m, a.sparse.values.bufferView, uint64_t(std::max(0, a.sparse.values.byteOffset)), n * elem,
                                         name + "'s sparse values");
        uint64_t last = 0;
        for (size_t k = 0; k < n; ++k) {
            uint32_t i = 0;
            memcpy(&i, idx + k * isize, isize);  // little-endian, as glTF's buffers are
            if (i >= count_) fail(name + "'s sparse index " + std::to_string(i) + " is out of range (count " + std::to_string(count_) + ")");
            if (k > 0 && i <= last) fail(name + "'s sparse indices do not strictly increase");
            last = i;
            memcpy(dense_.data() + size_t(i) * elem, val + k * elem, elem);
        }
        base_ = dense_.data();
        stride_ = elem;
    }

    std::string path_;
    const char* what_;
    const tinygltf::Accessor* acc_ = nullptr;
    size_t count_ = 0, stride_ = 0;
    int comps_ = 0, ctype_ = 0, csize_ = 0;
    const unsigned char* base_ = nullptr;
    std::vector<unsigned char> dense_;  // a sparse accessor's elements
};

// A texture reference's KHR_texture_transform, and its texture coordinate set (TEXCOORD_n; the
// extension's texCoord overrides the reference's). Throws "what: problem" through fail.
template <class Fail>
UvTransform uvTransform(const tinygltf::ExtensionMap& ext, int texCoord, int* set, Fail fail) {
    UvTransform t;
    *set = texCoord;
    auto it = ext.find("KHR_texture_transform");
    if (it == ext.end()) return t;
    const tinygltf::Value& o = it->second;
    if (!o.IsObject()) fail("KHR_texture_transform is not an object");
    auto pair = [&](const char* key, glm::vec2 fallback) {
        if (!o.Has(key)) return fallback;
        const tinygltf::Value& v = o.Get(key);
        if (!v.IsArray() || v.ArrayLen() != 2 || !v.Get(0).IsNumber() || !v.Get(1).IsNumber())
            fail(std::string("KHR_texture_transform ") + key + " is not 2 numbers");
        return glm::vec2(float(v.Get(0).GetNumberAsDouble()), float(v.Get(1).GetNumberAsDouble()));
    };
    const glm::vec2 offset = pair("offset", glm::vec2(0.0f)), scale = pair("scale", glm::vec2(1.0f));
    double r = 0;
    if (o.Has("rotation")) {
        if (!o.Get("rotation").IsNumber()) fail("KHR_texture_transform rotation is not a number");
        r = o.Get("rotation").GetNumberAsDouble();
    }
    if (o.Has("texCoord") && o.Get("texCoord").IsInt()) *set = o.Get("texCoord").GetNumberAsInt();
    const float c = float(std::cos(r)), sn = float(std::sin(r));
    t.col0 = scale.x * glm::vec2(c, -sn);
    t.col1 = scale.y * glm::vec2(sn, c);
    t.offset = offset;
    if (!std::isfinite(t.col0.x + t.col0.y + t.col1.x + t.col1.y + t.offset.x + t.offset.y)) fail("KHR_texture_transform holds a non-finite number");
    t.identity = false;
    return t;
}

// The largest coordinate a scene may have (Scene::sphereRadius and the distant lights' distances
// squared stay finite in float).
constexpr double kMaxCoordinate = 1e12;

double extNumber(const tinygltf::ExtensionMap& ext, const char* name, const char* key, double fallback) {
    auto it = ext.find(name);
    if (it == ext.end() || !it->second.IsObject() || !it->second.Has(key)) return fallback;
    const tinygltf::Value& v = it->second.Get(key);
    return v.IsNumber() ? v.GetNumberAsDouble() : fallback;
}

}  // namespace

glm::vec4 Texture::sample(glm::vec2 uv, bool clampV) const {
    float x = uv.x * width - 0.5f, y = uv.y * height - 0.5f;
    float fx = std::floor(x), fy = std::floor(y);
    float ax = x - fx, ay = y - fy;
    auto wrap = [](int i, int n) { int r = i % n; return r < 0 ? r + n : r; };
    int x0 = wrap(int(fx), width), x1 = wrap(int(fx) + 1, width);
    int y0 = clampV ? std::clamp(int(fy), 0, height - 1) : wrap(int(fy), height);
    int y1 = clampV ? std::clamp(int(fy) + 1, 0, height - 1) : wrap(int(fy) + 1, height);
    auto t = [&](int xx, int yy) { return texels[size_t(yy) * width + xx]; };
    return (t(x0, y0) * (1 - ax) + t(x1, y0) * ax) * (1 - ay) + (t(x0, y1) * (1 - ax) + t(x1, y1) * ax) * ay;
}

Scene::~Scene() {
    if (scene_) rtcReleaseScene(static_cast<RTCScene>(scene_));
    if (device_) rtcReleaseDevice(static_cast<RTCDevice>(device_));
}

float Scene::triangleArea(uint32_t tri) const {
    const glm::vec3* p = &positions[3 * size_t(tri)];
    return 0.5f * glm::length(glm::cross(p[1] - p[0], p[2] - p[0]));
}

glm::vec3 Scene::mappedNormal(uint32_t tri, float u, float v, glm::vec3 n) const {
    const Material& m = materials[triMaterial[tri]];
    const size_t b = 3 * size_t(tri);
    const float w = 1.0f - u - v;
    // The tangent: the vertices' TANGENT interpolated, or the direction of increasing u over the
    // triangle, with the handedness that makes cross(N, T) w point toward decreasing v (glTF's
    // v runs down the image, so its bitangent, MikkTSpace's, is -dp/dv).
    glm::vec3 t(0.0f);
    float hand = 1.0f;
    if (!tangents.empty() && tangents[b].w != 0) {
        const glm::vec4 ti = w * tangents[b] + u * tangents[b + 1] + v * tangents[b + 2];
        t = glm::vec3(ti);
        hand = tangents[b].w < 0 ? -1.0f : 1.0f;
    } else {
        const glm::vec3 e1 = positions[b + 1] - positions[b], e2 = positions[b + 2] - positions[b];
        const std::vector<glm::vec2>& t2 = uvSet(m.normalUv.set);  // the normal texture's set
        const glm::vec2 d1 = t2[b + 1] - t2[b], d2 = t2[b + 2] - t2[b];
        const float det = d1.x * d2.y - d2.x * d1.y;
        if (!(std::fabs(det) > 0)) return n;  // no UV layout: no tangent frame
        t = (e1 * d2.y - e2 * d1.y) / det;    // dp/du
        const glm::vec3 dpdv = (e2 * d1.x - e1 * d2.x) / det;
        hand = glm::dot(glm::cross(n, t), -dpdv) < 0 ? -1.0f : 1.0f;
    }
    t -= n * glm::dot(n, t);
    const float lt = glm::length(t);
    if (!(lt > 1e-12f)) return n;
    t /= lt;
    const glm::vec3 bt = glm::cross(n, t) * hand;
    const glm::vec3 c = glm::vec3(textures[m.normalTexture].sample(textureUv(m.normalUv, tri, u, v))) * 2.0f - 1.0f;
    const glm::vec3 mapped = t * (c.x * m.normalScale) + bt * (c.y * m.normalScale) + n * c.z;
    const float l = glm::length(mapped);
    return l > 1e-12f && std::isfinite(l) ? mapped / l : n;
}

SurfacePoint Scene::surface(uint32_t tri, float u, float v) const {
    SurfacePoint s;
    size_t b = 3 * size_t(tri);
    float w = 1.0f - u - v;
    const glm::vec3* p = &positions[b];
    s.triangle = tri;
    s.position = w * p[0] + u * p[1] + v * p[2];
    glm::vec3 ng = glm::cross(p[1] - p[0], p[2] - p[0]);
    float len = glm::length(ng);
    s.geomNormal = len > 0 ? ng / len : glm::vec3(0, 0, 1);
    glm::vec3 ns = w * normals[b] + u * normals[b + 1] + v * normals[b + 2];
    float ln = glm::length(ns);
    s.normal = ln > 1e-12f ? ns / ln : s.geomNormal;
    s.uv = uvAt(tri, u, v);
    const Material& m = materials[triMaterial[tri]];
    if (m.normalTexture >= 0) s.normal = mappedNormal(tri, u, v, s.normal);
    s.albedo = m.baseColor;
    if (m.baseColorTexture >= 0) s.albedo *= glm::vec3(textures[m.baseColorTexture].sample(textureUv(m.baseColorUv, tri, u, v)));
    if (!colors.empty()) s.albedo *= glm::vec3(w * colors[b] + u * colors[b + 1] + v * colors[b + 2]);
    s.roughness = m.roughness;
    s.metallic = m.metallic;
    if (m.metallicRoughnessTexture >= 0) {
        glm::vec4 t = textures[m.metallicRoughnessTexture].sample(textureUv(m.metallicRoughnessUv, tri, u, v));
        s.roughness *= t.g;
        s.metallic *= t.b;
    }
    s.emission = m.emission;
    if (m.emissiveTexture >= 0) s.emission *= glm::vec3(textures[m.emissiveTexture].sample(textureUv(m.emissiveUv, tri, u, v)));
    s.specular = m.specular;
    s.transmission = m.transmission;
    s.ior = m.ior;
    s.attenuation = m.attenuation;
    s.doubleSided = m.doubleSided;
    return s;
}

bool isDeltaSurface(const SurfacePoint& sp) { return isGlass(sp.transmission) || isMirror(sp.metallic, sp.roughness); }

void normalsToward(const SurfacePoint& sp, glm::vec3 w, glm::vec3& ng, glm::vec3& ns) {
    ng = glm::dot(sp.geomNormal, w) < 0 ? -sp.geomNormal : sp.geomNormal;
    ns = glm::dot(sp.normal, w) < 0 ? -sp.normal : sp.normal;
}

glm::vec2 Environment::uv(glm::vec3 w) const {
    glm::vec3 l = glm::transpose(frame) * w;  // frame is a rotation (checked when loaded)
    float u = std::atan2(l.z, l.x) * (0.5f / 3.14159265358979f);
    if (u < 0) u += 1.0f;
    return {u, std::acos(std::clamp(l.y, -1.0f, 1.0f)) * (1.0f / 3.14159265358979f)};
}

glm::vec3 Environment::direction(glm::vec2 t) const {
    const float phi = 2.0f * 3.14159265358979f * t.x, theta = 3.14159265358979f * t.y;
    const float st = std::sin(theta);
    return glm::normalize(frame * glm::vec3(st * std::cos(phi), std::cos(theta), st * std::sin(phi)));
}

glm::vec3 Environment::radiance(glm::vec3 w) const {
    if (textureSkipped) throw std::logic_error("Environment::radiance: the texture of " + textureFile + " was not decoded");
    if (texture.width == 0) return emission;
    return emission * glm::vec3(texture.sample(uv(w), true));  // around in u, clamped at the poles
}

glm::vec3 Scene::environmentRadiance(glm::vec3 w) const {
    glm::vec3 sum(0.0f);
    for (const Environment& e : environments) sum += e.radiance(w);
    return sum;
}

bool Scene::opaqueAt(uint32_t tri, float u, float v) const {
    const Material& m = materials[triMaterial[tri]];
    if (!m.mask) return true;
    float a = m.alpha;
    if (m.baseColorTexture >= 0) a *= textures[m.baseColorTexture].sample(textureUv(m.baseColorUv, tri, u, v)).a;
    if (!colors.empty()) {
        const size_t b = 3 * size_t(tri);
        a *= (1.0f - u - v) * colors[b].a + u * colors[b + 1].a + v * colors[b + 2].a;
    }
    return a >= m.alphaCutoff;
}

glm::vec3 Scene::emitted(const SurfacePoint& sp, glm::vec3 w) const {
    if (sp.doubleSided || glm::dot(sp.geomNormal, w) > 0) return sp.emission;
    return glm::vec3(0.0f);
}

Hit Scene::intersect(glm::vec3 o, glm::vec3 d, float tmax) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    rh.ray.org_x = o.x; rh.ray.org_y = o.y; rh.ray.org_z = o.z;
    rh.ray.dir_x = d.x; rh.ray.dir_y = d.y; rh.ray.dir_z = d.z;
    rh.ray.tnear = 0.0f;
    rh.ray.tfar = tmax;
    rh.ray.mask = 0xffffffffu;
    rh.ray.flags = 0;
    rh.ray.time = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(static_cast<RTCScene>(scene_), &ctx, &rh);
    Hit h;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
    h.valid = true;
    h.t = rh.ray.tfar;
    h.triangle = hitTriangle(rh.hit.geomID, rh.hit.primID);
    h.u = rh.hit.u;
    h.v = rh.hit.v;
    return h;
}

bool Scene::occluded(glm::vec3 o, glm::vec3 d, float tmax) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay r;
    r.org_x = o.x; r.org_y = o.y; r.org_z = o.z;
    r.dir_x = d.x; r.dir_y = d.y; r.dir_z = d.z;
    r.tnear = 0.0f;
    r.tfar = tmax;
    r.mask = 0xffffffffu;
    r.flags = 0;
    r.time = 0;
    rtcOccluded1(static_cast<RTCScene>(scene_), &ctx, &r);
    return r.tfar < 0.0f;
}

bool Scene::visible(glm::vec3 a, glm::vec3 na, glm::vec3 b, glm::vec3 nb) const {
    glm::vec3 org, dir;
    float tfar;
    if (!shadowRay(a, na, b, nb, org, dir, tfar)) return true;
    return !occluded(org, dir, tfar);
}

static_assert(sizeof(Scene::RayPacket16) == sizeof(RTCRay16), "RayPacket16 is RTCRay16");
static_assert(offsetof(Scene::RayPacket16, tfar) == offsetof(RTCRay16, tfar), "RayPacket16.tfar");
static_assert(offsetof(Scene::RayPacket16, flags) == offsetof(RTCRay16, flags), "RayPacket16.flags");
static_assert(offsetof(Scene::RayPacket16, dirX) == offsetof(RTCRay16, dir_x), "RayPacket16.dirX");

void Scene::occluded16(const int* valid, RayPacket16& p) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcOccluded16(valid, static_cast<RTCScene>(scene_), &ctx, reinterpret_cast<RTCRay16*>(&p));
}

void Scene::occludedFirst(size_t m, const int* valid, RayPacket16& p) const {
    if (m > 8) return occluded16(valid, p);
    // Up to 8 rays: Embree's 8-wide packet costs about two thirds of a 16-wide one, whatever the
    // lanes in use, and its results were the 16-wide packet's over all 1.3 billion rays of the
    // Cornell box's full visibility at 800 x 600 (rtcOccluded1, 4-wide packets and 16-wide
    // packets of shuffled rows each differed on one of them; rtcOccluded4 is no cheaper).
    alignas(32) RTCRay8 r;
    alignas(32) int v8[8];
    for (size_t k = 0; k < 8; ++k) {
        v8[k] = k < m ? valid[k] : 0;
        r.org_x[k] = p.orgX[k], r.org_y[k] = p.orgY[k], r.org_z[k] = p.orgZ[k];
        r.dir_x[k] = p.dirX[k], r.dir_y[k] = p.dirY[k], r.dir_z[k] = p.dirZ[k];
        r.tnear[k] = p.tnear[k], r.tfar[k] = p.tfar[k], r.time[k] = p.time[k];
        r.mask[k] = p.mask[k], r.id[k] = p.id[k], r.flags[k] = p.flags[k];
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcOccluded8(v8, static_cast<RTCScene>(scene_), &ctx, &r);
    for (size_t k = 0; k < m; ++k) p.tfar[k] = r.tfar[k];
}

void Scene::occludedBatch(size_t n, const glm::vec3* org, const glm::vec3* dir, const float* tfar, uint8_t* blocked) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    for (size_t base = 0; base < n; base += 16) {
        // Embree requires the packet and its valid mask aligned to 64 bytes.
        alignas(64) RTCRay16 r;
        alignas(64) int valid[16];
        size_t m = std::min<size_t>(16, n - base);
        for (size_t k = 0; k < 16; ++k) {
            size_t i = base + k;
            bool on = k < m && tfar[i] > 0;
            valid[k] = on ? -1 : 0;
            r.org_x[k] = on ? org[i].x : 0; r.org_y[k] = on ? org[i].y : 0; r.org_z[k] = on ? org[i].z : 0;
            r.dir_x[k] = on ? dir[i].x : 0; r.dir_y[k] = on ? dir[i].y : 0; r.dir_z[k] = on ? dir[i].z : 1;
            r.tnear[k] = 0.0f;
            r.tfar[k] = on ? tfar[i] : 0.0f;
            r.time[k] = 0;
            r.mask[k] = 0xffffffffu;
            r.id[k] = 0;
            r.flags[k] = 0;
        }
        rtcOccluded16(valid, static_cast<RTCScene>(scene_), &ctx, &r);
        for (size_t k = 0; k < m; ++k) blocked[base + k] = valid[k] && r.tfar[k] < 0.0f ? 1 : 0;
    }
}

namespace {

// Embree's filter for the geometry of alpha-masked triangles (intersection and occlusion alike):
// a hit where the surface does not exist (Scene::opaqueAt) is rejected, and the ray goes on.
void alphaFilter(const RTCFilterFunctionNArguments* args) {
    const Scene* s = static_cast<const Scene*>(args->geometryUserPtr);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const uint32_t tri = s->hitTriangle(Scene::kMaskedGeometry, RTCHitN_primID(args->hit, args->N, i));
        if (!s->opaqueAt(tri, RTCHitN_u(args->hit, args->N, i), RTCHitN_v(args->hit, args->N, i))) args->valid[i] = 0;
    }
}

}  // namespace

void Scene::buildEmbree() {
    RTCDevice dev = rtcNewDevice(nullptr);
    if (!dev) sceneError(path, "cannot create the Embree device (error " + std::to_string(int(rtcGetDeviceError(nullptr))) + ")");
    device_ = dev;
    RTCScene sc = rtcNewScene(dev);
    scene_ = sc;
    rtcSetSceneBuildQuality(sc, RTC_BUILD_QUALITY_HIGH);
    rtcSetSceneFlags(sc, RTC_SCENE_FLAG_ROBUST);
    // Without a masked triangle: one geometry of every triangle, primitive i triangle i. With
    // some: the others in geometry 0, with no filter (their hits cost what they cost without
    // masks), and the masked ones in geometry kMaskedGeometry, with the filter.
    if (maskedTriangles)
        for (uint32_t t = 0; t < triangleCount(); ++t) geometryTriangles_[masked(t) ? kMaskedGeometry : 0].push_back(t);
    for (unsigned id = 0; id < (maskedTriangles ? 2u : 1u); ++id) {
        const std::vector<uint32_t>& list = geometryTriangles_[id];
        const size_t n = maskedTriangles ? list.size() : triangleCount();
        if (n == 0) continue;
        RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
        auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, 3 * n));
        auto* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, n));
        if (!v || !idx) sceneError(path, "Embree could not allocate the geometry");
        for (size_t k = 0; k < n; ++k) {
            const size_t t = maskedTriangles ? list[k] : k;
            for (size_t c = 0; c < 3; ++c) {
                const glm::vec3& p = positions[3 * t + c];
                v[9 * k + 3 * c] = p.x, v[9 * k + 3 * c + 1] = p.y, v[9 * k + 3 * c + 2] = p.z;
                idx[3 * k + c] = uint32_t(3 * k + c);
            }
        }
        if (id == kMaskedGeometry) {
            rtcSetGeometryUserData(g, this);
            rtcSetGeometryIntersectFilterFunction(g, alphaFilter);
            rtcSetGeometryOccludedFilterFunction(g, alphaFilter);
        }
        rtcCommitGeometry(g);
        rtcAttachGeometryByID(sc, g, id);
        rtcReleaseGeometry(g);
    }
    rtcCommitScene(sc);
    if (rtcGetDeviceError(dev) != RTC_ERROR_NONE) sceneError(path, "Embree failed to build the scene");
}

namespace {

// n finite numbers from a JSON array into out; false when the value is not that.
bool readVec(const tinygltf::Value& v, size_t n, float* out) {
    if (!v.IsArray() || v.ArrayLen() != n) return false;
    for (size_t i = 0; i < n; ++i) {
        if (!v.Get(int(i)).IsNumber()) return false;
        out[i] = float(v.Get(int(i)).GetNumberAsDouble());
        if (!std::isfinite(out[i])) return false;
    }
    return true;
}

// An environment's texture, from its file's bytes: OpenEXR (.exr, linear), Radiance HDR (.hdr,
// linear) or an 8- or 16-bit image stb_image reads (PNG, JPEG, ...: sRGB-encoded). Not through
// OpenImageIO: every stage that loads a scene would load its hundreds of libraries (0.3 s and
// 130 MB at start).
Texture readEnvironmentTexture(const std::string& scenePath, const std::string& file, const std::string& bytes) {
    Texture t;
    const bool exr = file.size() > 4 && (file.compare(file.size() - 4, 4, ".exr") == 0 || file.compare(file.size() - 4, 4, ".EXR") == 0);
    DecodedImage d;
    try {
        d = decodeImage(file, bytes, exr);
    } catch (const std::exception& e) {
        sceneError(scenePath, "environment texture '" + file + "' cannot be read: " + e.what());
    }
    t.width = d.width;
    t.height = d.height;
    const std::vector<float>& rgb = d.rgb;
    const bool srgb = d.encoded;
    t.texels.resize(size_t(t.width) * t.height);
    for (size_t p = 0; p < t.texels.size(); ++p) {
        glm::vec4 c(0.0f, 0.0f, 0.0f, 1.0f);
        for (int k = 0; k < 3; ++k) {
            const float x = rgb[p * 3 + k];
            if (!std::isfinite(x) || x < 0)
                sceneError(scenePath, "environment texture '" + file + "': pixel " + std::to_string(p) + " is negative or not finite");
            c[k] = srgb ? srgbToLinear(x) : x;
        }
        t.texels[p] = c;
    }
    return t;
}

// The scene extras' yocto_environments: [{"emission": [r, g, b], "emission_tex_uri": FILE,
// "frame": [x, y, z axes, origin]}, ...]; emission_tex_uri and frame optional (the frame's origin
// does not matter at infinity).
void loadEnvironments(const std::string& path, const tinygltf::Value& list, Scene& sc, bool decode) {
    const std::string dir = path.find('/') == std::string::npos ? "" : path.substr(0, path.rfind('/') + 1);
    if (!list.IsArray()) sceneError(path, "yocto_environments is not an array");
    for (size_t i = 0; i < list.ArrayLen(); ++i) {
        const tinygltf::Value& e = list.Get(int(i));
        const std::string what = "yocto_environments[" + std::to_string(i) + "]";
        if (!e.IsObject()) sceneError(path, what + " is not an object");
        Environment env;
        if (e.Has("emission") && !readVec(e.Get("emission"), 3, &env.emission.x))
            sceneError(path, what + ".emission is not three finite numbers");
        if (std::min({env.emission.x, env.emission.y, env.emission.z}) < 0) sceneError(path, what + ".emission is negative");
        if (e.Has("frame")) {
            float f[12];
            if (!readVec(e.Get("frame"), 12, f)) sceneError(path, what + ".frame is not twelve finite numbers");
            env.frame = glm::mat3(f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7], f[8]);
            const glm::mat3 g = glm::transpose(env.frame) * env.frame;
            for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b)
                    if (std::fabs(g[a][b] - (a == b ? 1.0f : 0.0f)) > 1e-3f) sceneError(path, what + ".frame is not a rotation");
        }
        if (e.Has("emission_tex_uri")) {
            if (!e.Get("emission_tex_uri").IsString()) sceneError(path, what + ".emission_tex_uri is not a string");
            env.textureFile = dir + e.Get("emission_tex_uri").Get<std::string>();
            // The file's bytes, read once, are part of the scene's content id, decoded or not.
            std::ifstream in(env.textureFile, std::ios::binary);
            if (!in) sceneError(path, "environment texture '" + env.textureFile + "' cannot be read: " + strerror(errno));
            std::stringstream bytes;
            bytes << in.rdbuf();
            const std::string b = bytes.str();
            sc.id = XXH64(b.data(), b.size(), sc.id);
            if (decode) env.texture = readEnvironmentTexture(path, env.textureFile, b);
            env.textureSkipped = !decode;
        } else if (e.Has("emission_tex")) {
            sceneError(path, what + " has an emission_tex but no emission_tex_uri naming its file");
        }
        if (std::max({env.emission.x, env.emission.y, env.emission.z}) > 0) sc.environments.push_back(std::move(env));
    }
}

}  // namespace

std::unique_ptr<Scene> loadScene(const std::string& path, const SceneOptions& opt) {
    std::unique_ptr<Scene> sc(new Scene());
    sc->path = path;
    {
        std::ifstream probe(path, std::ios::binary);
        if (!probe) sceneError(path, std::string("cannot open: ") + strerror(errno));
        struct stat st;
        if (stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) sceneError(path, "is a directory");
    }
    tinygltf::TinyGLTF loader;
    tinygltf::Model m;
    std::string err, warn;
    bool binary = path.size() >= 4 && (path.compare(path.size() - 4, 4, ".glb") == 0 || path.compare(path.size() - 4, 4, ".GLB") == 0);
    bool ok = binary ? loader.LoadBinaryFromFile(&m, &err, &warn, path) : loader.LoadASCIIFromFile(&m, &err, &warn, path);
    if (!ok) {
        std::string e = err.empty() ? "not a valid glTF file" : err;
        std::replace(e.begin(), e.end(), '\n', ' ');
        while (!e.empty() && e.back() == ' ') e.pop_back();
        sceneError(path, e);
    }
    {  // Extensions: one the file requires and this loader does not read is refused; one it only uses gets a warning.
        static const char* const kRead[] = {"KHR_lights_punctual",      "KHR_materials_emissive_strength", "KHR_materials_specular",
                                            "KHR_materials_transmission", "KHR_materials_ior",             "KHR_texture_transform",
                                            "KHR_mesh_quantization",      "KHR_materials_volume"};
        auto read = [](const std::string& e) { return std::find(std::begin(kRead), std::end(kRead), e) != std::end(kRead); };
        std::string required, used;
        for (const std::string& e : m.extensionsRequired)
            if (!read(e)) required += (required.empty() ? "" : ", ") + e;
        if (!required.empty()) sceneError(path, "requires extensions this renderer does not read: " + required);
        for (const std::string& e : m.extensionsUsed)  // EXT_lights_image_based has a warning of its own
            if (!read(e) && e != "EXT_lights_image_based") used += (used.empty() ? "" : ", ") + e;
        if (!used.empty()) sc->warnings.push_back("extensions not read (the scene is rendered without them): " + used);
    }

    // Content id: the file's bytes, the buffers and the decoded images.
    {
        std::ifstream in(path, std::ios::binary);
        std::stringstream ss;
        ss << in.rdbuf();
        std::string bytes = ss.str();
        XXH64_state_t* st = XXH64_createState();
        XXH64_reset(st, 0);
        XXH64_update(st, bytes.data(), bytes.size());
        for (const auto& b : m.buffers) XXH64_update(st, b.data.data(), b.data.size());
        for (const auto& im : m.images) XXH64_update(st, im.image.data(), im.image.size());
        sc->id = XXH64_digest(st);
        XXH64_freeState(st);
    }

    // Textures: decode once to linear float RGBA. Colour textures (base colour, emission) are sRGB.
    std::vector<int> decoded(2 * m.images.size(), -1);  // (image, srgb) -> index into sc->textures
    auto textureRef = [&](int tex, bool srgb) -> int {
        if (tex < 0) return -1;
        if (size_t(tex) >= m.textures.size()) sceneError(path, "texture index " + std::to_string(tex) + " out of range");
        int src = m.textures[tex].source;
        if (src < 0 || size_t(src) >= m.images.size()) sceneError(path, "texture " + std::to_string(tex) + " has no image");
        int& cached = decoded[2 * size_t(src) + (srgb ? 1 : 0)];
        if (cached >= 0) return cached;
        const tinygltf::Image& im = m.images[src];
        if (im.width <= 0 || im.height <= 0 || im.image.empty())
            sceneError(path, "image " + std::to_string(src) + " ('" + im.uri + "') could not be decoded");
        if (im.bits != 8 && im.bits != 16) sceneError(path, "image " + std::to_string(src) + " has " + std::to_string(im.bits) + "-bit channels");
        size_t need = size_t(im.width) * im.height * im.component * (im.bits / 8);
        if (im.image.size() < need) sceneError(path, "image " + std::to_string(src) + " data is short");
        Texture t;
        t.width = im.width;
        t.height = im.height;
        t.texels.resize(size_t(im.width) * im.height);
        // 8-bit values through tables: the same floats as the formulas, without a pow per texel.
        float unit8[256], linear8[256];
        for (int v = 0; v < 256; ++v) unit8[v] = v / 255.0f, linear8[v] = srgbToLinear(unit8[v]);
        for (size_t i = 0; i < t.texels.size(); ++i) {
            float c[4] = {0, 0, 0, 1};
            for (int k = 0; k < im.component && k < 4; ++k) {
                size_t o = (i * im.component + k) * (im.bits / 8);
                if (im.bits == 8) c[k] = srgb && k < 3 ? linear8[im.image[o]] : unit8[im.image[o]];
                else c[k] = (im.image[o] | im.image[o + 1] << 8) / 65535.0f;
            }
            if (im.component < 3) c[1] = c[2] = c[0];
            if (srgb && im.bits != 8)
                for (int k = 0; k < 3; ++k) c[k] = srgbToLinear(c[k]);
            t.texels[i] = glm::vec4(c[0], c[1], c[2], c[3]);
        }
        sc->textures.push_back(std::move(t));
        cached = int(sc->textures.size()) - 1;
        return cached;
    };

    bool secondSet = false;  // some texture reads TEXCOORD_1: every triangle keeps its 3 (Scene::uvs1)
    for (const auto& gm : m.materials) {
        Material mat;
        mat.name = gm.name;
        const auto& pbr = gm.pbrMetallicRoughness;
        if (pbr.baseColorFactor.size() == 4) {
            mat.baseColor = glm::vec3(float(pbr.baseColorFactor[0]), float(pbr.baseColorFactor[1]), float(pbr.baseColorFactor[2]));
            mat.alpha = float(pbr.baseColorFactor[3]);
        }
        const std::string materialName = "material '" + (gm.name.empty() ? std::to_string(sc->materials.size()) : gm.name) + "'";
        if (gm.alphaMode == "MASK" || gm.alphaMode == "BLEND") {
            mat.mask = true;
            mat.alphaCutoff = gm.alphaMode == "MASK" ? float(gm.alphaCutoff) : 0.5f;
            if (!std::isfinite(mat.alphaCutoff) || mat.alphaCutoff < 0)
                sceneError(path, materialName + ": alphaCutoff must be a finite number of at least 0");
            if (gm.alphaMode == "BLEND")
                sc->warnings.push_back(materialName + ": alphaMode BLEND rendered as MASK with alphaCutoff 0.5 (visibility is 0 or 1)");
        } else if (gm.alphaMode != "OPAQUE") {
            sceneError(path, materialName + ": unknown alphaMode '" + gm.alphaMode + "' (OPAQUE, MASK or BLEND)");
        }
        if (!std::isfinite(mat.alpha)) sceneError(path, materialName + ": baseColorFactor holds a non-finite number");
        mat.metallic = float(pbr.metallicFactor);
        mat.roughness = float(pbr.roughnessFactor);
        mat.baseColorTexture = textureRef(pbr.baseColorTexture.index, true);
        mat.metallicRoughnessTexture = textureRef(pbr.metallicRoughnessTexture.index, false);
        float strength = float(extNumber(gm.extensions, "KHR_materials_emissive_strength", "emissiveStrength", 1.0));
        if (gm.emissiveFactor.size() == 3)
            mat.emission = strength * glm::vec3(float(gm.emissiveFactor[0]), float(gm.emissiveFactor[1]), float(gm.emissiveFactor[2]));
        mat.emissiveTexture = textureRef(gm.emissiveTexture.index, true);
        mat.normalTexture = textureRef(gm.normalTexture.index, false);
        mat.normalScale = float(gm.normalTexture.scale);
        if (!std::isfinite(mat.normalScale)) sceneError(path, materialName + ": normalTexture scale is not finite");
        {  // each texture's UV transform and set; a texture of another set than TEXCOORD_0 and 1 is read from TEXCOORD_0
            auto fail = [&](const std::string& problem) { sceneError(path, materialName + ": " + problem); };
            int set = 0;
            std::vector<std::string> others;
            auto take = [&](const tinygltf::ExtensionMap& ext, int index, int texCoord, const char* which, UvTransform& out) {
                if (index < 0) return;
                out = uvTransform(ext, texCoord, &set, fail);
                if (set == 1) out.set = 1, secondSet = true;
                else if (set != 0) others.push_back(std::string(which) + " (TEXCOORD_" + std::to_string(set) + ")");
            };
            take(pbr.baseColorTexture.extensions, pbr.baseColorTexture.index, pbr.baseColorTexture.texCoord, "base colour", mat.baseColorUv);
            take(pbr.metallicRoughnessTexture.extensions, pbr.metallicRoughnessTexture.index, pbr.metallicRoughnessTexture.texCoord,
                 "metallic-roughness", mat.metallicRoughnessUv);
            take(gm.emissiveTexture.extensions, gm.emissiveTexture.index, gm.emissiveTexture.texCoord, "emissive", mat.emissiveUv);
            take(gm.normalTexture.extensions, gm.normalTexture.index, gm.normalTexture.texCoord, "normal", mat.normalUv);
            if (!others.empty()) {
                std::string list;
                for (const std::string& o : others) list += (list.empty() ? "" : ", ") + o;
                sc->warnings.push_back(materialName + ": textures read from TEXCOORD_0 instead of a set past TEXCOORD_1: " + list);
            }
        }
        mat.doubleSided = gm.doubleSided;
        mat.transmission = float(extNumber(gm.extensions, "KHR_materials_transmission", "transmissionFactor", 0.0));
        mat.ior = float(extNumber(gm.extensions, "KHR_materials_ior", "ior", 1.5));
        if (auto vol = gm.extensions.find("KHR_materials_volume"); vol != gm.extensions.end() && vol->second.IsObject()) {
            // Absorption along the paths inside a transmissive material (its thickness, a
            // rasterizer's stand-in for the geometry, is not needed: the paths cross the mesh).
            const tinygltf::Value& o = vol->second;
            double distance = HUGE_VAL;
            if (o.Has("attenuationDistance")) {
                const tinygltf::Value& d = o.Get("attenuationDistance");
                distance = d.IsNumber() ? d.GetNumberAsDouble() : -1;
                if (!(distance > 0)) sceneError(path, materialName + ": KHR_materials_volume attenuationDistance must be a number above 0");
            }
            glm::dvec3 colour(1.0);
            if (o.Has("attenuationColor")) {
                const tinygltf::Value& c = o.Get("attenuationColor");
                bool ok = c.IsArray() && c.ArrayLen() == 3;
                for (int k = 0; ok && k < 3; ++k) {
                    ok = c.Get(k).IsNumber();
                    if (ok) colour[k] = c.Get(k).GetNumberAsDouble();
                    ok = ok && colour[k] >= 0 && colour[k] <= 1;
                }
                if (!ok) sceneError(path, materialName + ": KHR_materials_volume attenuationColor must be 3 numbers from 0 to 1");
            }
            if (mat.transmission > 0 && std::isfinite(distance))
                for (int k = 0; k < 3; ++k) mat.attenuation[k] = colour[k] > 0 ? float(-std::log(colour[k]) / distance) : HUGE_VALF;
        }
        mat.specular = glm::clamp(float(extNumber(gm.extensions, "KHR_materials_specular", "specularFactor", 1.0)), 0.0f, 1.0f);
        if (!std::isfinite(mat.roughness) || !std::isfinite(mat.metallic) || !std::isfinite(mat.emission.x + mat.emission.y + mat.emission.z))
            sceneError(path, "material '" + gm.name + "' holds a non-finite number");
        mat.metallic = glm::clamp(mat.metallic, 0.0f, 1.0f);
        mat.roughness = glm::clamp(mat.roughness, 0.0f, 1.0f);
        sc->materials.push_back(mat);
    }
    const uint32_t defaultMaterial = uint32_t(sc->materials.size());
    {
        Material d;
        d.name = "(default)";
        d.metallic = 0.0f;  // a grey diffuse, as the glTF spec's default is metallic 1 which would be a black mirror here
        d.baseColor = glm::vec3(0.8f);
        sc->materials.push_back(d);
    }

    // Walk the default scene's node tree.
    int sceneIndex = m.defaultScene >= 0 ? m.defaultScene : 0;
    if (m.scenes.empty()) sceneError(path, "no scene in the file");
    if (size_t(sceneIndex) >= m.scenes.size()) sceneError(path, "default scene index out of range");
    bool cameraFound = false;
    std::vector<std::string> cameraNames;
    struct Item { int node; glm::mat4 parent; int depth; };
    std::vector<Item> stack;
    for (int n : m.scenes[sceneIndex].nodes) stack.push_back({n, glm::mat4(1.0f), 0});
    size_t skipped = 0;
    bool tangentsOn = false;  // some primitive so far had TANGENT: every triangle from then on gets its 3
    bool colorsOn = false;    // the same for COLOR_0
    while (!stack.empty()) {
        Item it = stack.back();
        stack.pop_back();
        if (it.node < 0 || size_t(it.node) >= m.nodes.size()) sceneError(path, "node index " + std::to_string(it.node) + " out of range");
        if (it.depth > 256) sceneError(path, "node hierarchy deeper than 256 (a cycle?)");
        const tinygltf::Node& node = m.nodes[it.node];
        glm::mat4 M = it.parent * nodeMatrix(node);
        for (int c : node.children) stack.push_back({c, M, it.depth + 1});
        glm::mat3 M3(M);
        glm::mat3 N3 = glm::transpose(glm::inverse(M3));
        bool flip = glm::determinant(M3) < 0;

        if (node.camera >= 0) {
            if (size_t(node.camera) >= m.cameras.size()) sceneError(path, "camera index out of range");
            const tinygltf::Camera& cam = m.cameras[node.camera];
            std::string name = !node.name.empty() ? node.name : cam.name;
            cameraNames.push_back(name);
            bool wanted = opt.camera.empty() ? !cameraFound : (name == opt.camera || cam.name == opt.camera);
            const bool ortho = cam.type == "orthographic";
            if ((cam.type == "perspective" || ortho) && wanted) {
                Camera& c = sc->camera;
                c.name = name;
                c.position = glm::vec3(M * glm::vec4(0, 0, 0, 1));
                c.forward = glm::normalize(M3 * glm::vec3(0, 0, -1));
                c.up = glm::normalize(M3 * glm::vec3(0, 1, 0));
                c.right = glm::normalize(glm::cross(c.forward, c.up));
                c.up = glm::cross(c.right, c.forward);
                c.orthographic = ortho;
                if (ortho) {
                    // The node's scale does not scale the view (glTF: xmag and ymag alone size it).
                    const double xmag = cam.orthographic.xmag, ymag = cam.orthographic.ymag;
                    if (!(std::isfinite(xmag) && std::isfinite(ymag) && xmag != 0 && ymag != 0))
                        sceneError(path, "orthographic camera '" + name + "' has an invalid xmag or ymag (finite and not 0)");
                    c.ymag = float(std::fabs(ymag));
                    c.aspect = float(std::fabs(xmag / ymag));
                } else {
                    c.yfov = float(cam.perspective.yfov);
                    c.aspect = float(cam.perspective.aspectRatio);
                    if (!(c.yfov > 0 && c.yfov < 3.14f)) sceneError(path, "camera '" + name + "' has an invalid yfov");
                }
                if (!std::isfinite(c.position.x + c.position.y + c.position.z) || !std::isfinite(c.forward.x + c.forward.y + c.forward.z) ||
                    !std::isfinite(c.up.x + c.up.y + c.up.z))
                    sceneError(path, "camera '" + name + "' has a degenerate node transform");
                cameraFound = true;
            }
        }

        auto le = node.extensions.find("KHR_lights_punctual");
        if (le != node.extensions.end() && le->second.IsObject() && le->second.Has("light")) {
            int li = le->second.Get("light").GetNumberAsInt();
            if (li < 0 || size_t(li) >= m.lights.size()) sceneError(path, "light index " + std::to_string(li) + " out of range");
            const tinygltf::Light& gl = m.lights[li];
            PunctualLight L;
            L.type = gl.type == "spot" ? PunctualType::Spot : gl.type == "directional" ? PunctualType::Directional : PunctualType::Point;
            if (gl.type != "spot" && gl.type != "point" && gl.type != "directional")
                sceneError(path, "light '" + gl.name + "' has unknown type '" + gl.type + "'");
            glm::vec3 col(1.0f);
            if (gl.color.size() == 3) col = glm::vec3(float(gl.color[0]), float(gl.color[1]), float(gl.color[2]));
            L.intensity = col * float(gl.intensity);
            L.position = glm::vec3(M * glm::vec4(0, 0, 0, 1));
            L.direction = glm::normalize(M3 * glm::vec3(0, 0, -1));
            if (L.type == PunctualType::Spot) {
                L.cosInner = std::cos(float(gl.spot.innerConeAngle));
                L.cosOuter = std::cos(float(gl.spot.outerConeAngle));
            }
            if (!std::isfinite(L.intensity.x + L.intensity.y + L.intensity.z + L.position.x + L.position.y + L.position.z))
                sceneError(path, "light '" + gl.name + "' holds a non-finite number");
            if (L.type != PunctualType::Point && !std::isfinite(L.direction.x + L.direction.y + L.direction.z))
                sceneError(path, "light '" + gl.name + "' has no direction (its node's transform flattens its -z axis)");
            if (std::max({L.intensity.x, L.intensity.y, L.intensity.z}) > 0) sc->lights.push_back(L);
        }

        if (node.mesh < 0) continue;
        if (size_t(node.mesh) >= m.meshes.size()) sceneError(path, "mesh index " + std::to_string(node.mesh) + " out of range");
        const tinygltf::Mesh& mesh = m.meshes[node.mesh];
        for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
            const tinygltf::Primitive& prim = mesh.primitives[pi];
            if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) {
                ++skipped;
                continue;
            }
            std::string what = "mesh '" + mesh.name + "' primitive " + std::to_string(pi);
            auto pa = prim.attributes.find("POSITION");
            if (pa == prim.attributes.end()) sceneError(path, what + ": no POSITION attribute");
            AccessorReader pos(path, m, pa->second, 3, what.c_str());
            std::unique_ptr<AccessorReader> nrm, uv;
            auto na = prim.attributes.find("NORMAL");
            if (na != prim.attributes.end()) nrm.reset(new AccessorReader(path, m, na->second, 3, what.c_str()));
            auto ta = prim.attributes.find("TEXCOORD_0");
            if (ta != prim.attributes.end()) uv.reset(new AccessorReader(path, m, ta->second, 2, what.c_str()));
            if (nrm && nrm->count() != pos.count()) sceneError(path, what + ": NORMAL count differs from POSITION count");
            if (uv && uv->count() != pos.count()) sceneError(path, what + ": TEXCOORD_0 count differs from POSITION count");
            std::unique_ptr<AccessorReader> uv1;
            auto ta1 = prim.attributes.find("TEXCOORD_1");
            if (secondSet && ta1 != prim.attributes.end()) uv1.reset(new AccessorReader(path, m, ta1->second, 2, what.c_str()));
            if (uv1 && uv1->count() != pos.count()) sceneError(path, what + ": TEXCOORD_1 count differs from POSITION count");
            std::unique_ptr<AccessorReader> tan;
            auto tga = prim.attributes.find("TANGENT");
            if (tga != prim.attributes.end()) tan.reset(new AccessorReader(path, m, tga->second, 4, what.c_str()));
            if (tan && tan->count() != pos.count()) sceneError(path, what + ": TANGENT count differs from POSITION count");
            if (tan && !tangentsOn) tangentsOn = true, sc->tangents.assign(sc->positions.size(), glm::vec4(0.0f));
            std::unique_ptr<AccessorReader> col;
            auto ca = prim.attributes.find("COLOR_0");
            int colorComponents = 0;
            if (ca != prim.attributes.end()) {  // VEC3 or VEC4 (anything else refused as not VEC4)
                const bool three = ca->second >= 0 && size_t(ca->second) < m.accessors.size() &&
                                   tinygltf::GetNumComponentsInType(m.accessors[size_t(ca->second)].type) == 3;
                colorComponents = three ? 3 : 4;
                col.reset(new AccessorReader(path, m, ca->second, colorComponents, what.c_str()));
                if (col->count() != pos.count()) sceneError(path, what + ": COLOR_0 count differs from POSITION count");
                if (!colorsOn) colorsOn = true, sc->colors.assign(sc->positions.size(), glm::vec4(1.0f));
            }
            std::vector<uint32_t> idx;
            if (prim.indices >= 0) {
                AccessorReader ir(path, m, prim.indices, 1, what.c_str());
                idx.resize(ir.count());
                for (size_t i = 0; i < idx.size(); ++i) {
                    idx[i] = ir.index(i);
                    if (idx[i] >= pos.count())
                        sceneError(path, what + ": index " + std::to_string(idx[i]) + " out of range (" + std::to_string(pos.count()) + " vertices)");
                }
            } else {
                idx.resize(pos.count());
                for (size_t i = 0; i < idx.size(); ++i) idx[i] = uint32_t(i);
            }
            if (idx.size() % 3 != 0) sceneError(path, what + ": index count is not a multiple of 3");
            uint32_t matId = prim.material >= 0 ? uint32_t(prim.material) : defaultMaterial;
            if (prim.material >= 0 && size_t(prim.material) >= m.materials.size()) sceneError(path, what + ": material index out of range");
            for (size_t t = 0; t < idx.size(); t += 3) {
                glm::vec3 p[3], n[3];
                glm::vec2 w[3], w1[3];
                glm::vec4 tg[3] = {glm::vec4(0.0f), glm::vec4(0.0f), glm::vec4(0.0f)};
                glm::vec4 cl[3] = {glm::vec4(1.0f), glm::vec4(1.0f), glm::vec4(1.0f)};
                uint32_t order[3] = {idx[t], flip ? idx[t + 2] : idx[t + 1], flip ? idx[t + 1] : idx[t + 2]};
                for (int k = 0; k < 3; ++k) {
                    uint32_t i = order[k];
                    glm::vec3 lp(pos.get(i, 0), pos.get(i, 1), pos.get(i, 2));
                    if (!std::isfinite(lp.x) || !std::isfinite(lp.y) || !std::isfinite(lp.z))
                        sceneError(path, what + ": vertex " + std::to_string(i) + " has a NaN or infinite position");
                    p[k] = glm::vec3(M * glm::vec4(lp, 1.0f));
                    n[k] = nrm ? N3 * glm::vec3(nrm->get(i, 0), nrm->get(i, 1), nrm->get(i, 2)) : glm::vec3(0.0f);
                    if (!std::isfinite(n[k].x + n[k].y + n[k].z)) n[k] = glm::vec3(0.0f);
                    w[k] = uv ? glm::vec2(uv->get(i, 0), uv->get(i, 1)) : glm::vec2(0.0f);
                    w1[k] = uv1 ? glm::vec2(uv1->get(i, 0), uv1->get(i, 1)) : glm::vec2(0.0f);
                    if (col) {
                        for (int c = 0; c < colorComponents; ++c) cl[k][c] = col->get(i, c);
                        if (!std::isfinite(cl[k].x + cl[k].y + cl[k].z + cl[k].w))
                            sceneError(path, what + ": vertex " + std::to_string(i) + " has a NaN or infinite COLOR_0");
                        cl[k] = glm::clamp(cl[k], 0.0f, 1.0f);
                    }
                    if (tan) {  // a direction in the surface: transformed by M; a mirror flips its handedness
                        const glm::vec3 tw = M3 * glm::vec3(tan->get(i, 0), tan->get(i, 1), tan->get(i, 2));
                        const float hw = (tan->get(i, 3) < 0 ? -1.0f : 1.0f) * (flip ? -1.0f : 1.0f);
                        if (std::isfinite(tw.x + tw.y + tw.z) && glm::length(tw) > 0) tg[k] = glm::vec4(tw, hw);
                    }
                }
                if (tg[0].w == 0 || tg[1].w == 0 || tg[2].w == 0) tg[0] = tg[1] = tg[2] = glm::vec4(0.0f);  // all or none
                glm::vec3 ng = glm::cross(p[1] - p[0], p[2] - p[0]);
                float area2 = glm::length(ng);
                // Degenerate triangles are kept so counts match the file; they are never hit and,
                // with zero area, never sampled as emitters.
                if (area2 > 0) ng /= area2;
                else {
                    ng = glm::vec3(0, 0, 1);
                    ++sc->degenerateTriangles;
                }
                for (int k = 0; k < 3; ++k) {
                    float l = glm::length(n[k]);
                    n[k] = l > 1e-12f ? n[k] / l : ng;  // computed from the face when missing
                }
                for (int k = 0; k < 3; ++k) {
                    sc->positions.push_back(p[k]);
                    sc->normals.push_back(n[k]);
                    sc->uvs.push_back(w[k]);
                    if (secondSet) sc->uvs1.push_back(w1[k]);
                    if (tangentsOn) sc->tangents.push_back(tg[k]);
                    if (colorsOn) sc->colors.push_back(cl[k]);
                }
                sc->triMaterial.push_back(matId);
            }
        }
    }
    sc->skippedPrimitives = skipped;
    if (skipped) sc->warnings.push_back(std::to_string(skipped) + " primitive(s) not of mode TRIANGLES skipped");
    // Environments: yocto's, in the scene's extras (the shipped classroom's sky). The
    // image-based-lighting extension, and any other environment in the extras, are not rendered:
    // say so, since a scene lit mostly by its sky comes out dark without it.
    if (std::find(m.extensionsUsed.begin(), m.extensionsUsed.end(), "EXT_lights_image_based") != m.extensionsUsed.end())
        sc->warnings.push_back("environment light (EXT_lights_image_based) not rendered: only emissive triangles, punctual lights and "
                               "yocto_environments light the scene");
    const tinygltf::Value& extras = m.scenes[sceneIndex].extras;
    if (extras.IsObject())
        for (const std::string& key : extras.Keys()) {
            if (key == "yocto_environments") {
                loadEnvironments(path, extras.Get(key), *sc, opt.environmentTextures);
                continue;
            }
            if (key.find("environment") != std::string::npos)
                sc->warnings.push_back("environment light (scene extras: " + key +
                                       ") not rendered: only emissive triangles, punctual lights and yocto_environments light the scene");
        }

    if (sc->triangleCount() == 0) sceneError(path, "no geometry: the default scene holds no triangles");
    for (uint32_t t = 0; t < sc->triangleCount(); ++t) {
        const Material& mat = sc->materials[sc->triMaterial[t]];
        if (std::max({mat.emission.x, mat.emission.y, mat.emission.z}) > 0) sc->emissiveTriangles.push_back(t);
        sc->maskedTriangles += mat.mask;
    }
    if (opt.requireLight && sc->emissiveTriangles.empty() && sc->lights.empty() && sc->environments.empty())
        sceneError(path, "no light source: no emissive material, no KHR_lights_punctual light and no environment");
    sc->hasCamera = cameraFound;
    if (!cameraFound && !opt.camera.empty()) {
        std::string list;
        for (const auto& n : cameraNames) list += (list.empty() ? "" : ", ") + ("'" + n + "'");
        sceneError(path, "no camera named '" + opt.camera + "' (cameras: " + (list.empty() ? "none" : list) + ")");
    }
    if (!cameraFound && opt.requireCamera) sceneError(path, "no camera in the scene (perspective or orthographic)");

    auto ext = m.extras;
    if (ext.IsObject() && ext.Has("film")) {
        const tinygltf::Value& film = ext.Get("film");
        if (film.IsObject() && film.Has("width") && film.Has("height") && film.Get("width").IsNumber() && film.Get("height").IsNumber()) {
            sc->filmWidth = film.Get("width").GetNumberAsInt();
            sc->filmHeight = film.Get("height").GetNumberAsInt();
        }
    }

    glm::vec3 lo(1e30f), hi(-1e30f);
    for (const auto& p : sc->positions) {
        lo = glm::min(lo, p);
        hi = glm::max(hi, p);
    }
    for (const auto& l : sc->lights) {
        if (l.type == PunctualType::Directional) continue;  // no position: its node's translation says nothing
        lo = glm::min(lo, l.position);
        hi = glm::max(hi, l.position);
    }
    // Float ray tracing needs the scene's coordinates, its extent squared and the distant lights'
    // points 1e4 radii out (squared: 1e8 radii squared) to stay far from float's range.
    {
        double reach = 0;
        for (int c = 0; c < 3; ++c) reach = std::max({reach, std::fabs(double(lo[c])), std::fabs(double(hi[c]))});
        if (!(reach <= kMaxCoordinate)) {
            char text[160];
            snprintf(text, sizeof text, "positions reach %.3g, after the node transforms (at most %.0e in any coordinate)", reach, kMaxCoordinate);
            sceneError(path, text);
        }
    }
    sc->boundsMin = lo;
    sc->boundsMax = hi;
    sc->sphereCenter = 0.5f * (lo + hi);
    sc->sphereRadius = std::max(0.5f * glm::length(hi - lo), 1e-6f);
    sc->rayEpsilon = 1e-4f * sc->sphereRadius;
    sc->buildEmbree();
    return sc;
}

}  // namespace amc
