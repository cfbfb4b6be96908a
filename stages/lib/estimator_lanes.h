// The estimators of kernels/estimator.h (amcEstimateSides for points, amcEstimateVsl for virtual
// spherical lights) for up to 16 receivers against one light at a time, on the host: the same
// floats, pair for pair, as the scalar functions, in branch-free loops over the receivers that
// the compiler vectorizes.
#pragma once

#include <cstddef>
#include <cstdint>

#include "../../kernels/estimator.h"

namespace amc {

constexpr size_t kEstimatorLanes = 16;

// Up to 16 receivers' positions, geometric normals (their shadow rays' offsets, for
// setupShadowPacket) and BSDF terms (amcReceiverSide), field by field.
struct ReceiverLanes {
    alignas(64) float px[kEstimatorLanes], py[kEstimatorLanes], pz[kEstimatorLanes];
    alignas(64) float gx[kEstimatorLanes], gy[kEstimatorLanes], gz[kEstimatorLanes];  // the geometric normal
    alignas(64) float nx[kEstimatorLanes], ny[kEstimatorLanes], nz[kEstimatorLanes];  // the normal (the side's n)
    alignas(64) float vx[kEstimatorLanes], vy[kEstimatorLanes], vz[kEstimatorLanes];  // wo (the side's v)
    alignas(64) float br[kEstimatorLanes], bg[kEstimatorLanes], bb[kEstimatorLanes];  // base colour
    alignas(64) float f0r[kEstimatorLanes], f0g[kEstimatorLanes], f0b[kEstimatorLanes];
    alignas(64) float f90[kEstimatorLanes], fs[kEstimatorLanes], alpha[kEstimatorLanes], kdv[kEstimatorLanes],
        g1v[kEstimatorLanes], cv[kEstimatorLanes];
    size_t count = 0;
    // Lane count (at most 16): receiver r, its side rs (amcReceiverSide(&r)).
    void set(size_t lane, const AmcReceiver& r, const AmcBsdfSide& rs);
    // Lanes count to 15 repeat lane 0 (their results are computed and ignored).
    void pad();
    // The receivers at(0), ..., at(n - 1) (n at most 16) that are not background, in that order,
    // each with its side, the rest padded; taken[k] is lane k's q. Returns count. each(k, r, rs)
    // is called for every lane k taken, with its receiver and side (for what else a caller keeps
    // of them).
    template <class At, class Each>
    size_t load(size_t n, At at, uint32_t* taken, Each each) {
        count = 0;
        for (size_t q = 0; q < n; ++q) {
            const AmcReceiver& r = at(q);
            if (r.flags & AMC_RCV_BACKGROUND) continue;
            const AmcBsdfSide rs = amcReceiverSide(&r);
            set(count, r, rs);
            each(count, r, rs);
            taken[count++] = uint32_t(q);
        }
        if (count) pad();
        return count;
    }
    template <class At>
    size_t load(size_t n, At at, uint32_t* taken) {
        return load(n, at, taken, [](size_t, const AmcReceiver&, const AmcBsdfSide&) {});
    }
};

// out{r,g,b}[k] = amcEstimateSides(receiver k, its side, v, vs, dmin), bit for bit, for all 16
// lanes (each out array has room for 16; lanes from count on hold their padding's results; vs =
// amcVplSide(&v), read for surface VPLs only).
void estimateLanes(const ReceiverLanes& lanes, const AmcVpl& v, const AmcBsdfSide& vs, float dmin, float* outR, float* outG,
                   float* outB);

// What amcEstimateVsl reads of up to 16 receivers beyond ReceiverLanes (AmcVslReceiver): the
// frame of the normal (tn, bn), the lobe probability of amcBsdfSample and amcVslSeed's terms.
struct VslLanes {
    alignas(64) float tx[kEstimatorLanes], ty[kEstimatorLanes], tz[kEstimatorLanes];
    alignas(64) float bx[kEstimatorLanes], by[kEstimatorLanes], bz[kEstimatorLanes];
    alignas(64) float ps[kEstimatorLanes];
    alignas(64) uint32_t pixelHash[kEstimatorLanes], sampleHash[kEstimatorLanes];
    void set(size_t lane, const AmcVslReceiver& q);
    // Lanes count to 15 repeat lane 0.
    void pad(size_t count);
};

// out{r,g,b}[k] = amcEstimateVsl(receiver k, its side, its AmcVslReceiver, v, vs, dmin, radius,
// amcVslSeed(receiver k, column)), bit for bit, for all 16 lanes (lanes from L.count on hold
// their padding's results).
void estimateVslLanes(const ReceiverLanes& L, const VslLanes& Q, const AmcVpl& v, const AmcBsdfSide& vs, float dmin, float radius,
                      uint32_t column, float* outR, float* outG, float* outB);

// A block's sums: lane k adds (r, g, b)[k], as doubles, to (sr, sg, sb)[k] where bit shift[k]
// of bits is set (shift[k] < 32), as `if (bit) sum += value` one lane at a time would, to the bit:
// each receiver's sum over the columns it sees, in the order of the calls.
void accumulateLanes(uint32_t bits, const uint32_t* shift, const float* r, const float* g, const float* b, double* sr, double* sg,
                     double* sb);

}  // namespace amc
