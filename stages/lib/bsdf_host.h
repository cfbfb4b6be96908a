// Host-side glue between glm vectors and the shared C BSDF (kernels/bsdf.h).
#pragma once

#include <glm/glm.hpp>

#include "../../kernels/bsdf.h"

namespace amc {

inline AmcV3 toC(glm::vec3 v) { return amcV3(v.x, v.y, v.z); }
inline glm::vec3 toGlm(AmcV3 v) { return glm::vec3(v.x, v.y, v.z); }
inline void store3(float* dst, glm::vec3 v) {
    dst[0] = v.x;
    dst[1] = v.y;
    dst[2] = v.z;
}
inline glm::vec3 load3(const float* p) { return glm::vec3(p[0], p[1], p[2]); }

inline AmcMaterial makeMaterial(glm::vec3 baseColor, float roughness, float metallic, float specular) {
    AmcMaterial m;
    m.specular = specular;
    m.baseColor = toC(baseColor);
    m.roughness = roughness;
    m.metallic = metallic;
    return m;
}

// Delta surfaces, followed by path code rather than stored as receivers or VPLs.
constexpr float kMirrorRoughness = 0.05f;
inline bool isGlass(float transmission) { return transmission > 0.0f; }
inline bool isMirror(float metallic, float roughness) { return metallic >= 0.999f && roughness < kMirrorRoughness; }

// Exact dielectric Fresnel reflectance for cosine cosI on the incident side and relative IOR eta = n_t / n_i.
inline float fresnelDielectric(float cosI, float eta) {
    float s2 = (1.0f - cosI * cosI) / (eta * eta);
    if (s2 >= 1.0f) return 1.0f;
    float cosT = std::sqrt(1.0f - s2);
    float rs = (cosI - eta * cosT) / (cosI + eta * cosT), rp = (eta * cosI - cosT) / (eta * cosI + cosT);
    return 0.5f * (rs * rs + rp * rp);
}

// Follows a delta (mirror or glass) interaction: returns the new direction and multiplies
// weight by the interaction's colour. wo points back along the arriving ray, ng is the
// geometric normal (not turned), u a uniform number choosing reflection or refraction.
inline glm::vec3 deltaBounce(glm::vec3 wo, glm::vec3 ng, glm::vec3 baseColor, float transmission, float ior, float u,
                             glm::vec3& weight) {
    bool entering = glm::dot(ng, wo) > 0;
    glm::vec3 n = entering ? ng : -ng;
    float c = glm::dot(n, wo);
    glm::vec3 reflected = 2.0f * c * n - wo;
    if (!isGlass(transmission)) {
        weight *= baseColor;
        return reflected;
    }
    float eta = entering ? ior : 1.0f / ior;
    float F = fresnelDielectric(c, eta);
    if (u < F) return reflected;
    float s2 = (1.0f - c * c) / (eta * eta);
    glm::vec3 t = -wo / eta + (c / eta - std::sqrt(std::max(0.0f, 1.0f - s2))) * n;
    weight *= baseColor;
    return glm::normalize(t);
}

// The medium (its absorption coefficient, KHR_materials_volume) a ray is in after a delta
// interaction that turned wo (pointing back along the arriving ray) into dir at a surface of
// geometric normal ng and coefficient sigma: refracted in through the front (the side ng points
// to), sigma; out through the back, none; reflected, the same as before.
inline glm::vec3 mediumAfter(glm::vec3 wo, glm::vec3 dir, glm::vec3 ng, glm::vec3 sigma, glm::vec3 before) {
    const bool fromFront = glm::dot(ng, wo) > 0, toFront = glm::dot(ng, dir) > 0;
    if (fromFront == toFront) return before;
    return fromFront ? sigma : glm::vec3(0.0f);
}
// A path segment of length t through a medium of coefficient sigma: weight x exp(-sigma t).
inline void absorb(glm::vec3& weight, glm::vec3 sigma, float t) {
    if (t > 0 && (sigma.x > 0 || sigma.y > 0 || sigma.z > 0)) weight *= glm::exp(-sigma * t);
}

}  // namespace amc
