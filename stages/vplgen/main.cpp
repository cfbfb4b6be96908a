// vplgen: light paths from the scene's emitters leave virtual point lights.
#include <cstdlib>

#include "../lib/cli.h"
#include "vplgen.h"

int main(int argc, char** argv) {
    amc::StageCli cli("vplgen", "Trace light paths and store a virtual point light at every non-delta vertex.");
    amc::VplgenOptions o;
    std::string scene, output;
    // required
    cli.app.add_option("SCENE", scene, "glTF 2.0 scene (.gltf or .glb)")->required();
    cli.app.add_option("-o,--output", output, "Output VPL file ('-': stdout)")->required();
    // optional
    cli.app.add_option("--count", o.count, "VPLs wanted; the number of light paths adapts")->capture_default_str()
        ->check(CLI::Validator(
            [](std::string& in) {
                char* end = nullptr;
                const double v = std::strtod(in.c_str(), &end);
                return end != in.c_str() && *end == 0 && v >= 1 ? std::string() : "must be a number of at least 1, not " + in;
            },
            "COUNT >= 1"));
    cli.app.add_option("--max-depth", o.maxDepth, "VPLs at depths 0 .. max-depth - 1")->capture_default_str()->check(CLI::Range(1, 1000));
    cli.app.add_option("--min-depth", o.minDepth, "Only the VPLs at this depth or deeper (1: indirect light alone)")->capture_default_str()->check(CLI::Range(0, 999));
    cli.app.add_option("--clamping", o.clamping, "Clamping distance factor (0: no clamping)")->capture_default_str()->check(CLI::Range(0.0, 1.0));
    cli.addSeed();
    cli.addThreads();
    return cli.run(argc, argv, [&] {
        amc::requireWritableOutput(output);
        o.seed = cli.seed;
        amc::SceneOptions so;
        so.requireCamera = false;
        auto s = amc::loadScene(scene, so);
        for (const auto& w : s->warnings) amc::warn(scene + ": " + w);
        amc::detail("parameters " + amc::vplgenParameters(o).dump());
        amc::VplFile f = amc::generateVpls(*s, o);
        amc::writeVpls(output, f);
        size_t distant = 0;
        for (const AmcVpl& v : f.vpls) distant += v.kind == AMC_VPL_DISTANT;
        amc::note(std::to_string(f.vpls.size()) + " VPLs from " + std::to_string(f.paths) + " light paths" +
                  (distant ? " (" + std::to_string(distant) + " distant lights)" : std::string()) + ", clamping distance " + std::to_string(f.clampDistance));
    });
}
