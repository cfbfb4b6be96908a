#include "exports.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <unistd.h>

#include <glm/glm.hpp>

namespace amc {

namespace {

struct PlyPoint {
    float pos[3];
    float normal[3];
    uint8_t rgb[3];
};

// Through a temporary file renamed at the end, so a failed export leaves nothing behind.
void writePly(const std::string& path, const std::vector<PlyPoint>& pts, const std::string& comment) {
    std::string tmp = path + ".tmp." + std::to_string(getpid());
    const TemporaryOutput guard(tmp);
    FILE* f = fopen(tmp.c_str(), "wb");
    if (!f) throw IoError(path, std::string("cannot create: ") + strerror(errno));
    std::string head = "ply\nformat binary_little_endian 1.0\ncomment " + comment + "\nelement vertex " + std::to_string(pts.size()) +
                       "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
                       "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
    bool ok = fwrite(head.data(), 1, head.size(), f) == head.size();
    for (const PlyPoint& p : pts) {
        ok = ok && fwrite(p.pos, sizeof(float), 3, f) == 3;
        ok = ok && fwrite(p.normal, sizeof(float), 3, f) == 3;
        ok = ok && fwrite(p.rgb, 1, 3, f) == 3;
    }
    ok = (fclose(f) == 0) && ok;
    if (!ok || rename(tmp.c_str(), path.c_str()) != 0) {
        unlink(tmp.c_str());
        throw IoError(path, "write failed");
    }
}

// A distinct, deterministic hue per slice (golden-ratio steps around the colour wheel).
void sliceColour(uint32_t slice, uint8_t out[3]) {
    double h = std::fmod(0.137 + 0.6180339887498949 * slice, 1.0) * 6.0;
    double x = 1.0 - std::fabs(std::fmod(h, 2.0) - 1.0);
    double r = 0, g = 0, b = 0;
    switch (int(h)) {
    case 0: r = 1, g = x; break;
    case 1: r = x, g = 1; break;
    case 2: g = 1, b = x; break;
    case 3: g = x, b = 1; break;
    case 4: r = x, b = 1; break;
    default: r = 1, b = x; break;
    }
    const double lo = 0.25;  // never black, so that slices stay visible on dark backgrounds
    out[0] = uint8_t(std::lround(255 * (lo + (1 - lo) * r)));
    out[1] = uint8_t(std::lround(255 * (lo + (1 - lo) * g)));
    out[2] = uint8_t(std::lround(255 * (lo + (1 - lo) * b)));
}

}  // namespace

size_t writeVplPly(const std::string& path, const VplFile& f) {
    // Distant lights (environment samples, directional lights) lie 1e4 scene radii out: drawn
    // instead on a sphere around the other
    // VPLs (1.5 x their bounds' half-diagonal out from the bounds' centre, in their direction),
    // coloured by their irradiance (power / d^2) against its own percentile.
    const size_t n = f.vpls.size();
    // A distant light's squared distance, |pos|^2: so far out, the scene's offset from the origin
    // changes it by a few parts in 10^4 at most.
    auto distance2 = [](const AmcVpl& v) { return v.pos[0] * v.pos[0] + v.pos[1] * v.pos[1] + v.pos[2] * v.pos[2]; };
    std::vector<float> brightest(n);
    glm::dvec3 lo(1e300), hi(-1e300);
    for (size_t i = 0; i < n; ++i) {
        const AmcVpl& v = f.vpls[i];
        float b = std::max({v.power[0], v.power[1], v.power[2]});
        if (v.kind == AMC_VPL_DISTANT) {
            b /= distance2(v);  // irradiance
        } else {
            lo = glm::min(lo, glm::dvec3(v.pos[0], v.pos[1], v.pos[2]));
            hi = glm::max(hi, glm::dvec3(v.pos[0], v.pos[1], v.pos[2]));
        }
        brightest[i] = b;
    }
    if (lo.x > hi.x) lo = hi = glm::dvec3(0.0);
    const glm::dvec3 centre = 0.5 * (lo + hi);
    const double radius = std::max(1.5 * 0.5 * glm::length(hi - lo), 1e-6);
    // 1 / the 99th percentile of each group's brightness (distant lights, the others).
    auto scaleOf = [&](bool distant) {
        std::vector<float> sorted;
        for (size_t i = 0; i < n; ++i)
            if ((f.vpls[i].kind == AMC_VPL_DISTANT) == distant) sorted.push_back(brightest[i]);
        if (sorted.empty()) return 1.0f;
        size_t k = std::min(sorted.size() - 1, size_t(0.99 * double(sorted.size())));
        std::nth_element(sorted.begin(), sorted.begin() + ptrdiff_t(k), sorted.end());
        return sorted[k] > 0 ? 1.0f / sorted[k] : 1.0f;
    };
    const float scale = scaleOf(false), distantScale = scaleOf(true);
    std::vector<PlyPoint> pts(n);
    for (size_t i = 0; i < n; ++i) {
        const AmcVpl& v = f.vpls[i];
        const bool distant = v.kind == AMC_VPL_DISTANT;
        glm::dvec3 p(v.pos[0], v.pos[1], v.pos[2]);
        if (distant) p = centre + radius * glm::normalize(p - centre);
        for (int c = 0; c < 3; ++c) {
            pts[i].pos[c] = float(p[c]);
            pts[i].normal[c] = v.normal[c];
            pts[i].rgb[c] = srgbByte(distant ? v.power[c] / distance2(v) * distantScale : v.power[c] * scale);
        }
    }
    writePly(path, pts, "amc VPLs, colour = power / 99th percentile (distant lights: on a sphere around the rest, irradiance / its 99th percentile), from " + f.info.name);
    return pts.size();
}

size_t writeReceiverPly(const std::string& path, const ReceiverFile& r, const SliceFile* slices) {
    std::vector<int64_t> sliceOf;
    if (slices) {
        if (slices->receiversId != r.info.id)
            throw IoError(slices->info.name, "was made from other receivers than " + r.info.name + " (receivers " +
                                                 idHex(slices->receiversId) + ", expected " + idHex(r.info.id) + ")");
        sliceOf.assign(r.receivers.size(), -1);
        for (size_t s = 0; s < slices->slices.size(); ++s)
            for (uint32_t i : slices->slices[s].receivers) sliceOf[i] = int64_t(s);
    }
    std::vector<PlyPoint> pts;
    for (size_t i = 0; i < r.receivers.size(); ++i) {
        const AmcReceiver& v = r.receivers[i];
        if (v.flags & AMC_RCV_BACKGROUND) continue;
        if (slices && sliceOf[i] < 0) continue;
        PlyPoint p;
        for (int c = 0; c < 3; ++c) {
            p.pos[c] = v.pos[c];
            p.normal[c] = v.normal[c];
            p.rgb[c] = srgbByte(v.albedo[c]);
        }
        if (slices) sliceColour(uint32_t(sliceOf[i]), p.rgb);
        pts.push_back(p);
    }
    writePly(path, pts, std::string("amc receivers, colour = ") + (slices ? "slice" : "albedo") + ", from " + r.info.name);
    return pts.size();
}

size_t writeCutPly(const std::string& path, const CutFile& cuts, const VplFile& vpls, uint32_t slice) {
    if (cuts.vplsId != vpls.info.id)
        throw IoError(cuts.info.name, "was made from other VPLs than " + vpls.info.name + " (VPLs " + idHex(cuts.vplsId) + ", expected " +
                                          idHex(vpls.info.id) + ")");
    if (cuts.vplCount != vpls.vpls.size())
        throw IoError(cuts.info.name, "counts " + std::to_string(cuts.vplCount) + " VPLs, " + vpls.info.name + " holds " + std::to_string(vpls.vpls.size()));
    if (slice >= cuts.cuts.size()) throw std::out_of_range("writeCutPly: slice " + std::to_string(slice) + " of " + std::to_string(cuts.cuts.size()));
    std::vector<PlyPoint> pts;
    const std::vector<uint32_t>& cut = cuts.cuts[slice];
    for (size_t k = 0; k < cut.size(); ++k) {
        const AmcLightNode& node = cuts.nodes[cut[k]];
        uint8_t hue[3];
        sliceColour(uint32_t(k), hue);
        for (uint32_t q = node.firstVpl; q < node.firstVpl + node.vplCount; ++q) {
            const uint32_t i = cuts.vplOrder[q];
            const AmcVpl& v = vpls.vpls[i];
            PlyPoint p;
            for (int c = 0; c < 3; ++c) {
                p.pos[c] = v.pos[c];
                p.normal[c] = v.normal[c];
                p.rgb[c] = i == node.representative ? hue[c] : uint8_t(hue[c] / 2);
            }
            pts.push_back(p);
        }
    }
    writePly(path, pts, "amc lightcut of slice " + std::to_string(slice) + " (" + std::to_string(cut.size()) +
                            " clusters), colour = cluster, its representative brightest, from " + cuts.info.name + " and " + vpls.info.name);
    return pts.size();
}

const char* columnKindName(ColumnKind k) {
    switch (k) {
        case ColumnKind::TracedFully: return "traced_fully";
        case ColumnKind::Stored: return "stored";
        case ColumnKind::Matched: return "matched";
        case ColumnKind::Complement: return "matched_complement";
        case ColumnKind::MatchedConstant: return "matched_constant";
        case ColumnKind::Proven: return "proven";
        case ColumnKind::Constant: return "constant";
    }
    return "?";
}

void kindColour(ColumnKind k, uint8_t out[3]) {
    static const uint8_t colours[kColumnKinds][3] = {
        {220, 60, 50},   // traced fully: red
        {240, 150, 40},  // stored, completed from samples: orange
        {70, 120, 235},  // matched: blue
        {170, 80, 210},  // matched to a complement: purple
        {235, 210, 60},  // matched to the constant column: yellow
        {60, 190, 90},   // proven: green
        {60, 180, 180},  // constant, proven or matched: teal
    };
    for (int c = 0; c < 3; ++c) out[c] = colours[int(k)][c];
}

ColumnKind columnKind(const SliceVisibility& v, uint32_t col, bool storedAreTraced) {
    const uint32_t ref = v.refs.empty() ? SliceVisibility::kColumnStored : v.refs[col];
    const bool withMask = !v.mask.empty();
    uint32_t traced = 0;
    if (withMask) {
        const uint32_t W = v.wordsPerColumn();
        for (uint32_t w = 0; w < W; ++w) traced += uint32_t(__builtin_popcountll(v.mask[size_t(col) * W + w]));
    }
    if (ref == SliceVisibility::kColumnStored) {
        if (withMask) return traced == v.rows ? ColumnKind::TracedFully : ColumnKind::Stored;
        return storedAreTraced ? ColumnKind::TracedFully : ColumnKind::Stored;
    }
    if (SliceVisibility::constantRef(ref)) {
        if (!withMask) return ColumnKind::Constant;
        return traced ? ColumnKind::MatchedConstant : ColumnKind::Proven;
    }
    return (ref & SliceVisibility::kColumnComplement) ? ColumnKind::Complement : ColumnKind::Matched;
}

MatrixImage visibilityMatrixImage(const SliceVisibility& v, bool storedAreTraced) {
    const uint32_t rows = v.rows, cols = v.cols, W = v.wordsPerColumn(), gap = 6;
    const bool withMask = !v.mask.empty();
    // Sorted view: a column and its complement share a key (the form whose first row is 0),
    // columns ordered by key, then rows ordered by their bits over the sorted columns.
    std::vector<std::vector<uint64_t>> key(cols, std::vector<uint64_t>(W));
    std::vector<char> flipped(cols, 0);
    for (uint32_t j = 0; j < cols; ++j) {
        bool flip = rows > 0 && v.get(0, j);
        flipped[j] = flip;
        for (uint32_t w = 0; w < W; ++w) {
            uint64_t word = v.bits[size_t(j) * W + w];
            if (flip) word = ~word;
            if (w == W - 1 && rows % 64) word &= (uint64_t(1) << (rows % 64)) - 1;
            key[j][w] = word;
        }
    }
    std::vector<uint32_t> colOrder(cols), rowOrder(rows);
    for (uint32_t j = 0; j < cols; ++j) colOrder[j] = j;
    for (uint32_t i = 0; i < rows; ++i) rowOrder[i] = i;
    // a group of equal keys shows its columns first, then their complements
    std::stable_sort(colOrder.begin(), colOrder.end(), [&](uint32_t a, uint32_t b) {
        return key[a] != key[b] ? key[a] > key[b] : flipped[a] < flipped[b];
    });
    const uint32_t RW = (cols + 63) / 64;
    std::vector<std::vector<uint64_t>> rowKey(rows, std::vector<uint64_t>(RW, 0));
    for (uint32_t k = 0; k < cols; ++k)
        for (uint32_t i = 0; i < rows; ++i)
            if (v.get(i, colOrder[k])) rowKey[i][k / 64] |= uint64_t(1) << (63 - k % 64);
    std::stable_sort(rowOrder.begin(), rowOrder.end(), [&](uint32_t a, uint32_t b) { return rowKey[a] > rowKey[b]; });

    MatrixImage img;
    const uint32_t panels = withMask ? 3 : 2;
    img.width = panels * cols + (panels - 1) * gap;
    img.height = rows + kKindGap + kKindBand;
    img.withMask = withMask;
    img.rgb.assign(size_t(img.width) * img.height * 3, 128);
    auto put = [&](uint32_t x, uint32_t y, uint8_t r, uint8_t g, uint8_t b) {
        uint8_t* p = &img.rgb[(size_t(y) * img.width + x) * 3];
        p[0] = r, p[1] = g, p[2] = b;
    };
    for (uint32_t i = 0; i < rows; ++i)
        for (uint32_t j = 0; j < cols; ++j) {
            uint8_t raw = v.get(i, j) ? 255 : 0;
            put(j, i, raw, raw, raw);
            uint8_t s = v.get(rowOrder[i], colOrder[j]) ? 255 : 0;
            put(cols + gap + j, i, s, s, s);
            if (withMask) {
                bool traced = (v.mask[size_t(j) * W + i / 64] >> (i % 64)) & 1u;
                if (traced) put(2 * (cols + gap) + j, i, 255, 40, 40);
                else {
                    uint8_t d = v.get(i, j) ? 110 : 20;
                    put(2 * (cols + gap) + j, i, d, d, d);
                }
            }
        }
    // The bands: each column's kind under it, in each panel's column order.
    std::vector<ColumnKind> kind(cols);
    for (uint32_t j = 0; j < cols; ++j) {
        kind[j] = columnKind(v, j, storedAreTraced);
        img.kinds[int(kind[j])]++;
    }
    for (uint32_t p = 0; p < panels; ++p)
        for (uint32_t j = 0; j < cols; ++j) {
            uint8_t c[3];
            kindColour(kind[p == 1 ? colOrder[j] : j], c);
            for (uint32_t y = rows + kKindGap; y < img.height; ++y) put(p * (cols + gap) + j, y, c[0], c[1], c[2]);
        }
    return img;
}

void colormap(double t, uint8_t out[3]) {
    static const double stops[5][3] = {{68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
    t = std::min(std::max(t, 0.0), 1.0) * 4.0;
    int k = std::min(int(t), 3);
    double u = t - k;
    for (int c = 0; c < 3; ++c) out[c] = uint8_t(std::lround(stops[k][c] * (1 - u) + stops[k + 1][c] * u));
}

HeatmapBuilder::HeatmapBuilder(const ReceiverFile& r, const VisibilityInfo& vis) : r_(r) {
    if (vis.receiversId != r.info.id)
        throw IoError(vis.info.name, "was made from other receivers than " + r.info.name + " (receivers " + idHex(vis.receiversId) +
                                         ", expected " + idHex(r.info.id) + ")");
    sum_.assign(size_t(r.width) * r.height, 0.0);
    count_.assign(sum_.size(), 0);
}

void HeatmapBuilder::addReceiver(uint32_t i, double value) {
    if (i >= r_.receivers.size())
        throw IoError(r_.info.name, "holds " + std::to_string(r_.receivers.size()) + " receivers; the visibility file names receiver " +
                                        std::to_string(i));
    const uint32_t p = r_.receivers[i].pixel;
    if (p >= sum_.size())
        throw IoError(r_.info.name, "receiver " + std::to_string(i) + " names pixel " + std::to_string(p) + " outside the image");
    sum_[p] += value;
    count_[p]++;
}

void HeatmapBuilder::add(const SliceVisibility& s) {
    uint64_t entries = uint64_t(s.rows) * s.cols;
    double f = entries ? double(s.stats.rays()) / double(entries) : 0.0;
    largest_ = std::max(largest_, f);
    for (uint32_t i : s.receivers) addReceiver(i, f);
}

void HeatmapBuilder::addRows(const SliceVisibility& s, const std::vector<double>& rows) {
    perRow_ = true;
    for (uint32_t k = 0; k < s.rows && k < rows.size(); ++k) addReceiver(s.receivers[k], rows[k]);
}

size_t HeatmapBuilder::pixelsAboveZero() const {
    size_t n = 0;
    for (size_t p = 0; p < sum_.size(); ++p) n += count_[p] && sum_[p] > 0;
    return n;
}

Heatmap HeatmapBuilder::finish(double scaleMax) const {
    Heatmap h;
    h.width = r_.width;
    h.height = r_.height;
    double largest = largest_;
    if (perRow_)
        for (size_t p = 0; p < sum_.size(); ++p)
            if (count_[p]) largest = std::max(largest, sum_[p] / count_[p]);
    h.scaleMax = scaleMax > 0 ? scaleMax : (largest > 0 ? largest : 1.0);
    h.rgb.assign(sum_.size() * 3, 40);
    for (size_t p = 0; p < sum_.size(); ++p)
        if (count_[p]) colormap(sum_[p] / count_[p] / h.scaleMax, &h.rgb[p * 3]);
    return h;
}

Json histogram(const std::vector<double>& values, int maxBins) {
    double mx = 0;
    for (double v : values) mx = std::max(mx, v);
    double raw = mx > 0 ? mx / maxBins : 0.01;
    double p10 = std::pow(10.0, std::floor(std::log10(raw)));
    double step = p10 * 10;
    for (double m : {1.0, 2.0, 5.0, 10.0})
        if (m * p10 >= raw * (1 - 1e-12)) {
            step = m * p10;
            break;
        }
    size_t bins = size_t(std::floor(mx / step)) + 1;
    bins = std::min<size_t>(bins, size_t(maxBins) + 1);
    std::vector<uint64_t> counts(bins, 0);
    for (double v : values) counts[std::min(bins - 1, size_t(std::floor(v / step)))]++;
    return {{"bin_width", step}, {"counts", counts}};
}

std::string histogramText(const Json& h, const char* fmt) {
    double w = h["bin_width"].get<double>();
    uint64_t most = 1;
    for (const auto& c : h["counts"]) most = std::max(most, c.get<uint64_t>());
    std::string out;
    char buf[160];
    for (size_t k = 0; k < h["counts"].size(); ++k) {
        uint64_t c = h["counts"][k].get<uint64_t>();
        char lo[32], hi[32];
        snprintf(lo, sizeof lo, fmt, k * w);
        snprintf(hi, sizeof hi, fmt, (k + 1) * w);
        snprintf(buf, sizeof buf, "    [%s, %s) %7llu ", lo, hi, (unsigned long long)c);
        out += buf;
        out += std::string(size_t(std::lround(40.0 * double(c) / double(most))), '#');
        out += "\n";
    }
    return out;
}

}  // namespace amc
