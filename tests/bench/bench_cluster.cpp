// make bench-cluster: light tree build and cut extraction time at 10k, 100k and 1M VPLs with
// 1000 clusters per slice (Cornell box, 200 x 150 x 4 receivers, slices of 1000).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "stages/cluster/cluster.h"
#include "stages/lib/cli.h"
#include "stages/receivergen/receivergen.h"
#include "stages/slice/slice.h"
#include "stages/vplgen/vplgen.h"

using namespace amc;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
    std::string out = argc > 1 ? argv[1] : "bench/cluster.md";
    gVerbosity = 0;
    auto scene = loadScene("scenes/cornell-box.gltf");
    ReceivergenOptions ro;
    ro.width = 200;
    ro.height = 150;
    ReceiverFile rcv = generateReceivers(*scene, ro);
    const ReceiverShapes shapes = receiverShapes(rcv);
    SliceFile slices = sliceReceivers(rcv, SliceOptions{});
    FILE* f = fopen(out.c_str(), "w");
    if (!f) {
        perror(out.c_str());
        return 1;
    }
    fprintf(f, "# bench-cluster\n\nLight tree (top-down, principal-axis splits) and per-slice lightcuts of 1000 clusters;\n"
               "Cornell box, %zu slices of at most 1000 receivers (200 x 150 x 4). Command: `make bench-cluster`.\n\n",
            slices.slices.size());
    fprintf(f, "| VPLs | tree build (s), %d threads | the same on 1 thread (s) | build / (n log2 n) (ns) | cuts, all slices (s) | cut per slice (ms) |\n"
               "|---:|---:|---:|---:|---:|---:|\n",
            tbb::this_task_arena::max_concurrency());
    printf("%10s %14s %14s %22s %16s\n", "VPLs", "tree build s", "on 1 thread s", "build/(n log2 n) ns", "cuts s");
    for (uint64_t n : {10000ull, 100000ull, 1000000ull}) {
        VplgenOptions vo;
        vo.count = n;
        vo.clamping = 0.1f;
        VplFile vpls = generateVpls(*scene, vo);
        // The build on one thread and on every thread (large subtrees are built in parallel),
        // in turn, three times each, the fastest of each kept: the same tree, side by side.
        double serial = 1e30, build = 1e30;
        LightTree tree;
        for (int run = 0; run < 3; ++run) {
            {
                tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
                auto t0 = Clock::now();
                LightTree t = buildLightTree(vpls.vpls, 0.1f * rcv.sceneRadius, 1);
                serial = std::min(serial, std::chrono::duration<double>(Clock::now() - t0).count());
            }
            auto t0 = Clock::now();
            tree = buildLightTree(vpls.vpls, 0.1f * rcv.sceneRadius, 1);
            build = std::min(build, std::chrono::duration<double>(Clock::now() - t0).count());
        }
        ClusterOptions co;
        auto t1 = Clock::now();
        tbb::parallel_for(size_t(0), slices.slices.size(), [&](size_t k) {
            const Slice& s = slices.slices[k];
            (void)sliceCut(tree, s, sliceNormalCone(shapes, s), vpls.clampDistance, co);
        });
        double cuts = std::chrono::duration<double>(Clock::now() - t1).count();
        double perNlogN = build / (double(n) * std::log2(double(n))) * 1e9;
        printf("%10llu %14.3f %14.3f %22.2f %16.3f\n", (unsigned long long)n, build, serial, perNlogN, cuts);
        fprintf(f, "| %llu | %.3f | %.3f (%.2fx) | %.2f | %.3f | %.3f |\n", (unsigned long long)n, build, serial, serial / build, perNlogN, cuts,
                1e3 * cuts / slices.slices.size());
    }
    fprintf(f, "\nA constant build / (n log2 n) column means n log n growth. The paper replaced the bottom-up O(n^2)\n"
               "tree because it was too slow at 100k VPLs.\n");
    fclose(f);
    printf("wrote %s\n", out.c_str());
    return 0;
}
