#include "bamc.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "../lib/sampling.h"

namespace amc {

void updateRowDistribution(std::vector<double>& d, const std::vector<uint8_t>& col) {
    size_t n = col.size();
    if (!n) return;
    size_t runs = 1;
    for (size_t i = 1; i < n; ++i) runs += col[i] != col[i - 1];
    size_t start = 0;
    for (size_t i = 1; i <= n; ++i)
        if (i == n || col[i] != col[i - 1]) {
            double w = 1.0 / (double(runs) * double(i - start));
            for (size_t k = start; k < i; ++k) d[k] += w;
            start = i;
        }
}

namespace {

}  // namespace

// A Fenwick (binary indexed) tree over the row weights: a draw in proportion to the remaining
// weight and the removal of a drawn row are O(log rows) each.
void RowSampler::build(const std::vector<double>& w) {
    n_ = w.size();
    t_.assign(n_ + 1, 0.0);
    for (size_t i = 0; i < n_; ++i) {
        t_[i + 1] += w[i];
        size_t p = (i + 1) + ((i + 1) & (~(i + 1) + 1));
        if (p <= n_) t_[p] += t_[i + 1];
    }
    w_ = w;
    total_ = 0;
    for (double x : w) total_ += x;
    step_ = 1;
    while (step_ * 2 <= n_) step_ *= 2;
}

void RowSampler::add(size_t i, double delta) {
    for (size_t p = i + 1; p <= n_; p += p & (~p + 1)) t_[p] += delta;
}

// The row where the running sum passes u.
size_t RowSampler::find(double u) const {
    size_t pos = 0;
    for (size_t s = step_; s > 0; s >>= 1)
        if (pos + s <= n_ && t_[pos + s] <= u) {
            pos += s;
            u -= t_[pos];
        }
    return std::min(pos, n_ - 1);
}

void RowSampler::draw(uint32_t k, Rng& rng, std::vector<uint32_t>& taken, uint32_t stamp, std::vector<uint32_t>& out) {
    out.clear();
    k = std::min<uint32_t>(k, uint32_t(n_));
    double remaining = total_;
    // Successive draws in proportion to the weight left (sampling without replacement); a drawn
    // row's weight is removed, then every removal is undone.
    while (out.size() < k) {
        size_t i = remaining > 0 ? find(double(rng.uniform()) * remaining) : rng.below(uint32_t(n_));
        if (taken[i] == stamp) {
            // Rounding can land on a removed row; fall back to the next free row.
            for (size_t t = 1; t <= n_; ++t) {
                size_t j = (i + t) % n_;
                if (taken[j] != stamp) {
                    i = j;
                    break;
                }
            }
        }
        taken[i] = stamp;
        out.push_back(uint32_t(i));
        add(i, -w_[i]);
        remaining -= w_[i];
    }
    for (uint32_t i : out) add(i, w_[i]);
    std::sort(out.begin(), out.end());
}

namespace {

// k distinct rows uniformly among those not yet taken (taken is updated), increasing order.
void sampleUniform(uint32_t rows, uint32_t k, Rng& rng, std::vector<uint32_t>& taken, uint32_t stamp, std::vector<uint32_t>& out) {
    out.clear();
    uint32_t free = 0;
    for (uint32_t i = 0; i < rows && free < 2 * k + 1; ++i) free += taken[i] != stamp;
    if (free <= 2 * k) {  // few free rows left: choose among them explicitly
        std::vector<uint32_t> f;
        for (uint32_t i = 0; i < rows; ++i)
            if (taken[i] != stamp) f.push_back(i);
        k = std::min<uint32_t>(k, uint32_t(f.size()));
        for (uint32_t j = 0; j < k; ++j) std::swap(f[j], f[j + rng.below(uint32_t(f.size()) - j)]);
        out.assign(f.begin(), f.begin() + k);
        for (uint32_t i : out) taken[i] = stamp;
        std::sort(out.begin(), out.end());
        return;
    }
    while (out.size() < k) {
        uint32_t i = rng.below(rows);
        if (taken[i] == stamp) continue;
        taken[i] = stamp;
        out.push_back(i);
    }
    std::sort(out.begin(), out.end());
}

}  // namespace

void completeBamc(uint32_t rows, uint32_t /*cols*/, const std::vector<uint8_t>& groups, const std::vector<uint32_t>& order,
                  const BamcOptions& o, uint64_t seed, uint64_t stream, const ColumnOracle& oracle, SliceVisibility& v,
                  const std::vector<std::array<float, 3>>& positions) {
    const bool nearest = o.nearestMatch && !positions.empty();
    Rng rng(seed, stream);
    float alpha = o.alpha;
    const bool keepMask = !v.mask.empty();
    const uint32_t W = v.wordsPerColumn();
    const uint64_t lastMask = rows % 64 ? (uint64_t(1) << (rows % 64)) - 1 : ~uint64_t(0);
    struct Group {
        std::vector<std::vector<uint64_t>> basis;  // fully sampled columns, bit-packed like v.bits
        std::vector<uint32_t> basisColumn;         // the column each came from
        std::vector<double> d;                     // row distribution
        RowSampler sampler;                        // over d, rebuilt when d changes
        void rebuild() { sampler.build(d); }
    };
    std::vector<Group> gs(8);
    std::vector<uint8_t> col(rows), buf(rows);
    std::vector<uint32_t> traced(rows, 0);  // traced[i] == stamp: row i of the current column is traced
    uint32_t stamp = 0;
    std::vector<uint32_t> omega, pi, rest;
    std::vector<uint8_t> sampled, check;
    std::vector<std::pair<uint32_t, uint8_t>> matches;  // (basis index, complemented)
    auto bit = [](const std::vector<uint64_t>& q, uint32_t i) { return uint8_t((q[i / 64] >> (i % 64)) & 1u); };

    auto markTraced = [&](uint32_t j, uint32_t i) {
        if (keepMask) v.mask[size_t(j) * W + i / 64] |= uint64_t(1) << (i % 64);
    };
    // Traces every row of column j not yet traced, completing col; returns the rays.
    auto fullySample = [&](uint32_t j) {
        rest.clear();
        for (uint32_t i = 0; i < rows; ++i)
            if (traced[i] != stamp) rest.push_back(i);
        oracle(j, rest.data(), rest.size(), buf.data());
        for (size_t k = 0; k < rest.size(); ++k) {
            col[rest[k]] = buf[k];
            markTraced(j, rest[k]);
        }
        return uint64_t(rest.size());
    };

    for (uint32_t j : order) {
        Group& g = gs[groups[j] & 7];
        if (g.d.empty()) {
            g.d.assign(rows, 1.0 / rows);
            g.rebuild();
        }
        ++stamp;
        uint64_t* out = v.bits.data() + size_t(j) * W;
        if (!g.basis.empty()) {
            uint32_t k = std::min<uint32_t>(rows, uint32_t(std::ceil(double(alpha) * rows)));
            if (o.importance) g.sampler.draw(k, rng, traced, stamp, omega);
            else sampleUniform(rows, k, rng, traced, stamp, omega);
            sampled.resize(omega.size());
            oracle(j, omega.data(), omega.size(), sampled.data());
            v.stats.raysSampled += omega.size();
            for (size_t q = 0; q < omega.size(); ++q) {
                col[omega[q]] = sampled[q];
                markTraced(j, omega[q]);
            }
            // Boolean match (sec. 4.5.1): a basis column, or its complement, equal on the sampled rows.
            matches.clear();
            for (uint32_t b = 0; b < g.basis.size(); ++b) {
                const std::vector<uint64_t>& q = g.basis[b];
                bool same = true, comp = true;
                for (size_t t = 0; t < omega.size() && (same || comp); ++t) {
                    uint8_t x = bit(q, omega[t]);
                    same &= x == sampled[t];
                    comp &= x != sampled[t];
                }
                if (same) matches.push_back({b, 0});
                else if (comp) matches.push_back({b, 1});
            }
            if (!matches.empty()) {
                size_t pick = 0;
                if (matches.size() > 1 && nearest) {
                    auto dist = [&](uint32_t b) {
                        const auto& p = positions[g.basisColumn[b]];
                        const auto& q = positions[j];
                        return (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) + (p[2] - q[2]) * (p[2] - q[2]);
                    };
                    for (size_t t = 1; t < matches.size(); ++t)
                        if (dist(matches[t].first) < dist(matches[pick].first)) pick = t;
                } else if (matches.size() > 1) {
                    pick = rng.below(uint32_t(matches.size()));
                }
                const std::vector<uint64_t>& q = g.basis[matches[pick].first];
                const bool complement = matches[pick].second;
                // Verification (Algorithm 4): beta x rows uniform rows disjoint from the sampled ones.
                uint32_t kv = uint32_t(std::ceil(double(o.beta) * rows));
                sampleUniform(rows, kv, rng, traced, stamp, pi);
                check.resize(pi.size());
                oracle(j, pi.data(), pi.size(), check.data());
                v.stats.raysVerification += pi.size();
                bool ok = true;
                for (size_t t = 0; t < pi.size(); ++t) {
                    ok &= uint8_t(bit(q, pi[t]) ^ complement) == check[t];
                    col[pi[t]] = check[t];
                    markTraced(j, pi[t]);
                }
                if (ok) {
                    // The match agrees with every traced entry: the column is the basis column (or its complement).
                    for (uint32_t w = 0; w < W; ++w) out[w] = complement ? ~q[w] : q[w];
                    out[W - 1] &= lastMask;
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
        v.stats.raysFull += fullySample(j);
        v.stats.columnsFull++;
        std::fill(out, out + W, 0);
        for (uint32_t i = 0; i < rows; ++i) out[i / 64] |= uint64_t(col[i]) << (i % 64);
        g.basis.emplace_back(out, out + W);
        g.basisColumn.push_back(j);
        if (o.importance) {
            updateRowDistribution(g.d, col);
            g.rebuild();
        }
    }
    v.stats.finalAlpha = alpha;
}

}  // namespace amc
