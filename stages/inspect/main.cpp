// inspect: print what any intermediate file holds.
#include <cstdio>

#include "../lib/cli.h"
#include "inspect.h"

int main(int argc, char** argv) {
    amc::StageCli cli("inspect", "Print an intermediate file's kind, version, lineage, parameters, counts and metadata.");
    std::vector<std::string> files;
    bool json = false;
    // required
    cli.app.add_option("FILE", files, "Intermediate files ('-' reads stdin)")->required();
    // optional
    cli.app.add_flag("--json", json, "Print one JSON object per file (a JSON array when several)");
    return cli.run(argc, argv, [&] {
        amc::Json all = amc::Json::array();
        for (const auto& f : files) {
            amc::Json r = amc::inspectFile(f);
            if (json) all.push_back(r);
            else fputs(amc::inspectText(r).c_str(), stdout);
        }
        if (json) puts((files.size() == 1 ? all[0] : all).dump(2).c_str());
    });
}
