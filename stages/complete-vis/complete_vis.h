// complete-vis: the boolean visibility matrix of each slice (receivers x cut clusters).
#pragma once

#include <atomic>
#include <chrono>
#include <functional>

#include "../../formats/files.h"
#include "../lib/scene.h"
#include "../lib/shadow_packet.h"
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

// A slice as the tracer reads it (built once per slice): its receivers' positions and geometric
// normals, row by row, and the light end of each column's rays (the representative of each
// cluster of the cut: position, the normal its rays are offset along, the offset).
struct SliceRays {
    using Light = PacketLight;
    std::vector<ReceiverPoint> rows;
    // For tracing whole columns (prepare's allRows): the rows' coordinates as arrays, pos x, y,
    // z then normal x, y, z, each of `stride` floats (rows rounded up to 16, the last row repeated).
    std::vector<float> coords;
    size_t stride = 0;
    std::vector<Light> lights;
    // Time in ColumnTracer's trace calls for this slice (TraceClock ticks): the calling thread's,
    // plus the parts of split calls that other threads traced (helperTicks, counted in both).
    mutable uint64_t ticks = 0;
    mutable uint64_t calls = 0;  // Embree packet calls for this slice
    mutable uint64_t helperTicks = 0, splitCalls = 0;  // (split calls: ColumnTracer::kSplitRows)
};

// What a slice's set-up reads of each node of the cut file, 32 bytes a node (one cache line
// where an AmcLightNode spans two or three): the representative's position, the normal its rays
// are offset along (zero when it is not oriented), and bamc's brightness key (columnOrder).
struct CutColumns {
    struct Node {
        float b[3], nb[3];
        uint64_t key;  // ordering as the brightness descends
    };
    std::vector<Node> nodes;  // by node index
    explicit CutColumns(const CutFile& cuts);
    static Node of(const AmcLightNode& node);  // one node's
};

// The clock of the time spent tracing: the CPU's time-stamp counter where there is one (a read
// costs a few cycles, where a system clock read would weigh on millions of short trace calls),
// converted to seconds against the steady clock over the tracer's lifetime.
class TraceClock {
public:
    TraceClock();
    static uint64_t now();
    double seconds(uint64_t ticks) const;
private:
    uint64_t t0_;
    std::chrono::steady_clock::time_point s0_;
};

// Traces V_ij for the given rows of one column: receiver rows[k] of the slice toward the
// representative of the column's cluster. out[k] = 1 when visible. The rays are the ones
// Scene::shadowRay makes (the same floats, so every stage traces the same rays), set up 16 at a
// time straight into Embree's packet layout.
class ColumnTracer {
public:
    ColumnTracer(const Scene& s, const ReceiverPoints& r, const CutFile& c) : s_(s), r_(r), c_(c) {}
    // allRows: also the coordinate arrays traceColumn reads.
    // columns: the cut file's nodes as CutColumns holds them (null: read from the cut file).
    SliceRays prepare(const Slice& slice, const std::vector<uint32_t>& cut, bool allRows = false, const CutColumns* columns = nullptr) const;
    // The coordinate arrays of a slice prepared without allRows (those traceColumn reads), from its rows.
    static void addCoordinates(SliceRays& slice);
    // column: the index in the slice's cut.
    void trace(const SliceRays& slice, uint32_t column, const uint32_t* rows, size_t n, uint8_t* out) const;
    // Every row of the column, in order (the packets trace's would be for rows 0, 1, ...), read
    // straight from the coordinate arrays: out[i] for row i. The slice prepared with allRows.
    void traceColumn(const SliceRays& slice, uint32_t column, uint8_t* out) const;
    // A call of at least 2 kSplitRows rows is split into parts of kSplitRows rows (whole packets,
    // so the same packets and results), which idle threads take: a slice far larger than the
    // others, or a single slice, is traced on every thread.
    static constexpr size_t kSplitRows = 1024;
    // Adds a finished slice's trace time to the total (once per slice: no shared counter per call).
    void finish(const SliceRays& slice) const {
        ticks_ += slice.ticks;
        calls_ += slice.calls;
        helperTicks_ += slice.helperTicks;
        splitCalls_ += slice.splitCalls;
    }
    double traceSeconds() const { return clock_.seconds(ticks_.load()); }  // summed over threads
    double clockSeconds(uint64_t ticks) const { return clock_.seconds(ticks); }  // other ticks of its clock
    uint64_t calls() const { return calls_.load(); }  // Embree packet calls, all slices
    // The time threads spent tracing parts of other threads' slices (summed), and the calls split.
    double helperSeconds() const { return clock_.seconds(helperTicks_.load()); }
    uint64_t splitCalls() const { return splitCalls_.load(); }
private:
    // The rays of rows[0..n) (gathered), and of rows first..first + n of the coordinate arrays.
    void traceRows(const SliceRays& slice, const SliceRays::Light& light, const uint32_t* rows, size_t n, uint8_t* out) const;
    void traceAll(const SliceRays& slice, const SliceRays::Light& light, size_t first, size_t n, uint8_t* out) const;
    // Runs part(first, count) over rows 0..n, split when there are many, and counts the calls and time.
    template <typename Part>
    void split(const SliceRays& slice, size_t n, Part part) const;
    mutable std::atomic<uint64_t> ticks_{0}, calls_{0}, helperTicks_{0}, splitCalls_{0};
    TraceClock clock_;
    const Scene& s_;
    const ReceiverPoints& r_;
    const CutFile& c_;
};

// The tracer's gather of 16 rows (rows[idx[k]]) into six arrays of 16 floats, one after the
// other in out: positions x, y, z, then normals x, y, z. vector: the AVX-512 path the tracer
// takes where the CPU has it (false is returned when it does not); else the scalar path.
bool gatherRows16(const ReceiverPoint* rows, const uint32_t* idx, float* out, bool vector);

// Where the completion's time went, summed over threads: inside ColumnTracer (ray set-up and
// Embree) and in all of the slice's work.
struct VisTiming {
    double traceSeconds = 0, sliceSeconds = 0;
    double shaftSeconds = 0;  // in bamc's shaft tests (part of the time outside ray tracing)
    double setupSeconds = 0;  // in the slices' set-up for bamc, amc and gauss (matrix, rays, column order; also outside)
    uint64_t calls = 0;  // Embree packet calls (up to 16 rays each): what sets the time in Embree here
    uint64_t splitCalls = 0;  // trace calls of many rows split over the threads (ColumnTracer::kSplitRows)
    size_t mostWaiting = 0;   // the most slices made and not yet written at one time
    size_t inFlightLimit = 0;  // the most there may be (slices in flight at once)
};

// bamc's view of a slice's columns: each column's group (the octant of the direction from the
// slice centroid to its representative), the columns brightest first (ties by index), and each
// column's representative position. skip (null: none): columns left out of the order (the
// shaft test's proven ones, which bamc never orders), their group and position left 0.
struct ColumnOrder {
    std::vector<uint8_t> groups;
    std::vector<uint32_t> order;
    std::vector<std::array<float, 3>> positions;
};
ColumnOrder columnOrder(const CutFile& cuts, const Slice& slice, const std::vector<uint32_t>& cut,
                        const std::vector<uint8_t>* skip = nullptr);
ColumnOrder columnOrder(const CutColumns& columns, const Slice& slice, const std::vector<uint32_t>& cut,
                        const std::vector<uint8_t>* skip = nullptr);  // the same

class ShaftCuller;
// Computes every slice (in parallel) and hands each to sink in slice order as soon as it and
// all before it are done, so a writer can stream them. shaft: the scene's shaft culler, built
// ahead by the caller (null: built here when bamc's shaft test is on).
void completeVisibility(const Scene& scene, const ReceiverPoints& rcv, const SliceFile& slices,
                        const CutFile& cuts, const CompleteVisOptions& o, const std::function<void(const SliceVisibility&)>& sink,
                        VisTiming* timing = nullptr, const ShaftCuller* shaft = nullptr);
inline void completeVisibility(const Scene& scene, const ReceiverFile& rcv, const SliceFile& slices, const CutFile& cuts,
                               const CompleteVisOptions& o, const std::function<void(const SliceVisibility&)>& sink,
                               VisTiming* timing = nullptr) {
    completeVisibility(scene, receiverPoints(rcv), slices, cuts, o, sink, timing);
}

VisibilityInfo visibilityInfo(const ReceiverPoints& rcv, const CutFile& cuts, const Scene& scene, const CompleteVisOptions& o);

}  // namespace amc
