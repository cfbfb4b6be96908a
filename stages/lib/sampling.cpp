#include "sampling.h"

namespace amc {

namespace {

// 8 of the stream's 64-bit values as 16 numbers. A loop the compiler vectorizes, cloned for
// AVX-512 and AVX2 and picked at run time; integer operations only, so every path agrees.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
void splitmixBlock(uint64_t state, uint32_t* out) {
    uint64_t z[8];
    for (int k = 0; k < 8; ++k) z[k] = splitmix64(state + uint64_t(k) * kSplitMixGamma);
    for (int k = 0; k < 8; ++k) out[2 * k] = uint32_t(z[k]), out[2 * k + 1] = uint32_t(z[k] >> 32);
}

}  // namespace

void BlockRng::block(uint32_t* out) {
    splitmixBlock(state_, out);
    state_ += 8 * kSplitMixGamma;
}

}  // namespace amc
