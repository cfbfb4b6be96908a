/* The BSDF, written once in the subset of C that OpenCL C and C++ both compile.
 *
 * Lambert + GGX microfacet specular (Cook-Torrance with separable Smith shadowing, Schlick
 * Fresnel), glTF metallic-roughness parameters plus the dielectric specular weight ks of
 * KHR_materials_specular (1 by default; 0 gives a pure Lambertian surface):
 *   F0 = mix(0.04 ks, baseColor, metallic), F90 = mix(ks, 1, metallic), alpha = max(roughness^2, 1e-3)
 *   F(c) = F0 + (F90 - F0) (1 - c)^5
 *   f(wi, wo) = (1 - metallic) baseColor / pi (1 - Fs(n.wi)) (1 - Fs(n.wo))
 *             + F(wo.h) D(h) G1(wi) G1(wo) / (4 |n.wi| |n.wo|)
 * where Fs is the scalar Schlick Fresnel of max(F0) and F90 at the normal angle. The (1 - Fs) factors on
 * both directions keep f reciprocal and the hemispherical reflectance at or below 1 at every angle
 * (tests/unit/bsdf_test.cpp). Reflection only: both directions must lie on the side of n; glass and
 * mirrors are delta surfaces handled by the path code.
 *
 * Directions are unit vectors pointing away from the surface.
 */
#ifndef AMC_KERNELS_BSDF_H
#define AMC_KERNELS_BSDF_H

#ifdef __OPENCL_C_VERSION__
#define AMC_FN static inline
#else
#include <math.h>
#define AMC_FN static inline
#endif

/* fmax and fmin with their NaN rule (the other operand wins), inline on the host too, where
 * the C library's are calls; | rather than ||, so that loops over them have no branch to keep
 * them from vectorizing (stages/lib/estimator_lanes.cpp). */
#ifdef __OPENCL_C_VERSION__
#define amcFmax fmax
#define amcFmin fmin
#else
AMC_FN float amcFmax(float a, float b) { return ((b != b) | (a > b)) ? a : b; }
AMC_FN float amcFmin(float a, float b) { return ((b != b) | (a < b)) ? a : b; }
#endif

#define AMC_PI 3.14159265358979323846f
#define AMC_INV_PI 0.31830988618379067154f

typedef struct AmcV3 {
    float x, y, z;
} AmcV3;

AMC_FN AmcV3 amcV3(float x, float y, float z) {
    AmcV3 r;
    r.x = x;
    r.y = y;
    r.z = z;
    return r;
}
AMC_FN AmcV3 amcLoad3(const float* p) { return amcV3(p[0], p[1], p[2]); }
AMC_FN AmcV3 amcAdd(AmcV3 a, AmcV3 b) { return amcV3(a.x + b.x, a.y + b.y, a.z + b.z); }
AMC_FN AmcV3 amcSub(AmcV3 a, AmcV3 b) { return amcV3(a.x - b.x, a.y - b.y, a.z - b.z); }
AMC_FN AmcV3 amcScale(AmcV3 a, float s) { return amcV3(a.x * s, a.y * s, a.z * s); }
AMC_FN AmcV3 amcMul(AmcV3 a, AmcV3 b) { return amcV3(a.x * b.x, a.y * b.y, a.z * b.z); }
AMC_FN float amcDot(AmcV3 a, AmcV3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
AMC_FN AmcV3 amcCross(AmcV3 a, AmcV3 b) {
    return amcV3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
AMC_FN float amcLength(AmcV3 a) { return sqrt(amcDot(a, a)); }
AMC_FN AmcV3 amcNormalize(AmcV3 a) {
    float l = amcLength(a);
    return l > 0.0f ? amcScale(a, 1.0f / l) : a;
}
AMC_FN float amcMax3(AmcV3 a) { return amcFmax(a.x, amcFmax(a.y, a.z)); }
AMC_FN float amcLuminance(AmcV3 a) { return 0.2126f * a.x + 0.7152f * a.y + 0.0722f * a.z; }

/* An orthonormal frame around n (Duff et al. 2017). */
AMC_FN void amcFrame(AmcV3 n, AmcV3* t, AmcV3* b) {
    float s = n.z >= 0.0f ? 1.0f : -1.0f;
    float a = -1.0f / (s + n.z);
    float c = n.x * n.y * a;
    *t = amcV3(1.0f + s * n.x * n.x * a, s * c, -s * n.x);
    *b = amcV3(c, s + n.y * n.y * a, -n.y);
}
AMC_FN AmcV3 amcToWorld(AmcV3 v, AmcV3 n) {
    AmcV3 t, b;
    amcFrame(n, &t, &b);
    return amcAdd(amcAdd(amcScale(t, v.x), amcScale(b, v.y)), amcScale(n, v.z));
}

typedef struct AmcMaterial {
    AmcV3 baseColor;
    float roughness;
    float metallic;
    float specular; /* ks */
} AmcMaterial;

AMC_FN float amcAlpha(float roughness) { return amcFmax(roughness * roughness, 1e-3f); }

AMC_FN AmcV3 amcF0(AmcMaterial m) {
    float k = 0.04f * m.specular * (1.0f - m.metallic);
    return amcV3(k + m.baseColor.x * m.metallic, k + m.baseColor.y * m.metallic, k + m.baseColor.z * m.metallic);
}
AMC_FN float amcF90(AmcMaterial m) { return m.specular * (1.0f - m.metallic) + m.metallic; }

AMC_FN float amcSchlick1(float f0, float f90, float c) {
    float t = 1.0f - amcFmin(amcFmax(c, 0.0f), 1.0f);
    float t2 = t * t;
    return f0 + (f90 - f0) * t2 * t2 * t;
}

AMC_FN float amcGgxD(float ch, float alpha) {
    float a2 = alpha * alpha;
    float d = ch * ch * (a2 - 1.0f) + 1.0f;
    return a2 / (AMC_PI * d * d);
}

AMC_FN float amcSmithG1(float c, float alpha) {
    float a2 = alpha * alpha;
    return 2.0f * c / (c + sqrt(a2 + (1.0f - a2) * c * c));
}

/* The BSDF at a point with one of its two directions fixed (f is symmetric in wi and wo):
 * everything that depends on the material and the fixed direction v alone, computed once
 * for a receiver (v = wo) or a VPL (v = w_in) and reused for every light or receiver. */
typedef struct AmcBsdfSide {
    AmcV3 n, v, baseColor, f0;
    float f90, fs, alpha;
    float kdv; /* (1 - metallic) (1 - Fs(n.v)) / pi */
    float g1v; /* G1(n.v) */
    float cv;  /* n.v */
} AmcBsdfSide;

AMC_FN AmcBsdfSide amcBsdfFix(AmcMaterial m, AmcV3 n, AmcV3 v) {
    AmcBsdfSide s;
    s.n = n;
    s.v = v;
    s.baseColor = m.baseColor;
    s.f0 = amcF0(m);
    s.f90 = amcF90(m);
    s.fs = amcMax3(s.f0);
    s.alpha = amcAlpha(m.roughness);
    s.cv = amcDot(n, v);
    s.kdv = (1.0f - m.metallic) * (1.0f - amcSchlick1(s.fs, s.f90, s.cv)) * AMC_INV_PI;
    s.g1v = s.cv > 0.0f ? amcSmithG1(s.cv, s.alpha) : 0.0f;
    return s;
}

/* f(u, v) for the fixed v of s and unit u. Zero unless both directions are on n's side. */
AMC_FN AmcV3 amcBsdfEvalFixed(const AmcBsdfSide* s, AmcV3 u) {
    float cu = amcDot(s->n, u);
    if (cu <= 0.0f || s->cv <= 0.0f) return amcV3(0.0f, 0.0f, 0.0f);
    float kd = s->kdv * (1.0f - amcSchlick1(s->fs, s->f90, cu));
    AmcV3 h = amcNormalize(amcAdd(u, s->v));
    float ch = amcFmax(amcDot(s->n, h), 0.0f);
    float oh = amcFmax(amcDot(s->v, h), 0.0f);
    float spec = amcGgxD(ch, s->alpha) * amcSmithG1(cu, s->alpha) * s->g1v / (4.0f * cu * s->cv);
    float t = 1.0f - oh;
    float t5 = t * t * t * t * t;
    return amcV3(kd * s->baseColor.x + spec * (s->f0.x + (s->f90 - s->f0.x) * t5),
                 kd * s->baseColor.y + spec * (s->f0.y + (s->f90 - s->f0.y) * t5),
                 kd * s->baseColor.z + spec * (s->f0.z + (s->f90 - s->f0.z) * t5));
}

/* f(wi, wo) for unit n, wi, wo. Zero unless both directions are on n's side. */
AMC_FN AmcV3 amcBsdfEval(AmcMaterial m, AmcV3 n, AmcV3 wi, AmcV3 wo) {
    AmcBsdfSide s = amcBsdfFix(m, n, wo);
    return amcBsdfEvalFixed(&s, wi);
}

/* Probability of picking the specular lobe when sampling, from wo's Fresnel weight. */
AMC_FN float amcSpecularProbability(AmcMaterial m, float co) {
    if (m.metallic >= 1.0f) return 1.0f;
    if (m.specular <= 0.0f) return 0.0f;
    float fs = amcSchlick1(amcMax3(amcF0(m)), amcF90(m), co);
    float diffuse = (1.0f - m.metallic) * (1.0f - fs) * amcLuminance(m.baseColor);
    float specular = fs + m.metallic * (1.0f - fs);
    float p = specular / (specular + diffuse + 1e-6f);
    return amcFmin(amcFmax(p, 0.1f), 0.9f);
}

/* Density (solid angle) of amcBsdfSample choosing wi, given wo. */
AMC_FN float amcBsdfPdf(AmcMaterial m, AmcV3 n, AmcV3 wi, AmcV3 wo) {
    float ci = amcDot(n, wi), co = amcDot(n, wo);
    if (ci <= 0.0f || co <= 0.0f) return 0.0f;
    float ps = amcSpecularProbability(m, co);
    AmcV3 h = amcNormalize(amcAdd(wi, wo));
    float ch = amcFmax(amcDot(n, h), 0.0f);
    float oh = amcDot(wo, h);
    float alpha = amcAlpha(m.roughness);
    float pSpec = oh > 0.0f ? amcGgxD(ch, alpha) * ch / (4.0f * oh) : 0.0f;
    return ps * pSpec + (1.0f - ps) * ci * AMC_INV_PI;
}

/* Samples wi given wo from two uniform numbers u1, u2 and a lobe choice u0. Returns the pdf
 * (0 when the sample falls below the surface; *wi is then meaningless). */
AMC_FN float amcBsdfSample(AmcMaterial m, AmcV3 n, AmcV3 wo, float u0, float u1, float u2, AmcV3* wi) {
    float co = amcDot(n, wo);
    if (co <= 0.0f) return 0.0f;
    float ps = amcSpecularProbability(m, co);
    if (u0 < ps) {
        float alpha = amcAlpha(m.roughness);
        float a2 = alpha * alpha;
        float cosT = sqrt((1.0f - u1) / (1.0f + (a2 - 1.0f) * u1));
        float sinT = sqrt(amcFmax(0.0f, 1.0f - cosT * cosT));
        float phi = 2.0f * AMC_PI * u2;
        AmcV3 h = amcToWorld(amcV3(sinT * cos(phi), sinT * sin(phi), cosT), n);
        float oh = amcDot(wo, h);
        *wi = amcSub(amcScale(h, 2.0f * oh), wo);
    } else {
        float r = sqrt(u1);
        float phi = 2.0f * AMC_PI * u2;
        *wi = amcToWorld(amcV3(r * cos(phi), r * sin(phi), sqrt(amcFmax(0.0f, 1.0f - u1))), n);
    }
    if (amcDot(n, *wi) <= 0.0f) return 0.0f;
    return amcBsdfPdf(m, n, *wi, wo);
}

#endif
