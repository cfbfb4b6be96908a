#include "bamc.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#if defined(__GNUC__) && defined(__x86_64__)
#include <x86intrin.h>
#endif

#include "../lib/cpu.h"
#include "../lib/sampling.h"

namespace amc {

void RowDistribution::reset(uint32_t rows) {
    rows_ = rows;
    runs_.assign(1, Span{0, rows});
    components_.assign(1, Span{0, 1});
}

void RowDistribution::addColumn(const std::vector<uint8_t>& col) {
    std::vector<uint64_t> bits((rows_ + 63) / 64);
    packBits(col.data(), rows_, bits.data());
    addColumnBits(bits.data());
}

void RowDistribution::addColumnBits(const uint64_t* bits) {
    const uint32_t W = (rows_ + 63) / 64;
    const uint32_t first = uint32_t(runs_.size());
    uint32_t start = 0;
    for (uint32_t w = 0; w < W; ++w) {
        // Bit t of `ends`: row 64 w + t differs from the next row (or is the last row).
        const uint64_t next = (bits[w] >> 1) | (w + 1 < W ? bits[w + 1] << 63 : 0);
        uint64_t ends = bits[w] ^ next;
        const uint32_t inWord = std::min<uint32_t>(64, rows_ - 64 * w);
        if (w + 1 == W) {  // the last row ends the last run; rows past it are not rows
            const uint64_t valid = inWord == 64 ? ~uint64_t(0) : (uint64_t(1) << inWord) - 1;
            ends = (ends & valid) | uint64_t(1) << (inWord - 1);
        }
        for (; ends; ends &= ends - 1) {
            const uint32_t end = 64 * w + uint32_t(__builtin_ctzll(ends)) + 1;
            runs_.push_back(Span{start, end - start});
            start = end;
        }
    }
    components_.push_back(Span{first, uint32_t(runs_.size()) - first});
}

std::vector<double> RowDistribution::weights() const {
    std::vector<double> d(rows_, 0.0);
    for (const Span& c : components_)
        for (uint32_t r = c.first; r < c.first + c.count; ++r) {
            const double w = 1.0 / (double(c.count) * double(runs_[r].count));
            for (uint32_t i = runs_[r].first; i < runs_[r].first + runs_[r].count; ++i) d[i] += w;
        }
    return d;
}

namespace {

// 16 candidate rows from three blocks of numbers u (u[k], u[16 + k], u[32 + k] for candidate k):
// a component, a run of it, a row of the run, each uniformly. The candidates do not depend on
// one another, so their loads overlap (the compiler keeps the loop scalar: its loads are
// gathers of pairs).
void mixtureCandidates(const uint32_t* u, uint32_t components, const RowDistribution::Span* comp, const RowDistribution::Span* runs,
                       uint32_t* cand, int from, int to) {
    for (int k = from; k < to; ++k) {
        const RowDistribution::Span c = comp[BlockRng::below(u[k], components)];
        const RowDistribution::Span r = runs[c.first + BlockRng::below(u[16 + k], c.count)];
        cand[k] = r.first + BlockRng::below(u[32 + k], r.count);
    }
}

// Takes the count candidates in order until out holds k rows or tries reach limit: a candidate
// already taken is rejected (no branch: its slot in out is written over by the next).
inline void takeCandidates(const uint32_t* cand, int count, uint32_t k, size_t limit, std::vector<uint32_t>& taken, uint32_t stamp,
                           uint32_t* out, uint32_t& n, size_t& tries) {
    for (int t = 0; t < count && n < k && tries < limit; ++t, ++tries) {
        const uint32_t i = cand[t];
        const bool fresh = taken[i] != stamp;
        taken[i] = stamp;
        out[n] = i;
        n += fresh;
    }
}

}  // namespace

void RowDistribution::draw(uint32_t k, BlockRng& rng, std::vector<uint32_t>& taken, uint32_t stamp, std::vector<uint32_t>& out) const {
    out.clear();
    k = std::min(k, rows_);
    if (k == 0) return;
    // With replacement, rejecting taken rows: expected tries k / (weight left / total).
    out.resize(k);
    uint32_t n = 0;
    size_t tries = 0;
    const size_t limit = 8 * size_t(k) + 64;
    alignas(64) uint32_t u[48], cand[16];
    while (n < k && tries < limit) {
        rng.block(u), rng.block(u + 16), rng.block(u + 32);
        // The candidates as they are needed: as many as rows are still wanted, then (after
        // rejections) the rest; the numbers of those not needed are drawn all the same.
        const int wanted = int(std::min<size_t>(16, k - n));
        mixtureCandidates(u, uint32_t(components_.size()), components_.data(), runs_.data(), cand, 0, wanted);
        takeCandidates(cand, wanted, k, limit, taken, stamp, out.data(), n, tries);
        if (n < k && tries < limit && wanted < 16) {
            mixtureCandidates(u, uint32_t(components_.size()), components_.data(), runs_.data(), cand, wanted, 16);
            takeCandidates(cand + wanted, 16 - wanted, k, limit, taken, stamp, out.data(), n, tries);
        }
    }
    out.resize(n);
    if (n < k) {
        // Most of the weight is taken: successive draws from the free rows in proportion to their
        // weight, O(rows) each.
        const std::vector<double> w = weights();
        std::vector<uint32_t> rows;
        for (uint32_t i = 0; i < rows_; ++i)
            if (taken[i] != stamp) rows.push_back(i);
        while (out.size() < k && !rows.empty()) {
            double sum = 0;
            for (uint32_t i : rows) sum += w[i];
            double u1 = double(rng.uniform()) * sum;
            size_t pick = rows.size() - 1;  // rounding past the end
            for (size_t t = 0; t < rows.size(); ++t)
                if ((u1 -= w[rows[t]]) < 0) {
                    pick = t;
                    break;
                }
            taken[rows[pick]] = stamp;
            out.push_back(rows[pick]);
            rows.erase(rows.begin() + ptrdiff_t(pick));
        }
    }
}

namespace {

// Word w (of W) of the rows not traced: traced's clear bits, none past the last row.
inline uint64_t untracedWord(const uint64_t* traced, uint32_t w, uint32_t W, uint32_t rows) {
    return ~traced[w] & (w + 1 == W && rows % 64 ? (uint64_t(1) << (rows % 64)) - 1 : ~uint64_t(0));
}

#if defined(__GNUC__) && defined(__x86_64__)
// 16 rows a step: their indices compressed in a register by the step's 16 bits, all 16 stored
// (those past the count are written over by the next step or lie in out's slack). In a
// register, not with the compressing store, which some CPUs run as slow microcode.
__attribute__((target("avx512f,popcnt"))) size_t untracedAvx512(const uint64_t* traced, uint32_t rows, uint32_t* out) {
    const uint32_t W = (rows + 63) / 64;
    const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    size_t n = 0;
    for (uint32_t w = 0; w < W; ++w) {
        const uint64_t m = untracedWord(traced, w, W, rows);
        for (uint32_t q = 0; q < 4; ++q) {
            const __mmask16 k = __mmask16(m >> (16 * q));
            const __m512i idx = _mm512_add_epi32(_mm512_set1_epi32(int(w * 64 + 16 * q)), lane);
            _mm512_storeu_si512(out + n, _mm512_maskz_compress_epi32(k, idx));
            n += size_t(__builtin_popcount(unsigned(k)));
        }
    }
    return n;
}

// 64 rows a step: the next values (as many as the step's untraced rows, a masked load: nothing
// read past them) expanded in a register into the step's untraced bytes, its traced ones kept.
__attribute__((target("avx512f,avx512bw,avx512vbmi2,popcnt"))) void fillAvx512(const uint64_t* traced, uint32_t rows,
                                                                                  const uint8_t* values, uint8_t* col) {
    const uint32_t W = (rows + 63) / 64;
    size_t used = 0;
    for (uint32_t w = 0; w < W; ++w) {
        const uint32_t here = std::min<uint32_t>(64, rows - 64 * w);
        const __mmask64 bytes = here == 64 ? ~__mmask64(0) : (__mmask64(1) << here) - 1;
        const __mmask64 m = untracedWord(traced, w, W, rows);
        const unsigned count = unsigned(__builtin_popcountll(m));
        const __m512i v = _mm512_maskz_loadu_epi8(count == 64 ? ~__mmask64(0) : (__mmask64(1) << count) - 1, values + used);
        const __m512i kept = _mm512_maskz_loadu_epi8(bytes, col + 64 * size_t(w));
        _mm512_mask_storeu_epi8(col + 64 * size_t(w), bytes, _mm512_mask_expand_epi8(kept, m, v));
        used += count;
    }
}

const CpuFeatures kCpu = cpuFeatures();
const bool kUntracedAvx512 = kCpu.avx512f;
const bool kFillAvx512 = kCpu.avx512f && kCpu.avx512bw && kCpu.avx512vbmi2;
#else
const bool kUntracedAvx512 = false, kFillAvx512 = false;
#endif

}  // namespace

size_t untracedRows(const uint64_t* traced, uint32_t rows, uint32_t* out, bool vector) {
    if (vector) {
#if defined(__GNUC__) && defined(__x86_64__)
        if (kUntracedAvx512) return untracedAvx512(traced, rows, out);
#endif
        return 0;
    }
    const uint32_t W = (rows + 63) / 64;
    size_t n = 0;
    for (uint32_t w = 0; w < W; ++w)  // a word at a time, its clear bits in order
        for (uint64_t m = untracedWord(traced, w, W, rows); m; m &= m - 1) out[n++] = w * 64 + uint32_t(__builtin_ctzll(m));
    return n;
}

bool fillUntraced(const uint64_t* traced, uint32_t rows, const uint32_t* untraced, size_t n, const uint8_t* values, uint8_t* col,
                  bool vector) {
    if (vector) {
#if defined(__GNUC__) && defined(__x86_64__)
        if (kFillAvx512) {
            fillAvx512(traced, rows, values, col);
            return true;
        }
#endif
        return false;
    }
    for (size_t k = 0; k < n; ++k) col[untraced[k]] = values[k];
    return true;
}

namespace {

// k distinct rows uniformly among those not yet taken (taken is updated), in the order drawn.
// `used`: how many rows are taken already (so no scan counts them).
void sampleUniform(uint32_t rows, uint32_t used, uint32_t k, BlockRng& rng, std::vector<uint32_t>& taken, uint32_t stamp,
                   std::vector<uint32_t>& out) {
    out.clear();
    const uint32_t free = rows - std::min(used, rows);
    if (free <= 2 * k) {  // few free rows left: choose among them explicitly
        std::vector<uint32_t> f;
        for (uint32_t i = 0; i < rows; ++i)
            if (taken[i] != stamp) f.push_back(i);
        k = std::min<uint32_t>(k, uint32_t(f.size()));
        for (uint32_t j = 0; j < k; ++j) std::swap(f[j], f[j + rng.below(uint32_t(f.size()) - j)]);
        out.assign(f.begin(), f.begin() + k);
        for (uint32_t i : out) taken[i] = stamp;
        return;
    }
    // At least half the rows free: expected tries under 2k, so no limit is needed.
    out.resize(k);
    uint32_t n = 0;
    size_t tries = 0;
    alignas(64) uint32_t u[16], cand[16];
    while (n < k) {
        rng.block(u);
        for (int t = 0; t < 16; ++t) cand[t] = BlockRng::below(u[t], rows);
        takeCandidates(cand, 16, k, ~size_t(0), taken, stamp, out.data(), n, tries);
    }
}

}  // namespace

void completeBamc(uint32_t rows, uint32_t cols, const std::vector<uint8_t>& groups, const std::vector<uint32_t>& order,
                  const BamcOptions& o, uint64_t seed, uint64_t stream, const ColumnOracle& oracle, SliceVisibility& v,
                  const std::vector<std::array<float, 3>>& positions, const std::vector<uint8_t>& proven,
                  const WholeColumnOracle* whole) {
    const bool nearest = o.nearestMatch && !positions.empty();
    BlockRng rng(seed, stream);
    double alpha = o.alpha;
    const bool keepMask = !v.mask.empty();
    const uint32_t W = v.wordsPerColumn();
    // A group's basis Q: its fully sampled columns, whose bits are those v.bits holds for them.
    struct Group {
        std::vector<uint32_t> basisColumn;  // the column each basis column is
        // Q transposed: row i's bit of basis column b at rowBits[i * words + b / 64], so that a
        // column is matched against the whole basis a word at a time.
        std::vector<uint64_t> rowBits;
        uint32_t words = 0;
        RowDistribution d;  // Algorithm 3's row distribution
        uint32_t size() const { return uint32_t(basisColumn.size()); }
        uint8_t bit(uint32_t b, uint32_t i) const { return uint8_t((rowBits[size_t(i) * words + b / 64] >> (b % 64)) & 1u); }
        void add(const std::vector<uint8_t>& col, uint32_t rows, uint32_t column) {
            const uint32_t b = size();
            basisColumn.push_back(column);
            if (b / 64 >= words) {  // one more word per row
                std::vector<uint64_t> grown(size_t(rows) * (words + 1), 0);
                for (uint32_t i = 0; i < rows; ++i)
                    for (uint32_t w = 0; w < words; ++w) grown[size_t(i) * (words + 1) + w] = rowBits[size_t(i) * words + w];
                rowBits.swap(grown);
                ++words;
            }
            uint64_t* r = rowBits.data() + b / 64;
            const uint32_t shift = b % 64;
            if (words == 1) {  // the usual case: a loop the compiler vectorizes
                for (uint32_t i = 0; i < rows; ++i) r[i] |= uint64_t(col[i] & 1u) << shift;
            } else {
                for (uint32_t i = 0; i < rows; ++i) r[size_t(i) * words] |= uint64_t(col[i] & 1u) << shift;
            }
        }
    };
    // Verified matches are stored as references to their basis column (the file keeps one copy).
    v.refs.assign(v.cols, SliceVisibility::kColumnStored);
    const uint32_t floorRows = std::min(o.minRows, rows);
    const uint32_t kv = o.beta > 0 ? std::max(rowsAtRate(o.beta, rows), floorRows) : 0;  // verification rows
    std::vector<Group> gs(8);
    std::vector<uint8_t> col(rows), buf(rows);
    std::vector<uint32_t> traced(rows, 0);  // traced[i] == stamp: row i of the current column is traced
    uint32_t stamp = 0;
    std::vector<uint32_t> omega, pi, rest;
    std::vector<uint8_t> sampled;
    std::vector<uint64_t> matchWords, sameWords;

    auto markTraced = [&](uint32_t j, uint32_t i) {
        if (keepMask) v.mask[size_t(j) * W + i / 64] |= uint64_t(1) << (i % 64);
    };
    // Traces every row of column j not traced yet (tracedRows: those traced; none when null),
    // completing col; returns the rays. Every entry of the column is traced afterwards.
    rest.resize(rows + 16);  // untracedRows' slack
    std::vector<uint64_t> tracedBits(W);
    auto fullySample = [&](uint32_t j, const std::vector<uint32_t>* tracedRows) {
        std::fill(tracedBits.begin(), tracedBits.end(), 0);
        if (tracedRows)
            for (uint32_t i : *tracedRows) tracedBits[i / 64] |= uint64_t(1) << (i % 64);
        // The rows left, in row order (the vector paths where the CPU has them: the same rows, the same bytes).
        const size_t n = untracedRows(tracedBits.data(), rows, rest.data(), kUntracedAvx512);
        oracle(j, rest.data(), n, buf.data());
        fillUntraced(tracedBits.data(), rows, rest.data(), n, buf.data(), col.data(), kFillAvx512);
        v.maskColumn(j);
        return uint64_t(n);
    };

    // The proven columns: every ray unoccluded (the column of 1s) or occluded (0s). Set first, in
    // index order, whether or not order lists them (nothing below reads them).
    if (!proven.empty())
        for (uint32_t j = 0; j < cols; ++j)
            if (proven[j] != kNotProven) {
                v.setColumnFrom(j, proven[j] == kProvenHidden ? SliceVisibility::kColumnZeros : SliceVisibility::kColumnOnes);
                v.stats.columnsProven++;
            }
    uint32_t completed = 0;    // columns completed so far (matched or traced fully)
    bool tracingRest = false;  // the slice traces its other columns fully (--trace-rest)
    for (uint32_t j : order) {
        if (!proven.empty() && proven[j] != kNotProven) continue;
        tracingRest = tracingRest || (o.traceRest > 0 && completed >= BamcOptions::kTraceRestAfter &&
                                      double(v.stats.columnsFull) >= o.traceRest * double(completed));
        ++completed;
        if (tracingRest) {  // every row, in row order; no basis or d kept up for the columns after
            if (whole) {
                (*whole)(j, col.data());
                v.maskColumn(j);
            } else {
                fullySample(j, nullptr);  // no row traced before: every row
            }
            v.stats.raysFull += rows;
            v.stats.columnsFull++;
            v.stats.columnsTracedRest++;
            v.setColumn(j, col.data());
            continue;
        }
        Group& g = gs[groups[j] & 7];
        if (g.d.rows() != rows) g.d.reset(rows);
        ++stamp;
        const bool sampleFirst = g.size() > 0 || o.constantColumn;
        if (sampleFirst) {
            const uint32_t k = std::max(rowsAtRate(alpha, rows), floorRows);
            if (o.importance) g.d.draw(k, rng, traced, stamp, omega);
            else sampleUniform(rows, 0, k, rng, traced, stamp, omega);
            // The verification rows (Algorithm 4: beta x rows, uniform, disjoint from the sampled
            // ones) do not depend on the match, so they are drawn now and traced with the sampled
            // rows in one batch: fuller ray packets. Without a match they are part of the full column.
            sampleUniform(rows, uint32_t(omega.size()), kv, rng, traced, stamp, pi);
            const size_t ns = omega.size(), nv = pi.size();
            omega.insert(omega.end(), pi.begin(), pi.end());
            sampled.resize(omega.size());
            oracle(j, omega.data(), omega.size(), sampled.data());
            if (keepMask)
                for (uint32_t i : omega) markTraced(j, i);
            v.stats.raysSampled += ns;
            // Boolean match (sec. 4.5.1): a basis column, or its complement, equal on the sampled
            // rows; 64 basis columns at a time. matchWords[w]: bit b set, basis column 64 w + b
            // of group h matches (sameWords: as it is; otherwise complemented). Returns whether
            // any does; several: more than one.
            auto matchIn = [&](const Group& h, bool& several) {
                const uint32_t nb = h.size();
                bool any = false;  // (no popcount: without -mpopcnt it is a library call)
                several = false;
                matchWords.resize(h.words);
                sameWords.resize(h.words);
                for (uint32_t w = 0; w < h.words; ++w) {
                    uint64_t same = nb - w * 64 >= 64 ? ~uint64_t(0) : (uint64_t(1) << (nb - w * 64)) - 1, comp = same;
                    for (size_t t = 0; t < ns && (same | comp); ++t) {
                        uint64_t r = h.rowBits[size_t(omega[t]) * h.words + w];
                        uint64_t x = r ^ (uint64_t(sampled[t] & 1u) - 1);  // bit b set: basis column b agrees with the sample
                        same &= x;
                        comp &= ~x;
                    }
                    const uint64_t m = same | comp;
                    matchWords[w] = m;
                    sameWords[w] = same;
                    several |= (m & (m - 1)) != 0 || (any && m != 0);
                    any |= m != 0;
                }
                return any;
            };
            // The squared distance from column j's light to that of basis column c of group h.
            auto distance = [&](const Group& h, uint32_t c) {
                const auto& q = positions[j];
                const auto& p = positions[h.basisColumn[c]];
                return (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) + (p[2] - q[2]) * (p[2] - q[2]);
            };
            bool several = false;
            bool any = matchIn(g, several);
            // The match to verify: ref names it (kColumnStored: none); b, its basis column in
            // group mg.
            uint32_t ref = SliceVisibility::kColumnStored, b = ~0u;
            const Group* mg = &g;
            bool complement = false;
            // Group h's matches (matchWords) against the best so far (b in mg, its light at
            // distance best): with nearest, one whose light is nearer; without, only when there is
            // none yet (the first in basis order).
            float best = 0;
            auto takeNearest = [&](const Group& h) {
                for (uint32_t w = 0; w < h.words; ++w)
                    for (uint64_t m = matchWords[w]; m; m &= m - 1) {
                        const uint32_t c = w * 64 + uint32_t(__builtin_ctzll(m));
                        const float d = nearest ? distance(h, c) : 0.0f;
                        if (b == ~0u || d < best) b = c, best = d, mg = &h, complement = !((sameWords[w] >> (c % 64)) & 1u);
                    }
            };
            if (any) {
                // One match: the first in basis order; with nearest, the first of those whose light
                // is nearest; otherwise the pick-th at random.
                if (several && nearest) {
                    takeNearest(g);
                } else {
                    uint32_t count = 0;
                    if (several)
                        for (uint32_t w = 0; w < g.words; ++w) count += uint32_t(__builtin_popcountll(matchWords[w]));
                    uint32_t pick = several ? rng.below(count) : 0;
                    for (uint32_t w = 0; b == ~0u; ++w) {
                        uint64_t m = matchWords[w];
                        if (!m) continue;
                        if (pick) {
                            const uint32_t here = uint32_t(__builtin_popcountll(m));
                            if (pick >= here) {
                                pick -= here;
                                continue;
                            }
                            for (; pick; --pick) m &= m - 1;
                        }
                        b = w * 64 + uint32_t(__builtin_ctzll(m));
                    }
                    complement = !((sameWords[b / 64] >> (b % 64)) & 1u);
                }
            }
            // No basis column of the group matches (or it has none yet): the constant column, when
            // every sampled entry has the same value; else, with otherGroups, a basis column of
            // the slice's other groups, the one whose light is nearest with nearest, else the
            // first in group and basis order. A light near its octant's border often casts the
            // column a light of the neighbouring octant did.
            bool constant = false;
            if (!any && o.constantColumn && ns > 0) {
                constant = true;
                for (size_t t = 1; t < ns; ++t) constant &= sampled[t] == sampled[0];
            }
            if (!any && !constant && o.otherGroups) {
                for (int q = 0; q < 8 && (nearest || b == ~0u); ++q)
                    if (&gs[q] != &g && gs[q].size() > 0 && matchIn(gs[q], several)) takeNearest(gs[q]);
                any = b != ~0u;
            }
            if (any) ref = mg->basisColumn[b] | (complement ? SliceVisibility::kColumnComplement : 0);
            else if (constant) ref = sampled[0] ? SliceVisibility::kColumnOnes : SliceVisibility::kColumnZeros;
            if (ref == SliceVisibility::kColumnStored) {
                v.stats.raysFull += nv;  // traced ahead for a verification that does not happen
            } else {
                // Verification (Algorithm 4) on the rows traced after the sampled ones.
                v.stats.raysVerification += nv;
                bool ok = true;
                if (b == ~0u)
                    for (size_t t = ns; t < omega.size(); ++t) ok &= sampled[t] == sampled[0];
                else
                    for (size_t t = ns; t < omega.size(); ++t) ok &= uint8_t(mg->bit(b, omega[t]) ^ complement) == sampled[t];
                if (ok) {
                    // The match agrees with every traced entry: the column is the one ref names.
                    v.setColumnFrom(j, ref);
                    v.stats.matches++;
                    if (o.adaptive && o.decay) alpha = std::max(o.alpha, alpha - o.beta / 8);
                    continue;
                }
                v.stats.verificationFailures++;
                if (o.adaptive) alpha = std::min(alpha + o.beta, o.omega);
            }
        }
        // No basis yet, no match, or a failed verification: trace the rest of the column
        // (traced entries keep their traced values), add it to the basis and to d.
        if (sampleFirst)
            for (size_t q = 0; q < omega.size(); ++q) col[omega[q]] = sampled[q];
        v.stats.raysFull += fullySample(j, sampleFirst ? &omega : nullptr);
        v.stats.columnsFull++;
        v.setColumn(j, col.data());
        g.add(col, rows, j);
        if (o.importance) g.d.addColumnBits(v.bits.data() + size_t(j) * W);
    }
    v.stats.finalAlpha = tracingRest ? 1.0f : float(alpha);
}

}  // namespace amc
