#include "inspect.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>


#include "../combine/combine.h"
#include "exports.h"

namespace amc {

namespace {

// inspectFile of an image.
Json inspectImage(const std::string& path) {
    const ImageInfo info = describeImage(path);
    Json r;
    r["file"] = path;
    r["kind"] = "image";
    r["format"] = info.format;
    r["width"] = info.width;
    r["height"] = info.height;
    r["channels"] = info.channels;
    r["pixel_type"] = info.pixelType;
    Json meta = info.attributes;
    r["program"] = meta.value("program", "");
    r["inputs"] = Json::array();
    for (const char* k : {"radiance", "receivers"})
        if (meta.contains(std::string(k) + "_id")) r["inputs"].push_back({{"kind", k}, {"id", meta[std::string(k) + "_id"]}});
    Json params = Json::object();
    if (meta.contains("parameters") && meta["parameters"].is_string()) {
        try {
            params = Json::parse(meta["parameters"].get<std::string>());
        } catch (const std::exception&) {
            params = {{"(unparsed)", meta["parameters"]}};
        }
    }
    r["parameters"] = params;
    double seconds = 0;
    bool timed = false;
    for (auto it = meta.begin(); it != meta.end(); ++it)
        if (it.key().rfind("seconds_", 0) == 0 && it.value().is_number()) seconds += it.value().get<double>(), timed = true;
    if (timed) meta["seconds_total"] = std::round(seconds * 1e6) / 1e6;
    r["metadata"] = meta;
    const Image img = readImage(path);
    if (img.window()) r["window"] = {{"x", img.x}, {"y", img.y}, {"frame_width", img.frameWidth}, {"frame_height", img.frameHeight}};
    std::array<double, 3> sum{}, mn{}, mx{};
    mn.fill(std::numeric_limits<double>::infinity());
    mx.fill(-std::numeric_limits<double>::infinity());
    uint64_t nonFinite = 0, finite[3] = {};
    for (size_t i = 0; i < img.rgb.size(); ++i) {
        const double v = img.rgb[i];
        const int c = int(i % 3);
        if (!std::isfinite(v)) {
            ++nonFinite;
            continue;
        }
        sum[c] += v, ++finite[c];
        mn[c] = std::min(mn[c], v), mx[c] = std::max(mx[c], v);
    }
    Json counts;
    counts["pixels"] = uint64_t(img.width) * img.height;
    counts["mean"] = Json::array();
    for (int c = 0; c < 3; ++c) counts["mean"].push_back(finite[c] ? sum[c] / double(finite[c]) : 0.0);
    counts["min"] = finite[0] ? Json(mn) : Json(nullptr);
    counts["max"] = finite[0] ? Json(mx) : Json(nullptr);
    counts["non_finite"] = nonFinite;
    r["counts"] = counts;
    return r;
}

std::string imageText(const Json& r) {
    const auto text = [](const Json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); };
    std::ostringstream o;
    o << r["file"].get<std::string>() << "\n";
    o << "  kind        image\n";
    o << "  format      " << text(r["format"]) << ", " << text(r["width"]) << " x " << text(r["height"]) << ", " << text(r["pixel_type"]) << "\n";
    o << "  channels   ";
    for (const auto& c : r["channels"]) o << " " << text(c);
    o << "\n";
    if (r.contains("window"))
        o << "  window      " << r["width"] << " x " << r["height"] << " at (" << r["window"]["x"] << ", " << r["window"]["y"] << ") of "
          << r["window"]["frame_width"] << " x " << r["window"]["frame_height"] << "\n";
    if (!text(r["program"]).empty()) {
        o << "  program     " << text(r["program"]) << "\n  inputs     ";
        for (const auto& i : r["inputs"]) o << " " << text(i["kind"]) << ":" << text(i["id"]);
        o << "\n  parameters\n";
        for (auto it = r["parameters"].begin(); it != r["parameters"].end(); ++it) o << "    " << it.key() << " = " << text(it.value()) << "\n";
    }
    o << "  counts\n";
    for (auto it = r["counts"].begin(); it != r["counts"].end(); ++it) o << "    " << it.key() << " = " << text(it.value()) << "\n";
    if (!r["metadata"].empty()) {
        o << "  metadata\n";
        for (auto it = r["metadata"].begin(); it != r["metadata"].end(); ++it) {
            if (it.key() == "parameters" || it.key() == "program" || it.key() == "radiance_id" || it.key() == "receivers_id") continue;
            o << "    " << it.key() << " = " << text(it.value()) << "\n";
        }
    }
    return o.str();
}

}  // namespace

Json inspectFile(const std::string& path) {
    if (path != "-" && !startsAsContainer(path) && looksLikeImage(path)) return inspectImage(path);
    Header h;
    Json counts = summarize(path, &h);
    Json report;
    report["file"] = path;
    report["kind"] = kindName(h.kind);
    report["version"] = std::to_string(h.major) + "." + std::to_string(h.minor);
    report["flags"] = h.flags;
    report["id"] = idHex(h.id);
    report["inputs"] = h.meta.value("inputs", Json::array());
    report["program"] = h.meta.value("program", "");
    report["program_version"] = h.meta.value("program_version", "");
    report["parameters"] = h.meta.value("parameters", Json::object());
    report["counts"] = counts;
    report["metadata"] = h.meta;
    // Visibility totals are known only once every slice is written: they close the file, and
    // are shown with the metadata.
    if (h.kind == Kind::Visibility && counts.contains("totals")) {
        for (auto it = counts["totals"].begin(); it != counts["totals"].end(); ++it) report["metadata"][it.key()] = it.value();
        report["counts"].erase("totals");
        report["counts"]["sample_fraction_histogram"] = histogram(counts["slice_sample_fraction"].get<std::vector<double>>());
    }
    return report;
}

static std::string scalar(const Json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); }

std::string inspectText(const Json& r) {
    if (r["kind"] == "image") return imageText(r);
    std::ostringstream o;
    o << r["file"].get<std::string>() << "\n";
    o << "  kind        " << scalar(r["kind"]) << "\n";
    o << "  version     " << scalar(r["version"]) << "\n";
    o << "  id          " << scalar(r["id"]) << "\n";
    o << "  program     " << scalar(r["program"]) << " " << scalar(r["program_version"]) << "\n";
    o << "  inputs     ";
    if (r["inputs"].empty()) o << " (none)";
    for (const auto& i : r["inputs"]) o << " " << scalar(i.value("kind", Json("?"))) << ":" << scalar(i.value("id", Json("?")));
    o << "\n  parameters\n";
    for (auto it = r["parameters"].begin(); it != r["parameters"].end(); ++it)
        o << "    " << it.key() << " = " << scalar(it.value()) << "\n";
    o << "  counts\n";
    for (auto it = r["counts"].begin(); it != r["counts"].end(); ++it) {
        if (it.key() == "sample_fraction_histogram") continue;
        std::string v = scalar(it.value());
        if (v.size() > 200) v = v.substr(0, 200) + "... (" + std::to_string(it.value().size()) + " values; --json for all)";
        o << "    " << it.key() << " = " << v << "\n";
    }
    if (r["counts"].contains("sample_fraction_histogram")) {
        const auto& f = r["counts"]["slice_sample_fraction"];
        if (!f.empty()) {
            double mn = 1, mx = 0;
            for (const auto& x : f) mn = std::min(mn, x.get<double>()), mx = std::max(mx, x.get<double>());
            char line[160];
            snprintf(line, sizeof line, "  per-slice sample fraction: min %.2f %%, max %.2f %%, total %.2f %%\n", 100 * mn, 100 * mx,
                     100 * r["counts"]["sample_fraction"].get<double>());
            o << line;
        }
        Json h = r["counts"]["sample_fraction_histogram"];
        // shown in percent
        h["bin_width"] = 100 * h["bin_width"].get<double>();
        o << "  histogram of per-slice sample fractions (%)\n" << histogramText(h, "%5.1f");
    }
    o << "  metadata\n";
    for (auto it = r["metadata"].begin(); it != r["metadata"].end(); ++it) {
        if (it.key() == "parameters" || it.key() == "inputs" || it.key() == "program" || it.key() == "program_version") continue;
        o << "    " << it.key() << " = " << scalar(it.value()) << "\n";
    }
    return o.str();
}

Json visibilitySlices(const std::string& path) {
    VisibilityReader r(path);
    SliceVisibility v;
    Json out = Json::array();
    while (r.next(v)) {
        // The file's totals' keys, for this slice alone.
        Json j = visibilityTotals(v.stats, uint64_t(v.rows) * v.cols);
        j["slice"] = v.slice, j["rows"] = v.rows, j["cols"] = v.cols;
        j["columns_proven"] = v.stats.columnsProven;  // the totals leave these out where they are 0
        j["columns_traced_rest"] = v.stats.columnsTracedRest;
        j["final_alpha"] = v.stats.finalAlpha;
        out.push_back(std::move(j));
    }
    return out;
}

std::string visibilitySlicesText(const Json& slices) {
    std::ostringstream o;
    char line[256];
    snprintf(line, sizeof line, "%6s %6s %6s %9s %9s %9s %8s %6s %7s %6s %6s %6s %7s\n", "slice", "rows", "cols", "sampled", "verified",
             "full", "fraction", "full", "matched", "failed", "proven", "rest", "alpha");
    o << line;
    snprintf(line, sizeof line, "%6s %6s %6s %9s %9s %9s %8s %6s %7s %6s %6s %6s %7s\n", "", "", "", "(rays)", "(rays)", "(rays)", "",
             "(cols)", "(cols)", "", "(cols)", "(cols)", "final");
    o << line;
    for (const Json& s : slices) {
        snprintf(line, sizeof line, "%6u %6u %6u %9llu %9llu %9llu %7.2f%% %6u %7u %6u %6u %6u %7.4f\n", s["slice"].get<unsigned>(),
                 s["rows"].get<unsigned>(), s["cols"].get<unsigned>(), (unsigned long long)s["rays_sampled"].get<uint64_t>(),
                 (unsigned long long)s["rays_verification"].get<uint64_t>(), (unsigned long long)s["rays_full"].get<uint64_t>(),
                 100 * s["sample_fraction"].get<double>(), s["columns_full"].get<unsigned>(), s["matches"].get<unsigned>(),
                 s["verification_failures"].get<unsigned>(), s["columns_proven"].get<unsigned>(),
                 s["columns_traced_rest"].get<unsigned>(), s["final_alpha"].get<double>());
        o << line;
    }
    return o.str();
}

Json diffVisibility(const std::string& pa, const std::string& pb,
                    const std::function<void(const SliceVisibility&, const std::vector<uint32_t>&)>& perSlice) {
    VisibilityReader a(pa), b(pb);
    if (a.info().cutsId != b.info().cutsId)
        throw IoError(pb, "made from other cuts than " + pa + " (cuts " + idHex(b.info().cutsId) + ", expected " + idHex(a.info().cutsId) + ")");
    if (a.info().receiversId != b.info().receiversId) throw IoError(pb, "made from other receivers than " + pa);
    if (a.info().sliceCount != b.info().sliceCount) throw IoError(pb, "holds another number of slices than " + pa);
    SliceVisibility sa, sb;
    uint64_t entries = 0, diff = 0, rowsDiffering = 0;
    Json slices = Json::array();
    while (a.next(sa)) {
        if (!b.next(sb)) throw IoError(pb, "ends before " + pa);
        if (sa.rows != sb.rows || sa.cols != sb.cols || sa.receivers != sb.receivers)
            throw IoError(pb, "slice " + std::to_string(sa.slice) + " has another shape than in " + pa);
        uint64_t d = 0;
        std::vector<uint32_t> rows(sa.rows, 0);  // per row, its entries that differ
        const uint32_t W = sa.wordsPerColumn();
        for (size_t k = 0; k < sa.bits.size(); ++k) {
            const uint64_t differ = sa.bits[k] ^ sb.bits[k];
            d += uint64_t(__builtin_popcountll(differ));
            for (uint64_t x = differ; x; x &= x - 1) rows[(k % W) * 64 + uint32_t(__builtin_ctzll(x))]++;
        }
        for (uint32_t r : rows) rowsDiffering += r != 0;
        if (perSlice) perSlice(sa, rows);
        uint64_t e = uint64_t(sa.rows) * sa.cols;
        entries += e;
        diff += d;
        slices.push_back({{"slice", sa.slice}, {"mismatch_fraction", double(d) / double(e)}, {"mismatches", d}});
    }
    if (b.next(sb)) throw IoError(pb, "holds more slices than " + pa);
    return {{"a", pa}, {"b", pb}, {"entries", entries}, {"mismatches", diff}, {"rows_differing", rowsDiffering},
            {"mismatch_fraction", entries ? double(diff) / double(entries) : 0.0}, {"slices", slices}};
}

}  // namespace amc
