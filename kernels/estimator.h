/* The many-lights estimator of one receiver-VPL pair without visibility (the entry S_ij of the
 * paper's M = S o V), written once for the C++ reference and the OpenCL kernels.
 *
 * Receiver i at x_i (normal n_i, outgoing wo, BSDF f_i); VPL j at x_j;
 * w = (x_j - x_i)/|x_j - x_i|, d = |x_j - x_i|, d_min the clamping distance:
 *   surface VPL: P_j f_j(w_in, -w) f_i(w, wo) |n_j.w| |n_i.w| / max(d, d_min)^2
 *   area-emitter sample: (P_j / pi) max(0, -n_j.w) f_i(w, wo) |n_i.w| / max(d, d_min)^2
 *   point light: I_j f_i(w, wo) |n_i.w| / d^2 (spot: times the cone falloff; a distant light,
 *   an environment sample or a directional light as a point light far out, the same)
 */
#ifndef AMC_KERNELS_ESTIMATOR_H
#define AMC_KERNELS_ESTIMATOR_H

#include "bsdf.h"
#include "types.h"

AMC_FN AmcMaterial amcReceiverMaterial(const AmcReceiver* r) {
    AmcMaterial m;
    m.baseColor = amcLoad3(r->albedo);
    m.roughness = r->roughness;
    m.metallic = r->metallic;
    m.specular = r->specular;
    return m;
}

AMC_FN AmcMaterial amcVplMaterial(const AmcVpl* v) {
    AmcMaterial m;
    m.baseColor = amcLoad3(v->albedo);
    m.roughness = v->roughness;
    m.metallic = v->metallic;
    m.specular = v->specular;
    return m;
}

/* Spot cone falloff: 1 inside cosInner, 0 outside cosOuter, smooth in between. */
AMC_FN float amcSpotFalloff(float cosAngle, float cosInner, float cosOuter) {
    if (cosAngle <= cosOuter) return 0.0f;
    if (cosAngle >= cosInner || cosInner <= cosOuter) return 1.0f;
    float t = (cosAngle - cosOuter) / (cosInner - cosOuter);
    return t * t * (3.0f - 2.0f * t);
}

/* A receiver's BSDF with wo fixed, a VPL's with w_in fixed (used by surface VPLs only):
 * computed once per receiver and per light, reused for every pair. */
AMC_FN AmcBsdfSide amcReceiverSide(const AmcReceiver* r) {
    return amcBsdfFix(amcReceiverMaterial(r), amcLoad3(r->normal), amcLoad3(r->wo));
}
AMC_FN AmcBsdfSide amcVplSide(const AmcVpl* v) { return amcBsdfFix(amcVplMaterial(v), amcLoad3(v->normal), amcLoad3(v->win)); }

/* The VPL's emission toward unit direction toR (from the VPL to the receiver), per unit power:
 * f_j(w_in, toR) |n_j.toR| for a surface VPL (its normal was turned toward the incoming light
 * when it was stored; vs = amcVplSide(v)), max(0, n_j.toR) / pi for an area-emitter sample. */
AMC_FN AmcV3 amcVplEmission(const AmcVpl* v, const AmcBsdfSide* vs, AmcV3 toR) {
    AmcV3 nj = amcLoad3(v->normal);
    if (v->kind == AMC_VPL_AREA) {
        float e = amcFmax(0.0f, amcDot(nj, toR)) * AMC_INV_PI;
        return amcV3(e, e, e);
    }
    return amcScale(amcBsdfEvalFixed(vs, toR), fabs(amcDot(nj, toR)));
}

/* The unit direction w from the receiver to the VPL, their distance d and the receiver cosine
 * n_i.w; 0 when the pair exchanges no light (the same point, or the VPL behind the receiver). */
AMC_FN int amcPairGeometry(const AmcReceiver* r, const AmcVpl* v, AmcV3* w, float* d, float* cosI) {
    AmcV3 dv = amcSub(amcLoad3(v->pos), amcLoad3(r->pos));
    float d2 = amcDot(dv, dv);
    if (d2 <= 0.0f) return 0;
    *d = sqrt(d2);
    *w = amcScale(dv, 1.0f / *d);
    *cosI = amcDot(amcLoad3(r->normal), *w);
    return *cosI > 0.0f;
}

/* The estimator, given rs = amcReceiverSide(r) and vs = amcVplSide(v). */
AMC_FN AmcV3 amcEstimateSides(const AmcReceiver* r, const AmcBsdfSide* rs, const AmcVpl* v, const AmcBsdfSide* vs, float dmin) {
    AmcV3 w;
    float d, cosI;
    if (!amcPairGeometry(r, v, &w, &d, &cosI)) return amcV3(0.0f, 0.0f, 0.0f);
    AmcV3 power = amcLoad3(v->power);
    if (AMC_VPL_OMNI(v->kind)) {
        AmcV3 fi = amcBsdfEvalFixed(rs, w);
        float g = cosI / (d * d);
        if (v->kind == AMC_VPL_SPOT)
            g *= amcSpotFalloff(-amcDot(amcLoad3(v->normal), w), v->cosInner, v->cosOuter);
        return amcScale(amcMul(power, fi), g);
    }
    /* The VPL's side first: where it sends nothing toward the receiver (behind its surface), the
     * product is 0 whatever the receiver's BSDF (finite: alpha >= 1e-3), which is not evaluated. */
    AmcV3 e = amcVplEmission(v, vs, amcScale(w, -1.0f));
    if (e.x <= 0.0f && e.y <= 0.0f && e.z <= 0.0f) return amcV3(0.0f, 0.0f, 0.0f);
    AmcV3 fi = amcBsdfEvalFixed(rs, w);
    float dc = amcFmax(d, dmin);
    return amcScale(amcMul(amcMul(power, e), fi), cosI / (dc * dc));
}

AMC_FN AmcV3 amcEstimate(const AmcReceiver* r, const AmcVpl* v, float dmin) {
    AmcBsdfSide rs = amcReceiverSide(r), vs = amcVplSide(v);
    return amcEstimateSides(r, &rs, v, &vs, dmin);
}

/* ---- Virtual spherical lights (Hasan et al. 2009), shade --vsl.
 *
 * VPL j spread over a sphere of radius r_j around x_j. Seen from receiver i the sphere fills a
 * cone around w of half-angle asin(min(r_j / d, 1)), of solid angle Omega. The receiver's BSDF
 * is integrated over that cone instead of being evaluated in the one direction w:
 *   L = P_j E_j(-w) |n_i.w| (1/Omega) Int_cone f_i(w', wo) dw' / max(d, d_min)^2,
 * with E_j(-w) = f_j(w_in, -w) |n_j.w| for a surface VPL and max(0, -n_j.w) / pi for an
 * area-emitter sample, as in amcEstimate. A glossy lobe narrower than the cone is so spread over
 * it: the spike a point VPL leaves in a glossy reflection becomes a smooth highlight, and the
 * lobe's energy is kept as long as it lies inside the cone. The integral is estimated with
 * AMC_VSL_SAMPLES directions drawn uniformly in the cone (stratified) and as many from the
 * receiver's BSDF (kept when they fall inside the cone), combined by the balance heuristic, so
 * that a narrow lobe is found by the BSDF samples and a broad one by the cone samples. The
 * random numbers are a hash of (pixel, sample, column): the same on every device and thread
 * count. Point and spot lights stay points; a vanishing cone gives the point estimate; on a
 * Lambertian receiver the mean equals the point value but for the part of the cone below the
 * horizon. */
#define AMC_VSL_SAMPLES 4

/* The hash's steps on x, an unsigned integer or (lanes.h) a vector of them. */
#define AMC_HASH_STEPS(x) \
    do {                  \
        x ^= x >> 16;     \
        x *= 0x7feb352du; \
        x ^= x >> 15;     \
        x *= 0x846ca68bu; \
        x ^= x >> 16;     \
    } while (0)
AMC_FN amc_u32 amcHash(amc_u32 x) {
    AMC_HASH_STEPS(x);
    return x;
}
/* A uniform number in [0, 1) from the state, which it advances. */
AMC_FN float amcHashUniform(amc_u32* state) {
    *state = amcHash(*state + 0x9e3779b9u);
    return (float)(*state >> 8) * (1.0f / 16777216.0f);
}

AMC_FN AmcV3 amcEstimateVsl(const AmcReceiver* r, const AmcBsdfSide* rs, const AmcVpl* v, const AmcBsdfSide* vs, float dmin,
                            float radius, amc_u32 seed) {
    if (radius <= 0.0f || AMC_VPL_OMNI(v->kind)) return amcEstimateSides(r, rs, v, vs, dmin);
    AmcV3 zero = amcV3(0.0f, 0.0f, 0.0f), w;
    float d, cosI;
    if (!amcPairGeometry(r, v, &w, &d, &cosI)) return zero;
    AmcV3 ni = amcLoad3(r->normal), wo = amcLoad3(r->wo);
    AmcV3 e = amcVplEmission(v, vs, amcScale(w, -1.0f));
    if (e.x <= 0.0f && e.y <= 0.0f && e.z <= 0.0f) return zero;
    float sinC = amcFmin(radius / d, 1.0f);
    float oneMinusCos = sinC * sinC / (1.0f + sqrt(amcFmax(0.0f, 1.0f - sinC * sinC))); /* 1 - cos, without cancellation */
    float omega = 2.0f * AMC_PI * oneMinusCos;
    if (omega < 1e-7f) return amcEstimateSides(r, rs, v, vs, dmin);
    float cosC = 1.0f - oneMinusCos;
    AmcMaterial mi = amcReceiverMaterial(r);
    AmcV3 t, b;
    amcFrame(w, &t, &b);
    amc_u32 state = seed;
    float rot = 2.0f * AMC_PI * amcHashUniform(&state);
    const float n = (float)AMC_VSL_SAMPLES, pc = 1.0f / omega;
    AmcV3 sum = zero;
    for (int k = 0; k < AMC_VSL_SAMPLES; ++k) {
        /* uniform in the cone, stratified in cos(theta), spread in phi by the golden angle */
        float u = ((float)k + amcHashUniform(&state)) / n;
        float cosT = 1.0f - u * oneMinusCos;
        float sinT = sqrt(amcFmax(0.0f, 1.0f - cosT * cosT));
        float phi = rot + 2.39996323f * (float)k;
        AmcV3 wk = amcAdd(amcAdd(amcScale(t, sinT * cos(phi)), amcScale(b, sinT * sin(phi))), amcScale(w, cosT));
        float pb = amcBsdfPdf(mi, ni, wk, wo);
        sum = amcAdd(sum, amcScale(amcBsdfEvalFixed(rs, wk), 1.0f / (n * (pc + pb))));
    }
    for (int k = 0; k < AMC_VSL_SAMPLES; ++k) {
        float u0 = amcHashUniform(&state), u1 = amcHashUniform(&state), u2 = amcHashUniform(&state);
        AmcV3 wk;
        float pb = amcBsdfSample(mi, ni, wo, u0, u1, u2, &wk);
        if (pb <= 0.0f || amcDot(wk, w) < cosC) continue;
        sum = amcAdd(sum, amcScale(amcBsdfEvalFixed(rs, wk), 1.0f / (n * (pc + pb))));
    }
    float dc = amcFmax(d, dmin);
    return amcScale(amcMul(amcMul(amcLoad3(v->power), e), sum), cosI * pc / (dc * dc));
}

/* The seed of a receiver-column pair for amcEstimateVsl. */
AMC_FN amc_u32 amcVslSeed(const AmcReceiver* r, amc_u32 column) {
    return amcHash(r->pixel * 0x9e3779b1u ^ amcHash(r->sample * 0x85ebca77u ^ amcHash(column + 0x27d4eb2fu)));
}

#endif
