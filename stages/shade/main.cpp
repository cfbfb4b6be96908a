// shade: radiance of every receiver from its slice's clusters and their visibility.
#include "../lib/cli.h"
#include "../lib/lineage.h"
#include "shade.h"

int main(int argc, char** argv) {
    amc::StageCli cli("shade", "Shade each slice: sum over its cut's clusters of S (shading without visibility) times V.");
    std::string rcvPath, vplPath, cutPath, visPath, output, device = "host";
    // required
    cli.app.add_option("RECEIVERS", rcvPath, "Receiver file (receivergen)")->required();
    cli.app.add_option("VPLS", vplPath, "VPL file (vplgen)")->required();
    cli.app.add_option("CUTS", cutPath, "Cut file (cluster)")->required();
    cli.app.add_option("--vis", visPath, "Visibility file (complete-vis; '-': stdin, shaded slice by slice as it arrives)")->required();
    cli.app.add_option("-o,--output", output, "Output radiance file ('-': stdout)")->required();
    // optional
    cli.app.add_option("--device", device, "host: the C++ path")->capture_default_str()->check(CLI::IsMember({"host"}));
    cli.addThreads();
    return cli.run(argc, argv, [&] {
        int stdinCount = (rcvPath == "-") + (vplPath == "-") + (cutPath == "-") + (visPath == "-");
        if (stdinCount > 1) throw amc::UsageError("only one input can be read from stdin");
        amc::ReceiverFile rcv = amc::readReceivers(rcvPath);
        amc::VplFile vpls = amc::readVpls(vplPath);
        amc::CutFile cuts = amc::readCuts(cutPath);
        amc::requireSameId(vpls.info.id, vplPath, cuts.vplsId, cutPath, "its VPLs", "cluster with these VPLs");
        amc::VisibilityReader vis(visPath);
        amc::requireSameId(cuts.info.id, cutPath, vis.info().cutsId, visPath, "its cuts", "complete-vis with these cuts");
        amc::requireSameId(rcv.info.id, rcvPath, vis.info().receiversId, visPath, "its receivers", "complete-vis with these receivers");
        amc::RadianceFile out;
        out.receiversId = rcv.info.id;
        out.radiance.assign(rcv.receivers.size(), {0.0f, 0.0f, 0.0f});
        amc::SliceVisibility sv;
        uint64_t rays = 0, entries = 0;
        amc::Progress progress("slices", vis.info().sliceCount);
        while (vis.next(sv)) {
            amc::checkSliceShape(vis.info(), cuts, sv);
            amc::shadeSliceHost(rcv, vpls, cuts, sv, out.radiance);
            rays += sv.stats.rays();
            entries += uint64_t(sv.rows) * sv.cols;
            progress.add(1);
        }
        progress.done();
        amc::Json params = {{"device", device}};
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
