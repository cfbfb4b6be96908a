// bench_bamc: the time bamc spends outside ray tracing, alone. Completes slices of a real
// visibility matrix (a `complete-vis --method full` file) with the matrix itself as the oracle,
// so that no ray is traced: what is left is drawing rows, matching, verification and the
// full-column bookkeeping. Single-threaded, each slice several times, the fastest kept.
//   bench_bamc SLICES CUTS FULL.VIS [SLICE_COUNT=200] [REPEATS=5] [SCENE RECEIVERS]
// Prints ns per column, less the time spent reading the matrix in place of tracing (timed with
// the tracer's clock), and checks that every run of a slice gives the same matrix. With the
// scene and receivers, the shaft test runs too (complete-vis's default), its time included and
// also given apart; without them, bamc runs with no proven column (--shaft off).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>

#include "formats/files.h"
#include "stages/complete-vis/bamc.h"
#include "stages/complete-vis/complete_vis.h"
#include "stages/complete-vis/shaft.h"
#include "stages/lib/cli.h"

using namespace amc;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
    if (argc < 4 || argc == 7) {
        fprintf(stderr, "usage: bench_bamc SLICES CUTS FULL.VIS [SLICE_COUNT] [REPEATS] [SCENE RECEIVERS]\n");
        return 2;
    }
    const size_t count = argc > 4 ? std::stoul(argv[4]) : 200;
    const int repeats = argc > 5 ? std::stoi(argv[5]) : 5;
    SliceFile slices = readSlices(argv[1]);
    CutFile cuts = readCuts(argv[2]);
    VisibilityReader full(argv[3]);
    std::unique_ptr<Scene> scene;
    std::unique_ptr<ShaftCuller> shaft;
    ReceiverPoints points;
    if (argc > 7) {
        SceneOptions so;
        so.requireCamera = false;
        scene = loadScene(argv[6], so);
        points = readReceiverPoints(argv[7]);
        shaft = std::make_unique<ShaftCuller>(*scene);
    }
    double shaftBest = 0;
    uint64_t provenColumns = 0;
    TraceClock clock;
    uint64_t oracleTicks = 0;
    double best = 0, bestOracle = 0;
    uint64_t columns = 0, rays = 0, entries = 0;
    SliceVisibility truth;
    for (size_t k = 0; k < count && full.next(truth); ++k) {
        const Slice& slice = slices.slices.at(truth.slice);
        const std::vector<uint32_t>& cut = cuts.cuts.at(truth.slice);
        ColumnOracle oracle = [&](uint32_t j, const uint32_t* rows, size_t n, uint8_t* out) {
            const uint64_t t0 = TraceClock::now();
            for (size_t q = 0; q < n; ++q) out[q] = truth.get(rows[q], j);
            oracleTicks += TraceClock::now() - t0;
        };
        double fastest = 1e30, fastestOracle = 0, fastestShaft = 0;
        std::vector<uint64_t> first;
        for (int r = 0; r < repeats; ++r) {
            oracleTicks = 0;
            std::vector<uint8_t> proven;
            double shaftSeconds = 0;
            if (shaft) {  // as complete-vis does it (bamcSlice), from the tracer's view of the slice
                ColumnTracer tracer(*scene, points, cuts);
                const SliceRays rays = tracer.prepare(slice, cut);
                const auto s0 = Clock::now();
                shaft->prove(rays.rows.data(), rays.rows.size(), rays.lights.data(), truth.cols, proven);
                shaftSeconds = std::chrono::duration<double>(Clock::now() - s0).count();
            }
            const auto t1 = Clock::now();
            const ColumnOrder c = columnOrder(cuts, slice, cut, proven.empty() ? nullptr : &proven);  // as bamcSlice
            SliceVisibility v;
            v.resize(truth.rows, truth.cols, false);
            completeBamc(v.rows, v.cols, c.groups, c.order, BamcOptions{}, 1, truth.slice, oracle, v, c.positions, proven);
            const double t = std::chrono::duration<double>(Clock::now() - t1).count() + shaftSeconds;
            if (t < fastest) fastest = t, fastestOracle = clock.seconds(oracleTicks), fastestShaft = shaftSeconds;
            if (r == 0) provenColumns += v.stats.columnsProven;
            if (r == 0) {
                first = v.bits;
                rays += v.stats.rays();
            } else if (v.bits != first) {
                fprintf(stderr, "bench_bamc: slice %u completed differently on run %d\n", truth.slice, r + 1);
                return 1;
            }
        }
        best += fastest;
        bestOracle += fastestOracle;
        shaftBest += fastestShaft;
        columns += truth.cols;
        entries += uint64_t(truth.rows) * truth.cols;
    }
    const double perColumn = columns ? 1e9 * (best - bestOracle) / double(columns) : 0.0;
    printf("%llu columns of %zu slices: %.0f ns per column outside ray tracing (%.0f ns more reading the matrix in place of "
           "rays), %.2f %% of the entries read\n",
           (unsigned long long)columns, count, perColumn, columns ? 1e9 * bestOracle / double(columns) : 0.0,
           entries ? 100.0 * double(rays) / double(entries) : 0.0);
    if (shaft)
        printf("; of those ns per column, the shaft test %.0f (%llu columns proven)\n", columns ? 1e9 * shaftBest / double(columns) : 0.0,
               (unsigned long long)provenColumns);
    return 0;
}
