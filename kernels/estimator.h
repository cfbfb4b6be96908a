/* The many-lights estimator of one receiver-VPL pair without visibility (the entry S_ij of the
 * paper's M = S o V), written once for the C++ reference and the OpenCL kernels.
 *
 * Receiver i at x_i (normal n_i, outgoing wo, BSDF f_i); VPL j at x_j;
 * w = (x_j - x_i)/|x_j - x_i|, d = |x_j - x_i|, d_min the clamping distance:
 *   surface VPL: P_j f_j(w_in, -w) f_i(w, wo) |n_j.w| |n_i.w| / max(d, d_min)^2
 *   area-emitter sample: (P_j / pi) max(0, -n_j.w) f_i(w, wo) |n_i.w| / max(d, d_min)^2
 *   point light: I_j f_i(w, wo) |n_i.w| / d^2 (spot: times the cone falloff)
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

AMC_FN AmcV3 amcEstimate(const AmcReceiver* r, const AmcVpl* v, float dmin) {
    AmcV3 zero = amcV3(0.0f, 0.0f, 0.0f);
    AmcV3 xi = amcLoad3(r->pos), ni = amcLoad3(r->normal), wo = amcLoad3(r->wo);
    AmcV3 xj = amcLoad3(v->pos);
    AmcV3 dv = amcSub(xj, xi);
    float d2 = amcDot(dv, dv);
    if (d2 <= 0.0f) return zero;
    float d = sqrt(d2);
    AmcV3 w = amcScale(dv, 1.0f / d);
    float cosI = amcDot(ni, w);
    if (cosI <= 0.0f) return zero;
    AmcV3 fi = amcBsdfEval(amcReceiverMaterial(r), ni, w, wo);
    AmcV3 power = amcLoad3(v->power);
    float g;
    if (v->kind == AMC_VPL_POINT || v->kind == AMC_VPL_SPOT) {
        g = cosI / d2;
        if (v->kind == AMC_VPL_SPOT)
            g *= amcSpotFalloff(-amcDot(amcLoad3(v->normal), w), v->cosInner, v->cosOuter);
        return amcScale(amcMul(power, fi), g);
    }
    float dc = fmax(d, dmin);
    AmcV3 nj = amcLoad3(v->normal);
    if (v->kind == AMC_VPL_AREA) {
        g = fmax(0.0f, -amcDot(nj, w)) * cosI / (dc * dc) * AMC_INV_PI;
        return amcScale(amcMul(power, fi), g);
    }
    /* Surface VPL: its normal was turned toward the incoming light when it was stored. */
    AmcV3 mw = amcScale(w, -1.0f);
    AmcV3 fj = amcBsdfEval(amcVplMaterial(v), nj, amcLoad3(v->win), mw);
    g = fabs(amcDot(nj, w)) * cosI / (dc * dc);
    return amcScale(amcMul(amcMul(power, fj), fi), g);
}

#endif
