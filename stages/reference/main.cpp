// reference: every receiver against every VPL with a traced shadow ray.
#include "../lib/cli.h"
#include "../lib/lineage.h"
#include "reference.h"

int main(int argc, char** argv) {
    amc::StageCli cli("reference", "Brute-force rendering: every VPL, full visibility. The ground truth.");
    std::string scene, vplPath, rcvPath, output;
    // required
    cli.app.add_option("SCENE", scene, "glTF 2.0 scene the VPLs and receivers were made from")->required();
    cli.app.add_option("VPLS", vplPath, "VPL file (vplgen)")->required();
    cli.app.add_option("RECEIVERS", rcvPath, "Receiver file (receivergen)")->required();
    cli.app.add_option("-o,--output", output, "Output radiance file ('-': stdout)")->required();
    // optional
    cli.addThreads();
    return cli.run(argc, argv, [&] {
        amc::requireWritableOutput(output);
        if (vplPath == "-" && rcvPath == "-") throw amc::UsageError("only one input can be read from stdin");
        amc::SceneOptions so;
        so.requireCamera = false;
        so.environmentTextures = false;  // its radiance is never asked here
        auto s = amc::loadScene(scene, so);
        amc::VplFile vpls = amc::readVpls(vplPath);
        amc::ReceiverFile rcv = amc::readReceivers(rcvPath);
        amc::requireSameId(s->id, scene, vpls.sceneId, vplPath, "its scene", "vplgen on this scene");
        amc::requireSameId(s->id, scene, rcv.sceneId, rcvPath, "its scene", "receivergen on this scene");
        amc::ReferenceStats st;
        amc::RadianceFile out = amc::renderReference(*s, vpls, rcv, &st);
        amc::writeRadiance(output, out);
        amc::note(std::to_string(st.rays) + " shadow rays for " + std::to_string(st.pairs) + " pairs in " +
                  std::to_string(st.seconds) + " s (" + std::to_string(st.rays / std::max(st.seconds, 1e-9) / 1e6) + " M rays/s)");
    });
}
