/* The point-light estimator of estimator.h (amcEstimateSides) in lanes: one receiver against
 * AMC_LANES cluster lights at a time, in OpenCL vector types, for the shadeLanes kernel.
 *
 * On a CPU device a work-item that loops over clusters one at a time runs scalar code (PoCL
 * vectorizes across work-items only where no loop separates them). Here each work-item holds
 * one receiver and evaluates AMC_LANES lights per step in float16: the SIMD units do the work.
 * A GPU runs the scalar kernel, where the work-items are the lanes.
 *
 * The lights of a batch are stored field-major (AMC_LF_* below): field f of light k at
 * table[f * stride + k], each slice's lights starting at a multiple of AMC_LANES and padded
 * with zero lights. A step whose lights are all hidden from the receiver or all behind it is
 * skipped after the visibility test or after the geometry. The kernel reads the visibility row
 * by row (the host transposes each slice's bits, appendRowMajorBits): a step's 16 bits are one
 * shift of one word. The host fills the table (stages/shade/opencl.cpp); the values are those
 * of the light's AmcVpl and of its amcVplSide. The arithmetic follows amcEstimateSides
 * operation by operation, every branch a select: results agree with the C++ path to float
 * rounding of the per-lane partial sums (tests/unit/cluster_test.cpp). */
#ifndef AMC_KERNELS_LANES_H
#define AMC_KERNELS_LANES_H

#define AMC_LANES 16u

/* Light table fields. */
#define AMC_LF_PX 0u /* position */
#define AMC_LF_PY 1u
#define AMC_LF_PZ 2u
#define AMC_LF_NX 3u /* normal (spot: axis) */
#define AMC_LF_NY 4u
#define AMC_LF_NZ 5u
#define AMC_LF_PR 6u /* power: the cluster's intensity */
#define AMC_LF_PG 7u
#define AMC_LF_PB 8u
#define AMC_LF_MODE 9u /* AMC_LM_* */
#define AMC_LF_VX 10u  /* amcVplSide: v = w_in */
#define AMC_LF_VY 11u
#define AMC_LF_VZ 12u
#define AMC_LF_BR 13u /* base colour */
#define AMC_LF_BG 14u
#define AMC_LF_BB 15u
#define AMC_LF_F0R 16u
#define AMC_LF_F0G 17u
#define AMC_LF_F0B 18u
#define AMC_LF_F90 19u
#define AMC_LF_FS 20u
#define AMC_LF_ALPHA 21u
#define AMC_LF_KDV 22u
#define AMC_LF_G1V 23u
#define AMC_LF_CV 24u
#define AMC_LF_COSIN 25u /* spot cone */
#define AMC_LF_COSOUT 26u
#define AMC_LF_COUNT 27u

/* Emission modes (AMC_LF_MODE), from AmcVpl.kind. */
#define AMC_LM_SURFACE 0.0f
#define AMC_LM_AREA 1.0f
#define AMC_LM_POINT 2.0f
#define AMC_LM_SPOT 3.0f

#ifdef __OPENCL_C_VERSION__

typedef float16 AmcLane;
typedef int16 AmcMask;

#define amcLaneLoad(t, stride, field, k) vload16(0, (t) + (size_t)(field) * (stride) + (k))
#define amcLaneZero ((AmcLane)(0.0f))

AMC_FN AmcLane amcLaneSchlick1(AmcLane f0, AmcLane f90, AmcLane c) {
    AmcLane t = 1.0f - fmin(fmax(c, 0.0f), 1.0f);
    AmcLane t2 = t * t;
    return f0 + (f90 - f0) * t2 * t2 * t;
}

/* amcBsdfEvalFixed in lanes: the side's n, v and terms per lane (n, v, f0: x y z), u per lane,
 * cu = n.u given. Lanes where cu <= 0 or cv <= 0 give 0. */
AMC_FN void amcLaneBsdf(AmcLane nx, AmcLane ny, AmcLane nz, AmcLane vx, AmcLane vy, AmcLane vz, AmcLane br, AmcLane bg,
                        AmcLane bb, AmcLane f0r, AmcLane f0g, AmcLane f0b, AmcLane f90, AmcLane fs, AmcLane alpha,
                        AmcLane kdv, AmcLane g1v, AmcLane cv, AmcLane ux, AmcLane uy, AmcLane uz, AmcLane cu, AmcLane* fr,
                        AmcLane* fg, AmcLane* fb) {
    AmcLane kd = kdv * (1.0f - amcLaneSchlick1(fs, f90, cu));
    AmcLane hx = ux + vx, hy = uy + vy, hz = uz + vz;
    AmcLane hl = sqrt(hx * hx + hy * hy + hz * hz);
    AmcMask hok = hl > 0.0f;
    AmcLane hi = 1.0f / hl;
    hx = select(hx, hx * hi, hok);
    hy = select(hy, hy * hi, hok);
    hz = select(hz, hz * hi, hok);
    AmcLane ch = fmax(nx * hx + ny * hy + nz * hz, 0.0f);
    AmcLane oh = fmax(vx * hx + vy * hy + vz * hz, 0.0f);
    /* D(ch) G1(cu) g1v / (4 cu cv) with one division: D = a2 / (pi q^2), G1(cu) = 2 cu / (cu + r) */
    AmcLane a2 = alpha * alpha;
    AmcLane q = ch * ch * (a2 - 1.0f) + 1.0f;
    AmcLane rt = sqrt(a2 + (1.0f - a2) * cu * cu);
    AmcLane spec = a2 * g1v / ((2.0f * AMC_PI) * q * q * (cu + rt) * cv);
    AmcLane t = 1.0f - oh;
    AmcLane t5 = t * t * t * t * t;
    AmcMask ok = (cu > 0.0f) & (cv > 0.0f);
    *fr = select(amcLaneZero, kd * br + spec * (f0r + (f90 - f0r) * t5), ok);
    *fg = select(amcLaneZero, kd * bg + spec * (f0g + (f90 - f0g) * t5), ok);
    *fb = select(amcLaneZero, kd * bb + spec * (f0b + (f90 - f0b) * t5), ok);
}

/* amcSpotFalloff in lanes. */
AMC_FN AmcLane amcLaneSpotFalloff(AmcLane c, AmcLane cosInner, AmcLane cosOuter) {
    AmcLane t = (c - cosOuter) / (cosInner - cosOuter);
    AmcLane s = t * t * (3.0f - 2.0f * t);
    s = select(s, (AmcLane)(1.0f), (c >= cosInner) | (cosInner <= cosOuter));
    return select(s, amcLaneZero, c <= cosOuter);
}

/* amcEstimateSides for receiver r (rs = amcReceiverSide(r), rs.cv > 0) and the AMC_LANES lights
 * at k of the table; lanes outside vis give 0. Adds the result to (ar, ag, ab). */
AMC_FN void amcLaneEstimate(const AmcReceiver* r, const AmcBsdfSide* rs, __global const float* t, uint stride, uint k,
                            AmcMask vis, float dmin, AmcLane* ar, AmcLane* ag, AmcLane* ab) {
    /* amcPairGeometry */
    AmcLane dx = amcLaneLoad(t, stride, AMC_LF_PX, k) - r->pos[0];
    AmcLane dy = amcLaneLoad(t, stride, AMC_LF_PY, k) - r->pos[1];
    AmcLane dz = amcLaneLoad(t, stride, AMC_LF_PZ, k) - r->pos[2];
    AmcLane d2 = dx * dx + dy * dy + dz * dz;
    AmcLane d = sqrt(d2);
    AmcLane id = 1.0f / d;
    AmcLane wx = dx * id, wy = dy * id, wz = dz * id;
    AmcLane cosI = r->normal[0] * wx + r->normal[1] * wy + r->normal[2] * wz;
    AmcMask ok = vis & (d2 > 0.0f) & (cosI > 0.0f);
    if (!any(ok)) return; /* every light of the step behind the receiver or hidden */
    /* the receiver's BSDF toward w: rs.n is the receiver's normal, so n.w = cosI */
    AmcLane fir, fig, fib;
    amcLaneBsdf((AmcLane)(rs->n.x), (AmcLane)(rs->n.y), (AmcLane)(rs->n.z), (AmcLane)(rs->v.x), (AmcLane)(rs->v.y),
                (AmcLane)(rs->v.z), (AmcLane)(rs->baseColor.x), (AmcLane)(rs->baseColor.y), (AmcLane)(rs->baseColor.z),
                (AmcLane)(rs->f0.x), (AmcLane)(rs->f0.y), (AmcLane)(rs->f0.z), (AmcLane)(rs->f90), (AmcLane)(rs->fs),
                (AmcLane)(rs->alpha), (AmcLane)(rs->kdv), (AmcLane)(rs->g1v), (AmcLane)(rs->cv), wx, wy, wz, cosI, &fir,
                &fig, &fib);
    AmcLane nx = amcLaneLoad(t, stride, AMC_LF_NX, k), ny = amcLaneLoad(t, stride, AMC_LF_NY, k),
            nz = amcLaneLoad(t, stride, AMC_LF_NZ, k);
    AmcLane mode = amcLaneLoad(t, stride, AMC_LF_MODE, k);
    /* the light's emission toward the receiver, toR = -w */
    AmcLane tx = -wx, ty = -wy, tz = -wz;
    AmcLane cj = nx * tx + ny * ty + nz * tz;
    AmcLane er, eg, eb;
    amcLaneBsdf(nx, ny, nz, amcLaneLoad(t, stride, AMC_LF_VX, k), amcLaneLoad(t, stride, AMC_LF_VY, k),
                amcLaneLoad(t, stride, AMC_LF_VZ, k), amcLaneLoad(t, stride, AMC_LF_BR, k), amcLaneLoad(t, stride, AMC_LF_BG, k),
                amcLaneLoad(t, stride, AMC_LF_BB, k), amcLaneLoad(t, stride, AMC_LF_F0R, k),
                amcLaneLoad(t, stride, AMC_LF_F0G, k), amcLaneLoad(t, stride, AMC_LF_F0B, k),
                amcLaneLoad(t, stride, AMC_LF_F90, k), amcLaneLoad(t, stride, AMC_LF_FS, k),
                amcLaneLoad(t, stride, AMC_LF_ALPHA, k), amcLaneLoad(t, stride, AMC_LF_KDV, k),
                amcLaneLoad(t, stride, AMC_LF_G1V, k), amcLaneLoad(t, stride, AMC_LF_CV, k), tx, ty, tz, cj, &er, &eg, &eb);
    AmcLane ac = fabs(cj);
    er *= ac;
    eg *= ac;
    eb *= ac;
    AmcMask area = mode == AMC_LM_AREA;
    AmcLane ea = fmax(0.0f, cj) * AMC_INV_PI;
    er = select(er, ea, area);
    eg = select(eg, ea, area);
    eb = select(eb, ea, area);
    AmcLane pr = amcLaneLoad(t, stride, AMC_LF_PR, k), pg = amcLaneLoad(t, stride, AMC_LF_PG, k),
            pb = amcLaneLoad(t, stride, AMC_LF_PB, k);
    AmcLane dc = fmax(d, dmin);
    AmcLane g = cosI / (dc * dc);
    AmcLane cr = pr * er * fir * g, cg = pg * eg * fig * g, cb = pb * eb * fib * g;
    /* point and spot lights: no emission factor, no clamping */
    AmcMask point = mode >= AMC_LM_POINT;
    if (any(point)) {
        AmcLane gp = cosI / (d * d);
        AmcMask spot = mode == AMC_LM_SPOT;
        if (any(spot)) {
            AmcLane fall = amcLaneSpotFalloff(-(nx * wx + ny * wy + nz * wz), amcLaneLoad(t, stride, AMC_LF_COSIN, k),
                                              amcLaneLoad(t, stride, AMC_LF_COSOUT, k));
            gp = select(gp, gp * fall, spot);
        }
        cr = select(cr, pr * fir * gp, point);
        cg = select(cg, pg * fig * gp, point);
        cb = select(cb, pb * fib * gp, point);
    }
    *ar += select(amcLaneZero, cr, ok);
    *ag += select(amcLaneZero, cg, ok);
    *ab += select(amcLaneZero, cb, ok);
}

/* The sum of the lanes, pairwise in a fixed order. */
AMC_FN float amcLaneSum(AmcLane a) {
    float8 h = a.lo + a.hi;
    float4 q = h.lo + h.hi;
    float2 p = q.lo + q.hi;
    return p.x + p.y;
}

#endif
#endif
