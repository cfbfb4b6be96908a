#include "estimator_lanes.h"

#include <cmath>
#include <cstdint>
#include <cstring>

namespace amc {

void ReceiverLanes::set(size_t k, const AmcReceiver& r, const AmcBsdfSide& s) {
    px[k] = r.pos[0], py[k] = r.pos[1], pz[k] = r.pos[2];
    gx[k] = r.geomNormal[0], gy[k] = r.geomNormal[1], gz[k] = r.geomNormal[2];
    nx[k] = s.n.x, ny[k] = s.n.y, nz[k] = s.n.z;
    vx[k] = s.v.x, vy[k] = s.v.y, vz[k] = s.v.z;
    br[k] = s.baseColor.x, bg[k] = s.baseColor.y, bb[k] = s.baseColor.z;
    f0r[k] = s.f0.x, f0g[k] = s.f0.y, f0b[k] = s.f0.z;
    f90[k] = s.f90, fs[k] = s.fs, alpha[k] = s.alpha, kdv[k] = s.kdv, g1v[k] = s.g1v, cv[k] = s.cv;
}

void ReceiverLanes::pad() {
    for (size_t k = count; k < kEstimatorLanes; ++k) {
        px[k] = px[0], py[k] = py[0], pz[k] = pz[0], gx[k] = gx[0], gy[k] = gy[0], gz[k] = gz[0];
        nx[k] = nx[0], ny[k] = ny[0], nz[k] = nz[0];
        vx[k] = vx[0], vy[k] = vy[0], vz[k] = vz[0], br[k] = br[0], bg[k] = bg[0], bb[k] = bb[0];
        f0r[k] = f0r[0], f0g[k] = f0g[0], f0b[k] = f0b[0];
        f90[k] = f90[0], fs[k] = fs[0], alpha[k] = alpha[0], kdv[k] = kdv[0], g1v[k] = g1v[0], cv[k] = cv[0];
    }
}

namespace {

#if defined(__GNUC__)
#define AMC_LANE_INLINE inline __attribute__((always_inline))
#else
#define AMC_LANE_INLINE inline
#endif

// The scalar functions of kernels/bsdf.h with early returns written out with those as selects,
// operation for operation (the same expression trees, so the same floats: IEEE operations, no
// contraction, sqrt correctly rounded); the others (amcFmax, amcSchlick1, amcGgxD, amcSmithG1)
// called as they are.

// x where on, else +0: through the bits, so that x is computed (and its inputs loaded) in every
// lane, where a select lets the compiler compute it under a condition, with masked loads that
// keep the loop from vectorizing.
AMC_LANE_INLINE float keep(bool on, float x) {
    uint32_t u;
    std::memcpy(&u, &x, sizeof u);
    u &= 0u - uint32_t(on);
    float r;
    std::memcpy(&r, &u, sizeof r);
    return r;
}

// amcBsdfEvalFixed of side (n, v, terms) toward unit u: f, or 0 where cu <= 0 or cv <= 0.
AMC_LANE_INLINE void evalFixed(float nx, float ny, float nz, float vx, float vy, float vz, float br, float bg, float bb, float f0r,
                               float f0g, float f0b, float f90, float fs, float alpha, float kdv, float g1v, float cv, float ux, float uy,
                               float uz, float& fr, float& fg, float& fb) {
    float cu = nx * ux + ny * uy + nz * uz;
    bool on = !((cu <= 0.0f) | (cv <= 0.0f));
    float kd = kdv * (1.0f - amcSchlick1(fs, f90, cu));
    float hx = ux + vx, hy = uy + vy, hz = uz + vz;
    float l = std::sqrt(hx * hx + hy * hy + hz * hz);
    float il = 1.0f / l;
    bool ln = l > 0.0f;
    hx = ln ? hx * il : hx, hy = ln ? hy * il : hy, hz = ln ? hz * il : hz;
    float ch = amcFmax(nx * hx + ny * hy + nz * hz, 0.0f);
    float oh = amcFmax(vx * hx + vy * hy + vz * hz, 0.0f);
    float spec = amcGgxD(ch, alpha) * amcSmithG1(cu, alpha) * g1v / (4.0f * cu * cv);
    float t = 1.0f - oh;
    float t5 = t * t * t * t * t;
    fr = keep(on, kd * br + spec * (f0r + (f90 - f0r) * t5));
    fg = keep(on, kd * bg + spec * (f0g + (f90 - f0g) * t5));
    fb = keep(on, kd * bb + spec * (f0b + (f90 - f0b) * t5));
}

enum class Light { Omni, Spot, Surface, Area };

// One kind of light against every lane: amcEstimateSides with its returns as selects.
template <Light kind>
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
void lanes(const ReceiverLanes& L, const AmcVpl& v, const AmcBsdfSide& vs, float dmin, float* __restrict outR, float* __restrict outG,
           float* __restrict outB) {
    const float bx = v.pos[0], by = v.pos[1], bz = v.pos[2];
    const float jx = v.normal[0], jy = v.normal[1], jz = v.normal[2];
    const float pr = v.power[0], pg = v.power[1], pb = v.power[2];
    const float cosInner = v.cosInner, cosOuter = v.cosOuter;
#pragma GCC unroll 1  // a loop for the vectorizer, not 16 copies of its body
    for (size_t k = 0; k < kEstimatorLanes; ++k) {
        // amcPairGeometry
        float dx = bx - L.px[k], dy = by - L.py[k], dz = bz - L.pz[k];
        float d2 = dx * dx + dy * dy + dz * dz;
        bool on = !(d2 <= 0.0f);
        float d = std::sqrt(d2);
        float id = 1.0f / d;
        float wx = dx * id, wy = dy * id, wz = dz * id;
        float cosI = L.nx[k] * wx + L.ny[k] * wy + L.nz[k] * wz;
        on = on & (cosI > 0.0f);
        float fr, fg, fb;
        evalFixed(L.nx[k], L.ny[k], L.nz[k], L.vx[k], L.vy[k], L.vz[k], L.br[k], L.bg[k], L.bb[k], L.f0r[k], L.f0g[k], L.f0b[k],
                  L.f90[k], L.fs[k], L.alpha[k], L.kdv[k], L.g1v[k], L.cv[k], wx, wy, wz, fr, fg, fb);
        float cr, cg, cb;
        if (kind == Light::Omni || kind == Light::Spot) {
            float g = cosI / (d * d);
            if (kind == Light::Spot) {
                float c = -(jx * wx + jy * wy + jz * wz);
                float t = (c - cosOuter) / (cosInner - cosOuter);
                float smooth = t * t * (3.0f - 2.0f * t);
                float falloff = c <= cosOuter ? 0.0f : ((c >= cosInner) | (cosInner <= cosOuter)) ? 1.0f : smooth;
                g *= falloff;
            }
            cr = pr * fr * g, cg = pg * fg * g, cb = pb * fb * g;
        } else {
            // amcVplEmission toward toR = -w
            float tx = wx * -1.0f, ty = wy * -1.0f, tz = wz * -1.0f;
            float cj = jx * tx + jy * ty + jz * tz;
            float er, eg, eb;
            if (kind == Light::Area) {
                const float ea = amcFmax(0.0f, cj) * AMC_INV_PI;
                er = ea, eg = ea, eb = ea;
            } else {
                float sr, sg, sb;
                evalFixed(vs.n.x, vs.n.y, vs.n.z, vs.v.x, vs.v.y, vs.v.z, vs.baseColor.x, vs.baseColor.y, vs.baseColor.z, vs.f0.x, vs.f0.y,
                          vs.f0.z, vs.f90, vs.fs, vs.alpha, vs.kdv, vs.g1v, vs.cv, tx, ty, tz, sr, sg, sb);
                float a = std::fabs(cj);
                er = sr * a, eg = sg * a, eb = sb * a;
            }
            on = on & !((er <= 0.0f) & (eg <= 0.0f) & (eb <= 0.0f));
            float dc = amcFmax(d, dmin);
            float g = cosI / (dc * dc);
            cr = pr * er * fr * g, cg = pg * eg * fg * g, cb = pb * eb * fb * g;
        }
        outR[k] = keep(on, cr);
        outG[k] = keep(on, cg);
        outB[k] = keep(on, cb);
    }
}

}  // namespace

void estimateLanes(const ReceiverLanes& L, const AmcVpl& v, const AmcBsdfSide& vs, float dmin, float* outR, float* outG, float* outB) {
    if (v.kind == AMC_VPL_SPOT) lanes<Light::Spot>(L, v, vs, dmin, outR, outG, outB);
    else if (AMC_VPL_OMNI(v.kind)) lanes<Light::Omni>(L, v, vs, dmin, outR, outG, outB);
    else if (v.kind == AMC_VPL_AREA) lanes<Light::Area>(L, v, vs, dmin, outR, outG, outB);
    else lanes<Light::Surface>(L, v, vs, dmin, outR, outG, outB);
}

}  // namespace amc
