// The instruction sets the CPU has, for the vector paths a stage picks once at start (each gives
// its scalar path's answers bit for bit). Where the compiler or CPU is another, all false: the
// scalar paths run.
#pragma once

namespace amc {

struct CpuFeatures {
    bool avx512f = false, avx512vl = false, avx512bw = false, avx512vbmi2 = false;
};

inline CpuFeatures cpuFeatures() {
    CpuFeatures f;
#if defined(__GNUC__) && defined(__x86_64__)
    __builtin_cpu_init();
    f.avx512f = __builtin_cpu_supports("avx512f");
    f.avx512vl = __builtin_cpu_supports("avx512vl");
    f.avx512bw = __builtin_cpu_supports("avx512bw");
    f.avx512vbmi2 = __builtin_cpu_supports("avx512vbmi2");
#endif
    return f;
}

}  // namespace amc
