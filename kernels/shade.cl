/* shade: S o V summed over each receiver's slice cut (paper sec. 4.4, 4.6).
 * One work-item per receiver row of a batch of slices; the estimator and the BSDF are the
 * shared headers the C++ path compiles too. Two kernels: shadeRows, one cluster at a time
 * (GPUs), and shadeLanes, AMC_LANES clusters at a time in vector types (CPU devices; lanes.h);
 * shadeRows and shadeLanesVsl shade virtual spherical lights. Both get, of each slice, only the
 * clusters some receiver of it sees, each with its column of the cut. */
#include "estimator.h"
#include "lanes.h"

/* Row gid of the batch: its receiver, its index in its slice and the slice's first light,
 * clusters, first word of bits and words per column (shadeRows) or per row (shadeLanes). */
typedef struct AmcBatchRow {
    AmcReceiver r;
    uint index, first, cols, bits, words;
} AmcBatchRow;

AMC_FN AmcBatchRow amcBatchRow(uint gid, __global const AmcReceiver* receivers, __global const uint* rowReceiver,
                               __global const uint* rowSlice, __global const uint* rowIndex, __global const uint* sliceLights,
                               __global const uint* sliceCols, __global const uint* sliceBits, __global const uint* sliceWords) {
    AmcBatchRow b;
    uint s = rowSlice[gid];
    b.r = receivers[rowReceiver[gid]];
    b.index = rowIndex[gid];
    b.first = sliceLights[s];
    b.cols = sliceCols[s];
    b.bits = sliceBits[s];
    b.words = sliceWords[s];
    return b;
}

__kernel void shadeRows(__global const AmcReceiver* receivers, /* every receiver of the file */
                        __global const uint* rowSlice,          /* the row's slice, in the batch */
                        __global const uint* rowIndex,          /* the row's index inside its slice */
                        __global const uint* sliceLights,       /* per slice: first light */
                        __global const uint* sliceCols,         /* per slice: clusters */
                        __global const uint* sliceBits,         /* per slice: first word of its bits */
                        __global const uint* sliceWords,        /* per slice: words per column */
                        __global const AmcVpl* lights,          /* cluster lights of every slice */
                        __global const ulong* bits,             /* visibility, column-major per slice */
                        const float dmin, const uint rows,
                        __global float* out,                    /* RGB per row */
                        __global const float* lightRadius,      /* per cluster light: VSL sphere radius */
                        const uint vsl,                         /* 1: virtual spherical lights */
                        __global const AmcBsdfSide* lightSides, /* per cluster light: amcVplSide */
                        __global const uint* rowReceiver,       /* the row's receiver */
                        __global const uint* lightColumn)       /* per cluster light: its column of the cut (the VSL seed's) */
{
    uint gid = get_global_id(0);
    if (gid >= rows) return;
    AmcBatchRow row = amcBatchRow(gid, receivers, rowReceiver, rowSlice, rowIndex, sliceLights, sliceCols, sliceBits, sliceWords);
    AmcReceiver r = row.r;
    uint first = row.first, cols = row.cols, W = row.words;
    __global const ulong* b = bits + row.bits + row.index / 64;
    ulong m = (ulong)1 << (row.index % 64);
    float sx = 0.0f, sy = 0.0f, sz = 0.0f;
    if ((r.flags & AMC_RCV_BACKGROUND) == 0) {
        AmcBsdfSide rs = amcReceiverSide(&r); /* once per receiver */
        AmcVslReceiver q; /* vsl only */
        if (vsl) q = amcVslReceiver(&r, &rs);
        for (uint j = 0; j < cols; ++j) {
            if ((b[(size_t)j * W] & m) == 0) continue;
            AmcVpl v = lights[first + j];
            AmcBsdfSide vs = lightSides[first + j];
            AmcV3 c = vsl ? amcEstimateVsl(&r, &rs, &q, &v, &vs, dmin, lightRadius[first + j], amcVslSeed(&r, lightColumn[first + j]))
                          : amcEstimateSides(&r, &rs, &v, &vs, dmin);
            sx += c.x;
            sy += c.y;
            sz += c.z;
        }
    }
    out[3 * gid] = sx;
    out[3 * gid + 1] = sy;
    out[3 * gid + 2] = sz;
}

/* A row of shadeLanes (vsl 0) or shadeLanesVsl (vsl 1): its receiver against its slice's cut,
 * AMC_LANES clusters a step. */
AMC_FN void amcShadeLanesRow(uint gid, __global const AmcReceiver* receivers, __global const uint* rowSlice,
                             __global const uint* rowIndex, __global const uint* sliceLights, __global const uint* sliceCols,
                             __global const uint* sliceBits, __global const uint* sliceWords, __global const float* table,
                             const uint stride, __global const ulong* bits, const float dmin, __global float* out,
                             __global const uint* rowReceiver, const uint vsl) {
    AmcBatchRow row = amcBatchRow(gid, receivers, rowReceiver, rowSlice, rowIndex, sliceLights, sliceCols, sliceBits, sliceWords);
    AmcReceiver r = row.r;
    uint first = row.first, cols = row.cols;
    __global const ulong* b = bits + row.bits + (size_t)row.index * row.words; /* column j at bit j % 64 of b[j / 64] */
    float sx = 0.0f, sy = 0.0f, sz = 0.0f;
    AmcBsdfSide rs = amcReceiverSide(&r); /* once per receiver */
    if ((r.flags & AMC_RCV_BACKGROUND) == 0 && rs.cv > 0.0f) {
        AmcLane ax = amcLaneZero, ay = amcLaneZero, az = amcLaneZero;
        const uint16 lane = (uint16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        AmcVslReceiver rq; /* vsl only (vsl is a constant in each kernel: the branches fold away) */
        if (vsl) rq = amcVslReceiver(&r, &rs);
        for (uint j0 = 0; j0 < cols; j0 += AMC_LANES) {
            uint m = (uint)(b[j0 / 64] >> (j0 % 64)) & 0xffffu; /* columns past cols are 0 */
            if (m == 0) continue;
            AmcMask vis = -convert_int16(((uint16)(m) >> lane) & 1u);
            if (vsl) amcLaneEstimateVsl(&r, &rs, &rq, table, stride, first + j0, vis, dmin, &ax, &ay, &az);
            else amcLaneEstimate(&r, &rs, table, stride, first + j0, vis, dmin, &ax, &ay, &az);
        }
        sx = amcLaneSum(ax);
        sy = amcLaneSum(ay);
        sz = amcLaneSum(az);
    }
    out[3 * gid] = sx;
    out[3 * gid + 1] = sy;
    out[3 * gid + 2] = sz;
}

/* Both lanes kernels take the same arguments: the lights' table holds each one's sphere radius
 * too (AMC_LF_RADIUS), which shadeLanes does not read. */
#define AMC_LANES_KERNEL(name, vsl)                                                                                          \
    __kernel void name(__global const AmcReceiver* receivers, /* every receiver of the file */                            \
                       __global const uint* rowSlice,          /* the row's slice, in the batch */                          \
                       __global const uint* rowIndex,          /* the row's index inside its slice */                       \
                       __global const uint* sliceLights,       /* per slice: first light, a multiple of AMC_LANES */        \
                       __global const uint* sliceCols,         /* per slice: clusters */                                    \
                       __global const uint* sliceBits,         /* per slice: first word of its bits */                      \
                       __global const uint* sliceWords,        /* per slice: words per row */                               \
                       __global const float* table,            /* cluster lights, field-major (lanes.h) */                  \
                       const uint stride,                      /* lights in the table */                                    \
                       __global const ulong* bits,             /* visibility, row-major per slice */                        \
                       const float dmin, const uint rows,                                                                   \
                       __global float* out,              /* RGB per row */                                                  \
                       __global const uint* rowReceiver) /* the row's receiver */                                           \
    {                                                                                                                        \
        uint gid = get_global_id(0);                                                                                         \
        if (gid >= rows) return;                                                                                             \
        amcShadeLanesRow(gid, receivers, rowSlice, rowIndex, sliceLights, sliceCols, sliceBits, sliceWords, table, stride, bits, \
                         dmin, out, rowReceiver, vsl);                                                                       \
    }
AMC_LANES_KERNEL(shadeLanes, 0u)
AMC_LANES_KERNEL(shadeLanesVsl, 1u)
