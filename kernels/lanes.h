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
 * with zero lights. Only the columns some receiver of the slice sees are there (the host leaves
 * out those hidden from all of them, stages/shade/shade.h visibleColumns), each with its column
 * of the cut; a step whose lights are all hidden from the receiver or all behind it is skipped
 * after the visibility test or after the geometry. The kernel reads the visibility row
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
#define AMC_LF_RADIUS 27u /* the virtual spherical light's radius (shadeLanesVsl; 0: a point) */
#define AMC_LF_COLUMN 28u /* the light's column of the slice's cut, its bits (as_uint): amcVslSeed's */
#define AMC_LF_COUNT 29u

/* Emission modes (AMC_LF_MODE), from AmcVpl.kind. */
#define AMC_LM_SURFACE 0.0f
#define AMC_LM_AREA 1.0f
#define AMC_LM_POINT 2.0f
#define AMC_LM_SPOT 3.0f

#ifdef __OPENCL_C_VERSION__

/* Inlined whatever the compiler's heuristics say, where the compiler is Clang (PoCL's is). */
#ifdef __clang__
#define AMC_ALWAYS_INLINE __attribute__((always_inline))
#else
#define AMC_ALWAYS_INLINE
#endif

typedef float16 AmcLane;
typedef int16 AmcMask;

#define amcLaneLoad(t, stride, field, k) vload16(0, (t) + (size_t)(field) * (stride) + (k))
#define amcLaneZero ((AmcLane)(0.0f))

AMC_FN AmcLane amcLaneSchlick1(AmcLane f0, AmcLane f90, AmcLane c) {
    AmcLane t = 1.0f - fmin(fmax(c, 0.0f), 1.0f);
    AmcLane t2 = t * t;
    return f0 + (f90 - f0) * t2 * t2 * t;
}

/* amcNormalize in lanes: (x, y, z) over its length, left as it is where that is 0. */
AMC_FN void amcLaneNormalize(AmcLane* x, AmcLane* y, AmcLane* z) {
    AmcLane l = sqrt(*x * *x + *y * *y + *z * *z);
    AmcMask ok = l > 0.0f;
    AmcLane il = 1.0f / l;
    *x = select(*x, *x * il, ok);
    *y = select(*y, *y * il, ok);
    *z = select(*z, *z * il, ok);
}

/* amcBsdfEvalFixed in lanes: the side's n, v and terms per lane (n, v, f0: x y z), u per lane,
 * cu = n.u given. Lanes where cu <= 0 or cv <= 0 give 0. */
AMC_FN void amcLaneBsdf(AmcLane nx, AmcLane ny, AmcLane nz, AmcLane vx, AmcLane vy, AmcLane vz, AmcLane br, AmcLane bg,
                        AmcLane bb, AmcLane f0r, AmcLane f0g, AmcLane f0b, AmcLane f90, AmcLane fs, AmcLane alpha,
                        AmcLane kdv, AmcLane g1v, AmcLane cv, AmcLane ux, AmcLane uy, AmcLane uz, AmcLane cu, AmcLane* fr,
                        AmcLane* fg, AmcLane* fb) {
    AmcLane kd = kdv * (1.0f - amcLaneSchlick1(fs, f90, cu));
    AmcLane hx = ux + vx, hy = uy + vy, hz = uz + vz;
    amcLaneNormalize(&hx, &hy, &hz);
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

/* What a step's pairs give the VSL estimator besides the point estimate: the unit direction
 * toward each light, the distance, the receiver cosine and the light's emission toward the
 * receiver (amcVplEmission: before its power). */
typedef struct AmcLanePair {
    AmcLane wx, wy, wz, d, cosI, er, eg, eb;
} AmcLanePair;

/* amcEstimateSides for receiver r (rs = amcReceiverSide(r), rs.cv > 0) and the AMC_LANES lights
 * at k of the table, into (cr, cg, cb), and the pair's terms into q. Returns the lanes in vis that
 * exchange light (d > 0, the light in front of the receiver): when there are none, nothing is
 * set. Always inlined: called from both estimators, PoCL's compiler otherwise calls it, and
 * shadeLanes ran 2-4 % slower on its CPU device. */
AMC_FN AMC_ALWAYS_INLINE AmcMask amcLanePoint(const AmcReceiver* r, const AmcBsdfSide* rs, __global const float* t,
                                                           uint stride, uint k, AmcMask vis, float dmin, AmcLane* outR,
                                                           AmcLane* outG, AmcLane* outB, AmcLanePair* q) {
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
    if (!any(ok)) return ok; /* every light of the step behind the receiver or hidden */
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
    *outR = cr;
    *outG = cg;
    *outB = cb;
    q->wx = wx, q->wy = wy, q->wz = wz, q->d = d, q->cosI = cosI, q->er = er, q->eg = eg, q->eb = eb;
    return ok;
}

/* amcEstimateSides for receiver r (rs = amcReceiverSide(r), rs.cv > 0) and the AMC_LANES lights
 * at k of the table; lanes outside vis give 0. Adds the result to (ar, ag, ab). */
AMC_FN void amcLaneEstimate(const AmcReceiver* r, const AmcBsdfSide* rs, __global const float* t, uint stride, uint k,
                            AmcMask vis, float dmin, AmcLane* ar, AmcLane* ag, AmcLane* ab) {
    AmcLane cr, cg, cb;
    AmcLanePair q;
    AmcMask ok = amcLanePoint(r, rs, t, stride, k, vis, dmin, &cr, &cg, &cb, &q);
    if (!any(ok)) return;
    *ar += select(amcLaneZero, cr, ok);
    *ag += select(amcLaneZero, cg, ok);
    *ab += select(amcLaneZero, cb, ok);
}

/* ---- Virtual spherical lights in lanes (amcEstimateVsl, estimator.h), for shadeLanesVsl: the
 * same directions, random numbers and sums lane by lane, every branch a select. */

/* amcSinCos in lanes. */
AMC_FN void amcLaneSinCos(AmcLane x, AmcLane* sinX, AmcLane* cosX) {
    AmcLane ax = fmin(fabs(x), 1e6f);
    int16 j = convert_int16(ax * 1.27323954473516f);
    j = (j + 1) & ~1;
    AmcLane y = convert_float16(j);
    AmcLane r = ((ax - y * 0.78515625f) - y * 2.4187564849853515625e-4f) - y * 3.77489497744594108e-8f;
    AmcLane z = r * r;
    AmcLane ps = ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f) * z * r + r;
    AmcLane pc = ((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z + 4.166664568298827e-2f) * z * z - 0.5f * z + 1.0f;
    int16 q = (j >> 1) & 3;
    AmcMask odd = (q & 1) != 0;
    AmcLane sv = select(ps, pc, odd), cv = select(pc, ps, odd);
    sv = select(sv, -sv, (q & 2) != 0);
    cv = select(cv, -cv, ((q + 1) & 2) != 0);
    *sinX = select(sv, -sv, x < 0.0f);
    *cosX = cv;
}

AMC_FN uint16 amcLaneHash(uint16 x) {
    AMC_HASH_STEPS(x);
    return x;
}
AMC_FN AmcLane amcLaneHashUniform(uint16* state) {
    *state = amcLaneHash(*state + 0x9e3779b9u);
    return convert_float16(*state >> 8) * (1.0f / 16777216.0f);
}

/* The receiver's BSDF f(u, wo) (amcLaneBsdf's floats) into (fr, fg, fb), and its amcBsdfPdf for
 * u, at once, for unit u per lane (amcVslBsdf in lanes): the half vector and the GGX terms found
 * once. rs = amcReceiverSide(r), ps its lobe probability (AmcVslReceiver). Lanes where n.u <= 0
 * give 0 for both. */
AMC_FN AmcLane amcLaneReceiverBsdfPdf(const AmcBsdfSide* rs, float ps, AmcLane ux, AmcLane uy, AmcLane uz, AmcLane* fr,
                                      AmcLane* fg, AmcLane* fb) {
    AmcLane cu = rs->n.x * ux + rs->n.y * uy + rs->n.z * uz;
    AmcLane kd = rs->kdv * (1.0f - amcLaneSchlick1((AmcLane)(rs->fs), (AmcLane)(rs->f90), cu));
    AmcLane hx = ux + rs->v.x, hy = uy + rs->v.y, hz = uz + rs->v.z;
    amcLaneNormalize(&hx, &hy, &hz);
    AmcLane ch = fmax(rs->n.x * hx + rs->n.y * hy + rs->n.z * hz, 0.0f);
    AmcLane vh = rs->v.x * hx + rs->v.y * hy + rs->v.z * hz;
    AmcLane oh = fmax(vh, 0.0f);
    /* D(ch) G1(cu) g1v / (4 cu cv) with one division: D = a2 / (pi dd^2), G1(cu) = 2 cu / (cu + rt) */
    float a2 = rs->alpha * rs->alpha;
    AmcLane dd = ch * ch * (a2 - 1.0f) + 1.0f;
    AmcLane rt = sqrt(a2 + (1.0f - a2) * cu * cu);
    AmcLane spec = a2 * rs->g1v / ((2.0f * AMC_PI) * dd * dd * (cu + rt) * rs->cv);
    AmcLane t = 1.0f - oh;
    AmcLane t5 = t * t * t * t * t;
    AmcMask ok = (cu > 0.0f) & (AmcMask)(rs->cv > 0.0f ? -1 : 0);
    *fr = select(amcLaneZero, kd * rs->baseColor.x + spec * (rs->f0.x + (rs->f90 - rs->f0.x) * t5), ok);
    *fg = select(amcLaneZero, kd * rs->baseColor.y + spec * (rs->f0.y + (rs->f90 - rs->f0.y) * t5), ok);
    *fb = select(amcLaneZero, kd * rs->baseColor.z + spec * (rs->f0.z + (rs->f90 - rs->f0.z) * t5), ok);
    AmcLane pSpec = select(amcLaneZero, a2 / (AMC_PI * dd * dd) * ch / (4.0f * vh), vh > 0.0f);
    AmcLane p = ps * pSpec + (1.0f - ps) * cu * AMC_INV_PI;
    return select(amcLaneZero, p, ok);
}

/* amcEstimateVsl for receiver r (rs = amcReceiverSide(r), rs.cv > 0; rq = amcVslReceiver(r, rs))
 * and the AMC_LANES lights at k of the table, each seeded by its column of the slice's cut
 * (AMC_LF_COLUMN); lanes outside vis give 0. Adds the result to (ar, ag, ab). */
AMC_FN void amcLaneEstimateVsl(const AmcReceiver* r, const AmcBsdfSide* rs, const AmcVslReceiver* rq, __global const float* t,
                               uint stride, uint k, AmcMask vis, float dmin, AmcLane* ar, AmcLane* ag, AmcLane* ab) {
    AmcLane pr, pg, pb;
    AmcLanePair q;
    AmcMask ok = amcLanePoint(r, rs, t, stride, k, vis, dmin, &pr, &pg, &pb, &q);
    if (!any(ok)) return;
    AmcLane radius = amcLaneLoad(t, stride, AMC_LF_RADIUS, k);
    AmcLane mode = amcLaneLoad(t, stride, AMC_LF_MODE, k);
    AmcLane sinC = fmin(radius / q.d, 1.0f);
    AmcLane oneMinusCos = sinC * sinC / (1.0f + sqrt(fmax(0.0f, 1.0f - sinC * sinC)));
    AmcLane omega = 2.0f * AMC_PI * oneMinusCos;
    /* the point estimate: points and spots, no sphere, or a vanishing cone */
    AmcMask point = (radius <= 0.0f) | (mode >= AMC_LM_POINT) | (omega < 1e-7f);
    AmcMask dark = (q.er <= 0.0f) & (q.eg <= 0.0f) & (q.eb <= 0.0f);
    AmcMask sphere = ok & ~point & ~dark;
    AmcLane cr = amcLaneZero, cg = amcLaneZero, cb = amcLaneZero;
    if (any(sphere)) {
        AmcLane cosC = 1.0f - oneMinusCos;
        /* amcFrame(w) */
        AmcLane wx = q.wx, wy = q.wy, wz = q.wz;
        AmcLane sg = select((AmcLane)(-1.0f), (AmcLane)(1.0f), wz >= 0.0f);
        AmcLane fa = -1.0f / (sg + wz);
        AmcLane fc = wx * wy * fa;
        AmcLane tx = 1.0f + sg * wx * wx * fa, ty = sg * fc, tz = -sg * wx;
        AmcLane bx = fc, by = sg + wy * wy * fa, bz = -wy;
        uint16 column = as_uint16(amcLaneLoad(t, stride, AMC_LF_COLUMN, k));
        uint16 state = amcLaneHash((uint16)(rq->pixelHash) ^ amcLaneHash((uint16)(rq->sampleHash) ^ amcLaneHash(column + 0x27d4eb2fu)));
        AmcLane rot = 2.0f * AMC_PI * amcLaneHashUniform(&state);
        const float n = (float)AMC_VSL_SAMPLES;
        AmcLane pc = 1.0f / omega;
        AmcLane sr = amcLaneZero, sgr = amcLaneZero, sb = amcLaneZero;
        for (int s = 0; s < AMC_VSL_SAMPLES; ++s) {
            /* uniform in the cone, stratified in cos(theta), spread in phi by the golden angle */
            AmcLane u = ((float)s + amcLaneHashUniform(&state)) / n;
            AmcLane cosT = 1.0f - u * oneMinusCos;
            AmcLane sinT = sqrt(fmax(0.0f, 1.0f - cosT * cosT));
            AmcLane phi = rot + 2.39996323f * (float)s;
            AmcLane cp, sp;
            amcLaneSinCos(phi, &sp, &cp);
            AmcLane kx = tx * (sinT * cp) + bx * (sinT * sp) + wx * cosT;
            AmcLane ky = ty * (sinT * cp) + by * (sinT * sp) + wy * cosT;
            AmcLane kz = tz * (sinT * cp) + bz * (sinT * sp) + wz * cosT;
            AmcLane fr, fg, fb;
            AmcLane pdf = amcLaneReceiverBsdfPdf(rs, rq->ps, kx, ky, kz, &fr, &fg, &fb);
            AmcLane wgt = 1.0f / (n * (pc + pdf));
            sr += fr * wgt;
            sgr += fg * wgt;
            sb += fb * wgt;
        }
        if (rs->cv > 0.0f) { /* amcBsdfSample gives 0 for every sample otherwise */
            float a2 = rs->alpha * rs->alpha;
            for (int s = 0; s < AMC_VSL_SAMPLES; ++s) {
                AmcLane u0 = amcLaneHashUniform(&state), u1 = amcLaneHashUniform(&state), u2 = amcLaneHashUniform(&state);
                AmcLane phi = 2.0f * AMC_PI * u2;
                AmcLane cp, sp;
                amcLaneSinCos(phi, &sp, &cp);
                /* the specular lobe: a half vector, reflected */
                AmcLane cosT = sqrt((1.0f - u1) / (1.0f + (a2 - 1.0f) * u1));
                AmcLane sinT = sqrt(fmax(0.0f, 1.0f - cosT * cosT));
                AmcLane hx = rq->tn.x * (sinT * cp) + rq->bn.x * (sinT * sp) + rs->n.x * cosT;
                AmcLane hy = rq->tn.y * (sinT * cp) + rq->bn.y * (sinT * sp) + rs->n.y * cosT;
                AmcLane hz = rq->tn.z * (sinT * cp) + rq->bn.z * (sinT * sp) + rs->n.z * cosT;
                AmcLane oh = rs->v.x * hx + rs->v.y * hy + rs->v.z * hz;
                AmcLane sx = hx * (2.0f * oh) - rs->v.x, sy = hy * (2.0f * oh) - rs->v.y, sz = hz * (2.0f * oh) - rs->v.z;
                /* the diffuse lobe: cosine-weighted */
                AmcLane rr = sqrt(u1), cz = sqrt(fmax(0.0f, 1.0f - u1));
                AmcLane dx = rq->tn.x * (rr * cp) + rq->bn.x * (rr * sp) + rs->n.x * cz;
                AmcLane dy = rq->tn.y * (rr * cp) + rq->bn.y * (rr * sp) + rs->n.y * cz;
                AmcLane dz = rq->tn.z * (rr * cp) + rq->bn.z * (rr * sp) + rs->n.z * cz;
                AmcMask spec = u0 < rq->ps;
                AmcLane kx = select(dx, sx, spec), ky = select(dy, sy, spec), kz = select(dz, sz, spec);
                AmcLane above = rs->n.x * kx + rs->n.y * ky + rs->n.z * kz;
                AmcLane fr, fg, fb;
                AmcLane pdf = select(amcLaneZero, amcLaneReceiverBsdfPdf(rs, rq->ps, kx, ky, kz, &fr, &fg, &fb), above > 0.0f);
                AmcMask keep = ~((pdf <= 0.0f) | (kx * wx + ky * wy + kz * wz < cosC));
                AmcLane wgt = 1.0f / (n * (pc + pdf));
                sr += select(amcLaneZero, fr * wgt, keep);
                sgr += select(amcLaneZero, fg * wgt, keep);
                sb += select(amcLaneZero, fb * wgt, keep);
            }
        }
        AmcLane dc = fmax(q.d, dmin);
        AmcLane g = q.cosI * pc / (dc * dc);
        cr = amcLaneLoad(t, stride, AMC_LF_PR, k) * q.er * sr * g;
        cg = amcLaneLoad(t, stride, AMC_LF_PG, k) * q.eg * sgr * g;
        cb = amcLaneLoad(t, stride, AMC_LF_PB, k) * q.eb * sb * g;
    }
    *ar += select(select(amcLaneZero, cr, sphere), pr, ok & point);
    *ag += select(select(amcLaneZero, cg, sphere), pg, ok & point);
    *ab += select(select(amcLaneZero, cb, sphere), pb, ok & point);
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
