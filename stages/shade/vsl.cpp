#include "vsl.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

namespace amc {

std::vector<float> vslRadii(const VplFile& f, int k, float scale) {
    const size_t n = f.vpls.size();
    std::vector<float> radius(n, 0.0f);
    if (n < 2) return radius;
    // Environment samples lie far outside the scene and are never spheres: left out of the grid
    // (so out of its bounds) and of the neighbours.
    auto inGrid = [&](const AmcVpl& v) { return v.kind != AMC_VPL_DISTANT; };
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    size_t gridded = 0;
    for (const AmcVpl& v : f.vpls) {
        if (!inGrid(v)) continue;
        ++gridded;
        for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], v.pos[c]), hi[c] = std::max(hi[c], v.pos[c]);
    }
    if (gridded < 2) return radius;
    const size_t kk = std::min<size_t>(size_t(k), gridded - 1);
    // A uniform grid of about two VPLs a cell (VPLs lie on surfaces, so most cells are empty
    // and the occupied ones hold more), at most 256 cells along an axis.
    float ext = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-20f});
    double vol = 1;
    for (int c = 0; c < 3; ++c) vol *= std::max(double(hi[c] - lo[c]), ext * 1e-3);
    float h = std::max(float(std::cbrt(vol * 2.0 / double(gridded))), ext / 256.0f);
    int res[3];
    for (int c = 0; c < 3; ++c) res[c] = std::clamp(int(std::ceil((hi[c] - lo[c]) / h)), 1, 256);
    auto cellOf = [&](const float* p, int c) { return std::clamp(int((p[c] - lo[c]) / h), 0, res[c] - 1); };
    auto cellIndex = [&](int x, int y, int z) { return (size_t(z) * res[1] + y) * res[0] + x; };
    const size_t cells = size_t(res[0]) * res[1] * res[2];
    std::vector<uint32_t> start(cells + 1, 0), order(gridded);
    for (const AmcVpl& v : f.vpls)
        if (inGrid(v)) start[cellIndex(cellOf(v.pos, 0), cellOf(v.pos, 1), cellOf(v.pos, 2)) + 1]++;
    for (size_t c = 0; c < cells; ++c) start[c + 1] += start[c];
    {
        std::vector<uint32_t> fill(start.begin(), start.end() - 1);
        for (size_t i = 0; i < n; ++i) {
            if (!inGrid(f.vpls[i])) continue;
            const float* p = f.vpls[i].pos;
            order[fill[cellIndex(cellOf(p, 0), cellOf(p, 1), cellOf(p, 2))]++] = uint32_t(i);
        }
    }
    tbb::parallel_for(size_t(0), n, [&](size_t i) {
        const AmcVpl& v = f.vpls[i];
        if (AMC_VPL_OMNI(v.kind)) return;
        int cx = cellOf(v.pos, 0), cy = cellOf(v.pos, 1), cz = cellOf(v.pos, 2);
        std::vector<float> best;  // the kk smallest squared distances so far, a max-heap
        best.reserve(kk + 1);
        int maxRing = std::max({res[0], res[1], res[2]});
        for (int ring = 0; ring <= maxRing; ++ring) {
            // every point outside the rings searched so far is at least (ring - 1) h away
            if (best.size() == kk && ring > 0) {
                float reach = float(ring - 1) * h;
                if (reach * reach >= best.front()) break;
            }
            for (int z = cz - ring; z <= cz + ring; ++z) {
                if (z < 0 || z >= res[2]) continue;
                for (int y = cy - ring; y <= cy + ring; ++y) {
                    if (y < 0 || y >= res[1]) continue;
                    bool shellYZ = std::abs(z - cz) == ring || std::abs(y - cy) == ring;
                    for (int x = cx - ring; x <= cx + ring; x += (shellYZ ? 1 : std::max(1, 2 * ring))) {
                        if (x < 0 || x >= res[0]) continue;
                        size_t c = cellIndex(x, y, z);
                        for (uint32_t q = start[c]; q < start[c + 1]; ++q) {
                            uint32_t o = order[q];
                            if (o == i) continue;
                            float d2 = 0;
                            for (int a = 0; a < 3; ++a) d2 += (f.vpls[o].pos[a] - v.pos[a]) * (f.vpls[o].pos[a] - v.pos[a]);
                            if (best.size() < kk) {
                                best.push_back(d2);
                                std::push_heap(best.begin(), best.end());
                            } else if (d2 < best.front()) {
                                std::pop_heap(best.begin(), best.end());
                                best.back() = d2;
                                std::push_heap(best.begin(), best.end());
                            }
                        }
                    }
                }
            }
        }
        radius[i] = best.empty() ? 0.0f : scale * std::sqrt(best.front());
    });
    return radius;
}

}  // namespace amc
