// combine: average each pixel's samples, add the emission seen, write EXR (and PNG).
#include <cmath>
#include <fstream>

#include "../lib/cli.h"
#include "../lib/lineage.h"
#include "combine.h"

int main(int argc, char** argv) {
    amc::StageCli cli("combine", "Average the samples of each pixel, add the emission seen, write EXR and PNG.");
    std::string rcvPath, radPath, output, png, attrPath;
    float exposure = 0;
    // required
    cli.app.add_option("RECEIVERS", rcvPath, "Receiver file (receivergen)")->required();
    cli.app.add_option("RADIANCE", radPath, "Radiance file (reference or shade)")->required();
    cli.app.add_option("-o,--output", output, "Output image, linear float RGB (.exr)")->required();
    // optional
    cli.app.add_option("--png", png, "Also write an sRGB PNG (clamped)");
    cli.app.add_option("--exposure", exposure, "Exposure in stops applied to the PNG")->capture_default_str();
    cli.app.add_option("--attributes", attrPath, "JSON object of extra EXR header attributes (the pipeline's stage timings)");
    bool aovs = false;
    cli.app.add_flag("--aovs", aovs, "Also the receivers' attributes as EXR channels: albedo, N, P, emission, coverage (pixel means)");
    return cli.run(argc, argv, [&] {
        amc::requireImageName(output, true, false);
        if (!png.empty()) amc::requireImageName(png, false, true);
        amc::requireWritableOutput(output);
        if (!png.empty()) amc::requireWritableOutput(png);
        if (rcvPath == "-" && radPath == "-") throw amc::UsageError("only one input can be read from stdin");
        if (!std::isfinite(exposure)) throw amc::UsageError("--exposure must be finite");
        // The pixels' part of each receiver, or with --aovs the whole records.
        amc::ReceiverFile whole;
        amc::ReceiverPixels rcv = aovs ? amc::ReceiverPixels() : amc::readReceiverPixels(rcvPath);
        if (aovs) {
            whole = amc::readReceivers(rcvPath);
            rcv = amc::receiverPixels(whole);
        }
        amc::RadianceFile rad = amc::readRadiance(radPath);
        amc::requireSameId(rcv.info.id, rcvPath, rad.receiversId, radPath, "its receivers", "the stage that made it on these receivers");
        amc::Image img = amc::combineImage(rcv, rad);
        if (aovs) amc::addAovs(img, whole);
        amc::Json attr = rad.info.meta.value("parameters", amc::Json::object());
        amc::Json a;
        a["method"] = rad.info.meta.value("method", "");
        a["radiance_id"] = amc::idHex(rad.info.id);
        a["receivers_id"] = amc::idHex(rcv.info.id);
        a["program"] = rad.info.meta.value("program", "");
        for (const char* k : {"vpl_count", "rays_traced", "seconds", "sample_fraction"})
            if (rad.info.meta.contains(k)) a[k] = rad.info.meta[k];
        a["parameters"] = attr.dump();
        a["spp"] = rcv.spp;
        if (!attrPath.empty()) {
            std::ifstream in(attrPath);
            if (!in) throw amc::IoError(attrPath, "cannot open");
            amc::Json extra;
            try {
                extra = amc::Json::parse(in);
            } catch (const std::exception& e) {
                throw amc::IoError(attrPath, std::string("not valid JSON: ") + e.what());
            }
            if (!extra.is_object()) throw amc::IoError(attrPath, "not a JSON object");
            for (auto it = extra.begin(); it != extra.end(); ++it) a[it.key()] = it.value();
        }
        amc::writeExr(output, img, a);
        if (!png.empty()) amc::writePng(png, img, exposure);
        amc::note("wrote " + output + (png.empty() ? "" : " and " + png));
    });
}
