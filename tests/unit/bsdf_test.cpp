// The shared BSDF (kernels/bsdf.h): energy bound, reciprocity, and a sampler whose draws
// follow the pdf it reports.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "stages/lib/bsdf_host.h"
#include "stages/lib/sampling.h"

using namespace amc;

namespace {

AmcV3 dirFromCos(float c, float phi) {
    float s = std::sqrt(std::max(0.0f, 1.0f - c * c));
    return amcV3(s * std::cos(phi), s * std::sin(phi), c);
}

}  // namespace

// White furnace of the BSDF alone: the hemispherical reflectance int f cos dw, estimated with
// the BSDF's own importance sampling (low variance even for sharp lobes), stays at or below 1.
TEST(Bsdf, WhiteFurnaceNeverAboveOne) {
    const AmcV3 n = amcV3(0, 0, 1);
    Rng rng(7, 0);
    for (float metallic : {0.0f, 0.5f, 1.0f})
        for (float roughness : {0.02f, 0.1f, 0.3f, 0.6f, 1.0f})
            for (float co : {1.0f, 0.8f, 0.5f, 0.2f, 0.05f}) {
                AmcMaterial m = makeMaterial(glm::vec3(1.0f), roughness, metallic, 1.0f);
                AmcV3 wo = dirFromCos(co, 0.3f);
                const int N = 40000;
                double sum = 0, sum2 = 0;
                for (int i = 0; i < N; ++i) {
                    AmcV3 wi;
                    float pdf = amcBsdfSample(m, n, wo, rng.uniform(), rng.uniform(), rng.uniform(), &wi);
                    double w = 0;
                    if (pdf > 0) w = amcBsdfEval(m, n, wi, wo).x * amcDot(n, wi) / pdf;
                    sum += w;
                    sum2 += w * w;
                }
                double mean = sum / N, se = std::sqrt(std::max(0.0, sum2 / N - mean * mean) / N);
                EXPECT_LE(mean, 1.0 + 4 * se + 2e-3) << "metallic " << metallic << " roughness " << roughness << " cos " << co;
                EXPECT_GT(mean, 0.2) << "reflectance implausibly low: metallic " << metallic << " roughness " << roughness;
            }
}

TEST(Bsdf, PureLambertWithoutSpecularReflectsItsAlbedo) {
    // ks = 0 (KHR_materials_specular specularFactor 0): f = albedo / pi exactly.
    AmcMaterial m = makeMaterial(glm::vec3(0.5f), 1.0f, 0.0f, 0.0f);
    AmcV3 n = amcV3(0, 0, 1);
    for (float ci : {1.0f, 0.5f, 0.1f})
        for (float co : {0.9f, 0.3f}) {
            AmcV3 f = amcBsdfEval(m, n, dirFromCos(ci, 1.0f), dirFromCos(co, 2.5f));
            EXPECT_NEAR(f.x, 0.5f / AMC_PI, 1e-7f);
        }
}

TEST(Bsdf, Reciprocity) {
    Rng rng(3, 1);
    AmcV3 n = amcV3(0, 0, 1);
    for (int i = 0; i < 2000; ++i) {
        AmcMaterial m = makeMaterial(glm::vec3(rng.uniform(), rng.uniform(), rng.uniform()), rng.uniform(), rng.uniform(), rng.uniform());
        AmcV3 a = dirFromCos(rng.uniform(), 6.283f * rng.uniform()), b = dirFromCos(rng.uniform(), 6.283f * rng.uniform());
        AmcV3 f1 = amcBsdfEval(m, n, a, b), f2 = amcBsdfEval(m, n, b, a);
        EXPECT_NEAR(f1.x, f2.x, 1e-5f * std::max(1.0f, std::fabs(f1.x)));
        EXPECT_NEAR(f1.y, f2.y, 1e-5f * std::max(1.0f, std::fabs(f1.y)));
        EXPECT_NEAR(f1.z, f2.z, 1e-5f * std::max(1.0f, std::fabs(f1.z)));
    }
}

TEST(Bsdf, BelowTheSurfaceIsZero) {
    AmcMaterial m = makeMaterial(glm::vec3(0.8f), 0.5f, 0.0f, 1.0f);
    AmcV3 n = amcV3(0, 0, 1);
    AmcV3 up = dirFromCos(0.5f, 0), down = dirFromCos(-0.5f, 1);
    EXPECT_EQ(amcBsdfEval(m, n, up, down).x, 0.0f);
    EXPECT_EQ(amcBsdfEval(m, n, down, up).x, 0.0f);
    EXPECT_EQ(amcBsdfPdf(m, n, down, up), 0.0f);
}

// The sampler's draws land in each bin of (cos theta, phi) as often as the integral of the
// pdf over that bin predicts (a chi-square-like check, bin by bin within 5 sigma).
TEST(Bsdf, SamplingFollowsItsPdf) {
    const AmcV3 n = amcV3(0, 0, 1);
    const int NC = 16, NP = 8, N = 400000;
    for (float roughness : {0.15f, 0.5f, 1.0f})
        for (float metallic : {0.0f, 1.0f}) {
            AmcMaterial m = makeMaterial(glm::vec3(0.7f, 0.5f, 0.3f), roughness, metallic, 1.0f);
            AmcV3 wo = dirFromCos(0.6f, 0.0f);
            std::vector<double> counts(NC * NP, 0.0), expected(NC * NP, 0.0);
            Rng rng(11, uint64_t(roughness * 100 + metallic));
            for (int i = 0; i < N; ++i) {
                AmcV3 wi;
                float pdf = amcBsdfSample(m, n, wo, rng.uniform(), rng.uniform(), rng.uniform(), &wi);
                if (pdf <= 0) continue;
                EXPECT_NEAR(pdf, amcBsdfPdf(m, n, wi, wo), 1e-4f * pdf);
                int ic = std::min(NC - 1, int(wi.z * NC));
                float phi = std::atan2(wi.y, wi.x);
                if (phi < 0) phi += 2 * AMC_PI;
                int ip = std::min(NP - 1, int(phi / (2 * AMC_PI) * NP));
                counts[ic * NP + ip] += 1;
            }
            // Integrate the pdf over each bin (d omega = d cos d phi) on a fine midpoint grid.
            const int S = 24;
            double total = 0;
            for (int ic = 0; ic < NC; ++ic)
                for (int ip = 0; ip < NP; ++ip) {
                    double acc = 0;
                    for (int a = 0; a < S; ++a)
                        for (int b = 0; b < S; ++b) {
                            float c = (ic + (a + 0.5f) / S) / NC, ph = 2 * AMC_PI * (ip + (b + 0.5f) / S) / NP;
                            acc += amcBsdfPdf(m, n, dirFromCos(c, ph), wo);
                        }
                    double binArea = (1.0 / NC) * (2 * AMC_PI / NP);
                    expected[ic * NP + ip] = acc / (S * S) * binArea * N;
                    total += expected[ic * NP + ip];
                }
            EXPECT_LE(total, N * 1.01) << "pdf integrates above 1";
            for (int k = 0; k < NC * NP; ++k) {
                double e = expected[k], c = counts[k];
                // Midpoint integration of a peaked pdf has its own error: allow 3 % of the bin besides the noise.
                EXPECT_NEAR(c, e, 5 * std::sqrt(e + 1) + 0.03 * e)
                    << "bin " << k << " roughness " << roughness << " metallic " << metallic;
            }
        }
}

TEST(Sampling, DiscreteDistributionMatchesWeights) {
    Distribution1D d({1.0, 0.0, 3.0, 6.0});
    EXPECT_DOUBLE_EQ(d.pmf(0), 0.1);
    EXPECT_DOUBLE_EQ(d.pmf(1), 0.0);
    std::vector<int> h(4, 0);
    Rng rng(5, 5);
    const int N = 200000;
    for (int i = 0; i < N; ++i) h[d.sample(rng.uniform())]++;
    EXPECT_EQ(h[1], 0);
    for (int k : {0, 2, 3}) EXPECT_NEAR(h[k], d.pmf(k) * N, 5 * std::sqrt(d.pmf(k) * N));
}
