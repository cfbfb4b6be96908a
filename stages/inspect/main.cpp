// inspect: print what any intermediate file holds; export it for viewing; compare images.
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>

#include "../lib/cli.h"
#include "exports.h"
#include "inspect.h"

namespace {

// The files named on the command line, read by kind, for the exports.
struct Inputs {
    std::unique_ptr<amc::VplFile> vpls;
    std::unique_ptr<amc::ReceiverFile> receivers;
    std::unique_ptr<amc::SliceFile> slices;
    std::unique_ptr<amc::CutFile> cuts;
    std::unique_ptr<amc::VisibilityReader> vis;
    std::string visPath;
};

Inputs readInputs(const std::vector<std::string>& files) {
    Inputs in;
    for (const auto& f : files) {
        auto r = std::make_unique<amc::ContainerReader>(f, std::nullopt);
        auto twice = [&](bool already) {
            if (already) throw amc::UsageError(std::string("two ") + amc::kindName(r->header().kind) + " files given; an export reads one of each kind");
        };
        switch (r->header().kind) {
        case amc::Kind::Vpls: twice(bool(in.vpls)); in.vpls = std::make_unique<amc::VplFile>(amc::readVpls(*r)); break;
        case amc::Kind::Receivers:
            twice(bool(in.receivers));
            in.receivers = std::make_unique<amc::ReceiverFile>(amc::readReceivers(*r));
            break;
        case amc::Kind::Slices: twice(bool(in.slices)); in.slices = std::make_unique<amc::SliceFile>(amc::readSlices(*r)); break;
        case amc::Kind::Cuts: twice(bool(in.cuts)); in.cuts = std::make_unique<amc::CutFile>(amc::readCuts(*r)); break;
        case amc::Kind::Visibility:
            twice(bool(in.vis));
            in.vis = std::make_unique<amc::VisibilityReader>(std::move(r));
            in.visPath = f;
            break;
        default: throw amc::UsageError(f + ": " + std::string(amc::kindName(r->header().kind)) + " files have no export");
        }
    }
    return in;
}

}  // namespace

int main(int argc, char** argv) {
    amc::StageCli cli("inspect",
                      "Print an intermediate file's kind, version, lineage, parameters, counts and metadata (of an image: its "
                      "size, channels, the lineage combine wrote and its pixels' statistics); export files for "
                      "viewing (--ply, --png, --heatmap); compare two visibility files (--diff) or two images (--compare).");
    std::vector<std::string> files;
    bool json = false, diff = false, compare = false, perSlice = false;
    std::string ply, png, heatmap, diffImage;
    int64_t slice = -1;
    double heatmapMax = 0;
    // required
    cli.app.add_option("FILE", files, "Intermediate files ('-' reads stdin) or images, or two images with --compare")->required();
    // optional
    cli.app.add_flag("--json", json, "Print JSON (one object per file, a JSON array when several)");
    cli.app.add_flag("--slices", perSlice, "A visibility file's statistics slice by slice: rays sampled, verified and in full "
                                           "columns, the sample fraction, columns traced fully, matched and proven, verification "
                                           "failures, columns traced after the slice gave up completing (--trace-rest), "
                                           "the final alpha");
    cli.app.add_flag("--diff", diff, "Compare two visibility files of the same slices and cuts: fraction of entries that differ "
                                     "(with their receiver file and --heatmap, also where: each pixel's fraction)");
    cli.app.add_option("--ply", ply, "Write a PLY point cloud: of the VPL file (colour: power), of the receiver file (colour: "
                                     "its slice when a slice file is also given, else albedo), or of slice --slice's lightcut "
                                     "from a cut file and its VPL file (each VPL coloured by its cluster)");
    cli.app.add_option("--slice", slice, "The slice --png draws, whose cut --ply exports, or that --slices alone lists")->check(CLI::Range(int64_t(0), int64_t(UINT32_MAX)));
    cli.app.add_option("--png", png, "Write slice --slice's visibility matrix as an image: raw, sorted (paper Fig. 3) and, when "
                                     "kept, the sample mask in red, each over a band of how its columns were completed");
    cli.app.add_option("--heatmap", heatmap, "Write the per-slice sample fraction over the image (needs the visibility file and "
                                             "its receiver file); with --diff, each pixel's fraction of entries that differ");
    cli.app.add_option("--heatmap-max", heatmapMax, "The fraction --heatmap draws brightest, above 0 and at most 1 (default: the largest slice's, or with --diff the largest pixel's)");
    cli.app.add_flag("--compare", compare, "Compare IMAGE against REFERENCE: RMSE of both raised to 1/2.2 (as the paper), "
                                           "relMSE, maximum and mean error");
    cli.app.add_option("--diff-image", diffImage, "With --compare: write |a^(1/2.2) - b^(1/2.2)| per channel (EXR, PNG, ...)");
    return cli.run(argc, argv, [&] {
        int modes = int(diff) + int(compare) + int(perSlice) + int(!ply.empty() || !png.empty() || (!heatmap.empty() && !diff));
        if (modes > 1) throw amc::UsageError("--diff, --compare, --slices and the exports (--ply, --png, --heatmap) are used one at a time");
        if (perSlice) {
            if (files.size() != 1) throw amc::UsageError("--slices takes one visibility file");
            amc::Json slices = amc::visibilitySlices(files[0]);
            if (slice >= 0) {  // that slice alone
                if (uint64_t(slice) >= slices.size())
                    throw amc::UsageError("--slice " + std::to_string(slice) + ": " + files[0] + " holds " + std::to_string(slices.size()) + " slices");
                slices = amc::Json::array({slices[size_t(slice)]});
            }
            if (json) puts(amc::Json{{"file", files[0]}, {"slices", slices}}.dump(2).c_str());
            else fputs(amc::visibilitySlicesText(slices).c_str(), stdout);
            return;
        }
        if (!diffImage.empty() && !compare) throw amc::UsageError("--diff-image goes with --compare");
        if (slice >= 0 && png.empty() && ply.empty()) throw amc::UsageError("--slice goes with --png, --slices, or --ply of a cut file");
        if (!png.empty() && slice < 0) throw amc::UsageError("--png needs --slice K");
        if (cli.app.count("--heatmap-max") && !(heatmapMax > 0 && heatmapMax <= 1)) {
            std::ostringstream given;
            given << heatmapMax;
            throw amc::UsageError("--heatmap-max must be above 0 and at most 1, not " + given.str());
        }
        if (cli.app.count("--heatmap-max") && heatmap.empty()) throw amc::UsageError("--heatmap-max goes with --heatmap");
        if (compare) {
            if (files.size() != 2) throw amc::UsageError("--compare takes two images: IMAGE REFERENCE");
            if (!diffImage.empty()) amc::requireImageName(diffImage, true, true), amc::requireWritableOutput(diffImage);
            amc::Image a = amc::readImage(files[0]), b = amc::readImage(files[1]);
            // A crop's image against the whole reference: the reference's pixels in the crop's window.
            b = amc::windowOf(b, a, files[1], files[0]);
            amc::ImageError e = amc::compareImages(a, b);
            if (!diffImage.empty()) {
                amc::Image d = amc::differenceImage(a, b);
                std::string ext = diffImage.substr(diffImage.find_last_of('.') == std::string::npos ? diffImage.size() : diffImage.find_last_of('.'));
                if (ext == ".exr") amc::writeExr(diffImage, d, amc::Json::object());
                else {  // the differences as they are, 0 black to 1 white
                    std::vector<uint8_t> px(d.rgb.size());
                    for (size_t i = 0; i < px.size(); ++i) px[i] = uint8_t(std::lround(std::min(1.0f, d.rgb[i]) * 255.0f));
                    amc::writeRgb8(diffImage, d.width, d.height, px);
                }
            }
            amc::Json r = {{"image", files[0]}, {"reference", files[1]}, {"width", a.width}, {"height", a.height},
                           {"rmse", e.rmse}, {"relmse", e.relMse}, {"max_error", e.maxError}, {"mean_error", e.meanError}};
            if (a.window()) r["window"] = {{"x", a.x}, {"y", a.y}, {"frame_width", a.frameWidth}, {"frame_height", a.frameHeight}};
            if (json) puts(r.dump(2).c_str());
            else printf("%s vs %s: RMSE (1/2.2) %.6f, relMSE %.6g, max error %.6g, mean error %.6g\n", files[0].c_str(),
                        files[1].c_str(), e.rmse, e.relMse, e.maxError, e.meanError);
            return;
        }
        if (!diff && (!ply.empty() || !png.empty() || !heatmap.empty())) {
            for (const auto& out : {png, heatmap})
                if (!out.empty()) amc::requireImageName(out, false, true);
            for (const auto& out : {ply, png, heatmap})
                if (!out.empty()) amc::requireWritableOutput(out);
            Inputs in = readInputs(files);
            if (in.cuts && (ply.empty() || !png.empty() || !heatmap.empty()))
                throw amc::UsageError("a cut file's export is --ply of one slice's cut (--slice K, with its VPL file)");
            if (in.cuts && !in.vpls) throw amc::UsageError("--ply of a cut file needs its VPL file beside it");
            if (in.cuts && (in.receivers || in.slices || in.vis))
                throw amc::UsageError("--ply of a cut takes the cut file and its VPL file, nothing else");
            if (in.cuts && slice < 0) throw amc::UsageError("--ply of a cut file needs --slice K");
            if (!in.cuts && slice >= 0 && png.empty()) throw amc::UsageError("--slice goes with --png, --slices, or --ply of a cut file");
            if (!ply.empty() && in.vpls && in.receivers) throw amc::UsageError("--ply exports either a VPL file or a receiver file, not both");
            if (!ply.empty() && !in.vpls && !in.receivers) throw amc::UsageError("--ply needs a VPL file or a receiver file");
            amc::Json done = amc::Json::object();
            if (!png.empty() || !heatmap.empty()) {
                if (!in.vis) throw amc::UsageError(std::string(png.empty() ? "--heatmap" : "--png") + " needs a visibility file");
                std::unique_ptr<amc::HeatmapBuilder> hb;
                if (!heatmap.empty()) {
                    if (!in.receivers) throw amc::UsageError("--heatmap needs the receiver file beside the visibility file");
                    hb = std::make_unique<amc::HeatmapBuilder>(*in.receivers, in.vis->info());
                }
                if (!png.empty() && uint64_t(slice) >= in.vis->info().sliceCount)
                    throw amc::UsageError("--slice " + std::to_string(slice) + ": " + in.visPath + " holds " +
                                          std::to_string(in.vis->info().sliceCount) + " slices");
                amc::SliceVisibility s;
                amc::MatrixImage m;
                std::string what;
                // Every slice is read before anything is written, so that a damaged file fails
                // here as in any stage and leaves no output.
                while (in.vis->next(s)) {
                    if (hb) hb->add(s);
                    if (!png.empty() && s.slice == uint64_t(slice)) {
                        const std::string& method = in.vis->info().method;
                        m = amc::visibilityMatrixImage(s, method == "bamc" || method == "full");
                        amc::Json kinds = amc::Json::object();
                        for (int k = 0; k < amc::kColumnKinds; ++k) kinds[amc::columnKindName(amc::ColumnKind(k))] = m.kinds[k];
                        done["png"] = {{"slice", slice}, {"rows", s.rows}, {"cols", s.cols}, {"mask", m.withMask}, {"columns", kinds}};
                        what = "slice " + std::to_string(slice) + ": " + std::to_string(s.rows) + " receivers x " + std::to_string(s.cols) +
                               " clusters; raw | sorted" + (m.withMask ? " | sample mask" : "") + ", each over a band of how its columns were completed";
                    }
                }
                if (!png.empty()) {
                    amc::writeRgb8(png, m.width, m.height, m.rgb);
                    amc::note("wrote " + png + " (" + what + ")");
                }
                if (hb) {
                    amc::Heatmap h = hb->finish(heatmapMax);
                    amc::writeRgb8(heatmap, h.width, h.height, h.rgb);
                    done["heatmap"] = {{"width", h.width}, {"height", h.height}, {"scale_max", h.scaleMax}};
                    char buf[64];
                    snprintf(buf, sizeof buf, "%.2f %%", 100 * h.scaleMax);
                    amc::note("wrote " + heatmap + " (sample fraction 0 dark blue to " + buf + " yellow; background grey)");
                }
            }
            if (!ply.empty()) {
                if (in.cuts) {
                    if (uint64_t(slice) >= in.cuts->cuts.size())
                        throw amc::UsageError("--slice " + std::to_string(slice) + ": " + in.cuts->info.name + " holds " +
                                              std::to_string(in.cuts->cuts.size()) + " slices");
                    done["ply_points"] = amc::writeCutPly(ply, *in.cuts, *in.vpls, uint32_t(slice));
                    done["slice"] = slice;
                    done["clusters"] = in.cuts->cuts[size_t(slice)].size();
                } else if (in.vpls) done["ply_points"] = amc::writeVplPly(ply, *in.vpls);
                else done["ply_points"] = amc::writeReceiverPly(ply, *in.receivers, in.slices.get());
                amc::note("wrote " + ply + " (" + std::to_string(done["ply_points"].get<size_t>()) + " points)");
            }
            if (json) puts(done.dump(2).c_str());
            return;
        }
        if (diff) {
            // With --heatmap, the receiver file after the two visibility files: each pixel shows
            // the fraction of its receivers' entries that differ.
            std::unique_ptr<amc::ReceiverFile> receivers;
            std::unique_ptr<amc::HeatmapBuilder> hb;
            if (!heatmap.empty()) {
                if (files.size() != 3) throw amc::UsageError("--diff --heatmap takes two visibility files and their receiver file");
                amc::requireImageName(heatmap, false, true);
                amc::requireWritableOutput(heatmap);
                receivers = std::make_unique<amc::ReceiverFile>(amc::readReceivers(files[2]));
                hb = std::make_unique<amc::HeatmapBuilder>(*receivers, amc::VisibilityReader(files[0]).info());
            } else if (files.size() != 2) {
                throw amc::UsageError("--diff takes two visibility files (and their receiver file with --heatmap)");
            }
            amc::Json d = amc::diffVisibility(files[0], files[1], [&](const amc::SliceVisibility& s, const std::vector<uint32_t>& rows) {
                if (!hb) return;
                std::vector<double> f(rows.size());
                for (size_t i = 0; i < rows.size(); ++i) f[i] = s.cols ? double(rows[i]) / s.cols : 0.0;
                hb->addRows(s, f);
            });
            if (hb) {
                amc::Heatmap h = hb->finish(heatmapMax);
                amc::writeRgb8(heatmap, h.width, h.height, h.rgb);
                d["heatmap"] = {{"width", h.width}, {"height", h.height}, {"scale_max", h.scaleMax}, {"pixels_differing", hb->pixelsAboveZero()}};
                char buf[64];
                snprintf(buf, sizeof buf, "%.4g", 100 * h.scaleMax);
                amc::note("wrote " + heatmap + " (each pixel: the fraction of its receivers' entries that differ, 0 to " + buf + " %; " +
                          (hb->pixelsAboveZero() ? std::to_string(hb->pixelsAboveZero()) + " pixels with some)" : "none differ)"));
            }
            if (json) {
                puts(d.dump(2).c_str());
                return;
            }
            printf("%s vs %s: %llu of %llu entries differ (mismatch fraction %.6f)\n", files[0].c_str(), files[1].c_str(),
                   (unsigned long long)d["mismatches"].get<uint64_t>(), (unsigned long long)d["entries"].get<uint64_t>(),
                   d["mismatch_fraction"].get<double>());
            for (const auto& s : d["slices"])
                printf("  slice %u: %.6f\n", s["slice"].get<unsigned>(), s["mismatch_fraction"].get<double>());
            return;
        }
        amc::Json all = amc::Json::array();
        for (const auto& f : files) {
            amc::Json r = amc::inspectFile(f);
            if (json) all.push_back(r);
            else fputs(amc::inspectText(r).c_str(), stdout);
        }
        if (json) puts((files.size() == 1 ? all[0] : all).dump(2).c_str());
    });
}
