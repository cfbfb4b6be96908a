#include "estimator_lanes.h"

#include <algorithm>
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

void VslLanes::set(size_t k, const AmcVslReceiver& q) {
    tx[k] = q.tn.x, ty[k] = q.tn.y, tz[k] = q.tn.z;
    bx[k] = q.bn.x, by[k] = q.bn.y, bz[k] = q.bn.z;
    ps[k] = q.ps;
    pixelHash[k] = q.pixelHash, sampleHash[k] = q.sampleHash;
}

void VslLanes::pad(size_t count) {
    for (size_t k = count; k < kEstimatorLanes; ++k) {
        tx[k] = tx[0], ty[k] = ty[0], tz[k] = tz[0], bx[k] = bx[0], by[k] = by[0], bz[k] = bz[0];
        ps[k] = ps[0], pixelHash[k] = pixelHash[0], sampleHash[k] = sampleHash[0];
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

// x where a, y where b (never both), else +0: through the bits, as keep.
AMC_LANE_INLINE float either(bool a, float x, bool b, float y) {
    uint32_t u, w;
    std::memcpy(&u, &x, sizeof u);
    std::memcpy(&w, &y, sizeof w);
    u = (u & (0u - uint32_t(a))) | (w & (0u - uint32_t(b)));
    float r;
    std::memcpy(&r, &u, sizeof r);
    return r;
}

// amcNormalize(amcAdd(u, v)): the half vector of unit u and v (left as the sum where it is 0).
AMC_LANE_INLINE void halfVector(float ux, float uy, float uz, float vx, float vy, float vz, float& hx, float& hy, float& hz) {
    hx = ux + vx, hy = uy + vy, hz = uz + vz;
    float l = std::sqrt(hx * hx + hy * hy + hz * hz);
    float il = 1.0f / l;
    bool ln = l > 0.0f;
    hx = ln ? hx * il : hx, hy = ln ? hy * il : hy, hz = ln ? hz * il : hz;
}

// amcBsdfEvalFixed of side (n, v, terms) toward unit u: f, or 0 where cu <= 0 or cv <= 0.
AMC_LANE_INLINE void evalFixed(float nx, float ny, float nz, float vx, float vy, float vz, float br, float bg, float bb, float f0r,
                               float f0g, float f0b, float f90, float fs, float alpha, float kdv, float g1v, float cv, float ux, float uy,
                               float uz, float& fr, float& fg, float& fb) {
    float cu = nx * ux + ny * uy + nz * uz;
    bool on = !((cu <= 0.0f) | (cv <= 0.0f));
    float kd = kdv * (1.0f - amcSchlick1(fs, f90, cu));
    float hx, hy, hz;
    halfVector(ux, uy, uz, vx, vy, vz, hx, hy, hz);
    float ch = amcFmax(nx * hx + ny * hy + nz * hz, 0.0f);
    float oh = amcFmax(vx * hx + vy * hy + vz * hz, 0.0f);
    float spec = amcGgxD(ch, alpha) * amcSmithG1(cu, alpha) * g1v / (4.0f * cu * cv);
    float t = 1.0f - oh;
    float t5 = t * t * t * t * t;
    fr = keep(on, kd * br + spec * (f0r + (f90 - f0r) * t5));
    fg = keep(on, kd * bg + spec * (f0g + (f90 - f0g) * t5));
    fb = keep(on, kd * bb + spec * (f0b + (f90 - f0b) * t5));
}

// amcPairGeometry of lane k and the light at b: w, d and cosI; false where the pair exchanges no light.
AMC_LANE_INLINE bool pairGeometry(const ReceiverLanes& L, size_t k, float bx, float by, float bz, float& wx, float& wy, float& wz, float& d,
                                  float& cosI) {
    float dx = bx - L.px[k], dy = by - L.py[k], dz = bz - L.pz[k];
    float d2 = dx * dx + dy * dy + dz * dz;
    bool on = !(d2 <= 0.0f);
    d = std::sqrt(d2);
    float id = 1.0f / d;
    wx = dx * id, wy = dy * id, wz = dz * id;
    cosI = L.nx[k] * wx + L.ny[k] * wy + L.nz[k] * wz;
    return on & (cosI > 0.0f);
}

// amcBsdfEvalFixed of lane k's receiver side toward unit u.
AMC_LANE_INLINE void receiverBsdf(const ReceiverLanes& L, size_t k, float ux, float uy, float uz, float& fr, float& fg, float& fb) {
    evalFixed(L.nx[k], L.ny[k], L.nz[k], L.vx[k], L.vy[k], L.vz[k], L.br[k], L.bg[k], L.bb[k], L.f0r[k], L.f0g[k], L.f0b[k], L.f90[k],
              L.fs[k], L.alpha[k], L.kdv[k], L.g1v[k], L.cv[k], ux, uy, uz, fr, fg, fb);
}

enum class Light { Omni, Spot, Surface, Area };

// amcVplEmission of a surface VPL or an area-emitter sample (normal j, side vs) toward toR = -w.
template <Light kind>
AMC_LANE_INLINE void emission(float jx, float jy, float jz, const AmcBsdfSide& vs, float wx, float wy, float wz, float& er, float& eg,
                              float& eb) {
    float tx = wx * -1.0f, ty = wy * -1.0f, tz = wz * -1.0f;
    float cj = jx * tx + jy * ty + jz * tz;
    if (kind == Light::Area) {
        const float ea = amcFmax(0.0f, cj) * AMC_INV_PI;
        er = ea, eg = ea, eb = ea;
    } else {
        float sr, sg, sb;
        evalFixed(vs.n.x, vs.n.y, vs.n.z, vs.v.x, vs.v.y, vs.v.z, vs.baseColor.x, vs.baseColor.y, vs.baseColor.z, vs.f0.x, vs.f0.y, vs.f0.z,
                  vs.f90, vs.fs, vs.alpha, vs.kdv, vs.g1v, vs.cv, tx, ty, tz, sr, sg, sb);
        float a = std::fabs(cj);
        er = sr * a, eg = sg * a, eb = sb * a;
    }
}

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
        float wx, wy, wz, d, cosI;
        bool on = pairGeometry(L, k, bx, by, bz, wx, wy, wz, d, cosI);
        float fr, fg, fb;
        receiverBsdf(L, k, wx, wy, wz, fr, fg, fb);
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
            float er, eg, eb;
            emission<kind>(jx, jy, jz, vs, wx, wy, wz, er, eg, eb);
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

// amcVslBsdf of lane k's receiver toward unit u: f into (fr, fg, fb), the pdf returned; 0 for
// both where cu <= 0 or cv <= 0.
AMC_LANE_INLINE float vslBsdf(const ReceiverLanes& L, size_t k, float ps, float ux, float uy, float uz, float& fr, float& fg, float& fb) {
    const float nx = L.nx[k], ny = L.ny[k], nz = L.nz[k], vx = L.vx[k], vy = L.vy[k], vz = L.vz[k];
    const float alpha = L.alpha[k], cv = L.cv[k], f90 = L.f90[k];
    float cu = nx * ux + ny * uy + nz * uz;
    bool on = !((cu <= 0.0f) | (cv <= 0.0f));
    float kd = L.kdv[k] * (1.0f - amcSchlick1(L.fs[k], f90, cu));
    float hx, hy, hz;
    halfVector(ux, uy, uz, vx, vy, vz, hx, hy, hz);
    float ch = amcFmax(nx * hx + ny * hy + nz * hz, 0.0f);
    float vh = vx * hx + vy * hy + vz * hz;
    float oh = amcFmax(vh, 0.0f);
    float dd = amcGgxD(ch, alpha);
    float spec = dd * amcSmithG1(cu, alpha) * L.g1v[k] / (4.0f * cu * cv);
    float pSpec = keep(vh > 0.0f, dd * ch / (4.0f * vh));
    float pdf = ps * pSpec + (1.0f - ps) * cu * AMC_INV_PI;
    float t = 1.0f - oh;
    float t5 = t * t * t * t * t;
    fr = keep(on, kd * L.br[k] + spec * (L.f0r[k] + (f90 - L.f0r[k]) * t5));
    fg = keep(on, kd * L.bg[k] + spec * (L.f0g[k] + (f90 - L.f0g[k]) * t5));
    fb = keep(on, kd * L.bb[k] + spec * (L.f0b[k] + (f90 - L.f0b[k]) * t5));
    return keep(on, pdf);
}

constexpr int kVsl = AMC_VSL_SAMPLES;

// A surface VPL's or an area-emitter sample's sphere against every lane: amcEstimateVsl with
// its returns as selects, in two passes over the lanes: the pair, the random numbers and the
// sample angles; then the samples.
template <Light kind>
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
void vslLanes(const ReceiverLanes& L, const VslLanes& Q, const AmcVpl& v, const AmcBsdfSide& vs, float dmin, float radius,
              uint32_t column, float* __restrict outR, float* __restrict outG, float* __restrict outB) {
    const float bx = v.pos[0], by = v.pos[1], bz = v.pos[2];
    const float jx = v.normal[0], jy = v.normal[1], jz = v.normal[2];
    const float pr = v.power[0], pg = v.power[1], pb = v.power[2];
    const uint32_t columnHash = amcHash(column + 0x27d4eb2fu);
    const float n = float(kVsl);
    // Per lane: the pair (w, its frame, d, cosI), the emission, the cone, the point estimate's factor.
    alignas(64) float wx[kEstimatorLanes], wy[kEstimatorLanes], wz[kEstimatorLanes];
    alignas(64) float tx[kEstimatorLanes], ty[kEstimatorLanes], tz[kEstimatorLanes];
    alignas(64) float sx[kEstimatorLanes], sy[kEstimatorLanes], sz[kEstimatorLanes];  // amcFrame(w)'s b
    alignas(64) float er[kEstimatorLanes], eg[kEstimatorLanes], eb[kEstimatorLanes];
    alignas(64) float oneMinusCos[kEstimatorLanes], pc[kEstimatorLanes], scale[kEstimatorLanes];
    alignas(64) float gp[kEstimatorLanes];  // the point estimate's cosI / max(d, dmin)^2
    alignas(64) float qr[kEstimatorLanes], qg[kEstimatorLanes], qb[kEstimatorLanes];  // the point estimate
    alignas(64) uint32_t mode[kEstimatorLanes];  // 0: nothing, 1: the point estimate, 2: the sphere
    // The samples' random numbers and angles: cone sample s at s, BSDF sample s at kVsl + s.
    alignas(64) float cone[kVsl][kEstimatorLanes], u0[kVsl][kEstimatorLanes], u1[kVsl][kEstimatorLanes];
    alignas(64) float phi[2 * kVsl][kEstimatorLanes];
#pragma GCC unroll 1
    for (size_t k = 0; k < kEstimatorLanes; ++k) {
        float x, y, z, d, cosI;
        bool on = pairGeometry(L, k, bx, by, bz, x, y, z, d, cosI);
        wx[k] = x, wy[k] = y, wz[k] = z;
        float r, g, b;
        emission<kind>(jx, jy, jz, vs, x, y, z, r, g, b);
        er[k] = r, eg[k] = g, eb[k] = b;
        on = on & !((r <= 0.0f) & (g <= 0.0f) & (b <= 0.0f));
        float sinC = amcFmin(radius / d, 1.0f);
        float omc = sinC * sinC / (1.0f + std::sqrt(amcFmax(0.0f, 1.0f - sinC * sinC)));
        float omega = 2.0f * AMC_PI * omc;
        bool point = omega < 1e-7f;
        oneMinusCos[k] = omc;
        pc[k] = 1.0f / omega;
        float dc = amcFmax(d, dmin);
        scale[k] = cosI * pc[k] / (dc * dc);
        gp[k] = cosI / (dc * dc);
        mode[k] = on ? (point ? 1u : 2u) : 0u;
        // amcFrame(w)
        float sg = z >= 0.0f ? 1.0f : -1.0f;
        float fa = -1.0f / (sg + z);
        float fc = x * y * fa;
        tx[k] = 1.0f + sg * x * x * fa, ty[k] = sg * fc, tz[k] = -sg * x;
        sx[k] = fc, sy[k] = sg + y * y * fa, sz[k] = -y;
        // the random numbers, in amcEstimateVsl's order
        uint32_t state = amcHash(Q.pixelHash[k] ^ amcHash(Q.sampleHash[k] ^ columnHash));
        float rot = 2.0f * AMC_PI * amcHashUniform(&state);
        for (int s = 0; s < kVsl; ++s) {
            cone[s][k] = (float(s) + amcHashUniform(&state)) / n;
            phi[s][k] = rot + 2.39996323f * float(s);
        }
        for (int s = 0; s < kVsl; ++s) {
            u0[s][k] = amcHashUniform(&state);
            u1[s][k] = amcHashUniform(&state);
            phi[kVsl + s][k] = 2.0f * AMC_PI * amcHashUniform(&state);
        }
    }
    // The point estimate (amcEstimateSides) where the cone vanishes, a sphere far smaller than its
    // distance: found only when some lane needs it.
    bool anyPoint = false;
    for (size_t k = 0; k < kEstimatorLanes; ++k) anyPoint |= mode[k] == 1u;
    if (anyPoint) {
#pragma GCC unroll 1
        for (size_t k = 0; k < kEstimatorLanes; ++k) {
            float fr, fg, fb;
            receiverBsdf(L, k, wx[k], wy[k], wz[k], fr, fg, fb);
            qr[k] = pr * er[k] * fr * gp[k], qg[k] = pg * eg[k] * fg * gp[k], qb[k] = pb * eb[k] * fb * gp[k];
        }
    } else {
        std::fill(qr, qr + kEstimatorLanes, 0.0f), std::fill(qg, qg + kEstimatorLanes, 0.0f), std::fill(qb, qb + kEstimatorLanes, 0.0f);
    }
#pragma GCC unroll 1
    for (size_t k = 0; k < kEstimatorLanes; ++k) {
        const float x = wx[k], y = wy[k], z = wz[k], omc = oneMinusCos[k], p = pc[k], ps = Q.ps[k];
        const float cosC = 1.0f - omc;
        float ar = 0.0f, ag = 0.0f, ab = 0.0f;
#pragma GCC unroll 4  // kVsl: the samples written out, so that the loop over the lanes vectorizes
        for (int s = 0; s < kVsl; ++s) {
            // uniform in the cone
            float cosT = 1.0f - cone[s][k] * omc;
            float sinT = std::sqrt(amcFmax(0.0f, 1.0f - cosT * cosT));
            float sp, cp;
            amcSinCos(phi[s][k], &sp, &cp);
            float kx = tx[k] * (sinT * cp) + sx[k] * (sinT * sp) + x * cosT;
            float ky = ty[k] * (sinT * cp) + sy[k] * (sinT * sp) + y * cosT;
            float kz = tz[k] * (sinT * cp) + sz[k] * (sinT * sp) + z * cosT;
            float fr, fg, fb;
            float pdf = vslBsdf(L, k, ps, kx, ky, kz, fr, fg, fb);
            float wgt = 1.0f / (n * (p + pdf));
            ar = ar + fr * wgt, ag = ag + fg * wgt, ab = ab + fb * wgt;
        }
        const bool sampled = L.cv[k] > 0.0f;  // amcBsdfSample samples nothing otherwise
        const float nx = L.nx[k], ny = L.ny[k], nz = L.nz[k], ox = L.vx[k], oy = L.vy[k], oz = L.vz[k];
        const float a2 = L.alpha[k] * L.alpha[k];
#pragma GCC unroll 4
        for (int s = 0; s < kVsl; ++s) {
            // amcVslSample: the specular lobe's direction and the diffuse one, the lobe u0 picks
            const float v1 = u1[s][k];
            float sv, c;
            amcSinCos(phi[kVsl + s][k], &sv, &c);
            float cosT = std::sqrt((1.0f - v1) / (1.0f + (a2 - 1.0f) * v1));
            float sinT = std::sqrt(amcFmax(0.0f, 1.0f - cosT * cosT));
            float hx = Q.tx[k] * (sinT * c) + Q.bx[k] * (sinT * sv) + nx * cosT;
            float hy = Q.ty[k] * (sinT * c) + Q.by[k] * (sinT * sv) + ny * cosT;
            float hz = Q.tz[k] * (sinT * c) + Q.bz[k] * (sinT * sv) + nz * cosT;
            float oh = ox * hx + oy * hy + oz * hz;
            float rr = std::sqrt(v1), cz = std::sqrt(amcFmax(0.0f, 1.0f - v1));
            bool spec = u0[s][k] < ps;
            float kx = spec ? hx * (2.0f * oh) - ox : Q.tx[k] * (rr * c) + Q.bx[k] * (rr * sv) + nx * cz;
            float ky = spec ? hy * (2.0f * oh) - oy : Q.ty[k] * (rr * c) + Q.by[k] * (rr * sv) + ny * cz;
            float kz = spec ? hz * (2.0f * oh) - oz : Q.tz[k] * (rr * c) + Q.bz[k] * (rr * sv) + nz * cz;
            bool in = sampled & !((nx * kx + ny * ky + nz * kz <= 0.0f) | (kx * x + ky * y + kz * z < cosC));
            float fr, fg, fb;
            float pdf = vslBsdf(L, k, ps, kx, ky, kz, fr, fg, fb);
            in = in & !(pdf <= 0.0f);
            float wgt = 1.0f / (n * (p + pdf));
            ar = ar + keep(in, fr * wgt), ag = ag + keep(in, fg * wgt), ab = ab + keep(in, fb * wgt);
        }
        const float g = scale[k];
        const bool sphere = mode[k] == 2u, point = mode[k] == 1u;
        float cr = pr * er[k] * ar * g, cg = pg * eg[k] * ag * g, cb = pb * eb[k] * ab * g;
        outR[k] = either(sphere, cr, point, qr[k]);
        outG[k] = either(sphere, cg, point, qg[k]);
        outB[k] = either(sphere, cb, point, qb[k]);
    }
}

}  // namespace

void estimateLanes(const ReceiverLanes& L, const AmcVpl& v, const AmcBsdfSide& vs, float dmin, float* outR, float* outG, float* outB) {
    if (v.kind == AMC_VPL_SPOT) lanes<Light::Spot>(L, v, vs, dmin, outR, outG, outB);
    else if (AMC_VPL_OMNI(v.kind)) lanes<Light::Omni>(L, v, vs, dmin, outR, outG, outB);
    else if (v.kind == AMC_VPL_AREA) lanes<Light::Area>(L, v, vs, dmin, outR, outG, outB);
    else lanes<Light::Surface>(L, v, vs, dmin, outR, outG, outB);
}

void estimateVslLanes(const ReceiverLanes& L, const VslLanes& Q, const AmcVpl& v, const AmcBsdfSide& vs, float dmin, float radius,
                      uint32_t column, float* outR, float* outG, float* outB) {
    if (radius <= 0.0f || AMC_VPL_OMNI(v.kind)) estimateLanes(L, v, vs, dmin, outR, outG, outB);  // amcEstimateVsl's point
    else if (v.kind == AMC_VPL_AREA) vslLanes<Light::Area>(L, Q, v, vs, dmin, radius, column, outR, outG, outB);
    else vslLanes<Light::Surface>(L, Q, v, vs, dmin, radius, column, outR, outG, outB);
}

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
void accumulateLanes(uint32_t bits, const uint32_t* __restrict shift, const float* __restrict r, const float* __restrict g,
                     const float* __restrict b, double* __restrict sr, double* __restrict sg, double* __restrict sb) {
    // Adding +0 where the bit is clear leaves the sum as it is: it starts at +0 and is never -0
    // (x + y is -0 only when both are), so the sums are those of the branch, bit for bit.
#pragma GCC unroll 1
    for (size_t k = 0; k < kEstimatorLanes; ++k) {
        const bool on = (bits >> shift[k]) & 1u;
        sr[k] += on ? double(r[k]) : 0.0;
        sg[k] += on ? double(g[k]) : 0.0;
        sb[k] += on ? double(b[k]) : 0.0;
    }
}

}  // namespace amc
