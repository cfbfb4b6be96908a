// slice: split receivers into slices of nearby, similarly oriented receivers.
#include "../lib/cli.h"
#include "slice.h"

int main(int argc, char** argv) {
    amc::StageCli cli("slice", "Split the receivers into slices with a kd-tree over position and scaled normal.");
    amc::SliceOptions o;
    std::string input, output;
    // required
    cli.app.add_option("RECEIVERS", input, "Receiver file (receivergen; '-': stdin)")->required();
    cli.app.add_option("-o,--output", output, "Output slice file ('-': stdout)")->required();
    // optional
    cli.app.add_option("--size", o.size, "Most receivers in a slice")->capture_default_str()->check(CLI::Range(1u, 1u << 24));
    cli.app.add_option("--normal-weight", o.normalWeight, "Normal weight, times the scene's bounding-sphere radius")
        ->capture_default_str()->check(CLI::Range(0.0, 1e6));
    cli.addThreads();
    return cli.run(argc, argv, [&] {
        amc::requireWritableOutput(output);
        amc::detail("parameters " + amc::sliceParameters(o).dump());
        amc::ReceiverShapes rcv = amc::readReceiverShapes(input);
        amc::SliceFile f = amc::sliceReceivers(rcv, o);
        amc::writeSlices(output, f);
        size_t n = 0;
        for (const auto& s : f.slices) n += s.receivers.size();
        amc::note(std::to_string(f.slices.size()) + " slices over " + std::to_string(n) + " receivers");
    });
}
