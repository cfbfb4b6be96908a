#include "records.h"

namespace amc {

Json summarize(const std::string& path, Header* header) {
    auto opened = std::make_unique<ContainerReader>(path, std::nullopt);
    ContainerReader& r = *opened;
    *header = r.header();
    Json s = Json::object();
    switch (r.header().kind) {
    case Kind::Vpls: {
        VplFile f = readVpls(r);
        uint64_t byKind[AMC_VPL_DISTANT + 1] = {};
        uint32_t maxDepth = 0;
        double power[3] = {};
        for (const auto& v : f.vpls) {
            byKind[v.kind]++;
            maxDepth = std::max(maxDepth, v.depth);
            if (v.kind != AMC_VPL_DISTANT)  // a distant light's "power" is an intensity scaled by its distance squared
                for (int c = 0; c < 3; ++c) power[c] += v.power[c];
        }
        s["vpls"] = f.vpls.size();
        s["by_kind"] = {{"area", byKind[AMC_VPL_AREA]}, {"point", byKind[AMC_VPL_POINT]},
                        {"spot", byKind[AMC_VPL_SPOT]}, {"surface", byKind[AMC_VPL_SURFACE]},
                        {"distant", byKind[AMC_VPL_DISTANT]}};
        s["max_depth"] = maxDepth;
        s["total_power"] = {power[0], power[1], power[2]};
        break;
    }
    case Kind::Receivers: {
        ReceiverFile f = readReceivers(r);
        uint64_t bg = 0;
        for (const auto& v : f.receivers) bg += (v.flags & AMC_RCV_BACKGROUND) ? 1 : 0;
        s["receivers"] = f.receivers.size();
        s["background"] = bg;
        s["width"] = f.width;
        s["height"] = f.height;
        s["spp"] = f.spp;
        break;
    }
    case Kind::Slices: {
        SliceFile f = readSlices(r);
        size_t mn = SIZE_MAX, mx = 0, total = 0;
        for (const auto& sl : f.slices) {
            mn = std::min(mn, sl.receivers.size());
            mx = std::max(mx, sl.receivers.size());
            total += sl.receivers.size();
        }
        s["slices"] = f.slices.size();
        s["receivers"] = total;
        s["min_slice"] = f.slices.empty() ? 0 : mn;
        s["max_slice"] = mx;
        break;
    }
    case Kind::Cuts: {
        CutFile f = readCuts(r);
        uint64_t clusters = 0;
        for (const auto& c : f.cuts) clusters += c.size();
        s["nodes"] = f.nodes.size();
        s["vpls"] = f.vplCount;
        s["slices"] = f.cuts.size();
        s["clusters"] = clusters;
        s["mean_cut_size"] = f.cuts.empty() ? 0.0 : double(clusters) / double(f.cuts.size());
        break;
    }
    case Kind::Visibility: {
        // Re-open through the streaming reader so the per-slice checks apply.
        break;
    }
    case Kind::Radiance: {
        RadianceFile f = readRadiance(r);
        double sum[3] = {};
        for (const auto& v : f.radiance)
            for (int c = 0; c < 3; ++c) sum[c] += v[c];
        double n = f.radiance.empty() ? 1.0 : double(f.radiance.size());
        s["receivers"] = f.radiance.size();
        s["mean"] = {sum[0] / n, sum[1] / n, sum[2] / n};
        break;
    }
    }
    if (r.header().kind == Kind::Visibility) {
        VisibilityReader v(std::move(opened));
        SliceVisibility sv;
        uint64_t entries = 0, rays = 0, ones = 0, sampled = 0, verification = 0, full = 0, columns = 0, referring = 0, constant = 0, proven = 0,
                 gaveUp = 0, tracedRest = 0;
        Json perSlice = Json::array();
        while (v.next(sv)) {
            uint64_t e = uint64_t(sv.rows) * sv.cols;
            entries += e;
            rays += sv.stats.rays();
            sampled += sv.stats.raysSampled;
            verification += sv.stats.raysVerification;
            full += sv.stats.raysFull;
            for (uint64_t w : sv.bits) ones += uint64_t(__builtin_popcountll(w));
            columns += sv.cols;
            proven += sv.stats.columnsProven;
            gaveUp += sv.stats.columnsTracedRest > 0;
            tracedRest += sv.stats.columnsTracedRest;
            for (uint32_t ref : sv.refs) {
                referring += ref != SliceVisibility::kColumnStored;
                constant += SliceVisibility::constantRef(ref);
            }
            perSlice.push_back(e ? double(sv.stats.rays()) / double(e) : 0.0);
        }
        s["slices"] = v.info().sliceCount;
        s["entries"] = entries;
        s["rays_traced"] = rays;
        s["rays_sampled"] = sampled;
        s["rays_verification"] = verification;
        s["rays_full"] = full;
        s["visible_fraction"] = entries ? double(ones) / double(entries) : 0.0;
        s["columns"] = columns;
        // A copy or complement of a stored column, or constant: bamc's matches and its proven columns.
        s["columns_stored_as_references"] = referring;
        s["columns_constant"] = constant - proven;  // matches to the constant column (all 1s or all 0s)
        s["columns_proven"] = proven;               // proven visible or hidden by the shaft test, no ray traced
        // Slices that gave up completing (complete-vis --trace-rest), and the columns they traced fully after.
        s["slices_traced_rest"] = gaveUp;
        s["columns_traced_rest"] = tracedRest;
        s["sample_fraction"] = entries ? double(rays) / double(entries) : 0.0;
        s["slice_sample_fraction"] = perSlice;
        s["totals"] = v.totals();
    }
    return s;
}

}  // namespace amc
