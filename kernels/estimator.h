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

/* sin x and cos x for the directions of amcEstimateVsl (|x| up to about 1e4; NaN gives a finite
 * value): Cody and Waite's reduction by multiples of pi/2 in three parts and Cephes' polynomials
 * on [-pi/4, pi/4] (relative error about 1e-7), in float operations and selects alone. The C
 * library's sinf and cosf differ from one library to another and do not vectorize: with this,
 * the host's scalar and vector code (stages/lib/estimator_lanes.cpp) give the same floats on
 * every machine. */
AMC_FN void amcSinCos(float x, float* sinX, float* cosX) {
    float ax = amcFmin(fabs(x), 1e6f);
    int j = (int)(ax * 1.27323954473516f); /* x in units of pi/4, rounded up to an even number */
    j = (j + 1) & ~1;
    float y = (float)j;
    float r = ((ax - y * 0.78515625f) - y * 2.4187564849853515625e-4f) - y * 3.77489497744594108e-8f;
    float z = r * r;
    float ps = ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f) * z * r + r;
    float pc = ((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z + 4.166664568298827e-2f) * z * z - 0.5f * z + 1.0f;
    int q = (j >> 1) & 3; /* ax = q pi/2 + r, modulo 2 pi */
    float sv = (q & 1) ? pc : ps, cv = (q & 1) ? ps : pc;
    sv = (q & 2) ? -sv : sv;
    cv = ((q + 1) & 2) ? -cv : cv;
    *sinX = x < 0.0f ? -sv : sv;
    *cosX = cv;
}

/* What amcEstimateVsl reads of the receiver beyond its side rs = amcReceiverSide(r) (whose n, v =
 * wo, cv = n.wo and alpha it uses too), the same for every light: the frame of n (tn, bn:
 * amcToWorld's), the lobe probability of amcBsdfSample (0 where n.wo <= 0) and amcVslSeed's
 * terms of the receiver. Found once per receiver. */
typedef struct AmcVslReceiver {
    AmcV3 tn, bn;
    float ps;
    amc_u32 pixelHash, sampleHash;
} AmcVslReceiver;

AMC_FN AmcVslReceiver amcVslReceiver(const AmcReceiver* r, const AmcBsdfSide* rs) {
    AmcVslReceiver q;
    amcFrame(rs->n, &q.tn, &q.bn);
    q.ps = rs->cv > 0.0f ? amcSpecularProbability(amcReceiverMaterial(r), rs->cv) : 0.0f;
    q.pixelHash = r->pixel * 0x9e3779b1u;
    q.sampleHash = r->sample * 0x85ebca77u;
    return q;
}

/* amcBsdfEvalFixed(s, u), and amcBsdfPdf of the receiver toward u (its material, n and wo, whose
 * lobe probability is ps) into *pdf, at once: s is the receiver's side, so the two share the half
 * vector and D, found once. The same floats as the two calls. */
AMC_FN AmcV3 amcVslBsdf(const AmcBsdfSide* s, float ps, AmcV3 u, float* pdf) {
    float cu = amcDot(s->n, u);
    *pdf = 0.0f;
    if (cu <= 0.0f || s->cv <= 0.0f) return amcV3(0.0f, 0.0f, 0.0f);
    float kd = s->kdv * (1.0f - amcSchlick1(s->fs, s->f90, cu));
    AmcV3 h = amcNormalize(amcAdd(u, s->v));
    float ch = amcFmax(amcDot(s->n, h), 0.0f);
    float vh = amcDot(s->v, h);
    float oh = amcFmax(vh, 0.0f);
    float dd = amcGgxD(ch, s->alpha);
    float spec = dd * amcSmithG1(cu, s->alpha) * s->g1v / (4.0f * cu * s->cv);
    float pSpec = vh > 0.0f ? dd * ch / (4.0f * vh) : 0.0f;
    *pdf = ps * pSpec + (1.0f - ps) * cu * AMC_INV_PI;
    float t = 1.0f - oh;
    float t5 = t * t * t * t * t;
    return amcV3(kd * s->baseColor.x + spec * (s->f0.x + (s->f90 - s->f0.x) * t5),
                 kd * s->baseColor.y + spec * (s->f0.y + (s->f90 - s->f0.y) * t5),
                 kd * s->baseColor.z + spec * (s->f0.z + (s->f90 - s->f0.z) * t5));
}

/* The direction amcBsdfSample draws from (u0, u1, u2) for the receiver of side s and terms q
 * (s->cv > 0), the same floats but for the angle's sine and cosine (amcSinCos); whether it lies
 * above the surface is left to the caller. */
AMC_FN AmcV3 amcVslSample(const AmcBsdfSide* s, const AmcVslReceiver* q, float u0, float u1, float u2) {
    float sp, cp;
    amcSinCos(2.0f * AMC_PI * u2, &sp, &cp);
    if (u0 < q->ps) {
        float a2 = s->alpha * s->alpha;
        float cosT = sqrt((1.0f - u1) / (1.0f + (a2 - 1.0f) * u1));
        float sinT = sqrt(amcFmax(0.0f, 1.0f - cosT * cosT));
        AmcV3 h = amcAdd(amcAdd(amcScale(q->tn, sinT * cp), amcScale(q->bn, sinT * sp)), amcScale(s->n, cosT));
        float oh = amcDot(s->v, h);
        return amcSub(amcScale(h, 2.0f * oh), s->v);
    }
    float rr = sqrt(u1);
    return amcAdd(amcAdd(amcScale(q->tn, rr * cp), amcScale(q->bn, rr * sp)), amcScale(s->n, sqrt(amcFmax(0.0f, 1.0f - u1))));
}

/* rs = amcReceiverSide(r), q = amcVslReceiver(r, rs), vs = amcVplSide(v). */
AMC_FN AmcV3 amcEstimateVsl(const AmcReceiver* r, const AmcBsdfSide* rs, const AmcVslReceiver* q, const AmcVpl* v,
                            const AmcBsdfSide* vs, float dmin, float radius, amc_u32 seed) {
    if (radius <= 0.0f || AMC_VPL_OMNI(v->kind)) return amcEstimateSides(r, rs, v, vs, dmin);
    AmcV3 zero = amcV3(0.0f, 0.0f, 0.0f), w;
    float d, cosI;
    if (!amcPairGeometry(r, v, &w, &d, &cosI)) return zero;
    AmcV3 e = amcVplEmission(v, vs, amcScale(w, -1.0f));
    if (e.x <= 0.0f && e.y <= 0.0f && e.z <= 0.0f) return zero;
    float sinC = amcFmin(radius / d, 1.0f);
    float oneMinusCos = sinC * sinC / (1.0f + sqrt(amcFmax(0.0f, 1.0f - sinC * sinC))); /* 1 - cos, without cancellation */
    float omega = 2.0f * AMC_PI * oneMinusCos;
    if (omega < 1e-7f) return amcEstimateSides(r, rs, v, vs, dmin);
    float cosC = 1.0f - oneMinusCos;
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
        float sp, cp;
        amcSinCos(phi, &sp, &cp);
        AmcV3 wk = amcAdd(amcAdd(amcScale(t, sinT * cp), amcScale(b, sinT * sp)), amcScale(w, cosT));
        float pb;
        AmcV3 f = amcVslBsdf(rs, q->ps, wk, &pb);
        sum = amcAdd(sum, amcScale(f, 1.0f / (n * (pc + pb))));
    }
    /* amcBsdfSample's directions, kept when they fall inside the cone (none where n.wo <= 0,
     * where it samples nothing) */
    for (int k = 0; k < AMC_VSL_SAMPLES && rs->cv > 0.0f; ++k) {
        float u0 = amcHashUniform(&state), u1 = amcHashUniform(&state), u2 = amcHashUniform(&state);
        AmcV3 wk = amcVslSample(rs, q, u0, u1, u2);
        if (amcDot(rs->n, wk) <= 0.0f || amcDot(wk, w) < cosC) continue;
        float pb;
        AmcV3 f = amcVslBsdf(rs, q->ps, wk, &pb);
        if (pb <= 0.0f) continue;
        sum = amcAdd(sum, amcScale(f, 1.0f / (n * (pc + pb))));
    }
    float dc = amcFmax(d, dmin);
    return amcScale(amcMul(amcMul(amcLoad3(v->power), e), sum), cosI * pc / (dc * dc));
}

/* The seed of a receiver-column pair for amcEstimateVsl. */
AMC_FN amc_u32 amcVslSeed(const AmcReceiver* r, amc_u32 column) {
    return amcHash(r->pixel * 0x9e3779b1u ^ amcHash(r->sample * 0x85ebca77u ^ amcHash(column + 0x27d4eb2fu)));
}

#endif
