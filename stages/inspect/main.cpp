// inspect: print what any intermediate file holds.
#include <cstdio>

#include "../lib/cli.h"
#include "inspect.h"

int main(int argc, char** argv) {
    amc::StageCli cli("inspect", "Print an intermediate file's kind, version, lineage, parameters, counts and metadata.");
    std::vector<std::string> files;
    bool json = false, diff = false;
    // required
    cli.app.add_option("FILE", files, "Intermediate files ('-' reads stdin)")->required();
    // optional
    cli.app.add_flag("--json", json, "Print one JSON object per file (a JSON array when several)");
    cli.app.add_flag("--diff", diff, "Compare two visibility files of the same slices and cuts: fraction of entries that differ");
    return cli.run(argc, argv, [&] {
        if (diff) {
            if (files.size() != 2) throw amc::UsageError("--diff takes two visibility files");
            amc::Json d = amc::diffVisibility(files[0], files[1]);
            if (json) {
                puts(d.dump(2).c_str());
                return;
            }
            printf("%s vs %s: %llu of %llu entries differ (mismatch fraction %.6f)\n", files[0].c_str(), files[1].c_str(),
                   (unsigned long long)d["mismatches"].get<uint64_t>(), (unsigned long long)d["entries"].get<uint64_t>(),
                   d["mismatch_fraction"].get<double>());
            for (const auto& s : d["slices"])
                printf("  slice %u: %.6f\n", s["slice"].get<unsigned>(), s["mismatch_fraction"].get<double>());
            return;
        }
        amc::Json all = amc::Json::array();
        for (const auto& f : files) {
            amc::Json r = amc::inspectFile(f);
            if (json) all.push_back(r);
            else fputs(amc::inspectText(r).c_str(), stdout);
        }
        if (json) puts((files.size() == 1 ? all[0] : all).dump(2).c_str());
    });
}
