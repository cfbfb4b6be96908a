// complete-vis: per slice, the boolean visibility of receivers to cut clusters.
#include "../lib/cli.h"
#include "../lib/lineage.h"
#include "complete_vis.h"

int main(int argc, char** argv) {
    amc::StageCli cli("complete-vis", "Compute each slice's boolean visibility matrix (receivers x clusters of its cut).");
    amc::CompleteVisOptions o;
    std::string scene, rcvPath, slcPath, cutPath, output, method = "full";
    // required
    cli.app.add_option("SCENE", scene, "glTF 2.0 scene")->required();
    cli.app.add_option("RECEIVERS", rcvPath, "Receiver file (receivergen)")->required();
    cli.app.add_option("SLICES", slcPath, "Slice file (slice)")->required();
    cli.app.add_option("CUTS", cutPath, "Cut file (cluster)")->required();
    cli.app.add_option("-o,--output", output, "Output visibility file ('-': stdout, streamed slice by slice)")->required();
    // optional
    cli.app.add_option("--method", method, "full: every entry traced")->capture_default_str()->check(CLI::IsMember({"full"}));
    cli.app.add_flag("--keep-mask", o.keepMask, "Also store which entries were traced");
    cli.addSeed();
    cli.addThreads();
    return cli.run(argc, argv, [&] {
        o.seed = cli.seed;
        int stdinCount = (rcvPath == "-") + (slcPath == "-") + (cutPath == "-");
        if (stdinCount > 1) throw amc::UsageError("only one input can be read from stdin");
        amc::detail("parameters " + amc::completeVisParameters(o).dump());
        amc::SceneOptions so;
        so.requireCamera = false;
        auto s = amc::loadScene(scene, so);
        amc::ReceiverFile rcv = amc::readReceivers(rcvPath);
        amc::SliceFile slices = amc::readSlices(slcPath);
        amc::CutFile cuts = amc::readCuts(cutPath);
        amc::requireSameId(s->id, scene, rcv.sceneId, rcvPath, "its scene", "receivergen on this scene");
        amc::requireSameId(rcv.info.id, rcvPath, slices.receiversId, slcPath, "its receivers", "slice on these receivers");
        amc::requireSameId(slices.info.id, slcPath, cuts.slicesId, cutPath, "its slices", "cluster on these slices");
        if (cuts.cuts.size() != slices.slices.size())
            throw amc::IoError(cutPath, "holds " + std::to_string(cuts.cuts.size()) + " cuts for " + std::to_string(slices.slices.size()) + " slices");
        amc::VisibilityInfo info = amc::visibilityInfo(rcv, cuts, *s, o);
        amc::VisibilityWriter w(output, info);
        uint64_t rays = 0, entries = 0;
        amc::completeVisibility(*s, rcv, slices, cuts, o, [&](const amc::SliceVisibility& v) {
            w.write(v);
            rays += v.stats.rays();
            entries += uint64_t(v.rows) * v.cols;
        });
        w.finish();
        amc::note(std::to_string(rays) + " rays for " + std::to_string(entries) + " entries (" +
                  std::to_string(entries ? 100.0 * double(rays) / double(entries) : 0.0) + " %)");
    });
}
