// inspect's exports: point clouds, visibility matrices, sample-fraction heat maps and image
// comparisons, for viewing intermediate results outside the pipeline.
#pragma once

#include <string>
#include <vector>

#include "../../formats/files.h"
#include "../combine/combine.h"

namespace amc {

// Binary little-endian PLY of points with normals and colours (MeshLab, Blender, CloudCompare).
// VPLs: one point per VPL, coloured by its power (scaled so that the 99th percentile of the
// brightest channel is white, then sRGB). Receivers: one point per non-background receiver,
// coloured by its slice when slices are given (a distinct hue per slice), else by its albedo.
// Returns the number of points written.
size_t writeVplPly(const std::string& path, const VplFile& vpls);
size_t writeReceiverPly(const std::string& path, const ReceiverFile& receivers, const SliceFile* slices);
// One slice's lightcut: every VPL below a cluster of the slice's cut, coloured by its cluster (a
// distinct hue per cluster, in cut order; the cluster's representative at full brightness, the
// others at half), normals the VPLs'. vpls must be the cut file's (its id checked). Returns the
// number of points written.
size_t writeCutPly(const std::string& path, const CutFile& cuts, const VplFile& vpls, uint32_t slice);

// One slice's visibility matrix as an RGB image: rows are the slice's receivers (in slice
// order), columns its clusters (in cut order), white visible and black occluded; beside it the
// sorted view (paper Fig. 3: columns, then rows, ordered by their bit patterns, so that equal
// and complementary columns line up), and, when the file kept its sample mask, the traced
// entries in red over the matrix. Panels are separated by a grey band. Under each panel, a band
// of kKindBand rows shows how each of its columns was completed (ColumnKind, kindColour).
//
// How a column was completed, from its reference (SliceVisibility::refs) and, when the file
// kept it, its sample mask: traced fully (every row traced; without the mask, every stored
// column of bamc or full, whose stored columns are all traced fully), stored (completed from its
// samples: amc, gauss), matched to a stored column or its complement, matched to the constant
// column (constant, and some row traced), proven by the shaft test (constant, no row traced),
// or constant (without the mask, proven or matched: the slice's statistics count each).
enum class ColumnKind : uint8_t { TracedFully, Stored, Matched, Complement, MatchedConstant, Proven, Constant };
constexpr int kColumnKinds = 7;
const char* columnKindName(ColumnKind k);  // "traced_fully", "stored", ...
void kindColour(ColumnKind k, uint8_t out[3]);
// storedAreTraced: the method stores only fully traced columns (bamc, full).
ColumnKind columnKind(const SliceVisibility& v, uint32_t col, bool storedAreTraced);
constexpr uint32_t kKindBand = 8, kKindGap = 2;
struct MatrixImage {
    uint32_t width = 0, height = 0;
    std::vector<uint8_t> rgb;
    bool withMask = false;
    uint32_t kinds[kColumnKinds] = {};  // columns of each ColumnKind
};
MatrixImage visibilityMatrixImage(const SliceVisibility& v, bool storedAreTraced);

// The per-slice sample fraction over the image: each pixel shows the mean sample fraction of
// the slices its receivers belong to (background pixels dark grey), on a perceptual colour
// map from 0 to scaleMax (0: the largest slice fraction). Returns the scale used. Or any value
// per receiver (addRows: inspect --diff's fraction of each receiver's entries that differ).
struct Heatmap {
    uint32_t width = 0, height = 0;
    std::vector<uint8_t> rgb;
    double scaleMax = 0;
};
class HeatmapBuilder {
public:
    // The visibility file must come from these receivers.
    HeatmapBuilder(const ReceiverFile& receivers, const VisibilityInfo& vis);
    void add(const SliceVisibility& slice);
    // Per row instead of per slice: rows[i], the value of row i (its receiver's); scaleMax 0 in
    // finish is then the largest pixel's mean. Not mixed with add.
    void addRows(const SliceVisibility& slice, const std::vector<double>& rows);
    Heatmap finish(double scaleMax) const;
    size_t pixelsAboveZero() const;  // pixels whose mean is above 0
private:
    void addReceiver(uint32_t receiver, double value);
    const ReceiverFile& r_;
    std::vector<double> sum_;
    std::vector<uint32_t> count_;
    double largest_ = 0;
    bool perRow_ = false;
};

// Colour map for values in [0, 1] (dark blue through green to yellow).
void colormap(double t, uint8_t out[3]);

// A histogram of values in [0, max]: bin width a "nice" step (1, 2 or 5 times a power of ten)
// giving at most maxBins bins. {"bin_width": w, "counts": [...]}
Json histogram(const std::vector<double>& values, int maxBins = 20);
std::string histogramText(const Json& h, const char* unitFormat);

}  // namespace amc
