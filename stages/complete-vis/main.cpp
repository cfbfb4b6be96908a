// complete-vis: per slice, the boolean visibility of receivers to cut clusters.
#include <sstream>

#include "../../formats/background.h"
#include "../lib/cli.h"
#include "../lib/lineage.h"
#include "complete_vis.h"
#include "shaft.h"

// The share of the entries traced above which complete-vis warns that completion does not pay.
constexpr double kWarnFraction = 2.0 / 3.0;

// A number as a stream writes it (0.9, not std::to_string's 0.900000).
static std::string shortText(double x) {
    std::ostringstream text;
    text << x;
    return text.str();
}

int main(int argc, char** argv) {
    amc::StageCli cli("complete-vis", "Compute each slice's boolean visibility matrix (receivers x clusters of its cut).");
    amc::CompleteVisOptions o;
    std::string scene, rcvPath, slcPath, cutPath, output, method = "bamc", sampling = "importance", rate = "decay", match = "nearest", basis = "constant", shaft = "auto", groups = "all";
    // required
    cli.app.add_option("SCENE", scene, "glTF 2.0 scene")->required();
    cli.app.add_option("RECEIVERS", rcvPath, "Receiver file (receivergen)")->required();
    cli.app.add_option("SLICES", slcPath, "Slice file (slice)")->required();
    cli.app.add_option("CUTS", cutPath, "Cut file (cluster)")->required();
    cli.app.add_option("-o,--output", output, "Output visibility file ('-': stdout, streamed slice by slice)")->required();
    // optional
    cli.app.add_option("--method", method,
                       "bamc: Boolean Adaptive Matrix Completion; full: every entry traced; amc: real-valued AMC with a "
                       "pseudo-inverse (Algorithm 1); gauss: boolean Gauss-Jordan completion")
        ->capture_default_str()->check(CLI::IsMember({"bamc", "full", "amc", "gauss"}));
    auto* alphaOption = cli.app.add_option("--alpha", o.bamc.alpha, "Initial row sample rate")->capture_default_str()->check(CLI::Range(1e-6, 1.0));
    auto* betaOption = cli.app.add_option("--beta", o.bamc.beta, "Verification rate and alpha's step on a failure")->capture_default_str()->check(CLI::Range(0.0, 1.0));
    auto* omegaOption = cli.app.add_option("--omega", o.bamc.omega, "Largest alpha (when not given and --alpha is above it: --alpha)")
                            ->capture_default_str()->check(CLI::Range(1e-6, 1.0));
    auto* minRowsOption = cli.app.add_option("--min-rows", o.bamc.minRows,
                       "bamc: the fewest rows a column samples, and the fewest it verifies (every row left in a smaller slice; 0: "
                       "ceil(alpha x rows) and ceil(beta x rows) alone, the paper)")
        ->capture_default_str()->check(CLI::Range(0u, 1000000u));
    auto* samplingOption = cli.app.add_option("--sampling", sampling, "Row sampling: importance (Algorithm 3) or uniform")
        ->capture_default_str()->check(CLI::IsMember({"importance", "uniform"}));
    auto* rateOption = cli.app.add_option("--rate", rate, "Row rate: adaptive (raised on a failed verification, the paper), decay (also lowered by beta/8 after each verified match) or static")
        ->capture_default_str()->check(CLI::IsMember({"adaptive", "decay", "static"}));
    auto* matchOption = cli.app.add_option("--match", match, "Among several matching basis columns: random (the paper) or nearest (the one whose light is closest)")
        ->capture_default_str()->check(CLI::IsMember({"random", "nearest"}));
    auto* basisOption = cli.app.add_option("--basis", basis, "What a column with no matching basis column is matched against: constant (the column of all 1s or all 0s, also for a group's first column) or empty (nothing: traced fully, the paper)")
        ->capture_default_str()->check(CLI::IsMember({"constant", "empty"}));
    auto* groupsOption = cli.app.add_option("--groups", groups, "Where a column's match is looked for: all (its own group's basis columns; when none matches and its sampled entries are not all equal, the slice's other groups') or own (its own group's only: the paper)")
        ->capture_default_str()->check(CLI::IsMember({"all", "own"}));
    auto* shaftOption = cli.app.add_option("--shaft", shaft, "bamc: prove columns visible (no triangle meets the hull of the slice's ray origins and the cluster's representative) or hidden (one triangle crosses every ray) with no ray traced (on), or trace every column's samples (off: the paper); auto: on in a scene of at most " + std::to_string(amc::ShaftCuller::kAutoTriangles) + " triangles, off in a larger one, where the tests cost about what they save")
        ->capture_default_str()->check(CLI::IsMember({"auto", "on", "off"}));
    auto* traceRestOption = cli.app.add_option("--trace-rest", o.bamc.traceRest,
                       "bamc: once at least " + std::to_string(amc::BamcOptions::kTraceRestAfter) +
                       " of a slice's columns were completed (proven ones not counted) and at least this share of them was traced "
                       "fully, trace the slice's other columns fully with no samples (its final alpha is then 1, and the file counts those columns: inspect --slices); 0: never (the paper)")
        ->capture_default_str()->check(CLI::Range(0.0, 1.0));
    bool paper = false;
    auto* paperOption = cli.app.add_flag("--paper", paper,
                     "bamc as the paper describes it: --rate adaptive --match random --basis empty --groups own --shaft off "
                     "--min-rows 0 --trace-rest 0, each of them unless given too (--paper --shaft on: the paper's bamc with the shaft test)");
    cli.app.add_flag("--keep-mask", o.keepMask, "Also store which entries were traced");
    cli.addSeed();
    cli.addThreads();
    return cli.run(argc, argv, [&] {
        amc::requireWritableOutput(output);
        o.seed = cli.seed;
        // -v's options line shows the command line's values (the defaults where none is given):
        // --paper's choices are said beside it, for bamc (the other methods do not read them).
        std::string made;
        if (paper) {  // the paper's choices, where the command line names none (so recorded as if it had)
            auto choose = [&](CLI::Option* opt, auto& value, const auto& paperValue) {
                if (opt->count()) return;
                value = paperValue;
                if constexpr (std::is_floating_point_v<std::decay_t<decltype(value)>>)
                    made += " " + opt->get_name() + "=" + shortText(value);
                else if constexpr (std::is_arithmetic_v<std::decay_t<decltype(value)>>)
                    made += " " + opt->get_name() + "=" + std::to_string(value);
                else
                    made += " " + opt->get_name() + "=" + value;
            };
            choose(rateOption, rate, "adaptive");
            choose(matchOption, match, "random");
            choose(basisOption, basis, "empty");
            choose(groupsOption, groups, "own");
            choose(shaftOption, shaft, "off");
            choose(minRowsOption, o.bamc.minRows, 0u);
            choose(traceRestOption, o.bamc.traceRest, 0.0);
        }
        amc::parseMethod(method, &o.method);
        if (paper && o.method == amc::VisMethod::Bamc)
            amc::detail("--paper sets" + (made.empty() ? std::string(" nothing (every choice given)") : made));
        if (o.method != amc::VisMethod::Bamc) {
            // Options the chosen method does not read: said once, not refused (the run is the
            // one without them: the same file and lineage).
            std::vector<CLI::Option*> unread = {betaOption, omegaOption, minRowsOption, samplingOption, rateOption, matchOption,
                                                basisOption, groupsOption, shaftOption, traceRestOption, paperOption};
            if (o.method == amc::VisMethod::Full) unread.insert(unread.begin(), alphaOption);
            std::string names;
            for (CLI::Option* opt : unread)
                if (opt->count()) names += (names.empty() ? "" : ", ") + opt->get_name();
            if (!names.empty())
                amc::warn(names + (names.find(',') == std::string::npos ? " is" : " are") + " not read by --method " + method +
                          (o.method == amc::VisMethod::Full ? "" : " (it reads --alpha alone)") + ": ignored");
        }
        o.bamc.importance = sampling == "importance";
        o.bamc.constantColumn = basis == "constant";
        o.bamc.otherGroups = groups == "all";
        o.bamc.shaft = shaft != "off";  // auto: decided below, from the scene
        o.bamc.adaptive = rate != "static";
        o.bamc.decay = rate == "decay";
        o.bamc.nearestMatch = match == "nearest";
        if (o.bamc.omega < o.bamc.alpha) {
            if (omegaOption->count()) throw amc::UsageError("--omega must be at least --alpha");
            o.bamc.omega = o.bamc.alpha;  // --alpha 1 alone samples every row
        }
        int stdinCount = (rcvPath == "-") + (slcPath == "-") + (cutPath == "-");
        if (stdinCount > 1) throw amc::UsageError("only one input can be read from stdin");
        amc::SceneOptions so;
        so.requireCamera = false;
        const auto t0 = std::chrono::steady_clock::now();
        auto rcvF = amc::background([&] { return amc::readReceiverPoints(rcvPath); });
        auto slcF = amc::background([&] { return amc::readSlices(slcPath); });
        auto cutF = amc::background([&] { return amc::readCuts(cutPath); });
        so.environmentTextures = false;  // its radiance is never asked here
        auto s = amc::loadScene(scene, so);
        if (shaft == "auto" && o.method == amc::VisMethod::Bamc) {
            // Recorded as decided (the parameters, and so the lineage, are those of on or off).
            o.bamc.shaft = s->triangleCount() <= amc::ShaftCuller::kAutoTriangles;
            amc::detail("--shaft auto: " + std::string(o.bamc.shaft ? "on" : "off") + " (" + std::to_string(s->triangleCount()) + " triangles, " +
                        (o.bamc.shaft ? "at most " : "more than ") + std::to_string(amc::ShaftCuller::kAutoTriangles) + ")");
        }
        amc::detail("parameters " + amc::completeVisParameters(o).dump());
        // bamc's shaft culler, built while the inputs are still being read.
        std::unique_ptr<amc::ShaftCuller> shaftCuller;
        if (o.method == amc::VisMethod::Bamc && o.bamc.shaft) shaftCuller = std::make_unique<amc::ShaftCuller>(*s);
        amc::ReceiverPoints rcv = rcvF.get();
        amc::SliceFile slices = slcF.get();
        amc::CutFile cuts = cutF.get();
        amc::requireSameId(s->id, scene, rcv.sceneId, rcvPath, "its scene", "receivergen on this scene");
        amc::requireSameId(rcv.info.id, rcvPath, slices.receiversId, slcPath, "its receivers", "slice on these receivers");
        amc::requireSameId(slices.info.id, slcPath, cuts.slicesId, cutPath, "its slices", "cluster on these slices");
        if (cuts.cuts.size() != slices.slices.size())
            throw amc::IoError(cutPath, "holds " + std::to_string(cuts.cuts.size()) + " cuts for " + std::to_string(slices.slices.size()) + " slices");
        amc::detail("scene and inputs read in " + std::to_string(amc::secondsSince(t0)) + " s");
        amc::VisibilityInfo info = amc::visibilityInfo(rcv, cuts, *s, o);
        amc::VisibilityWriter w(output, info);
        uint64_t rays = 0, entries = 0, sliced = 0, columns = 0, full = 0, matches = 0, constant = 0, failures = 0, proven = 0;
        uint64_t gaveUp = 0, tracedRest = 0;  // slices that traced their rest fully (--trace-rest), and those columns
        amc::VisTiming timing;
        amc::completeVisibility(*s, rcv, slices, cuts, o, [&](const amc::SliceVisibility& v) {
            w.write(v);
            rays += v.stats.rays();
            entries += uint64_t(v.rows) * v.cols;
            sliced += v.rows;
            columns += v.cols;
            full += v.stats.columnsFull;
            matches += v.stats.matches;
            failures += v.stats.verificationFailures;
            proven += v.stats.columnsProven;
            gaveUp += v.stats.columnsTracedRest > 0;
            tracedRest += v.stats.columnsTracedRest;
            for (uint32_t ref : v.refs) constant += amc::SliceVisibility::constantRef(ref);
        }, &timing, shaftCuller.get());
        const auto t1 = std::chrono::steady_clock::now();
        w.finish();
        amc::detail("output finished in " + std::to_string(amc::secondsSince(t1)) + " s");
        amc::note(std::to_string(rays) + " rays for " + std::to_string(entries) + " entries (" +
                  std::to_string(entries ? 100.0 * double(rays) / double(entries) : 0.0) + " %)");
        // Past about two thirds of the entries traced, completion costs more than it saves: its
        // rays are scattered and each dearer than full's (the Cornell box at 200 x 150 with ever
        // larger slices: 45 % traced, 1.3x faster than full; 73 %, as fast; 89 %, 0.6x).
        if (o.method != amc::VisMethod::Full && entries && double(rays) > kWarnFraction * double(entries)) {
            char msg[320];
            snprintf(msg, sizeof msg,
                     "%s traced %.1f %% of the entries, where --method full is about as fast or faster; smaller slices "
                     "(these hold %.0f receivers on average: slice --size) make more of a slice's columns alike",
                     amc::methodName(o.method), 100.0 * double(rays) / double(entries), double(sliced) / double(std::max<size_t>(1, slices.slices.size())));
            amc::warn(msg);
        }
        amc::detail(std::to_string(timing.calls) + " Embree calls (packets of up to 16 rays)");
        amc::detail(std::to_string(timing.splitCalls) + " trace calls of " + std::to_string(2 * amc::ColumnTracer::kSplitRows) +
                    " rays or more split over the threads (parts of " + std::to_string(amc::ColumnTracer::kSplitRows) + ")");
        amc::detail("at most " + std::to_string(timing.mostWaiting) + " slices made and not yet written at once (up to " +
                    std::to_string(timing.inFlightLimit) + " in flight)");
        amc::detail(std::to_string(columns) + " columns: " + std::to_string(full) + " traced fully, " + std::to_string(matches) +
                    " matched (" + std::to_string(constant - proven) + " to the constant column), " + std::to_string(proven) +
                    " proven by the shaft test, " + std::to_string(failures) + " verifications failed");
        if (o.method == amc::VisMethod::Bamc)
            amc::detail("slices that traced their rest fully (--trace-rest " + shortText(o.bamc.traceRest) + "): " + std::to_string(gaveUp) +
                        ", with " + std::to_string(tracedRest) + " of the " + std::to_string(full) + " columns traced fully");
        amc::detail("time in slices " + std::to_string(timing.sliceSeconds) + " s (thread time), of which ray tracing " +
                    std::to_string(timing.traceSeconds) + " s, outside ray tracing " +
                    std::to_string(timing.sliceSeconds > 0 ? 100.0 * (1.0 - timing.traceSeconds / timing.sliceSeconds) : 0.0) + " % (shaft tests " +
                    std::to_string(timing.shaftSeconds) + " s, slice set-up " + std::to_string(timing.setupSeconds) + " s, the rest " +
                    std::to_string(std::max(0.0, timing.sliceSeconds - timing.traceSeconds - timing.shaftSeconds - timing.setupSeconds)) + " s)");
    });
}
