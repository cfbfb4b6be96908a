// Boolean Adaptive Matrix Completion against a matrix oracle, and on the Cornell box against
// fully traced visibility.
#include <cmath>
#include <functional>
#include <random>
#include <set>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "stages/cluster/cluster.h"
#include "stages/combine/combine.h"
#include "stages/complete-vis/bamc.h"
#include "stages/complete-vis/baselines.h"
#include "stages/complete-vis/complete_vis.h"
#include "stages/complete-vis/shaft.h"
#include "stages/lib/cli.h"
#include "stages/lib/sampling.h"
#include "stages/receivergen/receivergen.h"
#include "stages/shade/shade.h"
#include "stages/slice/slice.h"
#include "stages/vplgen/vplgen.h"

using namespace amc;

namespace {

// Algorithm 3 (eq. 5-6) written out, the explicit form RowDistribution must hold: adds to d the
// weights of a fully sampled column, each run of equal consecutive values getting a total weight
// of 1/runs spread evenly over its rows.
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

using Matrix = std::vector<std::vector<uint8_t>>;  // [col][row]

struct Result {
    SliceVisibility v;
    uint64_t mismatches = 0, oracleRays = 0;
};

// Runs a completion method on m through a matrix oracle and counts the wrong entries.
using Method = std::function<void(uint32_t rows, const std::vector<uint8_t>& groups, const std::vector<uint32_t>& order,
                                  const ColumnOracle& oracle, SliceVisibility& v)>;
// groups: each column's group (empty: all in group 0).
Result run(const Matrix& m, const Method& method, std::vector<uint8_t> groups = {}) {
    uint32_t cols = uint32_t(m.size()), rows = uint32_t(m[0].size());
    Result r;
    r.v.resize(rows, cols, true);
    if (groups.empty()) groups.assign(cols, 0);
    std::vector<uint32_t> order(cols);
    for (uint32_t j = 0; j < cols; ++j) order[j] = j;
    ColumnOracle oracle = [&](uint32_t j, const uint32_t* rowsIn, size_t n, uint8_t* out) {
        for (size_t k = 0; k < n; ++k) out[k] = m[j][rowsIn[k]];
        r.oracleRays += n;
    };
    method(rows, groups, order, oracle, r.v);
    for (uint32_t j = 0; j < cols; ++j)
        for (uint32_t i = 0; i < rows; ++i) r.mismatches += r.v.get(i, j) != m[j][i];
    return r;
}

Result complete(const Matrix& m, const BamcOptions& o, uint64_t seed = 1, const std::vector<uint8_t>& groups = {}) {
    return run(
        m,
        [&](uint32_t rows, const std::vector<uint8_t>& g, const std::vector<uint32_t>& order, const ColumnOracle& oracle,
            SliceVisibility& v) { completeBamc(rows, uint32_t(m.size()), g, order, o, seed, 0, oracle, v); },
        groups);
}

void expectCountersAddUp(const Result& r) {
    const SliceStats& s = r.v.stats;
    EXPECT_EQ(s.rays(), s.raysSampled + s.raysVerification + s.raysFull);
    EXPECT_EQ(s.rays(), r.oracleRays) << "every traced entry counted once";
    uint64_t masked = 0;
    for (uint64_t w : r.v.mask) masked += uint64_t(__builtin_popcountll(w));
    EXPECT_EQ(masked, r.oracleRays) << "the mask marks exactly the traced entries";
}

// A column of `rows` entries made of a few long runs.
std::vector<uint8_t> runColumn(uint32_t rows, std::mt19937& rng, int runs) {
    std::vector<uint32_t> cuts;
    for (int k = 0; k < runs - 1; ++k) cuts.push_back(rng() % rows);
    std::sort(cuts.begin(), cuts.end());
    std::vector<uint8_t> c(rows);
    uint8_t v = rng() & 1;
    size_t ci = 0;
    for (uint32_t i = 0; i < rows; ++i) {
        while (ci < cuts.size() && cuts[ci] == i) {
            v = !v;
            ++ci;
        }
        c[i] = v;
    }
    return c;
}

// count run columns, the first with fewestRuns runs, each next with one more.
Matrix runColumns(uint32_t rows, std::mt19937& rng, int count, int fewestRuns) {
    Matrix m;
    for (int k = 0; k < count; ++k) m.push_back(runColumn(rows, rng, fewestRuns + k));
    return m;
}

// cols columns, each one of base's at random, complemented half the time.
Matrix copiesAndComplements(const Matrix& base, uint32_t cols, std::mt19937& rng) {
    Matrix m;
    for (uint32_t j = 0; j < cols; ++j) {
        std::vector<uint8_t> c = base[rng() % base.size()];
        if (rng() & 1)
            for (auto& x : c) x = !x;
        m.push_back(c);
    }
    return m;
}

}  // namespace

TEST(Bamc, RankOneBlockMatrixFromFewSamples) {
    const uint32_t rows = 1000, cols = 300;
    Matrix m(cols, std::vector<uint8_t>(rows, 0));
    for (uint32_t j = 0; j < cols; ++j)
        if (j % 3 != 1)
            for (uint32_t i = 200; i < 650; ++i) m[j][i] = 1;  // u v^T: rows 200..649 x two thirds of the columns
    Result r = complete(m, BamcOptions{});
    EXPECT_EQ(r.mismatches, 0u);
    EXPECT_LT(double(r.v.stats.rays()), 0.1 * rows * cols) << "sample fraction " << double(r.v.stats.rays()) / (rows * cols);
    expectCountersAddUp(r);
}

// Algorithm 2 samples ceil(alpha x rows) rows and verifies on ceil(beta x rows): exactly that
// many per matched column, also where the product is a whole number that binary floating point
// misses by a rounding error (0.025 as a float times 1000 is 25.0000004, 0.07 x 100 is
// 7.000000000000001). With a floor (--min-rows), at least that many of each (the verification's
// only when beta > 0), and every row in a slice with fewer rows than sampled and verified rows.
TEST(Bamc, SampleAndVerificationCountsAreCeilOfRateTimesRows) {
    struct Case {
        uint32_t rows;
        double alpha, beta;
        uint32_t minRows;
        uint64_t sampled, verified;  // per matched column
    };
    for (const Case& c : {Case{1000, 0.025, 0.025, 0, 25, 25}, Case{1001, 0.025, 0.025, 0, 26, 26}, Case{100, 0.07, 0.03, 0, 7, 3},
                          Case{640, 0.1, 0.05, 0, 64, 32}, Case{999, 0.025, 0.01, 0, 25, 10},
                          // the floor: above both rates, between them, below both, with no verification, a slice under it
                          Case{100, 0.07, 0.03, 8, 8, 8}, Case{100, 0.07, 0.03, 5, 7, 5}, Case{1000, 0.025, 0.025, 8, 25, 25},
                          Case{40, 0.025, 0.025, 8, 8, 8}, Case{100, 0.07, 0.0, 8, 8, 0}, Case{12, 0.025, 0.025, 8, 8, 4},
                          Case{6, 0.025, 0.025, 8, 6, 0}}) {
        const uint32_t cols = 20;
        Matrix m(cols, std::vector<uint8_t>(c.rows, 0));
        for (uint32_t j = 0; j < cols; ++j)
            for (uint32_t i = c.rows / 3; i < c.rows; ++i) m[j][i] = 1;  // one column, repeated: every later one matches
        for (bool constant : {false, true}) {
            BamcOptions o;
            o.alpha = c.alpha, o.beta = c.beta, o.adaptive = false, o.constantColumn = constant, o.minRows = c.minRows;
            Result r = complete(m, o);
            expectCountersAddUp(r);
            EXPECT_EQ(r.mismatches, 0u) << c.rows << " rows";
            ASSERT_EQ(r.v.stats.matches, cols - 1u) << c.rows << " rows";
            // With the constant column the first column is sampled too (it is not constant: no
            // match, so its verification rows count as part of its full column).
            EXPECT_EQ(r.v.stats.raysSampled, (cols - (constant ? 0 : 1)) * c.sampled) << c.rows << " rows, alpha " << c.alpha;
            EXPECT_EQ(r.v.stats.raysVerification, (cols - 1) * c.verified) << c.rows << " rows, beta " << c.beta;
        }
    }
}

// The floor on sampled and verified rows (--min-rows) in a slice too small for the rates: 48
// rows, where alpha = beta = 0.025 sample one row and verify on one. Columns that are each a
// copy of one of a few distinct columns but for 4 rows of their own (flipped at random): one
// sample and one verification row see none of those rows in most columns, which then take the
// wrong entries of the column they match (2.8 % of the entries here); 8 and 8 rows see them
// far more often (0.5 %).
TEST(Bamc, MinimumRowsKeepSmallSlicesApart) {
    const uint32_t rows = 48, cols = 400;
    std::mt19937 rng(5);
    const Matrix base = runColumns(rows, rng, 4, 3);
    Matrix m(cols);
    for (uint32_t j = 0; j < cols; ++j) {
        m[j] = base[rng() % base.size()];
        for (int k = 0; k < 4; ++k) m[j][rng() % rows] ^= 1;  // a few rows of its own
    }
    auto wrongFraction = [&](uint32_t minRows) {
        BamcOptions o;
        o.minRows = minRows;
        Result r = complete(m, o);
        expectCountersAddUp(r);
        return double(r.mismatches) / (double(rows) * cols);
    };
    const double paper = wrongFraction(0), floor8 = wrongFraction(8);
    std::printf("small slices: wrong %.4f (paper) %.4f (floor 8)\n", paper, floor8);
    EXPECT_LT(floor8, 0.5 * paper) << "paper's rule " << paper << ", floor of 8 " << floor8;
    EXPECT_LT(floor8, 0.01);
}

// The constant column (--basis constant): columns of all 1s or all 0s are matched to it and
// verified, with no column fully traced for them, the group's first column included; columns
// of 1s but for a block of 200 rows are not taken for it (the samples, or else verification, see
// the block: missed by both with probability 0.8^50, 1e-5). Stored as constant references.
// Columns given as proven visible are all 1s with no ray traced and are counted; the rest are
// completed as before (exactly, here), and no proven column joins a basis.
TEST(Bamc, ProvenColumnsTakeNoRays) {
    const uint32_t rows = 500, cols = 120;
    std::mt19937 rng(17);
    const Matrix base = runColumns(rows, rng, 4, 3);
    Matrix m = copiesAndComplements(base, cols, rng);
    std::vector<uint8_t> proven(cols, 0);
    for (uint32_t j = 0; j < cols; j += 3) {
        m[j].assign(rows, 1);
        proven[j] = 1;
    }
    std::set<uint32_t> traced;
    Result r = run(m, [&](uint32_t n, const std::vector<uint8_t>& g, const std::vector<uint32_t>& order, const ColumnOracle& oracle,
                          SliceVisibility& v) {
        ColumnOracle logged = [&](uint32_t j, const uint32_t* rs, size_t k, uint8_t* out) {
            traced.insert(j);
            oracle(j, rs, k, out);
        };
        completeBamc(n, cols, g, order, BamcOptions{}, 1, 0, logged, v, {}, proven);
    });
    EXPECT_EQ(r.mismatches, 0u);
    expectCountersAddUp(r);
    EXPECT_EQ(r.v.stats.columnsProven, cols / 3);
    EXPECT_EQ(r.v.stats.columnsProven + r.v.stats.matches + r.v.stats.columnsFull, cols) << "every column accounted for once";
    for (uint32_t j = 0; j < cols; ++j) {
        EXPECT_EQ(traced.count(j), proven[j] ? 0u : 1u) << "column " << j;
        if (proven[j]) {
            EXPECT_EQ(r.v.refs[j], SliceVisibility::kColumnOnes);
        } else if (r.v.refs[j] != SliceVisibility::kColumnStored && !SliceVisibility::constantRef(r.v.refs[j])) {
            EXPECT_FALSE(proven[r.v.refs[j] & ~SliceVisibility::kColumnComplement]) << "a proven column is in no basis";
        }
    }
    // The order without the proven columns (as complete-vis orders a slice's columns once the
    // shaft test has run) gives the same matrix, references and counts.
    Result left = run(m, [&](uint32_t n, const std::vector<uint8_t>& g, const std::vector<uint32_t>& order, const ColumnOracle& oracle,
                             SliceVisibility& v) {
        std::vector<uint32_t> unproven;
        for (uint32_t j : order)
            if (!proven[j]) unproven.push_back(j);
        ASSERT_LT(unproven.size(), order.size());
        completeBamc(n, cols, g, unproven, BamcOptions{}, 1, 0, oracle, v, {}, proven);
    });
    EXPECT_EQ(left.v.bits, r.v.bits);
    EXPECT_EQ(left.v.refs, r.v.refs);
    EXPECT_EQ(left.v.stats.columnsProven, r.v.stats.columnsProven);
    EXPECT_EQ(left.v.stats.rays(), r.v.stats.rays());
}

TEST(Bamc, ConstantColumnsMatchWithoutFullSampling) {
    const uint32_t rows = 1000, cols = 200;
    std::mt19937 rng(41);
    const Matrix base = runColumns(rows, rng, 3, 4);
    Matrix m;
    for (uint32_t j = 0; j < cols; ++j) {
        if (j % 2 == 0) {
            m.push_back(std::vector<uint8_t>(rows, uint8_t((j / 2) % 2)));  // constant: 0s, 1s, ...
        } else if (j % 10 == 1) {
            std::vector<uint8_t> c(rows, 1);
            std::fill(c.begin() + 300, c.begin() + 500, 0);  // nearly constant (the same each time)
            m.push_back(c);
        } else {
            m.push_back(base[rng() % base.size()]);
        }
    }
    // Column 0 is all 0s: the group's first column, matched to the constant column.
    BamcOptions o;
    Result r = complete(m, o);
    EXPECT_EQ(r.mismatches, 0u);
    expectCountersAddUp(r);
    EXPECT_LE(r.v.stats.columnsFull, 6u) << "the distinct non-constant columns only";
    uint32_t zeros = 0, ones = 0;
    for (uint32_t ref : r.v.refs) zeros += ref == SliceVisibility::kColumnZeros, ones += ref == SliceVisibility::kColumnOnes;
    EXPECT_EQ(zeros, cols / 4);
    EXPECT_EQ(ones, cols / 4);
    // The paper's empty basis: the constant columns need a full column each (one of 0s, one of 1s: complements).
    BamcOptions paper;
    paper.constantColumn = false;
    Result e = complete(m, paper);
    EXPECT_EQ(e.mismatches, 0u);
    EXPECT_GT(e.v.stats.columnsFull, 0u);
    EXPECT_LT(r.v.stats.rays(), e.v.stats.rays()) << "the first column is not traced fully";
    for (uint32_t ref : e.v.refs) EXPECT_TRUE(ref != SliceVisibility::kColumnZeros && ref != SliceVisibility::kColumnOnes);
}

// --groups all: a column whose own group has no matching basis column (here: no basis yet) is
// matched against the other groups'. Group 1's columns are copies and complements of group 0's
// distinct columns: with the other groups searched, none of them is traced fully, and each
// refers to a group-0 column; with its own group only (the paper), group 1 builds its own basis.
TEST(Bamc, OtherGroupsBasisColumnsMatched) {
    const uint32_t rows = 1000, distinct = 5, perGroup = 100;
    std::mt19937 rng(23);
    const Matrix base = runColumns(rows, rng, int(distinct), 4);
    Matrix m(base.begin(), base.end());
    const Matrix copies = copiesAndComplements(base, 2 * perGroup - distinct, rng);
    m.insert(m.end(), copies.begin(), copies.end());
    std::vector<uint8_t> groups(m.size(), 0);
    std::fill(groups.begin() + perGroup, groups.end(), uint8_t(1));

    Result all = complete(m, BamcOptions{}, 1, groups);
    EXPECT_EQ(all.mismatches, 0u);
    expectCountersAddUp(all);
    EXPECT_LE(all.v.stats.columnsFull, distinct + all.v.stats.verificationFailures);
    // Group 1's columns: traced fully only after a failed verification (a wrong match among
    // several), else referring to group 0's columns or to those.
    uint32_t fromGroup0 = 0, stored1 = 0;
    for (uint32_t j = perGroup; j < m.size(); ++j) {
        const uint32_t ref = all.v.refs[j];
        stored1 += ref == SliceVisibility::kColumnStored;
        if (ref == SliceVisibility::kColumnStored || SliceVisibility::constantRef(ref)) continue;
        fromGroup0 += (ref & ~SliceVisibility::kColumnComplement) < perGroup;
    }
    EXPECT_LE(stored1, all.v.stats.verificationFailures);
    EXPECT_GE(fromGroup0, perGroup / 2) << "group 1 matched to group 0's basis";

    BamcOptions own;
    own.otherGroups = false;
    Result paper = complete(m, own, 1, groups);
    EXPECT_EQ(paper.mismatches, 0u);
    expectCountersAddUp(paper);
    EXPECT_GE(paper.v.stats.columnsFull, distinct + 1) << "group 1 traces its own first column";
    for (uint32_t j = perGroup; j < m.size(); ++j) {
        const uint32_t ref = paper.v.refs[j];
        if (ref == SliceVisibility::kColumnStored || SliceVisibility::constantRef(ref)) continue;
        EXPECT_GE(ref & ~SliceVisibility::kColumnComplement, perGroup) << "column " << j << " refers to its own group only";
    }
    EXPECT_LT(all.v.stats.rays(), paper.v.stats.rays());
}

TEST(Bamc, DistinctColumnsAndComplementsCompletedExactly) {
    const uint32_t rows = 1000, cols = 400;
    std::mt19937 rng(5);
    const Matrix base = runColumns(rows, rng, 6, 4);
    Matrix m = copiesAndComplements(base, cols, rng);
    Result r = complete(m, BamcOptions{});
    EXPECT_EQ(r.mismatches, 0u);
    EXPECT_LE(r.v.stats.columnsFull, 12u) << "only the distinct columns need full sampling";
    EXPECT_LT(double(r.v.stats.rays()), 0.1 * rows * cols);
    expectCountersAddUp(r);
}

// The ablations of paper Fig. 13 and 15 and the match rule. Columns that differ from a base
// column in a block of 60 of 1000 rows make verifications fail now and then. --rate static
// keeps alpha; --rate adaptive raises it by beta per failure up to omega (exactly, in the same
// float steps); decay also lowers it after matches, never below its start. Uniform sampling and
// a random match complete copies and complements with few full columns and few wrong entries.
// Every run's counters add up.
TEST(Bamc, RateSamplingAndMatchAblations) {
    const uint32_t rows = 1000, cols = 300;
    std::mt19937 rng(37);
    const Matrix base = runColumns(rows, rng, 4, 3);
    Matrix blocks;
    for (uint32_t j = 0; j < cols; ++j) {
        std::vector<uint8_t> c = base[rng() % base.size()];
        uint32_t at = rng() % (rows - 60);
        for (uint32_t i = at; i < at + 60; ++i) c[i] = !c[i];
        blocks.push_back(c);
    }
    // Every column differs from the others: the slice would trace its rest fully (--trace-rest)
    // once most of its columns fail their verification; the rates are measured without that.
    BamcOptions fixed;
    fixed.adaptive = false;
    fixed.traceRest = 0;
    Result st = complete(blocks, fixed);
    expectCountersAddUp(st);
    EXPECT_GT(st.v.stats.verificationFailures, 0u) << "the matrix must make verifications fail";
    EXPECT_EQ(st.v.stats.finalAlpha, float(fixed.alpha));

    BamcOptions raise;
    raise.decay = false;
    raise.traceRest = 0;
    Result ad = complete(blocks, raise);
    expectCountersAddUp(ad);
    ASSERT_GT(ad.v.stats.verificationFailures, 0u);
    double want = raise.alpha;
    for (uint64_t f = 0; f < ad.v.stats.verificationFailures; ++f) want = std::min(want + raise.beta, raise.omega);
    EXPECT_EQ(ad.v.stats.finalAlpha, float(want));
    EXPECT_GT(ad.v.stats.raysSampled, st.v.stats.raysSampled) << "a raised alpha samples more rows";

    BamcOptions decay;
    decay.traceRest = 0;
    Result dc = complete(blocks, decay);
    expectCountersAddUp(dc);
    EXPECT_GE(dc.v.stats.finalAlpha, float(BamcOptions{}.alpha));
    EXPECT_LE(dc.v.stats.finalAlpha, ad.v.stats.finalAlpha);

    Matrix copies = copiesAndComplements(base, cols, rng);
    BamcOptions uniform;
    uniform.importance = false;
    BamcOptions randomMatch;
    randomMatch.nearestMatch = false;
    // Uniform rows can miss where two base columns differ (a short run), and a wrong match then
    // passes verification now and then: over 3000 seeds uniform sampling fully sampled 5.9
    // columns a run on average (4 to 12) and got 2e-5 of the entries wrong; importance sampling
    // with a random match 4.1 columns and under 1e-6. Summed over 10 seeds, with margin.
    for (const BamcOptions& o : {uniform, randomMatch}) {
        uint64_t full = 0, wrong = 0;
        for (uint64_t seed = 1; seed <= 10; ++seed) {
            Result r = complete(copies, o, seed);
            expectCountersAddUp(r);
            full += r.v.stats.columnsFull;
            wrong += r.mismatches;
        }
        const char* what = o.importance ? "random match" : "uniform sampling";
        EXPECT_LE(full, o.importance ? 50u : 80u) << what;
        EXPECT_LT(double(wrong), 1e-3 * 10 * rows * cols) << what;
    }
}

// A basis of more than 64 columns in one group: the transposed basis grows past one word per
// row, and a column repeated (or complemented) is still matched to the right basis column.
TEST(Bamc, LargeBasisMatchedAcrossWords) {
    const uint32_t rows = 600, distinct = 150;
    std::mt19937 rng(17);
    Matrix m;
    for (uint32_t k = 0; k < distinct; ++k) {
        std::vector<uint8_t> c(rows);
        for (auto& x : c) x = rng() & 1;  // random: 15 sampled rows tell any two apart
        m.push_back(c);
    }
    for (uint32_t k = 0; k < 2 * distinct; ++k) {
        std::vector<uint8_t> c = m[(k * 37) % distinct];
        if (k % 2)
            for (auto& x : c) x = !x;
        m.push_back(c);
    }
    BamcOptions o;
    o.nearestMatch = false;
    o.traceRest = 0;  // the first 150 columns are all new: the default would trace the rest of the slice fully after 64
    Result r = complete(m, o);
    EXPECT_EQ(r.mismatches, 0u);
    // Each repeat is matched to its basis column, but for the few that also agree with another
    // one by chance on the sampled rows and take it: their verification fails and they are
    // fully sampled.
    const uint64_t failures = r.v.stats.verificationFailures;
    EXPECT_LT(failures, 10u);
    EXPECT_LE(r.v.stats.columnsFull, distinct + failures);
    EXPECT_GE(r.v.stats.matches + failures, 2 * distinct);
    expectCountersAddUp(r);
}

// --trace-rest: once at least BamcOptions::kTraceRestAfter columns were completed and at least
// traceRest of them were traced fully, every later column is traced fully in one oracle call of
// every row in row order, with no samples; the slice's final alpha is then 1. Columns of no
// structure give up after exactly 64 columns; new columns alternating with copies of the one
// before (half of them traced fully) give up at 0.5 and never at 0.6; copies of a few columns
// never give up; 0 never does.
TEST(Bamc, TraceRestOfAHopelessSlice) {
    const uint32_t rows = 300, cols = 200;
    std::mt19937 rng(23);
    Matrix noise(cols, std::vector<uint8_t>(rows));
    for (auto& c : noise)
        for (auto& x : c) x = rng() & 1;
    Matrix alternating = noise;
    for (uint32_t j = 1; j < cols; j += 2) alternating[j] = alternating[j - 1];
    const Matrix copies = copiesAndComplements(runColumns(rows, rng, 5, 3), cols, rng);
    // Completes m; calls[j]: column j's oracle calls, wholeFrom: the first column traced in one
    // call of every row in order (cols when none).
    // minRows: enough sampled rows that a copy never matches another column by chance.
    auto completeLogged = [&](const Matrix& m, double traceRest, std::vector<int>& calls, uint32_t& wholeFrom, uint32_t minRows = 8) {
        calls.assign(cols, 0);
        wholeFrom = cols;
        BamcOptions o;
        o.traceRest = traceRest;
        o.minRows = minRows;
        return run(m, [&](uint32_t n, const std::vector<uint8_t>& g, const std::vector<uint32_t>& order, const ColumnOracle& oracle,
                          SliceVisibility& v) {
            ColumnOracle logged = [&](uint32_t j, const uint32_t* rs, size_t k, uint8_t* out) {
                calls[j]++;
                bool inOrder = k == n;
                for (size_t t = 0; t < k && inOrder; ++t) inOrder = rs[t] == t;
                if (inOrder && calls[j] == 1) wholeFrom = std::min(wholeFrom, j);
                oracle(j, rs, k, out);
            };
            completeBamc(n, cols, g, order, o, 1, 0, logged, v);
        });
    };
    std::vector<int> calls;
    uint32_t wholeFrom = 0;
    Result r = completeLogged(noise, 0.9, calls, wholeFrom);
    EXPECT_EQ(r.mismatches, 0u);
    expectCountersAddUp(r);
    EXPECT_EQ(wholeFrom, BamcOptions::kTraceRestAfter);
    for (uint32_t j = 0; j < cols; ++j) EXPECT_EQ(calls[j], j < wholeFrom ? 2 : 1) << "column " << j;
    EXPECT_EQ(r.v.stats.columnsFull, cols);
    EXPECT_EQ(r.v.stats.rays(), uint64_t(rows) * cols) << "every entry traced once";
    EXPECT_EQ(r.v.stats.finalAlpha, 1.0f);
    for (uint32_t j = 0; j < cols; ++j) EXPECT_EQ(r.v.refs[j], SliceVisibility::kColumnStored);

    Result never = completeLogged(noise, 0, calls, wholeFrom);
    EXPECT_EQ(never.mismatches, 0u);
    EXPECT_EQ(wholeFrom, uint32_t(cols));
    EXPECT_EQ(never.v.stats.columnsFull, cols);
    EXPECT_LT(never.v.stats.finalAlpha, 1.0f);
    EXPECT_EQ(never.v.bits, r.v.bits);

    Result half = completeLogged(alternating, 0.5, calls, wholeFrom, 32);
    EXPECT_EQ(half.mismatches, 0u);
    expectCountersAddUp(half);
    EXPECT_EQ(wholeFrom, BamcOptions::kTraceRestAfter) << "32 of the first 64 traced fully";
    EXPECT_EQ(half.v.stats.matches, BamcOptions::kTraceRestAfter / 2);
    EXPECT_EQ(half.v.stats.finalAlpha, 1.0f);
    Result more = completeLogged(alternating, 0.6, calls, wholeFrom, 32);
    EXPECT_EQ(more.mismatches, 0u);
    EXPECT_EQ(wholeFrom, uint32_t(cols));
    EXPECT_EQ(more.v.stats.matches, cols / 2);
    EXPECT_LT(more.v.stats.finalAlpha, 1.0f);

    // With a whole-column oracle given, the columns after giving up are its, one call each and
    // none of the oracle's; the result, the mask and the counters are those above.
    {
        std::vector<int> wholeCalls(cols, 0), oracleCalls(cols, 0);
        Result w = run(noise, [&](uint32_t n, const std::vector<uint8_t>& g, const std::vector<uint32_t>& order,
                                  const ColumnOracle& oracle, SliceVisibility& v) {
            ColumnOracle counted = [&](uint32_t j, const uint32_t* rs, size_t k, uint8_t* out) {
                oracleCalls[j]++;
                oracle(j, rs, k, out);
            };
            WholeColumnOracle whole = [&](uint32_t j, uint8_t* out) {
                wholeCalls[j]++;
                std::vector<uint32_t> all(n);
                for (uint32_t i = 0; i < n; ++i) all[i] = i;
                oracle(j, all.data(), n, out);
            };
            BamcOptions o;
            completeBamc(n, cols, g, order, o, 1, 0, counted, v, {}, {}, &whole);
        });
        for (uint32_t j = 0; j < cols; ++j) {
            EXPECT_EQ(wholeCalls[j], j < BamcOptions::kTraceRestAfter ? 0 : 1) << "column " << j;
            EXPECT_EQ(oracleCalls[j], j < BamcOptions::kTraceRestAfter ? 2 : 0) << "column " << j;
        }
        EXPECT_EQ(w.v.bits, r.v.bits);
        EXPECT_EQ(w.v.stats.rays(), r.v.stats.rays());
        EXPECT_EQ(w.v.stats.raysFull, r.v.stats.raysFull);
        EXPECT_EQ(w.v.stats.columnsTracedRest, cols - BamcOptions::kTraceRestAfter);
        EXPECT_EQ(w.v.stats.finalAlpha, 1.0f);
        EXPECT_EQ(w.v.mask, r.v.mask);
        expectCountersAddUp(w);  // the whole columns' rays too, and the mask marking them
    }

    Result few = completeLogged(copies, 0.9, calls, wholeFrom);
    EXPECT_EQ(wholeFrom, uint32_t(cols));
    EXPECT_LT(few.v.stats.finalAlpha, 1.0f);
    Result fewNever = completeLogged(copies, 0, calls, wholeFrom);
    EXPECT_EQ(few.v.bits, fewNever.v.bits) << "a slice that never gives up is completed as without the rule";
    EXPECT_EQ(few.v.refs, fewNever.v.refs);
    EXPECT_EQ(few.v.stats.rays(), fewNever.v.stats.rays());
}

TEST(Bamc, AlphaOneIsExact) {
    std::mt19937 rng(9);
    Matrix m(80, std::vector<uint8_t>(300));
    for (auto& c : m)
        for (auto& x : c) x = rng() & 1;  // no structure at all
    BamcOptions o;
    o.alpha = 1.0f;
    o.omega = 1.0f;
    Result r = complete(m, o);
    EXPECT_EQ(r.mismatches, 0u);
    expectCountersAddUp(r);
}

// Paper Fig. 2, right: a column equal to the others but for a small block. Either sampling or
// verification traces a row of the block (the column is then fully sampled and exact), or the
// error is the block: every wrong entry lies in the feature's rows. (A caught feature column joins
// the basis, and another column may then borrow it wrongly: the bound is the feature's rows in
// every column, never anywhere else.)
TEST(Bamc, LocalizedFeatureCaughtOrBounded) {
    const uint32_t rows = 1000, cols = 50, feature = 6;
    int caught = 0;
    for (uint64_t seed = 1; seed <= 40; ++seed) {
        Matrix m(cols, std::vector<uint8_t>(rows, 1));
        for (uint32_t i = 500; i < 500 + feature; ++i) m[30][i] = 0;
        Result r = complete(m, BamcOptions{}, seed);
        uint64_t outside = 0, featureColumn = 0;
        for (uint32_t j = 0; j < cols; ++j)
            for (uint32_t i = 0; i < rows; ++i) {
                bool wrong = r.v.get(i, j) != m[j][i];
                outside += wrong && (i < 500 || i >= 500 + feature);
                featureColumn += wrong && j == 30;
            }
        EXPECT_EQ(outside, 0u) << "seed " << seed;
        EXPECT_LE(r.mismatches, uint64_t(feature) * cols);
        caught += featureColumn == 0;
    }
    // The 6-row feature is hit with probability about 1 - (1 - 6/1000)^50 ~ 26 % by alpha + beta
    // = 5 % of the rows; far more often or never would mean the samplers are off.
    EXPECT_GE(caught, 2);
    EXPECT_LE(caught, 30);
}

// bamc's generator: SplitMix64's stream (value n = splitmix64(key + n gamma)) read as the low
// then the high half of each value, whichever vector path the CPU takes; blocks and single
// numbers interleave without a gap or a repeat; keys differ by seed and by stream; below() and
// uniform() stay in range and spread evenly (chi-square over 16 bins, 99.99 % quantile 44.3).
// A fully sampled column's rows left to trace and the scatter of their values: the scalar path
// against the rows' definition, and the AVX-512 path (where the CPU has it) against the scalar
// one, on sizes with partial last words and masks none, some and all traced; the traced rows'
// bytes untouched, and nothing written past the column.
TEST(Bamc, UntracedRowsAndTheirValues) {
    std::mt19937 rng(29);
    bool rowsVector = false, fillVector = false;
    for (uint32_t rows : {1u, 17u, 63u, 64u, 65u, 128u, 700u, 1000u}) {
        for (int t = 0; t < 12; ++t) {
            const uint32_t W = (rows + 63) / 64;
            std::vector<uint64_t> traced(W);
            for (uint64_t& w : traced) w = t == 0 ? 0 : t == 1 ? ~uint64_t(0) : (uint64_t(rng()) << 32 | rng()) & (uint64_t(rng()) << 32 | rng());
            std::vector<uint32_t> want;
            for (uint32_t i = 0; i < rows; ++i)
                if (!((traced[i / 64] >> (i % 64)) & 1)) want.push_back(i);
            std::vector<uint32_t> scalar(rows + 16, 7), vector(rows + 16, 7);
            const size_t n = untracedRows(traced.data(), rows, scalar.data(), false);
            ASSERT_EQ(n, want.size()) << rows << " rows, try " << t;
            ASSERT_TRUE(std::equal(want.begin(), want.end(), scalar.begin())) << rows << " rows, try " << t;
            const size_t nv = untracedRows(traced.data(), rows, vector.data(), true);
            if (nv || want.empty()) {
                rowsVector |= nv > 0;
                ASSERT_EQ(nv, n);
                ASSERT_TRUE(std::equal(want.begin(), want.end(), vector.begin())) << rows << " rows, try " << t;
            }
            std::vector<uint8_t> values(n);
            for (uint8_t& v : values) v = uint8_t(2 + rng() % 250);
            std::vector<uint8_t> a(rows + 64, 1), b(rows + 64, 1);  // 1: the traced rows' bytes, and past the column
            ASSERT_TRUE(fillUntraced(traced.data(), rows, scalar.data(), n, values.data(), a.data(), false));
            for (size_t k = 0; k < n; ++k) ASSERT_EQ(a[want[k]], values[k]);
            for (uint32_t i = rows; i < rows + 64; ++i) ASSERT_EQ(a[i], 1);
            if (fillUntraced(traced.data(), rows, scalar.data(), n, values.data(), b.data(), true)) {
                fillVector = true;
                ASSERT_EQ(a, b) << rows << " rows, try " << t;
            }
        }
    }
    if (!rowsVector || !fillVector) GTEST_SKIP() << "no AVX-512 (VBMI2) on this CPU: the scalar paths alone checked";
}

TEST(Bamc, BlockRngIsSplitMix64sStream) {
    const uint64_t seed = 42, stream = 7;
    const uint64_t key = splitmix64(seed) ^ splitmix64(stream ^ 0x5851f42d4c957f2dull);
    BlockRng rng(seed, stream);
    std::vector<uint32_t> got;
    for (int b = 0; b < 5; ++b) {
        uint32_t block[16];
        rng.block(block);
        got.insert(got.end(), block, block + 16);
        for (int k = 0; k < 16; ++k) got.push_back(rng.next());  // a buffered block, then on
    }
    for (size_t t = 0; t < got.size(); ++t) {
        const uint64_t z = splitmix64(key + uint64_t(t / 2) * 0x9e3779b97f4a7c15ull);
        ASSERT_EQ(got[t], t % 2 ? uint32_t(z >> 32) : uint32_t(z)) << "number " << t;
    }
    BlockRng a(seed, stream), b(seed + 1, stream), c(seed, stream + 1);
    EXPECT_NE(a.next(), b.next());
    EXPECT_NE(BlockRng(seed, stream).next(), c.next());
    std::vector<int> bins(16, 0);
    const int N = 160000;
    for (int t = 0; t < N; ++t) {
        const uint32_t x = rng.below(16);
        ASSERT_LT(x, 16u);
        bins[x]++;
        const float u = rng.uniform();
        ASSERT_TRUE(u >= 0.0f && u < 1.0f);
    }
    double chi2 = 0;
    for (int x : bins) chi2 += (x - N / 16.0) * (x - N / 16.0) / (N / 16.0);
    EXPECT_LT(chi2, 44.3);
}

TEST(Bamc, RowDistributionFollowsAlgorithm3) {
    std::vector<double> d(6, 0.0);
    updateRowDistribution(d, {0, 0, 0, 1, 1, 0});  // runs of 3, 2, 1: each run weighs 1/3
    EXPECT_DOUBLE_EQ(d[0], 1.0 / 9);
    EXPECT_DOUBLE_EQ(d[2], 1.0 / 9);
    EXPECT_DOUBLE_EQ(d[3], 1.0 / 6);
    EXPECT_DOUBLE_EQ(d[5], 1.0 / 3);
    // The mixture holds the same d: the uniform start of 1/n each plus eq. 5-6 per column.
    const size_t n = 40;
    std::vector<double> w(n, 1.0 / n);
    RowDistribution mix(n);
    std::vector<std::vector<uint8_t>> cols(3, std::vector<uint8_t>(n, 0));
    for (size_t i = 10; i < 13; ++i) cols[0][i] = 1;
    for (size_t i = 0; i < n; ++i) cols[1][i] = i % 7 == 0;
    cols[2][n - 1] = 1;
    for (const auto& c : cols) {
        updateRowDistribution(w, c);
        mix.addColumn(c);
    }
    std::vector<double> mw = mix.weights();
    double total = 0;
    for (size_t i = 0; i < n; ++i) {
        EXPECT_NEAR(mw[i], w[i], 1e-12) << "row " << i;
        total += w[i];
    }
    EXPECT_NEAR(total, 1.0 + cols.size(), 1e-9) << "each component weighs 1";
    // Its draws follow d.
    BlockRng rng(3, 4);
    std::vector<int> hits(n, 0);
    const int N = 200000;
    std::vector<uint32_t> taken(n, 0);
    std::vector<uint32_t> out;
    for (int t = 0; t < N; ++t) {
        mix.draw(1, rng, taken, uint32_t(t + 1), out);
        hits[out[0]]++;
    }
    for (size_t i = 0; i < n; ++i) {
        double p = w[i] / total;
        EXPECT_NEAR(hits[i], p * N, 5 * std::sqrt(N * p * (1 - p))) << "row " << i;
    }
    // Without replacement: k draws are k distinct rows.
    std::vector<uint32_t> mark(n, 0);
    mix.draw(30, rng, mark, 1, out);
    std::set<uint32_t> distinct(out.begin(), out.end());
    EXPECT_EQ(distinct.size(), 30u);
    // One row holding half the weight, every row drawn: the rejections exceed their budget and
    // the explicit fallback draws the rest, still distinct rows.
    RowDistribution heavy(200);
    std::vector<uint8_t> one(200, 0);
    one[0] = 1;
    for (int c = 0; c < 30; ++c) heavy.addColumn(one);
    std::vector<uint32_t> mark2(200, 0);
    heavy.draw(200, rng, mark2, 1, out);
    EXPECT_EQ(std::set<uint32_t>(out.begin(), out.end()).size(), 200u);
}

// The runs of a column are found a word of bits at a time: runs that cross words, a last word
// full or partial, a change at the very last row, one row: the mixture must still hold d as
// eq. 5-6 write it.
TEST(Bamc, RowDistributionRunsCrossWords) {
    std::mt19937 gen(17);
    for (uint32_t n : {1u, 2u, 63u, 64u, 65u, 128u, 150u, 1000u}) {
        std::vector<std::vector<uint8_t>> cols;
        cols.push_back(std::vector<uint8_t>(n, 1));  // one run
        std::vector<uint8_t> alt(n);
        for (uint32_t i = 0; i < n; ++i) alt[i] = i % 2;  // every row its own run
        cols.push_back(alt);
        std::vector<uint8_t> last(n, 0);
        last[n - 1] = 1;  // a change at the last row
        cols.push_back(last);
        for (int r = 0; r < 4; ++r) {  // runs of random lengths, across the word boundaries
            std::vector<uint8_t> c(n);
            uint8_t b = gen() & 1;
            for (uint32_t i = 0; i < n; ++i) {
                if (gen() % 23 == 0) b ^= 1;
                c[i] = b;
            }
            cols.push_back(c);
        }
        std::vector<double> want(n, 1.0 / n);
        RowDistribution mix(n);
        for (const auto& c : cols) {
            updateRowDistribution(want, c);
            mix.addColumn(c);
        }
        std::vector<double> got = mix.weights();
        for (uint32_t i = 0; i < n; ++i) ASSERT_NEAR(got[i], want[i], 1e-12) << n << " rows, row " << i;
    }
}

// The draws are the procedure bamc.h writes, number for number: per 16 candidates three blocks
// of the generator's numbers, candidate t a component (u[t]), a run of it (u[16 + t]) and a row
// of the run (u[32 + t]), each uniformly, taken in order unless taken already, until k rows.
// Rebuilt here from the columns' runs (component 0 one run of every row): a draw that skipped a
// number, or reused a candidate, gives other rows (the same law, so only this test sees it).
TEST(Bamc, RowDrawsUseTheGeneratorsNumbersInOrder) {
    std::mt19937 gen(5);
    for (uint32_t rows : {40u, 333u, 1000u})
        for (int columns : {0, 1, 6}) {
            RowDistribution mix(rows);
            std::vector<std::vector<std::pair<uint32_t, uint32_t>>> comps = {{{0, rows}}};  // runs: first, count
            for (int c = 0; c < columns; ++c) {
                std::vector<uint8_t> col(rows);
                uint8_t b = 1;
                for (uint32_t i = 0; i < rows; ++i) {
                    if (gen() % (c == 0 ? 3 : 30) == 0) b ^= 1;  // the first: many short runs
                    col[i] = b;
                }
                mix.addColumn(col);
                std::vector<std::pair<uint32_t, uint32_t>> runs;
                for (uint32_t i = 0; i < rows; ++i) {
                    if (i == 0 || col[i] != col[i - 1]) runs.push_back({i, 0});
                    runs.back().second++;
                }
                comps.push_back(runs);
            }
            BlockRng rng(9, rows + uint32_t(columns)), ref(9, rows + uint32_t(columns));
            std::vector<uint32_t> taken(rows, 0), refTaken(rows, 0), out;
            for (uint32_t stamp = 1; stamp <= 300; ++stamp) {
                const uint32_t k = 1 + uint32_t(gen() % std::min<uint32_t>(rows / 2, 60));
                // Some rows taken before the draw (the verification's share of the stamp).
                for (int q = 0; q < 3; ++q) {
                    const uint32_t i = uint32_t(gen() % rows);
                    taken[i] = refTaken[i] = stamp;
                }
                mix.draw(k, rng, taken, stamp, out);
                std::vector<uint32_t> want;
                alignas(64) uint32_t u[48];
                while (want.size() < k) {
                    ref.block(u), ref.block(u + 16), ref.block(u + 32);
                    for (int t = 0; t < 16 && want.size() < k; ++t) {
                        const auto& runs = comps[BlockRng::below(u[t], uint32_t(comps.size()))];
                        const auto& run = runs[BlockRng::below(u[16 + t], uint32_t(runs.size()))];
                        const uint32_t i = run.first + BlockRng::below(u[32 + t], run.second);
                        if (refTaken[i] != stamp) want.push_back(i);
                        refTaken[i] = stamp;
                    }
                }
                ASSERT_EQ(out, want) << rows << " rows, " << columns << " columns, draw " << stamp << " of " << k;
                ASSERT_EQ(taken, refTaken);
            }
        }
}

// Two rows drawn without replacement: row i is among them with probability
// p_i + sum_{j != i} p_j p_i / (1 - p_j), the law of successive draws in proportion to the
// weight left (the mixture's rejections must give exactly this). Drawing every row makes the
// rejections pile up at the end and exercises the explicit fallback.
TEST(Bamc, RowDrawsWithoutReplacementFollowSuccessiveDraws) {
    using Cols = std::vector<std::vector<uint8_t>>;
    for (const Cols& cols : {Cols{{0, 0, 0, 1, 1, 0}, {1, 0, 0, 0, 0, 0}}, Cols(12, std::vector<uint8_t>{1, 0, 0, 0, 0, 0})}) {
        RowDistribution mix(6);
        for (const auto& c : cols) mix.addColumn(c);
        std::vector<double> w = mix.weights();
        double total = 0;
        for (double x : w) total += x;
        std::vector<double> p(w.size()), incl(w.size(), 0.0);
        for (size_t i = 0; i < w.size(); ++i) p[i] = w[i] / total;
        for (size_t i = 0; i < w.size(); ++i) {
            incl[i] = p[i];
            for (size_t j = 0; j < w.size(); ++j)
                if (j != i) incl[i] += p[j] * p[i] / (1 - p[j]);
        }
        BlockRng rng(11, 2);
        std::vector<uint32_t> taken(w.size(), 0), out;
        std::vector<int> hits(w.size(), 0);
        const int N = 100000;
        for (int t = 0; t < N; ++t) {
            mix.draw(2, rng, taken, uint32_t(t + 1), out);
            ASSERT_EQ(out.size(), 2u);
            ASSERT_NE(out[0], out[1]);
            for (uint32_t i : out) hits[i]++;
        }
        for (size_t i = 0; i < w.size(); ++i)
            EXPECT_NEAR(hits[i], incl[i] * N, 5 * std::sqrt(N * incl[i] * (1 - incl[i])) + 1) << "row " << i << " of weight " << w[i];
        // every row, each once
        mix.draw(uint32_t(w.size()), rng, taken, uint32_t(N + 1), out);
        std::set<uint32_t> all(out.begin(), out.end());
        EXPECT_EQ(all.size(), w.size());
        // rows taken before are never drawn
        std::vector<uint32_t> some(w.size(), 0);
        some[0] = some[3] = 7;
        mix.draw(4, rng, some, 7, out);
        EXPECT_EQ(out.size(), 4u);
        for (uint32_t i : out) EXPECT_TRUE(i != 0 && i != 3);
    }
}

// bamc's column order: brightest first, ties by column index; groups the octant of the
// representative seen from the slice centroid. Brightnesses spread over many orders of magnitude,
// with ties (a node twice in the cut) and zeros, against a comparison sort written out.
TEST(Bamc, ColumnOrderIsBrightestFirstTiesByIndex) {
    std::mt19937 gen(29);
    CutFile cuts;
    const uint32_t n = 3000;
    cuts.nodes.resize(n);
    for (uint32_t k = 0; k < n; ++k) {
        AmcLightNode& node = cuts.nodes[k];
        const float scale = std::ldexp(1.0f, int(gen() % 60) - 30);
        for (int c = 0; c < 3; ++c) {
            node.intensity[c] = gen() % 5 == 0 ? 0.0f : float(gen() % 100000) / 7.0f * scale;  // every mantissa bit; zeros
            node.repPos[c] = float(int(gen() % 200) - 100);
        }
    }
    // Two nodes a hair apart, their sums differing in the last bits of a double's mantissa only.
    for (int c = 0; c < 3; ++c) cuts.nodes[0].intensity[c] = cuts.nodes[1].intensity[c] = c == 0 ? 1.0f : 0.0f;
    cuts.nodes[1].intensity[2] = std::ldexp(1.0f, -50);
    // 40 nodes whose brightnesses share a double's high 32 bits and differ below them (a long run
    // for the low halves' sort), some equal.
    for (uint32_t k = 2; k < 42; ++k) {
        cuts.nodes[k].intensity[0] = 1.0f, cuts.nodes[k].intensity[2] = 0.0f;
        cuts.nodes[k].intensity[1] = std::ldexp(float(gen() % 30), -45);
    }
    Slice slice;
    slice.centroid = {1.5f, -2.5f, 3.5f};
    std::vector<uint32_t> cut;
    for (uint32_t k = 0; k < 1000; ++k) cut.push_back(gen() % n);  // some nodes twice: ties
    for (uint32_t k = 0; k < 20; ++k) cut.push_back(cut[k * 7]);
    cut.push_back(0);
    cut.push_back(1);  // the brighter one after
    for (uint32_t k = 0; k < 50; ++k) cut.push_back(2 + gen() % 40);
    const ColumnOrder c = columnOrder(cuts, slice, cut);
    std::vector<uint32_t> want(cut.size());
    for (uint32_t j = 0; j < want.size(); ++j) want[j] = j;
    auto bright = [&](uint32_t j) {
        const AmcLightNode& node = cuts.nodes[cut[j]];
        return double(node.intensity[0]) + node.intensity[1] + node.intensity[2];
    };
    std::stable_sort(want.begin(), want.end(), [&](uint32_t a, uint32_t b) { return bright(a) > bright(b); });
    ASSERT_EQ(c.order, want);
    // The same from the nodes' compact copy (what complete-vis's slices read).
    const ColumnOrder d = columnOrder(CutColumns(cuts), slice, cut);
    EXPECT_EQ(d.order, c.order);
    EXPECT_EQ(d.groups, c.groups);
    EXPECT_EQ(d.positions, c.positions);
    // Columns skipped (the shaft test's proven ones): the order of the rest as it was, their
    // groups and positions as they were, the skipped ones' 0.
    std::vector<uint8_t> skip(cut.size(), 0);
    for (uint32_t j = 0; j < cut.size(); ++j) skip[j] = gen() % 3 == 0;
    for (const ColumnOrder& e : {columnOrder(cuts, slice, cut, &skip), columnOrder(CutColumns(cuts), slice, cut, &skip)}) {
        std::vector<uint32_t> kept;
        for (uint32_t j : c.order)
            if (!skip[j]) kept.push_back(j);
        ASSERT_LT(kept.size(), c.order.size());
        EXPECT_EQ(e.order, kept);
        for (uint32_t j = 0; j < cut.size(); ++j) {
            EXPECT_EQ(e.groups[j], skip[j] ? 0 : c.groups[j]) << "column " << j;
            const std::array<float, 3> zero{0.0f, 0.0f, 0.0f};
            EXPECT_EQ(e.positions[j], skip[j] ? zero : c.positions[j]) << "column " << j;
        }
    }
    for (uint32_t j = 0; j < cut.size(); ++j) {
        const AmcLightNode& node = cuts.nodes[cut[j]];
        uint8_t g = uint8_t((node.repPos[0] > 1.5f) | (node.repPos[1] > -2.5f) << 1 | (node.repPos[2] > 3.5f) << 2);
        ASSERT_EQ(c.groups[j], g) << "column " << j;
        ASSERT_EQ(c.positions[j][1], node.repPos[1]);
    }
}

// Slices are written in index order as they are made, with at most a few made and waiting:
// many small slices on 2 threads, every method. (Split into ranges, one a thread, the second
// thread's slices waited for the first half: hundreds at once.)
TEST(CompleteVis, SlicesStreamInOrderWithFewWaiting) {
    gVerbosity = 0;
    auto scene = loadScene("scenes/cornell-box.gltf");
    VplgenOptions vo;
    vo.count = 2000;
    VplFile vpls = generateVpls(*scene, vo);
    ReceivergenOptions ro;
    ro.width = 64;
    ro.height = 48;
    ro.spp = 1;
    ReceiverFile rcv = generateReceivers(*scene, ro);
    SliceOptions so;
    so.size = 8;
    SliceFile slices = sliceReceivers(rcv, so);
    ClusterOptions co;
    co.clusters = 20;
    CutFile cuts = clusterLights(vpls, rcv, slices, co);
    ASSERT_GT(slices.slices.size(), 300u);
    tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
    for (VisMethod m : {VisMethod::Bamc, VisMethod::Full}) {
        CompleteVisOptions o;
        o.method = m;
        VisTiming timing;
        size_t next = 0;
        completeVisibility(*scene, rcv, slices, cuts, o, [&](const SliceVisibility& v) { EXPECT_EQ(v.slice, next++); }, &timing);
        EXPECT_EQ(next, slices.slices.size()) << methodName(m);
        EXPECT_GE(timing.mostWaiting, 1u);
        EXPECT_LE(timing.mostWaiting, timing.inFlightLimit) << methodName(m);
        EXPECT_EQ(timing.inFlightLimit, 4u * std::min<size_t>(2, size_t(tbb::this_task_arena::max_concurrency())));
        EXPECT_LT(timing.mostWaiting, slices.slices.size() / 10) << methodName(m);
    }
}

TEST(Bamc, CornellBoxAgainstFullVisibility) {
    gVerbosity = 0;
    auto scene = loadScene("scenes/cornell-box.gltf");
    VplgenOptions vo;
    VplFile vpls = generateVpls(*scene, vo);  // 100k
    ReceivergenOptions ro;
    ro.width = 200;
    ro.height = 150;
    ReceiverFile rcv = generateReceivers(*scene, ro);
    SliceFile slices = sliceReceivers(rcv, SliceOptions{});
    CutFile cuts = clusterLights(vpls, rcv, slices, ClusterOptions{});
    auto run = [&](VisMethod m, std::vector<SliceVisibility>& out) {
        CompleteVisOptions o;
        o.method = m;
        RadianceFile rad;
        rad.receiversId = rcv.info.id;
        rad.radiance.assign(rcv.receivers.size(), {0, 0, 0});
        completeVisibility(*scene, rcv, slices, cuts, o, [&](const SliceVisibility& v) {
            out.push_back(v);
            shadeSliceHost(rcv, vpls, cuts, v, rad.radiance);
        });
        return combineImage(rcv, rad);
    };
    std::vector<SliceVisibility> full, bamc;
    Image fi = run(VisMethod::Full, full), bi = run(VisMethod::Bamc, bamc);
    uint64_t entries = 0, diff = 0, rays = 0;
    for (size_t s = 0; s < full.size(); ++s) {
        for (size_t k = 0; k < full[s].bits.size(); ++k) diff += uint64_t(__builtin_popcountll(full[s].bits[k] ^ bamc[s].bits[k]));
        entries += uint64_t(full[s].rows) * full[s].cols;
        rays += bamc[s].stats.rays();
        EXPECT_EQ(bamc[s].stats.rays(), bamc[s].stats.raysSampled + bamc[s].stats.raysVerification + bamc[s].stats.raysFull);
    }
    // Every column the shaft test proves visible is all 1s in the traced matrix, every one it
    // proves hidden all 0s, and those are the columns bamc counts as proven (the same proofs, as
    // complete-vis makes them).
    ShaftCuller shaft(*scene);
    const ReceiverPoints points = receiverPoints(rcv);
    ColumnTracer tracer(*scene, points, cuts);
    uint64_t proven = 0, hidden = 0, counted = 0, columns = 0;
    for (size_t s = 0; s < full.size(); ++s) {
        const SliceRays sr = tracer.prepare(slices.slices[s], cuts.cuts[s]);
        std::vector<uint8_t> pr;
        shaft.prove(sr.rows.data(), sr.rows.size(), sr.lights.data(), full[s].cols, pr);
        for (uint32_t j = 0; j < full[s].cols; ++j) {
            if (!pr[j]) continue;
            ++proven;
            hidden += pr[j] == ShaftCuller::kHidden;
            const bool visible = pr[j] == ShaftCuller::kVisible;
            for (uint32_t i = 0; i < full[s].rows; ++i)
                ASSERT_EQ(full[s].get(i, j), visible) << "slice " << s << " column " << j << " row " << i;
            EXPECT_EQ(bamc[s].refs[j], visible ? SliceVisibility::kColumnOnes : SliceVisibility::kColumnZeros);
        }
        counted += bamc[s].stats.columnsProven;
        columns += full[s].cols;
    }
    EXPECT_EQ(counted, proven);
    EXPECT_GT(proven, columns / 5);
    EXPECT_GT(hidden, columns / 50);
    double mismatch = double(diff) / entries, fraction = double(rays) / entries;
    double rmse = compareImages(fi, bi).rmse;
    std::printf("Cornell 200x150x4, 100k VPLs, 1000 clusters: sample fraction %.4f, mismatch %.6f, RMSE %.6f, columns proven %.4f (hidden %.4f)\n",
                fraction, mismatch, rmse, double(proven) / double(columns), double(hidden) / double(columns));
    EXPECT_LT(mismatch, 0.01);
    EXPECT_LT(fraction, 0.15);
    EXPECT_LT(rmse, 0.005);
}

namespace {

Result completeWith(const Matrix& m, double alpha, bool gauss) {
    return run(m, [&](uint32_t rows, const std::vector<uint8_t>& g, const std::vector<uint32_t>& order, const ColumnOracle& oracle,
                      SliceVisibility& v) {
        if (gauss) completeGauss(rows, g, order, alpha, 1, 0, oracle, v);
        else completeAmc(rows, g, order, alpha, 1, 0, oracle, v);
    });
}

}  // namespace

TEST(Baselines, AmcAndGaussExactAtAlphaOne) {
    std::mt19937 rng(13);
    Matrix m(40, std::vector<uint8_t>(200));
    for (auto& c : m)
        for (auto& x : c) x = rng() & 1;
    for (bool gauss : {false, true}) {
        Result r = completeWith(m, 1.0f, gauss);
        EXPECT_EQ(r.mismatches, 0u) << (gauss ? "gauss" : "amc");
        expectCountersAddUp(r);
    }
}

TEST(Baselines, AmcCompletesARankOneBlockMatrix) {
    const uint32_t rows = 800, cols = 200;
    Matrix m(cols, std::vector<uint8_t>(rows, 0));
    for (uint32_t j = 0; j < cols; ++j)
        if (j % 2)
            for (uint32_t i = 100; i < 500; ++i) m[j][i] = 1;
    Result r = completeWith(m, 0.05f, false);
    EXPECT_EQ(r.mismatches, 0u);
    EXPECT_LT(double(r.v.stats.rays()), 0.1 * rows * cols);
    expectCountersAddUp(r);
}

TEST(Baselines, GaussCompletesXorsOfDistinctColumns) {
    const uint32_t rows = 600, cols = 300;
    std::mt19937 rng(21);
    const Matrix base = runColumns(rows, rng, 4, 5);
    Matrix m;
    for (uint32_t j = 0; j < cols; ++j) {
        std::vector<uint8_t> c(rows, 0);
        for (const auto& b : base)
            if (rng() & 1)
                for (uint32_t i = 0; i < rows; ++i) c[i] ^= b[i];
        if (rng() & 1)
            for (auto& x : c) x = !x;
        m.push_back(c);
    }
    Result r = completeWith(m, 0.1f, true);
    EXPECT_EQ(r.mismatches, 0u);
    EXPECT_LE(r.v.stats.columnsFull, 6u) << "a basis of 4 columns (and the all-ones column) spans them all";
    expectCountersAddUp(r);
}
