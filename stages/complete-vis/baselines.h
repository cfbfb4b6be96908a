// The completion methods the paper compares BAMC with (Fig. 11-12): correct first, fast second.
#pragma once

#include "bamc.h"

namespace amc {

// Algorithm 1: real-valued Adaptive Matrix Completion on +-1 visibility. Omega: ceil(alpha x rows)
// uniform rows, redrawn whenever a column joins the basis Q. A column whose sampled entries lie in
// the range of Q_Omega (relative residual below 1e-6, through Eigen's complete orthogonal
// decomposition, i.e. Q Q_Omega^+) is reconstructed as Q Q_Omega^+ M_Omega and thresholded at 0;
// otherwise it is traced fully and joins Q.
void completeAmc(uint32_t rows, const std::vector<uint8_t>& groups, const std::vector<uint32_t>& order, double alpha,
                 uint64_t seed, uint64_t stream, const ColumnOracle& oracle, SliceVisibility& v);

// Boolean Gauss-Jordan completion (paper sec. 5.6): the same loop over GF(2). The basis holds the
// all-ones column and the fully traced columns; a column whose sampled entries are an XOR of basis
// columns on Omega (found by Gauss-Jordan elimination) is that XOR everywhere.
void completeGauss(uint32_t rows, const std::vector<uint8_t>& groups, const std::vector<uint32_t>& order, double alpha,
                   uint64_t seed, uint64_t stream, const ColumnOracle& oracle, SliceVisibility& v);

}  // namespace amc
