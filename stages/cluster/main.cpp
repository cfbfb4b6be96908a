// cluster: a light tree over the VPLs and one lightcut per slice.
#include <chrono>
#include <cstdio>

#include "../lib/cli.h"
#include "../lib/lineage.h"
#include "cluster.h"

int main(int argc, char** argv) {
    amc::StageCli cli("cluster", "Build a light tree over the VPLs (top-down) and extract one lightcut per slice.");
    amc::ClusterOptions o;
    std::string vplPath, rcvPath, slcPath, output;
    // required
    cli.app.add_option("VPLS", vplPath, "VPL file (vplgen)")->required();
    cli.app.add_option("RECEIVERS", rcvPath, "Receiver file (receivergen)")->required();
    cli.app.add_option("SLICES", slcPath, "Slice file (slice)")->required();
    cli.app.add_option("-o,--output", output, "Output cut file ('-': stdout)")->required();
    // optional
    cli.app.add_option("--clusters", o.clusters, "Clusters per slice")->capture_default_str()->check(CLI::Range(1u, 1u << 30));
    cli.app.add_option("--error", o.error, "Refine instead until every bound is below this fraction of the slice's estimated illumination")
        ->check(CLI::Range(0.0, 1.0));
    cli.app.add_option("--normal-scale", o.normalScale, "Normal scale for the tree's principal-axis split, times the scene radius")
        ->capture_default_str()->check(CLI::Range(0.0, 1e6));
    cli.addSeed();
    cli.addThreads();
    return cli.run(argc, argv, [&] {
        amc::requireWritableOutput(output);
        o.seed = cli.seed;
        int stdinCount = (vplPath == "-") + (rcvPath == "-") + (slcPath == "-");
        if (stdinCount > 1) throw amc::UsageError("only one input can be read from stdin");
        amc::detail("parameters " + amc::clusterParameters(o).dump());
        amc::VplFile vpls = amc::readVpls(vplPath);
        amc::ReceiverShapes rcv = amc::readReceiverShapes(rcvPath);
        amc::SliceFile slices = amc::readSlices(slcPath);
        amc::requireSameId(rcv.info.id, rcvPath, slices.receiversId, slcPath, "its receivers", "slice on these receivers");
        amc::requireSameId(rcv.sceneId, rcvPath, vpls.sceneId, vplPath, "its scene", "vplgen on the receivers' scene");
        amc::CutFile f = amc::clusterLights(vpls, rcv, slices, o);
        amc::writeCuts(output, f);
        double mean = 0;
        for (const auto& c : f.cuts) mean += double(c.size());
        char average[32];
        snprintf(average, sizeof average, "%.1f", f.cuts.empty() ? 0.0 : mean / double(f.cuts.size()));
        amc::note(std::to_string(f.nodes.size()) + " tree nodes, " + std::to_string(f.cuts.size()) + " cuts of " + average +
                  " clusters on average");
    });
}
