#include "complete_vis.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <stdexcept>

#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#endif

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>
#include <thread>

#include "../lib/cli.h"
#include "../lib/cpu.h"
#include "../lib/pair_rays.h"
#include "../lib/resources.h"
#include "baselines.h"
#include "shaft.h"

namespace amc {

const char* methodName(VisMethod m) {
    switch (m) {
    case VisMethod::Full: return "full";
    case VisMethod::Bamc: return "bamc";
    case VisMethod::Amc: return "amc";
    case VisMethod::Gauss: return "gauss";
    }
    return "?";
}

bool parseMethod(const std::string& name, VisMethod* out) {
    for (VisMethod m : {VisMethod::Bamc, VisMethod::Full, VisMethod::Amc, VisMethod::Gauss})
        if (name == methodName(m)) {
            *out = m;
            return true;
        }
    return false;
}

Json completeVisParameters(const CompleteVisOptions& o) {
    Json p = {{"method", methodName(o.method)}, {"keep_mask", o.keepMask}, {"seed", o.seed}};
    if (o.method == VisMethod::Amc || o.method == VisMethod::Gauss) p["alpha"] = o.bamc.alpha;
    if (o.method == VisMethod::Bamc) {
        p["alpha"] = o.bamc.alpha;
        p["beta"] = o.bamc.beta;
        p["omega"] = o.bamc.omega;
        p["min_rows"] = o.bamc.minRows;
        p["sampling"] = o.bamc.importance ? "importance" : "uniform";
        p["rate"] = !o.bamc.adaptive ? "static" : o.bamc.decay ? "decay" : "adaptive";
        p["match"] = o.bamc.nearestMatch ? "nearest" : "random";
        p["basis"] = o.bamc.constantColumn ? "constant" : "empty";
        p["groups"] = o.bamc.otherGroups ? "all" : "own";
        p["shaft"] = o.bamc.shaft;
        p["trace_rest"] = o.bamc.traceRest;
    }
    return p;
}

#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
uint64_t TraceClock::now() { return __rdtsc(); }
#else
uint64_t TraceClock::now() {
    return uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count());
}
#endif
TraceClock::TraceClock() : t0_(now()), s0_(std::chrono::steady_clock::now()) {}
double TraceClock::seconds(uint64_t ticks) const {
    double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - s0_).count();
    uint64_t dt = now() - t0_;
    return dt > 0 ? double(ticks) * elapsed / double(dt) : 0.0;
}

namespace {

// Gathers 16 rows' coordinates (rows idx[0..15] of `rows`) into the set-up's arrays: ax[k] =
// rows[idx[k]].pos[0], ..., nz[k] = rows[idx[k]].geomNormal[2]. Data movement only, so every
// path gives the same floats.
void gatherRowsScalar(const ReceiverPoint* rows, const uint32_t* idx, float* ax, float* ay, float* az, float* nx, float* ny,
                      float* nz) {
    for (size_t k = 0; k < 16; ++k) {
        const ReceiverPoint& r = rows[idx[k]];
        ax[k] = r.pos[0], ay[k] = r.pos[1], az[k] = r.pos[2];
        nx[k] = r.geomNormal[0], ny[k] = r.geomNormal[1], nz[k] = r.geomNormal[2];
    }
}

#if defined(__GNUC__) && defined(__x86_64__)
// The same with AVX-512: a row's six floats in one masked load, two rows to a register, then a
// transpose by two-source permutes (4 rows, then 8, then 16 per component) and six vector
// stores, where the scalar gather makes 96 loads and 96 stores (and the set-up's vector loads
// then wait on those stores).
__attribute__((target("avx512f,avx512vl"))) void gatherRowsAvx512(const ReceiverPoint* rows, const uint32_t* idx, float* ax,
                                                                   float* ay, float* az, float* nx, float* ny, float* nz) {
    __m512 z[8];
    for (int k = 0; k < 8; ++k) {  // z[k]: row 2k in floats 0-5, row 2k + 1 in floats 8-13
        const __m512 lo = _mm512_maskz_loadu_ps(0x3f, reinterpret_cast<const float*>(rows + idx[2 * k]));
        const __m512 hi = _mm512_maskz_loadu_ps(0x3f, reinterpret_cast<const float*>(rows + idx[2 * k + 1]));
        z[k] = _mm512_maskz_shuffle_f32x4(0xffff, lo, hi, _MM_SHUFFLE(1, 0, 1, 0));  // lo's floats 0-7, then hi's
    }
    // Rows 4q..4q+3 (z[2q], z[2q+1]): a[q] = their x, y, z, nx (4 floats each); b[q] = ny, nz.
    const __m512i four = _mm512_setr_epi32(0, 8, 16, 24, 1, 9, 17, 25, 2, 10, 18, 26, 3, 11, 19, 27);
    const __m512i fourRest = _mm512_setr_epi32(4, 12, 20, 28, 5, 13, 21, 29, 4, 12, 20, 28, 5, 13, 21, 29);
    __m512 a[4], b[4];
    for (int q = 0; q < 4; ++q) {
        a[q] = _mm512_permutex2var_ps(z[2 * q], four, z[2 * q + 1]);
        b[q] = _mm512_permutex2var_ps(z[2 * q], fourRest, z[2 * q + 1]);
    }
    // Rows 8o..8o+7: c = x | y, d = z | nx, e = ny | nz (8 floats each).
    const __m512i eightLo = _mm512_setr_epi32(0, 1, 2, 3, 16, 17, 18, 19, 4, 5, 6, 7, 20, 21, 22, 23);
    const __m512i eightHi = _mm512_setr_epi32(8, 9, 10, 11, 24, 25, 26, 27, 12, 13, 14, 15, 28, 29, 30, 31);
    __m512 c[2], d[2], e[2];
    for (int o = 0; o < 2; ++o) {
        c[o] = _mm512_permutex2var_ps(a[2 * o], eightLo, a[2 * o + 1]);
        d[o] = _mm512_permutex2var_ps(a[2 * o], eightHi, a[2 * o + 1]);
        e[o] = _mm512_permutex2var_ps(b[2 * o], eightLo, b[2 * o + 1]);
    }
    // All 16 rows of each component.
    const __m512i first = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 16, 17, 18, 19, 20, 21, 22, 23);
    const __m512i second = _mm512_setr_epi32(8, 9, 10, 11, 12, 13, 14, 15, 24, 25, 26, 27, 28, 29, 30, 31);
    _mm512_store_ps(ax, _mm512_permutex2var_ps(c[0], first, c[1]));
    _mm512_store_ps(ay, _mm512_permutex2var_ps(c[0], second, c[1]));
    _mm512_store_ps(az, _mm512_permutex2var_ps(d[0], first, d[1]));
    _mm512_store_ps(nx, _mm512_permutex2var_ps(d[0], second, d[1]));
    _mm512_store_ps(ny, _mm512_permutex2var_ps(e[0], first, e[1]));
    _mm512_store_ps(nz, _mm512_permutex2var_ps(e[0], second, e[1]));
}
#endif

using GatherRows = void (*)(const ReceiverPoint*, const uint32_t*, float*, float*, float*, float*, float*, float*);
GatherRows pickGatherRows() {
#if defined(__GNUC__) && defined(__x86_64__)
    const CpuFeatures cpu = cpuFeatures();
    if (cpu.avx512f && cpu.avx512vl) return gatherRowsAvx512;
#endif
    return gatherRowsScalar;
}
const GatherRows gatherRows = pickGatherRows();

// Traces a set-up packet's first m lanes and writes their visibility (1: visible) to out.
void tracePacket(const Scene& s, size_t m, const int* valid, Scene::RayPacket16& p, uint8_t* out) {
    s.occludedFirst(m, valid, p);
    uint8_t vis[16];  // all 16 lanes (a loop the compiler vectorizes), then the m in use
    for (size_t k = 0; k < 16; ++k) vis[k] = uint8_t((valid[k] == 0) | (p.tfar[k] >= 0.0f));  // (|, not ||: no branch per lane)
    memcpy(out, vis, m);
}

}  // namespace

bool gatherRows16(const ReceiverPoint* rows, const uint32_t* idx, float* out, bool vector) {
    GatherRows g = gatherRowsScalar;
    if (vector) {
        if (gatherRows == gatherRowsScalar) return false;
        g = gatherRows;
    }
    alignas(64) float c[6][16];
    g(rows, idx, c[0], c[1], c[2], c[3], c[4], c[5]);
    memcpy(out, c, sizeof c);
    return true;
}

namespace {

// bamc's brightness key of a node: the bits of its brightness (a double >= 0) complemented, so
// that they order as the brightness descends.
uint64_t brightnessKey(const AmcLightNode& node) {
    double bright = double(node.intensity[0]) + node.intensity[1] + node.intensity[2];
    if (!(bright > 0)) bright = 0;  // -0 and NaN (never in a checked cut file) sort as 0
    uint64_t bits;
    memcpy(&bits, &bright, 8);
    return ~bits;
}

}  // namespace

CutColumns::Node CutColumns::of(const AmcLightNode& rep) {
    Node n;
    const bool oriented = orientedKind(rep.repKind);  // as pairShadowRay
    for (int c = 0; c < 3; ++c) n.b[c] = rep.repPos[c], n.nb[c] = oriented ? rep.repNormal[c] : 0.0f;
    n.key = brightnessKey(rep);
    return n;
}

CutColumns::CutColumns(const CutFile& cuts) : nodes(cuts.nodes.size()) {
    tbb::parallel_for(size_t(0), nodes.size(), size_t(4096), [&](size_t k) {
        for (size_t i = k; i < std::min(nodes.size(), k + 4096); ++i) nodes[i] = of(cuts.nodes[i]);
    });
}

SliceRays ColumnTracer::prepare(const Slice& slice, const std::vector<uint32_t>& cut, bool allRows, const CutColumns* columns) const {
    SliceRays s;
    s.rows.resize(slice.receivers.size());
    for (size_t i = 0; i < s.rows.size(); ++i) s.rows[i] = r_.points[slice.receivers[i]];
    if (allRows) addCoordinates(s);
    s.lights.resize(cut.size());
    for (size_t j = 0; j < cut.size(); ++j) {
        const CutColumns::Node n = columns ? columns->nodes[cut[j]] : CutColumns::of(c_.nodes[cut[j]]);
        s.lights[j] = packetLight(n.b, n.nb, s_.rayEpsilon);
    }
    return s;
}

void ColumnTracer::addCoordinates(SliceRays& s) {
    if (s.rows.empty()) return;
    s.stride = (s.rows.size() + 15) / 16 * 16;
    s.coords.resize(6 * s.stride);
    for (size_t i = 0; i < s.stride; ++i) {
        const ReceiverPoint& r = s.rows[std::min(i, s.rows.size() - 1)];
        for (int c = 0; c < 3; ++c) s.coords[c * s.stride + i] = r.pos[c], s.coords[(3 + c) * s.stride + i] = r.geomNormal[c];
    }
}

void ColumnTracer::traceRows(const SliceRays& sr, const SliceRays::Light& light, const uint32_t* rows, size_t n, uint8_t* out) const {
    alignas(64) Scene::RayPacket16 p;
    alignas(64) int valid[16];
    initShadowPacket(p);
    // A packet's rows are gathered (scalar stores) one packet ahead, before the previous
    // packet's Embree call: by the time the set-up loads them as vectors the stores are done,
    // where loading them right after would wait on the store forwarding.
    alignas(64) float ax[16], ay[16], az[16], nx[16], ny[16], nz[16];
    auto gather = [&](size_t base) {
        const size_t m = std::min<size_t>(16, n - base);
        if (m == 16) return gatherRows(sr.rows.data(), rows + base, ax, ay, az, nx, ny, nz);
        uint32_t idx[16];
        for (size_t k = 0; k < 16; ++k) idx[k] = rows[base + std::min(k, m - 1)];  // the last row repeated past the end
        gatherRows(sr.rows.data(), idx, ax, ay, az, nx, ny, nz);
    };
    if (n) gather(0);
    for (size_t base = 0; base < n; base += 16) {
        const size_t m = std::min<size_t>(16, n - base);
        setupShadowPacket(ax, ay, az, nx, ny, nz, light, m, p, valid);
        if (base + 16 < n) gather(base + 16);
        tracePacket(s_, m, valid, p, out + base);
    }
}

void ColumnTracer::traceAll(const SliceRays& sr, const SliceRays::Light& light, size_t first, size_t n, uint8_t* out) const {
    const size_t S = sr.stride;
    const float* c = sr.coords.data();
    alignas(64) Scene::RayPacket16 p;
    alignas(64) int valid[16];
    initShadowPacket(p);
    for (size_t base = first; base < first + n; base += 16) {
        const size_t m = std::min<size_t>(16, first + n - base);
        setupShadowPacket(c + base, c + S + base, c + 2 * S + base, c + 3 * S + base, c + 4 * S + base, c + 5 * S + base, light, m, p, valid);
        tracePacket(s_, m, valid, p, out + base - first);
    }
}

template <typename Part>
void ColumnTracer::split(const SliceRays& sr, size_t n, Part part) const {
    const uint64_t t0 = TraceClock::now();
    sr.calls += (n + 15) / 16;
    if (n < 2 * kSplitRows) {
        part(size_t(0), n);
        sr.ticks += TraceClock::now() - t0;
        return;
    }
    // Parts of kSplitRows rows (whole packets: the packets, and so every result, are the ones
    // a single call makes), run by this thread and any other that is idle. Isolated: while this
    // thread waits for the last parts it takes no other work (another slice), whose time would
    // count as this slice's. The parts run elsewhere are this slice's thread time too.
    const std::thread::id caller = std::this_thread::get_id();
    std::atomic<uint64_t> elsewhere{0};
    const size_t parts = (n + kSplitRows - 1) / kSplitRows;
    tbb::this_task_arena::isolate([&] {
        tbb::parallel_for(size_t(0), parts, size_t(1), [&](size_t q) {
            const uint64_t p0 = TraceClock::now();
            part(q * kSplitRows, std::min(kSplitRows, n - q * kSplitRows));
            const uint64_t dt = TraceClock::now() - p0;
            if (std::this_thread::get_id() != caller) elsewhere += dt;
        });
    });
    sr.ticks += TraceClock::now() - t0 + elsewhere.load();
    sr.helperTicks += elsewhere.load();
    sr.splitCalls += 1;
}

void ColumnTracer::trace(const SliceRays& sr, uint32_t column, const uint32_t* rows, size_t n, uint8_t* out) const {
    const SliceRays::Light& light = sr.lights[column];
    split(sr, n, [&](size_t first, size_t count) { traceRows(sr, light, rows + first, count, out + first); });
}

void ColumnTracer::traceColumn(const SliceRays& sr, uint32_t column, uint8_t* out) const {
    const SliceRays::Light& light = sr.lights[column];
    const size_t n = sr.rows.size();
    if (n && sr.stride < n) throw std::logic_error("ColumnTracer::traceColumn: the slice was prepared without allRows");
    split(sr, n, [&](size_t first, size_t count) { traceAll(sr, light, first, count, out + first); });
}

namespace {

// A slice's share of the run's progress, counted in visibility entries: its columns count as
// they are traced (full) or begun (bamc; the proven ones at once), handed to the shared Progress
// a step at a time (a 200th of the run's entries), so that one large slice, or one slice of every
// receiver, shows its progress too; what is left counts when the slice is done.
class SliceProgress {
public:
    SliceProgress(Progress& p, uint64_t step, uint32_t rows, uint32_t cols) : p_(p), step_(step), rows_(rows), begun_(cols, 0) {}
    void column(uint32_t j) {
        if (begun_[j]) return;
        begun_[j] = 1;
        pending_ += rows_;
        if (pending_ >= step_) flush();
    }
    void proven(uint32_t count) {  // columns that reach no ray (never begun)
        pending_ += uint64_t(rows_) * count;
        if (pending_ >= step_) flush();
    }
    void done() { p_.add(uint64_t(rows_) * begun_.size() - counted_); }  // what no flush counted yet
private:
    void flush() {
        p_.add(pending_);
        counted_ += pending_;
        pending_ = 0;
    }
    Progress& p_;
    uint64_t step_, rows_, pending_ = 0, counted_ = 0;
    std::vector<uint8_t> begun_;
};

SliceVisibility fullSlice(const ColumnTracer& tracer, const Slice& slice, const std::vector<uint32_t>& cut, uint32_t index, bool keepMask,
                          SliceProgress& progress) {
    SliceVisibility v;
    v.slice = index;
    v.resize(uint32_t(slice.receivers.size()), uint32_t(cut.size()), keepMask);
    v.receivers = slice.receivers;
    std::vector<uint8_t> bits(v.rows);
    const SliceRays rays = tracer.prepare(slice, cut, true);
    for (uint32_t j = 0; j < v.cols; ++j) {
        tracer.traceColumn(rays, j, bits.data());
        v.setColumn(j, bits.data());
        progress.column(j);
    }
    tracer.finish(rays);
    for (uint32_t j = 0; j < v.cols; ++j) v.maskColumn(j);
    v.stats.raysFull = uint64_t(v.rows) * v.cols;
    v.stats.columnsFull = v.cols;
    v.stats.finalAlpha = 1.0f;
    return v;
}

}  // namespace

namespace {

// columnOrder from each column's representative position and brightness key (at(j): a pair of
// the position's floats and the key); columns with skip[j] != 0 left out (skip may be null).
template <class At>
ColumnOrder orderColumns(const Slice& slice, size_t n, const std::vector<uint8_t>* skip, At at) {
    ColumnOrder c;
    c.groups.assign(n, 0);
    c.positions.assign(n, {0.0f, 0.0f, 0.0f});
    c.order.reserve(n);
    // Brightest first, ties by column: a stable sort, by a key that orders as the brightness
    // descends (brightnessKey), of the columns in index order. Radix, a byte a time (bytes all
    // columns share are skipped).
    std::vector<uint64_t> key, keyTmp;
    key.reserve(n);
    for (uint32_t j = 0; j < n; ++j) {
        if (skip && (*skip)[j]) continue;
        const auto [pos, k] = at(j);
        uint8_t g = 0;
        for (int q = 0; q < 3; ++q) g |= uint8_t(pos[q] - slice.centroid[q] > 0 ? 1 << q : 0);
        c.groups[j] = g;
        c.positions[j] = {pos[0], pos[1], pos[2]};
        key.push_back(k);
        c.order.push_back(j);
    }
    const size_t m = key.size();
    keyTmp.resize(m);
    std::vector<uint32_t> tmp(m);
    for (int shift = 0; shift < 64; shift += 8) {
        size_t count[257] = {0};
        for (size_t j = 0; j < m; ++j) count[((key[j] >> shift) & 255) + 1]++;
        if (std::find(count + 1, count + 257, m) != count + 257) continue;  // one byte value: nothing moves
        for (int b = 0; b < 256; ++b) count[b + 1] += count[b];
        for (size_t j = 0; j < m; ++j) {
            const size_t to = count[(key[j] >> shift) & 255]++;
            keyTmp[to] = key[j];
            tmp[to] = c.order[j];
        }
        key.swap(keyTmp);
        c.order.swap(tmp);
    }
    return c;
}

}  // namespace

ColumnOrder columnOrder(const CutFile& cuts, const Slice& slice, const std::vector<uint32_t>& cut, const std::vector<uint8_t>* skip) {
    return orderColumns(slice, cut.size(), skip, [&](uint32_t j) {
        const AmcLightNode& node = cuts.nodes[cut[j]];
        return std::make_pair(node.repPos, brightnessKey(node));
    });
}

ColumnOrder columnOrder(const CutColumns& columns, const Slice& slice, const std::vector<uint32_t>& cut,
                        const std::vector<uint8_t>* skip) {
    return orderColumns(slice, cut.size(), skip, [&](uint32_t j) {
        const CutColumns::Node& node = columns.nodes[cut[j]];
        return std::make_pair(node.b, node.key);
    });
}

namespace {

// shaft: bamc's shaft test (null: none); shaftTicks: its time (TraceClock ticks); setupTicks: the
// time taken by the slice's set-up (its matrix, rays and column order).
SliceVisibility bamcSlice(const ColumnTracer& tracer, const Slice& slice, const std::vector<uint32_t>& cut,
                          uint32_t index, const CompleteVisOptions& o, const ShaftCuller* shaft, uint64_t& shaftTicks,
                          uint64_t& setupTicks, const CutColumns& columns, SliceProgress& progress) {
    const uint64_t start = TraceClock::now();
    SliceVisibility v;
    v.slice = index;
    v.resize(uint32_t(slice.receivers.size()), uint32_t(cut.size()), o.keepMask);
    v.receivers = slice.receivers;
    SliceRays rays = tracer.prepare(slice, cut, false, &columns);
    ColumnOracle oracle = [&](uint32_t j, const uint32_t* rows, size_t n, uint8_t* out) {
        progress.column(j);
        tracer.trace(rays, j, rows, n, out);
    };
    // The columns of a slice that gave up completing (--trace-rest) are traced as full
    // visibility traces its columns, from coordinate arrays made when the first is asked for
    // (their time counted as the slice's set-up): the same packets, so the same entries, as the
    // oracle's for every row in order.
    WholeColumnOracle whole = [&](uint32_t j, uint8_t* out) {
        if (rays.coords.empty()) {
            const uint64_t t0 = TraceClock::now();
            ColumnTracer::addCoordinates(rays);
            setupTicks += TraceClock::now() - t0;
        }
        progress.column(j);
        tracer.traceColumn(rays, j, out);
    };
    setupTicks = TraceClock::now() - start;
    std::vector<uint8_t> proven;  // bamc's shaft test's proofs (shaft: bamc only)
    if (shaft) {
        const uint64_t t0 = TraceClock::now();
        shaft->prove(rays.rows.data(), rays.rows.size(), rays.lights.data(), v.cols, proven);
        shaftTicks = TraceClock::now() - t0;
        progress.proven(uint32_t(v.cols - std::count(proven.begin(), proven.end(), uint8_t(kNotProven))));
    }
    // Only the columns left unproven are ordered: bamc sets the proven ones as they are.
    const uint64_t t0 = TraceClock::now();
    const ColumnOrder c = columnOrder(columns, slice, cut, proven.empty() ? nullptr : &proven);
    setupTicks += TraceClock::now() - t0;
    if (o.method == VisMethod::Amc) completeAmc(v.rows, c.groups, c.order, o.bamc.alpha, o.seed, index, oracle, v);
    else if (o.method == VisMethod::Gauss) completeGauss(v.rows, c.groups, c.order, o.bamc.alpha, o.seed, index, oracle, v);
    else completeBamc(v.rows, v.cols, c.groups, c.order, o.bamc, o.seed, index, oracle, v, c.positions, proven, &whole);
    tracer.finish(rays);
    return v;
}

}  // namespace

VisibilityInfo visibilityInfo(const ReceiverPoints& rcv, const CutFile& cuts, const Scene& scene, const CompleteVisOptions& o) {
    VisibilityInfo info;
    info.cutsId = cuts.info.id;
    info.receiversId = rcv.info.id;
    info.sliceCount = cuts.cuts.size();
    info.receiverCount = rcv.points.size();
    info.method = methodName(o.method);
    Json params = completeVisParameters(o);
    std::vector<InputRef> inputs = {{"scene", scene.id}, {"receivers", rcv.info.id}, {"cuts", cuts.info.id}};
    info.info.id = lineageId(Kind::Visibility, params, inputIds(inputs));
    info.info.meta = makeMeta("complete-vis", params, inputs);
    return info;
}

void completeVisibility(const Scene& scene, const ReceiverPoints& rcv, const SliceFile& slices,
                        const CutFile& cuts, const CompleteVisOptions& o, const std::function<void(const SliceVisibility&)>& sink,
                        VisTiming* timing, const ShaftCuller* shaftIn) {
    std::atomic<uint64_t> sliceNs{0};
    // Slices are taken in index order and written in index order, at most `inFlight` of them made
    // and not yet written at any time: the output streams as it is made, and memory holds a few
    // slices, whatever the slice count (a slice that takes long holds the others back, not
    // their matrices in memory). A parallel_for here would split the slices into ranges, each
    // thread its own: a second thread's slices, from the middle on, waited in memory for the
    // first half to be written.
    const size_t threads = std::min(size_t(std::max(1, tbb::this_task_arena::max_concurrency())),
                                    std::max<size_t>(1, tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism)));
    const size_t inFlight = 4 * threads;
    // Memory: each slice in flight holds its matrix (and mask), and bamc its basis. Refused up
    // front when the largest slices cannot fit.
    {
        double largest = 0;
        for (size_t k = 0; k < slices.slices.size(); ++k)
            largest = std::max(largest, double(slices.slices[k].receivers.size()) * double(cuts.cuts[k].size()));
        double perSlice = largest / 8 * (o.keepMask ? 2 : 1) * 2 + largest * 0.25;  // bits, mask, basis copies, ray buffers
        requireMemory(perSlice * double(inFlight), "the largest slice's visibility matrix (rows x clusters, per slice in flight)");
    }
    ColumnTracer tracer(scene, rcv, cuts);
    std::unique_ptr<ShaftCuller> built;
    const ShaftCuller* shaft = nullptr;
    if (o.method == VisMethod::Bamc && o.bamc.shaft) {
        if (!shaftIn) built = std::make_unique<ShaftCuller>(scene);
        shaft = shaftIn ? shaftIn : built.get();
    }
    std::atomic<uint64_t> shaftTicks{0}, setupTicks{0};
    std::unique_ptr<CutColumns> columns;  // what the slices' set-up reads of the cut file's nodes
    if (o.method != VisMethod::Full) columns = std::make_unique<CutColumns>(cuts);
    const size_t n = slices.slices.size();
    uint64_t entries = 0;
    for (size_t k = 0; k < n; ++k) entries += uint64_t(slices.slices[k].receivers.size()) * cuts.cuts[k].size();
    Progress progress("entries", entries);
    const uint64_t step = std::max<uint64_t>(1, entries / 200);
    size_t taken = 0, written = 0, mostWaiting = 0;
    std::atomic<size_t> made{0};
    tbb::parallel_pipeline(
        inFlight,
        tbb::make_filter<void, size_t>(tbb::filter_mode::serial_in_order,
                                       [&](tbb::flow_control& fc) -> size_t {
                                           if (taken < n) return taken++;
                                           fc.stop();
                                           return 0;
                                       }) &
            tbb::make_filter<size_t, std::shared_ptr<SliceVisibility>>(
                tbb::filter_mode::parallel,
                [&](size_t k) {
                    auto t0 = std::chrono::steady_clock::now();
                    uint64_t ticks = 0, setup = 0;
                    SliceProgress sp(progress, step, uint32_t(slices.slices[k].receivers.size()), uint32_t(cuts.cuts[k].size()));
                    auto v = std::make_shared<SliceVisibility>(
                        o.method == VisMethod::Full
                            ? fullSlice(tracer, slices.slices[k], cuts.cuts[k], uint32_t(k), o.keepMask, sp)
                            : bamcSlice(tracer, slices.slices[k], cuts.cuts[k], uint32_t(k), o, shaft, ticks, setup, *columns, sp));
                    sp.done();
                    shaftTicks += ticks;
                    setupTicks += setup;
                    sliceNs += uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count());
                    ++made;
                    return v;
                }) &
            tbb::make_filter<std::shared_ptr<SliceVisibility>, void>(tbb::filter_mode::serial_in_order,
                                                                     [&](const std::shared_ptr<SliceVisibility>& v) {
                                                                         mostWaiting = std::max(mostWaiting, made.load() - written);
                                                                         sink(*v);
                                                                         ++written;
                                                                     }));
    progress.done();
    if (timing) {
        timing->traceSeconds = tracer.traceSeconds();
        // Each slice's time on its own thread, and the parts of its rays other threads traced.
        timing->sliceSeconds = double(sliceNs.load()) * 1e-9 + tracer.helperSeconds();
        timing->splitCalls = tracer.splitCalls();
        timing->calls = tracer.calls();
        timing->shaftSeconds = tracer.clockSeconds(shaftTicks.load());
        timing->setupSeconds = tracer.clockSeconds(setupTicks.load());
        timing->mostWaiting = mostWaiting;
        timing->inFlightLimit = inFlight;
    }
}

}  // namespace amc
