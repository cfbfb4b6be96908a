#include "baselines.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "../lib/sampling.h"

namespace amc {

namespace {

void uniformRows(uint32_t rows, uint32_t k, Rng& rng, std::vector<uint32_t>& out) {
    std::vector<uint32_t> all(rows);
    for (uint32_t i = 0; i < rows; ++i) all[i] = i;
    k = std::min(k, rows);
    for (uint32_t j = 0; j < k; ++j) std::swap(all[j], all[j + rng.below(rows - j)]);
    out.assign(all.begin(), all.begin() + k);
    std::sort(out.begin(), out.end());
}

// Shared loop: per group a basis and a row set Omega; `tryComplete` reconstructs column j from its
// sampled entries (returns false when it cannot), `addBasis` takes a fully traced column.
template <class Group>
void completeLoop(uint32_t rows, const std::vector<uint8_t>& groups, const std::vector<uint32_t>& order, double alpha,
                  uint64_t seed, uint64_t stream, const ColumnOracle& oracle, SliceVisibility& v) {
    Rng rng(seed, stream);
    const uint32_t k = rowsAtRate(alpha, rows);
    const bool keepMask = !v.mask.empty();
    const uint32_t W = v.wordsPerColumn();
    std::vector<Group> gs(8, Group(rows));
    std::vector<uint8_t> sampled, col(rows), buf(rows);
    std::vector<uint32_t> rest;
    std::vector<uint8_t> isSampled(rows);
    for (Group& g : gs) uniformRows(rows, k, rng, g.omega);
    for (uint32_t j : order) {
        Group& g = gs[groups[j] & 7];
        sampled.resize(g.omega.size());
        oracle(j, g.omega.data(), g.omega.size(), sampled.data());
        v.stats.raysSampled += g.omega.size();
        for (uint32_t i : g.omega)
            if (keepMask) v.mask[size_t(j) * W + i / 64] |= uint64_t(1) << (i % 64);
        if (g.tryComplete(sampled, col)) {
            for (size_t t = 0; t < g.omega.size(); ++t) col[g.omega[t]] = sampled[t];  // traced entries keep their values
            v.stats.matches++;
        } else {
            std::fill(isSampled.begin(), isSampled.end(), 0);
            for (size_t t = 0; t < g.omega.size(); ++t) {
                isSampled[g.omega[t]] = 1;
                col[g.omega[t]] = sampled[t];
            }
            rest.clear();
            for (uint32_t i = 0; i < rows; ++i)
                if (!isSampled[i]) rest.push_back(i);
            oracle(j, rest.data(), rest.size(), buf.data());
            for (size_t t = 0; t < rest.size(); ++t) {
                col[rest[t]] = buf[t];
                if (keepMask) v.mask[size_t(j) * W + rest[t] / 64] |= uint64_t(1) << (rest[t] % 64);
            }
            v.stats.raysFull += rest.size();
            v.stats.columnsFull++;
            g.addBasis(col);
            uniformRows(rows, k, rng, g.omega);  // Algorithm 1: resample Omega
            g.refresh();
        }
        v.setColumn(j, col.data());
    }
    v.stats.finalAlpha = float(alpha);
}

struct AmcGroup {
    uint32_t rows;
    std::vector<uint32_t> omega;
    std::vector<Eigen::VectorXd> basis;  // +-1 columns
    Eigen::MatrixXd qOmega;
    Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod;
    explicit AmcGroup(uint32_t r) : rows(r) {}
    void addBasis(const std::vector<uint8_t>& col) {
        Eigen::VectorXd c(rows);
        for (uint32_t i = 0; i < rows; ++i) c[i] = col[i] ? 1.0 : -1.0;
        basis.push_back(c);
    }
    void refresh() {
        if (basis.empty()) return;
        qOmega.resize(Eigen::Index(omega.size()), Eigen::Index(basis.size()));
        for (size_t b = 0; b < basis.size(); ++b)
            for (size_t t = 0; t < omega.size(); ++t) qOmega(Eigen::Index(t), Eigen::Index(b)) = basis[b][omega[t]];
        cod.compute(qOmega);
    }
    bool tryComplete(const std::vector<uint8_t>& sampled, std::vector<uint8_t>& col) {
        if (basis.empty()) return false;
        Eigen::VectorXd m(Eigen::Index(sampled.size()));
        for (size_t t = 0; t < sampled.size(); ++t) m[Eigen::Index(t)] = sampled[t] ? 1.0 : -1.0;
        Eigen::VectorXd c = cod.solve(m);  // Q_Omega^+ M_Omega
        double residual = (qOmega * c - m).squaredNorm();
        if (residual > 1e-6 * m.squaredNorm()) return false;
        for (uint32_t i = 0; i < rows; ++i) {
            double x = 0;
            for (size_t b = 0; b < basis.size(); ++b) x += basis[b][i] * c[Eigen::Index(b)];
            col[i] = x > 0 ? 1 : 0;
        }
        return true;
    }
};

struct GaussGroup {
    uint32_t rows;
    std::vector<uint32_t> omega;
    std::vector<std::vector<uint8_t>> basis;  // the all-ones column, then traced columns
    explicit GaussGroup(uint32_t r) : rows(r) { basis.push_back(std::vector<uint8_t>(r, 1)); }
    void addBasis(const std::vector<uint8_t>& col) { basis.push_back(col); }
    void refresh() {}
    // Solves Q_Omega x = m over GF(2) by Gauss-Jordan elimination on the augmented matrix.
    bool tryComplete(const std::vector<uint8_t>& sampled, std::vector<uint8_t>& col) {
        if (basis.size() < 2) return false;  // a group's first column is traced fully
        size_t k = omega.size(), nb = basis.size();
        std::vector<std::vector<uint8_t>> a(k, std::vector<uint8_t>(nb + 1));
        for (size_t t = 0; t < k; ++t) {
            for (size_t b = 0; b < nb; ++b) a[t][b] = basis[b][omega[t]];
            a[t][nb] = sampled[t];
        }
        std::vector<int> pivotCol;
        size_t r = 0;
        for (size_t c = 0; c < nb && r < k; ++c) {
            size_t p = r;
            while (p < k && !a[p][c]) ++p;
            if (p == k) continue;
            std::swap(a[p], a[r]);
            for (size_t t = 0; t < k; ++t)
                if (t != r && a[t][c])
                    for (size_t q = c; q <= nb; ++q) a[t][q] ^= a[r][q];
            pivotCol.push_back(int(c));
            ++r;
        }
        for (size_t t = r; t < k; ++t)
            if (a[t][nb]) return false;  // inconsistent: not in the span on Omega
        std::vector<uint8_t> x(nb, 0);
        for (size_t t = 0; t < r; ++t) x[size_t(pivotCol[t])] = a[t][nb];
        std::fill(col.begin(), col.end(), 0);
        for (size_t b = 0; b < nb; ++b)
            if (x[b])
                for (uint32_t i = 0; i < rows; ++i) col[i] ^= basis[b][i];
        return true;
    }
};

}  // namespace

void completeAmc(uint32_t rows, const std::vector<uint8_t>& groups, const std::vector<uint32_t>& order, double alpha,
                 uint64_t seed, uint64_t stream, const ColumnOracle& oracle, SliceVisibility& v) {
    completeLoop<AmcGroup>(rows, groups, order, alpha, seed, stream, oracle, v);
}

void completeGauss(uint32_t rows, const std::vector<uint8_t>& groups, const std::vector<uint32_t>& order, double alpha,
                   uint64_t seed, uint64_t stream, const ColumnOracle& oracle, SliceVisibility& v) {
    completeLoop<GaussGroup>(rows, groups, order, alpha, seed, stream, oracle, v);
}

}  // namespace amc
