// shade: L_i = sum_j S_ij V_ij per receiver, slice by slice as the visibility arrives.
#pragma once

#include "../../formats/files.h"

namespace amc {

// The light a cluster sends: its representative VPL carrying the cluster's total intensity.
AmcVpl clusterLight(const VplFile& vpls, const AmcLightNode& node);
// Its VSL sphere radius: the representative's (0 when vslRadius is empty: point lights).
inline float clusterVslRadius(const std::vector<float>& vslRadius, const AmcLightNode& node) {
    return vslRadius.empty() ? 0.0f : vslRadius[node.representative];
}

// Adds the slice's S o V row sums into radiance (indexed by receiver), in C++ on the host.
// vslRadius (per VPL, from vslRadii) non-empty: virtual spherical lights, each cluster's
// sphere its representative's (kernels/estimator.h, amcEstimateVsl).
void shadeSliceHost(const ReceiverFile& rcv, const VplFile& vpls, const CutFile& cuts, const SliceVisibility& vis,
                    std::vector<std::array<float, 3>>& radiance, const std::vector<float>& vslRadius = {});

// Appends the slice's visibility of the columns `columns` (in that order; n = columns.size()) row
// by row: V(i, columns[k]) at bit k % 64 of word i * ceil(n / 64) + k / 64 (the file stores it
// column by column), 64 x 64 bits at a time.
void appendRowMajorBits(const SliceVisibility& v, const std::vector<uint32_t>& columns, std::vector<uint64_t>& out);

// The slice's columns with at least one entry 1, in column order: a column hidden from every
// receiver of the slice adds nothing to any sum, and the OpenCL kernels leave it out (the lanes
// kernels' steps of AMC_LANES then hold fewer hidden clusters; shadeRows loops over fewer).
std::vector<uint32_t> visibleColumns(const SliceVisibility& v);

// Rows [first, first + count) of a slice (first a multiple of 64, count > 0, within its rows) as
// a slice of their own: the same slice index and cut, their receivers and bits. Shading it gives
// those receivers the sums the whole slice gives them (each receiver's sum is its own).
SliceVisibility sliceRows(const SliceVisibility& v, uint32_t first, uint32_t count);

// Checks that a visibility slice belongs to these cuts (sizes, slice index); throws naming the file.
void checkSliceShape(const VisibilityInfo& info, const CutFile& cuts, const SliceVisibility& vis);

}  // namespace amc
