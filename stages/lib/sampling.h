// Random numbers and sampling helpers. Every random decision draws from an Rng keyed by
// (seed, stream), with a stream per path, pixel or slice, so results never depend on how work
// is split over threads.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace amc {

constexpr uint64_t kSplitMixGamma = 0x9e3779b97f4a7c15ull;  // SplitMix64's increment
inline uint64_t splitmix64(uint64_t x) {
    x += kSplitMixGamma;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

// PCG32 (O'Neill 2014): small state, good statistics, cheap to create per stream.
class Rng {
public:
    Rng(uint64_t seed, uint64_t stream) {
        state_ = 0;
        inc_ = (splitmix64(stream ^ 0x5851f42d4c957f2dull) << 1) | 1u;
        next();
        state_ += splitmix64(seed);
        next();
    }
    uint32_t next() {
        uint64_t old = state_;
        state_ = old * 6364136223846793005ull + inc_;
        uint32_t x = uint32_t(((old >> 18u) ^ old) >> 27u);
        uint32_t r = uint32_t(old >> 59u);
        return (x >> r) | (x << ((32 - r) & 31));
    }
    float uniform() { return float(next() >> 8) * (1.0f / 16777216.0f); }  // [0, 1)
    uint32_t below(uint32_t n) { return uint32_t((uint64_t(next()) * n) >> 32); }

private:
    uint64_t state_, inc_;
};

// SplitMix64's stream (Steele, Lea and Flood 2014; passes BigCrush) read as 32-bit numbers,
// 16 at a time: value n depends on n alone (the finalizer of key + (n + 1) x gamma), so a block
// is computed lane-parallel where a recurrence such as PCG makes every draw wait on the last.
// The vector and scalar paths give the same numbers. Keyed by (seed, stream) like Rng.
class BlockRng {
public:
    BlockRng(uint64_t seed, uint64_t stream) : state_(splitmix64(seed) ^ splitmix64(stream ^ 0x5851f42d4c957f2dull)) {}
    // The next 16 numbers (the low then the high half of 8 of the stream's 64-bit values).
    void block(uint32_t* out);
    uint32_t next() {
        if (used_ == 16) {
            block(buf_);
            used_ = 0;
        }
        return buf_[used_++];
    }
    float uniform() { return float(next() >> 8) * (1.0f / 16777216.0f); }  // [0, 1)
    uint32_t below(uint32_t n) { return below(next(), n); }
    // x in [0, 2^32) scaled to [0, n): the high half of x n.
    static uint32_t below(uint32_t x, uint32_t n) { return uint32_t((uint64_t(x) * n) >> 32); }

private:
    uint64_t state_;
    uint32_t buf_[16] = {};
    uint32_t used_ = 16;
};

// A discrete distribution over weights, sampled by inversion of the CDF.
class Distribution1D {
public:
    explicit Distribution1D(const std::vector<double>& w = {}) : cdf_(w.size() + 1, 0.0) {
        for (size_t i = 0; i < w.size(); ++i) cdf_[i + 1] = cdf_[i] + std::max(0.0, w[i]);
        total_ = cdf_.back();
    }
    double total() const { return total_; }
    size_t size() const { return cdf_.size() - 1; }
    double pmf(size_t i) const { return total_ > 0 ? (cdf_[i + 1] - cdf_[i]) / total_ : 0.0; }
    size_t sample(float u) const {
        double t = double(u) * total_;
        size_t lo = 0, hi = size();
        while (hi - lo > 1) {
            size_t mid = (lo + hi) / 2;
            if (cdf_[mid] <= t) lo = mid;
            else hi = mid;
        }
        while (lo + 1 < size() && cdf_[lo + 1] == cdf_[lo]) ++lo;  // never a zero-weight entry
        return lo;
    }

private:
    std::vector<double> cdf_;
    double total_ = 0;
};

inline glm::vec3 frameToWorld(glm::vec3 local, glm::vec3 n) {
    float s = n.z >= 0.0f ? 1.0f : -1.0f;
    float a = -1.0f / (s + n.z);
    float b = n.x * n.y * a;
    glm::vec3 t(1.0f + s * n.x * n.x * a, s * b, -s * n.x), bt(b, s + n.y * n.y * a, -n.y);
    return local.x * t + local.y * bt + local.z * n;
}

inline glm::vec3 sampleCosineHemisphere(glm::vec3 n, float u1, float u2) {
    float r = std::sqrt(u1), phi = 6.28318530718f * u2;
    return frameToWorld(glm::vec3(r * std::cos(phi), r * std::sin(phi), std::sqrt(std::max(0.0f, 1.0f - u1))), n);
}

inline glm::vec3 sampleUniformSphere(float u1, float u2) {
    float z = 1.0f - 2.0f * u1, r = std::sqrt(std::max(0.0f, 1.0f - z * z)), phi = 6.28318530718f * u2;
    return glm::vec3(r * std::cos(phi), r * std::sin(phi), z);
}

// Uniform on the unit disc.
inline glm::vec2 sampleUniformDisc(float u1, float u2) {
    float r = std::sqrt(u1), phi = 6.28318530718f * u2;
    return glm::vec2(r * std::cos(phi), r * std::sin(phi));
}

// Uniform within the cone of directions whose cosine to axis is at least cosMax.
inline glm::vec3 sampleUniformCone(glm::vec3 axis, float cosMax, float u1, float u2) {
    float c = 1.0f - u1 * (1.0f - cosMax), s = std::sqrt(std::max(0.0f, 1.0f - c * c)), phi = 6.28318530718f * u2;
    return frameToWorld(glm::vec3(s * std::cos(phi), s * std::sin(phi), c), axis);
}

// Uniform point on a triangle: barycentrics (b1, b2) of vertices 1 and 2.
inline glm::vec2 sampleTriangle(float u1, float u2) {
    float s = std::sqrt(u1);
    return glm::vec2(s * (1.0f - u2), s * u2);
}

inline float luminance(glm::vec3 c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

}  // namespace amc
