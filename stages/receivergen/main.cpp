// receivergen: camera rays for W x H pixels, spp samples each, to their first non-specular hit.
#include "../lib/cli.h"
#include "receivergen.h"

int main(int argc, char** argv) {
    amc::StageCli cli("receivergen", "Trace camera rays through mirrors and glass to the receivers: one per pixel sample.");
    amc::ReceivergenOptions o;
    std::string scene, output, camera;
    // required
    cli.app.add_option("SCENE", scene, "glTF 2.0 scene (.gltf or .glb)")->required();
    cli.app.add_option("-o,--output", output, "Output receiver file ('-': stdout)")->required();
    // optional
    cli.app.add_option("--width", o.width, "Image width (default: the scene's extras.film, else 640)")->check(CLI::Range(1, 65536));
    cli.app.add_option("--height", o.height, "Image height (default: from the width and the camera's aspect ratio)")->check(CLI::Range(1, 65536));
    cli.app.add_option("--spp", o.spp, "Samples per pixel on a stratified grid (a perfect square)")->capture_default_str()->check(CLI::Range(1, 4096));
    cli.app.add_option("--max-specular", o.maxSpecular, "Mirror and glass bounces followed")->capture_default_str()->check(CLI::Range(0, 100));
    std::vector<uint32_t> crop;
    cli.app.add_option("--crop", crop, "Only this window of the image, X Y WIDTH HEIGHT in pixels from the top left: the whole image's receivers there")
        ->expected(4)
        ->check(CLI::Range(0, 65536));
    cli.app.add_option("--camera", camera, "Camera node or camera name (default: the first camera, perspective or orthographic)");
    cli.addSeed();
    cli.addThreads();
    return cli.run(argc, argv, [&] {
        amc::requireWritableOutput(output);
        o.seed = cli.seed;
        if (!crop.empty()) o.cropX = crop[0], o.cropY = crop[1], o.cropWidth = crop[2], o.cropHeight = crop[3];
        amc::SceneOptions so;
        so.camera = camera;
        so.requireLight = false;
        auto s = amc::loadScene(scene, so);
        for (const auto& w : s->warnings) amc::warn(scene + ": " + w);
        amc::detail("parameters " + amc::receivergenParameters(o).dump());
        const amc::ReceiverHeader h = amc::writeGeneratedReceivers(*s, o, output);
        const std::string frame = h.cropped() ? " at (" + std::to_string(h.cropX) + ", " + std::to_string(h.cropY) + ") of " +
                                                    std::to_string(h.frameWidth) + " x " + std::to_string(h.frameHeight)
                                              : "";
        amc::note(std::to_string(uint64_t(h.width) * h.height * h.spp) + " receivers (" + std::to_string(h.width) + " x " +
                  std::to_string(h.height) + frame + ", " + std::to_string(h.spp) + " spp)");
    });
}
