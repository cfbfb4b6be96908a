// complete-vis: the boolean visibility matrix of each slice (receivers x cut clusters).
#pragma once

#include <atomic>
#include <functional>

#include "../../formats/files.h"
#include "../lib/scene.h"
#include "bamc.h"

namespace amc {

enum class VisMethod { Bamc, Full, Amc, Gauss };

struct CompleteVisOptions {
    VisMethod method = VisMethod::Bamc;
    BamcOptions bamc;
    bool keepMask = false;
    uint64_t seed = 1;
};

Json completeVisParameters(const CompleteVisOptions& o);
bool parseMethod(const std::string& name, VisMethod* out);
const char* methodName(VisMethod m);

// Traces V_ij for the given rows of one column: receiver rows[k] of the slice toward the
// representative of cluster `node`. out[k] = 1 when visible.
class ColumnTracer {
public:
    ColumnTracer(const Scene& s, const ReceiverFile& r, const CutFile& c) : s_(s), r_(r), c_(c) {}
    void trace(const Slice& slice, uint32_t node, const uint32_t* rows, size_t n, uint8_t* out) const;
    double traceSeconds() const { return double(ns_.load()) * 1e-9; }  // summed over threads
private:
    mutable std::atomic<uint64_t> ns_{0};
    const Scene& s_;
    const ReceiverFile& r_;
    const CutFile& c_;
};

// Where the completion's time went, summed over threads: inside ColumnTracer (ray set-up and
// Embree) and in all of the slice's work.
struct VisTiming {
    double traceSeconds = 0, sliceSeconds = 0;
};

// Computes every slice (in parallel) and hands each to sink in slice order as soon as it and
// all before it are done, so a writer can stream them.
void completeVisibility(const Scene& scene, const ReceiverFile& rcv, const SliceFile& slices,
                        const CutFile& cuts, const CompleteVisOptions& o, const std::function<void(const SliceVisibility&)>& sink,
                        VisTiming* timing = nullptr);

VisibilityInfo visibilityInfo(const ReceiverFile& rcv, const CutFile& cuts, const Scene& scene, const CompleteVisOptions& o);

}  // namespace amc
