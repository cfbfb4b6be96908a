// shade: radiance of every receiver from its slice's clusters and their visibility.
#include <algorithm>
#include <chrono>
#include <cstdlib>

#include "../../formats/background.h"
#include "../lib/cli.h"
#include "../lib/lineage.h"
#include "opencl.h"
#include "shade.h"
#include "vsl.h"

int main(int argc, char** argv) {
    amc::StageCli cli("shade", "Shade each slice: sum over its cut's clusters of S (shading without visibility) times V.");
    std::string rcvPath, vplPath, cutPath, visPath, output, device, kernel = "auto";
    bool listDevices = false, stats = false, vsl = false;
    uint32_t batchSlices = 32;
    uint64_t launchPairs = uint64_t(1) << 27;
    // required
    auto* rcvOpt = cli.app.add_option("RECEIVERS", rcvPath, "Receiver file (receivergen)");
    auto* vplOpt = cli.app.add_option("VPLS", vplPath, "VPL file (vplgen)");
    auto* cutOpt = cli.app.add_option("CUTS", cutPath, "Cut file (cluster)");
    auto* visOpt = cli.app.add_option("--vis", visPath, "Visibility file (complete-vis; '-': stdin, shaded slice by slice as it arrives)");
    auto* outOpt = cli.app.add_option("-o,--output", output, "Output radiance file ('-': stdout)");
    // optional
    cli.app.add_option("--device", device,
                       "OpenCL device: an index from --list-devices ('D' or 'P:D'), part of a device or platform name, "
                       "or 'host' for the C++ path (default: the first CPU device, PoCL's)");
    cli.app.add_option("--kernel", kernel,
                       "OpenCL kernel: 'lanes' (16 clusters per step in vector types, for CPU devices: shadeLanes, or "
                       "shadeLanesVsl with --vsl), 'rows' (one cluster per step, for GPUs: shadeRows) or 'auto' (by the device type)")
        ->capture_default_str()
        ->check(CLI::IsMember({"auto", "rows", "lanes"}));
    cli.app.add_flag("--list-devices", listDevices, "List the OpenCL platforms and devices, then exit");
    cli.app.add_flag("--vsl", vsl, "Virtual spherical lights for glossy receivers: each VPL spread over a sphere of twice the "
                                   "distance to its 10th nearest VPL, the BSDF integrated over the sphere's cone");
    cli.app.add_flag("--stats", stats, "Print kernel launches, kernel time and pair evaluations per second");
    cli.app.add_option("--batch", batchSlices, "Slices per kernel launch")->capture_default_str()->check(CLI::Range(1u, 100000u));
    cli.app.add_option("--launch-pairs", launchPairs,
                       "Most receiver-cluster pairs per kernel launch (fewer slices then, and a larger slice shaded in parts of "
                       "whole 64-row blocks): shorter launches, for a GPU that also drives a display; the radiance is the same")
        ->capture_default_str()->check(CLI::Range(uint64_t(1), uint64_t(1) << 40));
    cli.addThreads(", and those of PoCL's CPU device");
    return cli.run(argc, argv, [&] {
        // --threads N also sizes PoCL's CPU device, whose threads are set when its platform
        // starts (the first OpenCL call, below): N given wins over the environment's value.
        // PoCL 3 (Debian 12) reads the first name; later versions the other two, the CPU
        // driver's own before the generic one.
        if (cli.threads > 0) {
            const std::string n = std::to_string(cli.threads);
            for (const char* name : {"POCL_MAX_PTHREAD_COUNT", "POCL_CPU_MAX_CU_COUNT", "POCL_MAX_COMPUTE_UNITS"}) setenv(name, n.c_str(), 1);
        }
        if (listDevices) {
            auto devs = amc::listClDevices();
            if (devs.empty()) printf("no OpenCL device found (--device host shades without OpenCL)\n");
            for (size_t i = 0; i < devs.size(); ++i)
                printf("%zu  %d:%d  %s  [%s, %s, %s, %s]\n", i, devs[i].platform, devs[i].device, devs[i].deviceName.c_str(),
                       devs[i].platformName.c_str(), devs[i].type.c_str(), devs[i].version.c_str(),
                       amc::computeUnitCount(devs[i].computeUnits).c_str());
            printf("host  the C++ path (--device host)\n");
            return;
        }
        for (auto* opt : {rcvOpt, vplOpt, cutOpt, visOpt, outOpt})
            if (opt->count() == 0) throw amc::UsageError(opt->get_name() + " is required");
        amc::requireWritableOutput(output);
        int stdinCount = (rcvPath == "-") + (vplPath == "-") + (cutPath == "-") + (visPath == "-");
        if (stdinCount > 1) throw amc::UsageError("only one input can be read from stdin");
        const auto t0 = std::chrono::steady_clock::now();
        auto rcvF = amc::background([&] { return amc::readReceivers(rcvPath); });
        auto vplF = amc::background([&] { return amc::readVpls(vplPath); });
        auto cutF = amc::background([&] { return amc::readCuts(cutPath); });
        amc::ReceiverFile rcv = rcvF.get();
        amc::VplFile vpls = vplF.get();
        amc::CutFile cuts = cutF.get();
        amc::detail("inputs read in " + std::to_string(amc::secondsSince(t0)) + " s");
        amc::requireSameId(vpls.info.id, vplPath, cuts.vplsId, cutPath, "its VPLs", "cluster with these VPLs");
        amc::VisibilityReader vis(visPath);
        amc::requireSameId(cuts.info.id, cutPath, vis.info().cutsId, visPath, "its cuts", "complete-vis with these cuts");
        amc::requireSameId(rcv.info.id, rcvPath, vis.info().receiversId, visPath, "its receivers", "complete-vis with these receivers");
        std::vector<float> radius;
        if (vsl) radius = amc::vslRadii(vpls);
        if (vsl && amc::gVerbosity >= 2) {
            std::vector<float> sorted = radius;
            std::sort(sorted.begin(), sorted.end());
            amc::detail("VSL radius: median " + std::to_string(sorted.empty() ? 0.0f : sorted[sorted.size() / 2]) + ", max " +
                        std::to_string(sorted.empty() ? 0.0f : sorted.back()));
        }
        amc::RadianceFile out;
        out.receiversId = rcv.info.id;
        amc::reserveOnHugePages(out.radiance, rcv.receivers.size());
        out.radiance.assign(rcv.receivers.size(), {0.0f, 0.0f, 0.0f});
        const bool host = device == "host";
        std::unique_ptr<amc::ClShader> cl;
        if (!host) {
            // On this thread: an OpenCL platform may tie per-thread state to the thread that
            // creates its context (PoCL's, made on a short-lived thread, broke that thread's exit
            // under AddressSanitizer).
            const auto t1 = std::chrono::steady_clock::now();
            cl.reset(new amc::ClShader(device, amc::parseClKernel(kernel)));
            amc::detail("OpenCL set up in " + std::to_string(amc::secondsSince(t1)) + " s");
            amc::detail("OpenCL device " + cl->device().deviceName + " (" + cl->device().platformName + ", " +
                        amc::computeUnitCount(cl->device().computeUnits) + "), kernel " + cl->kernelName(vsl));
        }
        amc::SliceVisibility sv;
        std::vector<amc::SliceVisibility> batch;
        std::vector<std::vector<uint32_t>> batchColumns;  // each entry's slice's visibleColumns
        uint64_t rays = 0, entries = 0, batchPairs = 0;
        double hostSeconds = 0;
        // Progress in receivers shaded: a launch's once it is done (the next submit waits for it).
        uint64_t shadedTotal = 0, launched = 0, pending = 0;
        for (const AmcReceiver& r : rcv.receivers) shadedTotal += !(r.flags & AMC_RCV_BACKGROUND);
        amc::Progress progress("receivers", shadedTotal);
        // What the batch holds, for -v's launch lines: whole slices, and the parts of a slice too
        // large for one launch ("part 2 of 5 of slice 0").
        uint64_t batchWhole = 0;
        std::string batchParts;
        auto flush = [&] {
            // The device shades this batch while the next one is read.
            std::string what = batchWhole || batchParts.empty() ? amc::sliceCount(batchWhole) : "";
            if (!batchParts.empty()) what += (what.empty() ? "" : " and ") + batchParts;
            if (cl) cl->submit(rcv, vpls, cuts, batch, out.radiance, radius, what, batchColumns);
            progress.add(launched);
            launched = pending;
            pending = batchPairs = batchWhole = 0;
            batchParts.clear();
            batch.clear();
            batchColumns.clear();
        };
        // partNumber, parts: the part's number and the slice's count of parts (parts 0: a whole slice).
        // columns: the visible columns of the part's whole slice.
        auto shade = [&](amc::SliceVisibility&& part, const std::vector<uint32_t>& columns, uint32_t partNumber = 0, uint32_t parts = 0) {
            if (host) {
                auto t0 = std::chrono::steady_clock::now();
                amc::shadeSliceHost(rcv, vpls, cuts, part, out.radiance, radius);
                hostSeconds += amc::secondsSince(t0);
                progress.add(part.rows);
                return;
            }
            const uint64_t pairs = uint64_t(part.rows) * part.cols;
            if (!batch.empty() && batchPairs + pairs > launchPairs) flush();
            batchPairs += pairs;
            pending += part.rows;
            if (parts == 0) ++batchWhole;
            else batchParts += (batchParts.empty() ? "" : ", ") + std::string("part ") + std::to_string(partNumber) + " of " + std::to_string(parts) +
                               " of slice " + std::to_string(part.slice);
            batch.push_back(std::move(part));
            batchColumns.push_back(columns);
            if (batch.size() >= batchSlices || batchPairs >= launchPairs) flush();
        };
        while (vis.next(sv)) {
            amc::checkSliceShape(vis.info(), cuts, sv);
            rays += sv.stats.rays();
            entries += uint64_t(sv.rows) * sv.cols;
            // A slice of more pairs than a launch takes: parts of whole 64-row blocks.
            const uint64_t partRows = std::max<uint64_t>(64, launchPairs / std::max<uint32_t>(1, sv.cols) / 64 * 64);
            const std::vector<uint32_t> columns = host ? std::vector<uint32_t>{} : amc::visibleColumns(sv);
            if (sv.rows <= partRows) {
                shade(std::move(sv), columns);
                continue;
            }
            const uint32_t parts = uint32_t((sv.rows + partRows - 1) / partRows);
            for (uint32_t k = 0, first = 0; k < parts; ++k, first += uint32_t(partRows))
                shade(amc::sliceRows(sv, first, uint32_t(std::min<uint64_t>(partRows, sv.rows - first))), columns, k + 1, parts);
        }
        if (!batch.empty()) flush();
        if (cl) cl->wait();
        progress.add(launched);
        progress.done();
        if (stats) {
            if (cl) {
                const amc::KernelStats& ks = cl->stats();
                std::vector<double> t = ks.launchSeconds;
                std::sort(t.begin(), t.end());
                fprintf(stderr, "shade: kernel %s on %s: %llu launches, %.3f s, %.1f M pair evaluations/s\n",
                        cl->kernelName(vsl), cl->device().deviceName.c_str(), (unsigned long long)ks.launches,
                        ks.seconds, double(ks.pairs) / std::max(ks.seconds, 1e-9) / 1e6);
                if (!t.empty())
                    fprintf(stderr, "shade: launch time: min %.2f ms, median %.2f ms, max %.2f ms\n", 1e3 * t.front(),
                            1e3 * t[t.size() / 2], 1e3 * t.back());
                fprintf(stderr, "shade: %llu of %llu columns shaded (%.1f %%; the others hidden from every receiver of their slice)\n",
                        (unsigned long long)ks.columnsShaded, (unsigned long long)ks.columns,
                        ks.columns ? 100.0 * double(ks.columnsShaded) / double(ks.columns) : 0.0);
            } else
                fprintf(stderr, "shade: host path: %.3f s, %.1f M pair evaluations/s\n", hostSeconds, double(entries) / std::max(hostSeconds, 1e-9) / 1e6);
        }
        // The device is not part of the lineage: every device computes the same radiance (within float rounding).
        amc::Json params = {{"vsl", vsl}};
        std::vector<amc::InputRef> inputs = {{"receivers", rcv.info.id}, {"vpls", vpls.info.id}, {"cuts", cuts.info.id},
                                             {"visibility", vis.info().info.id}};
        out.info.id = amc::lineageId(amc::Kind::Radiance, params, amc::inputIds(inputs));
        out.info.meta = amc::makeMeta("shade", params, inputs);
        out.info.meta["method"] = vis.info().method;
        out.info.meta["vpl_count"] = vpls.vpls.size();
        out.info.meta["rays_traced"] = rays;
        out.info.meta["sample_fraction"] = entries ? double(rays) / double(entries) : 0.0;
        amc::writeRadiance(output, out);
    });
}
