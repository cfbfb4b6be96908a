// Boolean Adaptive Matrix Completion of one slice's visibility matrix (paper sec. 4.4-4.5,
// Algorithms 2-4; DESIGN.md sec. 4).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

#include "../../formats/files.h"

namespace amc {

struct BamcOptions {
    double alpha = 0.025;  // initial row sample rate
    double beta = 0.025;   // verification rate, and the step alpha grows by on a failure
    double omega = 0.4;    // the most alpha grows to
    // The fewest rows a column samples, and the fewest it verifies when beta > 0 (every row left,
    // in a slice with fewer): ceil(alpha x rows) and ceil(beta x rows) are 1 or 2 in a slice of
    // under 80 rows, far too few to tell columns apart. 0: the rates alone (the paper, whose
    // slices of 1000 rows sample 25).
    uint32_t minRows = 8;
    bool importance = true;  // Algorithm 3 row distribution; false: uniform rows
    bool adaptive = true;    // raise alpha on a failed verification; false: static rate
    bool decay = true;       // adaptive, and lower alpha by beta/8 after each verified match (not below its start)
    bool nearestMatch = true;   // among several matches take the basis column whose light is nearest
                                // (positions given); false: one at random, as the paper does
    bool otherGroups = true;  // when no basis column of the column's group matches and its sampled entries are
                              // not all equal (those take the constant column), match the slice's other groups'
                              // basis columns; false: the paper
    bool constantColumn = true;  // when no basis column matches (the group's first column included),
                                 // match the constant column (every entry 1, or every 0); false: the paper
    bool shaft = true;  // columns the shaft test proves visible or hidden (shaft.h) are all 1s or all 0s, with no ray traced;
                        // false: the paper (complete-vis applies it; completeBamc takes the proofs)
    // Once at least kTraceRestAfter of a slice's columns were completed (proven ones not counted)
    // and at least this share of them was traced fully, the slice's other columns are traced
    // fully straight away: no samples, no matching, no basis to keep (a slice whose columns
    // hardly ever match, where bamc's draws and bookkeeping cost more than the few rays a match
    // saves). The slice's final alpha is then 1. 0: never (the paper).
    double traceRest = 0.9;
    static constexpr uint32_t kTraceRestAfter = 64;
};

// What is known of a column before any ray (complete-vis's shaft test, shaft.h): nothing, every
// entry 1, or every entry 0.
enum ColumnProof : uint8_t { kNotProven = 0, kProvenVisible = 1, kProvenHidden = 2 };

// Traces entries of one column: out[k] = V(rows[k], col), 1 when visible.
using ColumnOracle = std::function<void(uint32_t col, const uint32_t* rows, size_t n, uint8_t* out)>;
// Traces every row of one column, in row order: out[i] = V(i, col). What the oracle gives for
// rows 0, 1, ..., rows - 1, entry for entry (complete-vis: from the slice's coordinate arrays, as
// full visibility traces, instead of gathering each packet's rows).
using WholeColumnOracle = std::function<void(uint32_t col, uint8_t* out)>;

// Completes a rows x cols matrix. groups[j] is column j's group (octant); order[] lists the
// columns brightest first (each group is processed in this order). Fills v.bits, v.stats and,
// when v.mask is sized, the traced entries. rng draws from (seed, slice).
// positions: each column's light position (used by nearestMatch; may be empty otherwise).
// proven: each column's ColumnProof; a proven column is set with no ray traced and counted in
// stats.columnsProven, whether or not order lists it. Empty: none proven.
// whole: traces the columns a slice traces fully once it gave up completing (--trace-rest),
// every row of each; null: the oracle, for rows 0, 1, ..., rows - 1.
void completeBamc(uint32_t rows, uint32_t cols, const std::vector<uint8_t>& groups, const std::vector<uint32_t>& order,
                  const BamcOptions& o, uint64_t seed, uint64_t stream, const ColumnOracle& oracle, SliceVisibility& v,
                  const std::vector<std::array<float, 3>>& positions = {}, const std::vector<uint8_t>& proven = {},
                  const WholeColumnOracle* whole = nullptr);

// Rows a rate asks for: ceil(rate x rows), at most rows. A product a rounding error above an
// integer counts as that integer (0.07 x 100 is 7.000000000000001 in binary: 7 rows, not 8).
inline uint32_t rowsAtRate(double rate, uint32_t rows) {
    const double x = rate * rows;
    return uint32_t(std::min<double>(rows, std::ceil(x - 1e-9 * x)));
}

// A fully sampled column's rows left to trace: those not set in traced (row i at bit i % 64 of
// traced[i / 64], ceil(rows / 64) words, bits past the last row ignored), in row order, into out,
// which must have room for rows + 16 (the vector path stores 16 at a time); returns how many.
// vector: the AVX-512 path, false where the CPU has not got it (nothing written then, 0 returned).
size_t untracedRows(const uint64_t* traced, uint32_t rows, uint32_t* out, bool vector);
// Their traced values (values[k] for the k-th untraced row, untraced[k]; n of them) into col (one
// byte per row), the traced rows' bytes left as they are. vector: the AVX-512 path (VBMI2), false
// where the CPU has not got it (nothing written then, false returned).
bool fillUntraced(const uint64_t* traced, uint32_t rows, const uint32_t* untraced, size_t n, const uint8_t* values, uint8_t* col,
                  bool vector);

class BlockRng;
// Algorithm 3's row distribution d, held as the mixture it is: the initial uniform weight 1/rows
// per row and one component per fully sampled column, each of total weight 1 (each run of equal
// consecutive values gets 1/runs, spread evenly over its rows; eq. 5-6). The uniform part is
// component 0, a single run of every row. Draws rows in proportion to d without replacement
// (Algorithm 2's "sample Omega from d") in O(1) a draw and with nothing to rebuild when a column
// is added: a component uniformly, a run of it uniformly, a row of the run uniformly, 16
// candidates at a time from three blocks of random numbers (no draw waits on the one before).
// Rows already taken are rejected, which gives the law of successive draws in proportion to the
// weight left; when rejections pile up (most of the weight taken), the rest is drawn from the
// remaining rows' explicit weights.
class RowDistribution {
public:
    explicit RowDistribution(uint32_t rows = 0) { reset(rows); }
    void reset(uint32_t rows);
    void addColumn(const std::vector<uint8_t>& column);  // column.size() == rows
    // The same, from the column's bits: row i at bit i % 64 of bits[i / 64], ceil(rows / 64)
    // words (bits past the last row ignored). A word at a time: its runs are where the bits change.
    void addColumnBits(const uint64_t* bits);
    std::vector<double> weights() const;                 // d, explicitly
    // k distinct rows (rows with taken[i] == stamp are never drawn; drawn rows are marked), in
    // the order drawn (not sorted: the order of the rays does not change any result).
    void draw(uint32_t k, BlockRng& rng, std::vector<uint32_t>& taken, uint32_t stamp, std::vector<uint32_t>& out) const;
    uint32_t rows() const { return rows_; }
    struct Span {
        uint32_t first, count;  // a run: its first row and rows; a component: its first run and runs
    };
private:
    uint32_t rows_ = 0;
    std::vector<Span> runs_;        // every component's runs, one after the other
    std::vector<Span> components_;  // component 0 the uniform part, then one per column
};

}  // namespace amc
