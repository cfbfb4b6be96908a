// slice and cluster: partition properties, light tree invariants, representatives drawn by
// intensity, and lightcut images converging to the brute-force reference.
#include <cmath>
#include <cstring>
#include <map>
#include <queue>
#include <random>
#include <set>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "stages/cluster/cluster.h"
#include "stages/combine/combine.h"
#include "stages/complete-vis/complete_vis.h"
#include "stages/lib/cli.h"
#include "stages/lib/pair_rays.h"
#include "stages/receivergen/receivergen.h"
#include "stages/reference/reference.h"
#include "stages/shade/opencl.h"
#include "stages/shade/shade.h"
#include "stages/shade/vsl.h"
#include "stages/slice/slice.h"
#include "stages/vplgen/vplgen.h"

using namespace amc;

namespace {

struct Cornell {
    std::unique_ptr<Scene> scene = loadScene("scenes/cornell-box.gltf");
    VplFile vpls;
    ReceiverFile rcv;
    Cornell(uint64_t count, uint32_t w, uint32_t h, uint32_t spp) {
        gVerbosity = 0;
        VplgenOptions vo;
        vo.count = count;
        vpls = generateVpls(*scene, vo);
        ReceivergenOptions ro;
        ro.width = w;
        ro.height = h;
        ro.spp = spp;
        rcv = generateReceivers(*scene, ro);
    }
    SliceFile slices(uint32_t sliceSize) const {
        SliceOptions so;
        so.size = sliceSize;
        return sliceReceivers(rcv, so);
    }
    CutFile cuts(const SliceFile& slices, uint32_t clusters) const {
        ClusterOptions co;
        co.clusters = clusters;
        return clusterLights(vpls, rcv, slices, co);
    }
    Image lightcut(uint32_t clusters, uint32_t sliceSize = 1000) const {
        SliceFile slices = this->slices(sliceSize);
        CutFile cuts = this->cuts(slices, clusters);
        RadianceFile rad;
        rad.receiversId = rcv.info.id;
        rad.radiance.assign(rcv.receivers.size(), {0, 0, 0});
        CompleteVisOptions full;
        full.method = VisMethod::Full;
        completeVisibility(*scene, rcv, slices, cuts, full,
                           [&](const SliceVisibility& v) { shadeSliceHost(rcv, vpls, cuts, v, rad.radiance); });
        return combineImage(rcv, rad);
    }
    Image reference() const { return combineImage(rcv, renderReference(*scene, vpls, rcv)); }
};

double rmseGamma(const Image& a, const Image& b) { return compareImages(a, b).rmse; }

}  // namespace

TEST(Slice, PartitionSizeAndCoherence) {
    Cornell c(100, 160, 120, 1);
    SliceFile f = c.slices(300);
    std::vector<int> seen(c.rcv.receivers.size(), 0);
    double meanSpread = 0;
    for (const Slice& s : f.slices) {
        ASSERT_LE(s.receivers.size(), 300u);
        ASSERT_FALSE(s.receivers.empty());
        double d = 0;
        for (uint32_t i : s.receivers) {
            seen[i]++;
            const float* p = c.rcv.receivers[i].pos;
            d += std::sqrt(std::pow(p[0] - s.centroid[0], 2) + std::pow(p[1] - s.centroid[1], 2) + std::pow(p[2] - s.centroid[2], 2));
            for (int k = 0; k < 3; ++k) {
                EXPECT_GE(p[k], s.bmin[k]);
                EXPECT_LE(p[k], s.bmax[k]);
            }
        }
        meanSpread += d / s.receivers.size();
    }
    meanSpread /= f.slices.size();
    for (size_t i = 0; i < seen.size(); ++i) {
        bool bg = c.rcv.receivers[i].flags & AMC_RCV_BACKGROUND;
        ASSERT_EQ(seen[i], bg ? 0 : 1) << "receiver " << i;
    }
    // Coherent slices: receivers sit far closer to their centroid than the scene is large
    // (under a tenth of the scene's bounding-sphere diameter).
    EXPECT_LT(meanSpread, 0.1 * 2 * c.rcv.sceneRadius) << "mean distance to the centroid " << meanSpread;
    // Consecutive receivers of a slice are close: the order follows the kd-tree.
    double step = 0;
    size_t steps = 0;
    for (const Slice& s : f.slices)
        for (size_t k = 1; k < s.receivers.size(); ++k) {
            const float* a = c.rcv.receivers[s.receivers[k - 1]].pos;
            const float* b = c.rcv.receivers[s.receivers[k]].pos;
            step += std::sqrt(std::pow(a[0] - b[0], 2) + std::pow(a[1] - b[1], 2) + std::pow(a[2] - b[2], 2));
            ++steps;
        }
    EXPECT_LT(step / steps, 0.5 * meanSpread);
}

// Large ranges of receivers are split in parallel: the slices, their receivers' order and every
// field are the same on one thread and on four.
TEST(Slice, SameOnAnyThreadCount) {
    Cornell c(100, 160, 120, 4);  // 76 800 receivers: ranges above the parallel threshold
    SliceFile one, four;
    {
        tbb::global_control g(tbb::global_control::max_allowed_parallelism, 1);
        one = c.slices(300);
    }
    {
        tbb::global_control g(tbb::global_control::max_allowed_parallelism, 4);
        four = c.slices(300);
    }
    ASSERT_GT(one.slices.size(), 100u);
    ASSERT_EQ(one.slices.size(), four.slices.size());
    for (size_t k = 0; k < one.slices.size(); ++k) {
        const Slice &a = one.slices[k], &b = four.slices[k];
        ASSERT_EQ(a.receivers, b.receivers) << "slice " << k;
        EXPECT_EQ(0, memcmp(a.centroid.data(), b.centroid.data(), sizeof a.centroid)) << "slice " << k;
        EXPECT_EQ(0, memcmp(a.meanNormal.data(), b.meanNormal.data(), sizeof a.meanNormal)) << "slice " << k;
        EXPECT_EQ(0, memcmp(a.bmin.data(), b.bmin.data(), sizeof a.bmin)) << "slice " << k;
        EXPECT_EQ(0, memcmp(a.bmax.data(), b.bmax.data(), sizeof a.bmax)) << "slice " << k;
    }
    EXPECT_EQ(one.info.id, four.info.id);
}

TEST(Cluster, TreeInvariantsAndCutsCoverEveryVpl) {
    Cornell c(5000, 48, 36, 1);
    SliceFile slices = c.slices(200);
    CutFile f = c.cuts(slices, 300);
    ASSERT_EQ(f.nodes.size(), 2 * c.vpls.vpls.size() - 1);
    std::vector<int> inLeaf(c.vpls.vpls.size(), 0);
    for (size_t k = 0; k < f.nodes.size(); ++k) {
        const AmcLightNode& n = f.nodes[k];
        if (n.child0 == AMC_NO_CHILD) {
            ASSERT_EQ(n.vplCount, 1u);
            inLeaf[f.vplOrder[n.firstVpl]]++;
            continue;
        }
        const AmcLightNode& a = f.nodes[n.child0];
        const AmcLightNode& b = f.nodes[n.child1];
        for (int ch = 0; ch < 3; ++ch)
            EXPECT_NEAR(n.intensity[ch], a.intensity[ch] + b.intensity[ch], 1e-5 * n.intensity[ch] + 1e-12);
        EXPECT_EQ(n.vplCount, a.vplCount + b.vplCount);
        EXPECT_EQ(a.firstVpl, n.firstVpl);
        EXPECT_EQ(b.firstVpl, n.firstVpl + a.vplCount);
        // The representative is one of the node's VPLs.
        bool found = false;
        for (uint32_t i = n.firstVpl; i < n.firstVpl + n.vplCount && !found; ++i) found = f.vplOrder[i] == n.representative;
        EXPECT_TRUE(found) << "node " << k;
    }
    for (int x : inLeaf) ASSERT_EQ(x, 1);
    ASSERT_EQ(f.cuts.size(), slices.slices.size());
    for (const auto& cut : f.cuts) {
        EXPECT_EQ(cut.size(), 300u);
        std::vector<int> cover(c.vpls.vpls.size(), 0);
        for (uint32_t id : cut)
            for (uint32_t i = f.nodes[id].firstVpl; i < f.nodes[id].firstVpl + f.nodes[id].vplCount; ++i) cover[f.vplOrder[i]]++;
        for (int x : cover) ASSERT_EQ(x, 1);
    }
}

// The tree's nodes are numbered depth first in pairs (a node's children next to each other, the
// first child's subtree before the second's children), which lets large subtrees be built in
// parallel; the tree is byte for byte the same on one thread and on four.
namespace {
void expectDepthFirstPairs(const LightTree& t, uint32_t node, uint32_t next) {
    const AmcLightNode& n = t.nodes[node];
    if (n.child0 == AMC_NO_CHILD) return;
    ASSERT_EQ(n.child0, next) << "node " << node;
    ASSERT_EQ(n.child1, next + 1) << "node " << node;
    expectDepthFirstPairs(t, n.child0, next + 2);
    expectDepthFirstPairs(t, n.child1, next + 2 * t.nodes[n.child0].vplCount);
}
}  // namespace

TEST(Cluster, TreeNumberedDepthFirstAndTheSameOnAnyThreadCount) {
    Cornell c(40000, 8, 6, 1);  // ten times the VPLs above which subtrees are built in parallel
    LightTree one, four;
    {
        tbb::global_control g(tbb::global_control::max_allowed_parallelism, 1);
        one = buildLightTree(c.vpls.vpls, 0.1f * c.rcv.sceneRadius, 7);
    }
    {
        tbb::global_control g(tbb::global_control::max_allowed_parallelism, 4);
        four = buildLightTree(c.vpls.vpls, 0.1f * c.rcv.sceneRadius, 7);
    }
    ASSERT_EQ(one.nodes.size(), 2 * c.vpls.vpls.size() - 1);
    expectDepthFirstPairs(one, 0, 1);
    ASSERT_EQ(one.nodes.size(), four.nodes.size());
    EXPECT_EQ(0, memcmp(one.nodes.data(), four.nodes.data(), one.nodes.size() * sizeof(AmcLightNode)));
    EXPECT_EQ(one.order, four.order);
}

// The root's representative is VPL j with probability intensity_j / total.
TEST(Cluster, RepresentativeDrawnInProportionToIntensity) {
    std::vector<AmcVpl> vpls(8);
    double total = 0;
    for (int i = 0; i < 8; ++i) {
        memset(&vpls[i], 0, sizeof(AmcVpl));
        vpls[i].kind = AMC_VPL_SURFACE;
        vpls[i].pos[0] = float(i);
        vpls[i].pos[1] = float(i * i % 5);
        vpls[i].normal[2] = 1;
        vpls[i].power[0] = vpls[i].power[1] = vpls[i].power[2] = float(i + 1);
        total += 3 * (i + 1);
    }
    std::vector<int> hits(8, 0);
    const int N = 20000;
    for (int s = 0; s < N; ++s) hits[buildLightTree(vpls, 1.0f, uint64_t(s)).nodes[0].representative]++;
    for (int i = 0; i < 8; ++i) {
        double p = 3 * (i + 1) / total;
        EXPECT_NEAR(hits[i], p * N, 5 * std::sqrt(N * p * (1 - p))) << "VPL " << i;
    }
}

TEST(Cluster, AllClustersEqualsTheReference) {
    Cornell c(2000, 48, 36, 1);
    Image ref = c.reference();
    Image lc = c.lightcut(2000, 300);
    double num = 0, den = 0, worst = 0;
    for (size_t i = 0; i < ref.rgb.size(); ++i) {
        num += std::fabs(lc.rgb[i] - ref.rgb[i]);
        den += std::fabs(ref.rgb[i]);
        worst = std::max(worst, std::fabs(double(lc.rgb[i]) - ref.rgb[i]) / std::max(1e-3, double(ref.rgb[i])));
    }
    EXPECT_LT(num / den, 1e-5) << "relative L1 difference";
    EXPECT_LT(worst, 1e-4) << "worst pixel relative difference";
}

TEST(Cluster, LightcutErrorFallsWithClusters) {
    Cornell c(100000, 64, 48, 1);
    Image ref = c.reference();
    double e250 = rmseGamma(c.lightcut(250), ref), e1000 = rmseGamma(c.lightcut(1000), ref), e4000 = rmseGamma(c.lightcut(4000), ref);
    RecordProperty("rmse_250", std::to_string(e250));
    RecordProperty("rmse_1000", std::to_string(e1000));
    RecordProperty("rmse_4000", std::to_string(e4000));
    EXPECT_GT(e250, e1000);
    EXPECT_GT(e1000, e4000);
    EXPECT_LT(e1000, 0.01);
    std::printf("lightcut RMSE (gamma 1/2.2) against the reference: 250: %.5f, 1000: %.5f, 4000: %.5f\n", e250, e1000, e4000);
}

// --error E: every node left in a cut is a leaf or has a bound below E x the slice's estimate,
// and a smaller E gives larger cuts.
TEST(Cluster, ErrorThresholdCuts) {
    Cornell c(3000, 48, 36, 1);
    SliceFile slices = c.slices(300);
    LightTree tree = buildLightTree(c.vpls.vpls, 0.1f * c.rcv.sceneRadius, 1);
    const ReceiverShapes shapes = receiverShapes(c.rcv);
    for (size_t k = 0; k < slices.slices.size(); ++k) {
        const Slice& s = slices.slices[k];
        float cone = sliceNormalCone(shapes, s);
        ClusterOptions coarse, fine;
        coarse.error = 0.02f;
        fine.error = 0.002f;
        std::vector<uint32_t> a = sliceCut(tree, s, cone, c.vpls.clampDistance, coarse);
        std::vector<uint32_t> b = sliceCut(tree, s, cone, c.vpls.clampDistance, fine);
        EXPECT_LT(a.size(), b.size()) << "slice " << k;
        double est = 0;
        for (uint32_t id : a) est += nodeIlluminationEstimate(tree.nodes[id], s, c.vpls.clampDistance);
        for (uint32_t id : a) {
            const AmcLightNode& n = tree.nodes[id];
            if (n.child0 == AMC_NO_CHILD) continue;
            EXPECT_LT(nodeErrorBound(n, s, cone, c.vpls.clampDistance), 0.02 * est * (1 + 1e-9)) << "slice " << k << " node " << id;
        }
    }
}

// sliceCut's heap and its terms found once per tree give the cut of the plain algorithm: a
// priority queue of nodeErrorBound (the bound of the node itself), refining the largest (ties:
// the lower index) until the cut holds the clusters asked for, or until every bound is below
// E x the slice's estimate; and a tree without its terms gives the same cut.
TEST(Cluster, CutEqualsTheWrittenOutRefinement) {
    Cornell c(3000, 48, 36, 1);
    SliceFile slices = c.slices(300);
    LightTree tree = buildLightTree(c.vpls.vpls, 0.1f * c.rcv.sceneRadius, 1);
    LightTree bare = tree;
    bare.bounds.clear();
    const ReceiverShapes shapes = receiverShapes(c.rcv);
    const float dmin = c.vpls.clampDistance;
    size_t leavesPopped = 0;  // leaves that reached the top of the queue (their own branch)
    auto written = [&](const Slice& s, float cone, const ClusterOptions& o) {
        struct Item {
            double err;
            uint32_t node;
            bool operator<(const Item& b) const { return err < b.err || (err == b.err && node > b.node); }
        };
        std::priority_queue<Item> q;
        std::vector<uint32_t> cut;
        q.push({nodeErrorBound(tree.nodes[0], s, cone, dmin), 0});
        size_t size = 1;
        double est = nodeIlluminationEstimate(tree.nodes[0], s, dmin);
        const size_t cap = o.error > 0 ? tree.nodes.size() : o.clusters;
        while (!q.empty() && size < cap) {
            const Item top = q.top();
            const AmcLightNode& n = tree.nodes[top.node];
            if (o.error > 0 && top.err < o.error * est) break;
            q.pop();
            if (n.child0 == AMC_NO_CHILD) {
                cut.push_back(top.node);
                ++leavesPopped;
                continue;
            }
            est -= nodeIlluminationEstimate(n, s, dmin);
            for (uint32_t ch : {n.child0, n.child1}) {
                q.push({nodeErrorBound(tree.nodes[ch], s, cone, dmin), ch});
                est += nodeIlluminationEstimate(tree.nodes[ch], s, dmin);
            }
            ++size;
        }
        for (; !q.empty(); q.pop()) cut.push_back(q.top().node);
        std::sort(cut.begin(), cut.end());
        return cut;
    };
    for (size_t k = 0; k < slices.slices.size(); ++k) {
        const Slice& s = slices.slices[k];
        const float cone = sliceNormalCone(shapes, s);
        ClusterOptions bySize, byError, all;
        bySize.clusters = 700;
        byError.error = 0.004f;
        all.clusters = 2900;  // nearly every VPL: leaves reach the top of the queue
        for (const ClusterOptions* o : {&bySize, &byError, &all}) {
            const std::vector<uint32_t> want = written(s, cone, *o);
            EXPECT_EQ(sliceCut(tree, s, cone, dmin, *o), want) << "slice " << k;
            EXPECT_EQ(sliceCut(bare, s, cone, dmin, *o), want) << "slice " << k;
        }
    }
    EXPECT_GT(leavesPopped, 0u);
}

// complete-vis sets its shadow rays up 16 at a time in its own vectorized loop: every entry of
// full visibility must equal pairVisible toward the cluster's representative, the one-ray
// Scene::shadowRay path the reference traces.
TEST(CompleteVis, PacketRaysMatchTheSingleRayPath) {
    Cornell c(5000, 48, 36, 1);
    SliceFile slices = c.slices(300);
    CutFile cuts = c.cuts(slices, 200);
    CompleteVisOptions full;
    full.method = VisMethod::Full;
    uint64_t entries = 0, visible = 0, packets = 0;
    VisTiming timing;
    completeVisibility(*c.scene, c.rcv, slices, cuts, full, [&](const SliceVisibility& v) {
        const std::vector<uint32_t>& cut = cuts.cuts[v.slice];
        packets += uint64_t(v.cols) * ((v.rows + 15) / 16);  // a column's rows, 16 to a packet
        for (uint32_t j = 0; j < v.cols; ++j) {
            const AmcVpl& rep = c.vpls.vpls[cuts.nodes[cut[j]].representative];
            for (uint32_t i = 0; i < v.rows; ++i) {
                bool want = pairVisible(*c.scene, c.rcv.receivers[v.receivers[i]], rep);
                ASSERT_EQ(v.get(i, j), want) << "slice " << v.slice << " row " << i << " column " << j;
                ++entries;
                visible += want;
            }
        }
    }, &timing);
    EXPECT_GT(entries, 100000u);
    EXPECT_GT(visible, entries / 4);  // both outcomes occur: the comparison is not vacuous
    EXPECT_LT(visible, entries);
    EXPECT_EQ(timing.calls, packets) << "Embree calls counted";
}

// A trace call of many rows is split into parts the idle threads take (ColumnTracer::kSplitRows):
// one slice of over 3000 rows, full and bamc (with its mask), on 1 and 2 threads. The parts must give
// every entry pairVisible gives, the same packets (Embree calls), the same file on any thread
// count, and thread time in slices no less than the time in trace calls.
TEST(CompleteVis, LargeSliceSplitsItsRaysOverThreads) {
    Cornell c(5000, 80, 60, 1);
    SliceFile slices = c.slices(8192);
    ASSERT_EQ(slices.slices.size(), 1u);
    CutFile cuts = c.cuts(slices, 60);
    const uint32_t rows = uint32_t(slices.slices[0].receivers.size());
    ASSERT_GE(rows, 3 * ColumnTracer::kSplitRows);
    for (VisMethod m : {VisMethod::Full, VisMethod::Bamc}) {
        CompleteVisOptions o;
        o.method = m;
        o.keepMask = true;
        o.bamc.shaft = false;  // (bamc's proofs would leave few columns to trace fully)
        std::vector<SliceVisibility> out[2];
        VisTiming timing[2];
        for (int t = 0; t < 2; ++t) {
            tbb::global_control threads(tbb::global_control::max_allowed_parallelism, size_t(t + 1));
            completeVisibility(*c.scene, c.rcv, slices, cuts, o, [&](const SliceVisibility& v) { out[t].push_back(v); }, &timing[t]);
            ASSERT_EQ(out[t].size(), 1u);
            EXPECT_GT(timing[t].splitCalls, 0u) << methodName(m);
            EXPECT_GE(timing[t].sliceSeconds, timing[t].traceSeconds * (1 - 1e-6)) << methodName(m);
        }
        const SliceVisibility& a = out[0][0];
        const SliceVisibility& b = out[1][0];
        EXPECT_EQ(a.bits, b.bits) << methodName(m);
        EXPECT_EQ(a.mask, b.mask) << methodName(m);
        EXPECT_EQ(a.refs, b.refs) << methodName(m);
        EXPECT_EQ(a.stats.rays(), b.stats.rays()) << methodName(m);
        EXPECT_EQ(timing[0].calls, timing[1].calls) << methodName(m);
        if (m == VisMethod::Full) {
            EXPECT_EQ(timing[1].splitCalls, uint64_t(b.cols));  // every column's call
            EXPECT_EQ(timing[1].calls, uint64_t(b.cols) * ((rows + 15) / 16));
        }
        // Every traced entry (every entry, for full) is what the one-ray path gives.
        const std::vector<uint32_t>& cut = cuts.cuts[0];
        uint64_t checked = 0;
        for (uint32_t j = 0; j < b.cols; ++j) {
            const AmcVpl& rep = c.vpls.vpls[cuts.nodes[cut[j]].representative];
            for (uint32_t i = 0; i < rows; ++i) {
                if (!((b.mask[size_t(j) * b.wordsPerColumn() + i / 64] >> (i % 64)) & 1u)) continue;
                ASSERT_EQ(b.get(i, j), pairVisible(*c.scene, c.rcv.receivers[b.receivers[i]], rep))
                    << methodName(m) << " row " << i << " column " << j;
                ++checked;
            }
        }
        EXPECT_GT(checked, uint64_t(2 * ColumnTracer::kSplitRows)) << methodName(m);
    }
}

// bamc's packets gather their rows (AVX-512 where the CPU has it): both paths must give every
// row's six floats, bit for bit, in lane order, for any rows (repeats included).
TEST(CompleteVis, RowGatherPathsGiveTheRowsFloats) {
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(-1e3f, 1e3f);
    std::vector<ReceiverPoint> rows(37);
    for (ReceiverPoint& r : rows)
        for (int c = 0; c < 3; ++c) r.pos[c] = u(rng), r.geomNormal[c] = u(rng);
    rows[5].pos[1] = -0.0f, rows[6].geomNormal[2] = 1e-40f;  // signed zero, subnormal
    bool vectorRan = false;
    for (int t = 0; t < 200; ++t) {
        uint32_t idx[16];
        for (uint32_t& i : idx) i = uint32_t(rng() % rows.size());
        if (t == 0) idx[15] = uint32_t(rows.size() - 1);  // the last row: no read past the array
        float scalar[96], vector[96];
        ASSERT_TRUE(gatherRows16(rows.data(), idx, scalar, false));
        for (int k = 0; k < 16; ++k)
            for (int c = 0; c < 3; ++c) {
                ASSERT_EQ(memcmp(&scalar[c * 16 + k], &rows[idx[k]].pos[c], 4), 0) << "lane " << k;
                ASSERT_EQ(memcmp(&scalar[(3 + c) * 16 + k], &rows[idx[k]].geomNormal[c], 4), 0) << "lane " << k;
            }
        if (gatherRows16(rows.data(), idx, vector, true)) {
            vectorRan = true;
            ASSERT_EQ(memcmp(scalar, vector, sizeof scalar), 0) << "try " << t;
        }
    }
    if (!vectorRan) GTEST_SKIP() << "no AVX-512 on this CPU: the scalar path alone checked";
}

// The lanes kernel reads visibility row by row: the 64 x 64 block transpose of the file's
// column-major bits, on sizes that leave partial blocks both ways; of every column, and of the
// columns some row sees (visibleColumns), which are all it takes.
TEST(Shade, RowMajorBitsAreTheTranspose) {
    std::mt19937 rng(23);
    for (auto [rows, cols] : {std::pair<uint32_t, uint32_t>{150, 130}, {64, 64}, {1, 200}, {1000, 17}}) {
        SliceVisibility v;
        v.resize(rows, cols, false);
        for (uint32_t i = 0; i < rows; ++i)
            for (uint32_t j = 0; j < cols; ++j) v.set(i, j, rng() & 1);
        std::vector<uint64_t> out = {42};  // appended after what is there
        std::vector<uint32_t> every(cols);
        for (uint32_t j = 0; j < cols; ++j) every[j] = j;
        appendRowMajorBits(v, every, out);
        const uint32_t Wr = (cols + 63) / 64;
        ASSERT_EQ(out.size(), 1 + size_t(rows) * Wr);
        EXPECT_EQ(out[0], 42u);
        for (uint32_t i = 0; i < rows; ++i)
            for (uint32_t j = 0; j < Wr * 64; ++j) {
                bool bit = (out[1 + size_t(i) * Wr + j / 64] >> (j % 64)) & 1;
                ASSERT_EQ(bit, j < cols && v.get(i, j)) << rows << " x " << cols << ": row " << i << " column " << j;
            }
        // Every third column hidden from every row, and the first one: visibleColumns leaves them
        // out (the last row's bit alone keeps a column), and the subset's bits are its columns'.
        for (uint32_t j = 0; j < cols; ++j)
            for (uint32_t i = 0; i < rows; ++i) v.set(i, j, j % 3 == 0 ? false : j % 3 == 1 ? i == rows - 1 : v.get(i, j) || i == 0);
        const std::vector<uint32_t> kept = visibleColumns(v);
        std::vector<uint32_t> expected;
        for (uint32_t j = 0; j < cols; ++j)
            if (j % 3) expected.push_back(j);
        EXPECT_EQ(kept, expected) << rows << " x " << cols;
        std::vector<uint64_t> sub;
        appendRowMajorBits(v, kept, sub);
        const uint32_t Wk = uint32_t(kept.size() + 63) / 64;
        ASSERT_EQ(sub.size(), size_t(rows) * Wk);
        for (uint32_t i = 0; i < rows; ++i)
            for (uint32_t k = 0; k < Wk * 64; ++k) {
                bool bit = (sub[size_t(i) * Wk + k / 64] >> (k % 64)) & 1;
                ASSERT_EQ(bit, k < kept.size() && v.get(i, kept[k])) << rows << " x " << cols << ": row " << i << " kept column " << k;
            }
    }
}

// A slice too large for one launch is shaded in parts of whole 64-row blocks (sliceRows), each
// given the columns its whole slice sees: its receivers get, to the byte, the sums the whole
// slice gives them, where a part's own visible columns (fewer, here) would move clusters between
// lanes and change the float rounding.
TEST(Shade, PartsOfASliceShadeItsVisibleColumnsAsTheWholeSlice) {
    Cornell c(5000, 64, 48, 1);
    SliceFile slices = c.slices(100000);  // one slice
    CutFile cuts = c.cuts(slices, 300);
    std::vector<SliceVisibility> all;
    completeVisibility(*c.scene, c.rcv, slices, cuts, CompleteVisOptions{}, [&](const SliceVisibility& v) { all.push_back(v); });
    ASSERT_EQ(all.size(), 1u);
    const SliceVisibility& whole = all[0];
    const std::vector<uint32_t> columns = visibleColumns(whole);
    ASSERT_GT(whole.rows, 1024u);
    SliceVisibility a = sliceRows(whole, 0, 64), b = sliceRows(whole, 64, whole.rows - 64);
    EXPECT_LT(visibleColumns(a).size(), columns.size()) << "a part alone sees fewer columns: the test has something to show";
    for (const std::vector<float>& radius : {std::vector<float>{}, vslRadii(c.vpls)}) {
        ClShader cl("", ClKernel::Lanes);
        std::vector<std::array<float, 3>> one(c.rcv.receivers.size(), {0, 0, 0}), parts = one;
        cl.shade(c.rcv, c.vpls, cuts, all, one, radius);
        cl.submit(c.rcv, c.vpls, cuts, {a}, parts, radius, "", {columns});
        cl.submit(c.rcv, c.vpls, cuts, {b}, parts, radius, "", {columns});
        cl.wait();
        EXPECT_EQ(0, memcmp(one.data(), parts.data(), one.size() * sizeof one[0])) << (radius.empty() ? "point" : "VSL");
        EXPECT_THROW(cl.submit(c.rcv, c.vpls, cuts, {a, b}, parts, radius, "", {columns}), std::logic_error);
    }
}

// Both OpenCL kernels (on PoCL's CPU device here) and the C++ path agree on every receiver:
// shadeRows, one cluster per step, and shadeLanes (shadeLanesVsl with virtual spherical
// lights), 16 clusters per step in vector types. 500
// clusters per slice leave a partial last step of lanes; some VPLs are turned into point and
// spot lights so that every emission mode of the lanes kernel is exercised.
TEST(Shade, OpenClKernelsAgreeWithHost) {
    Cornell c(20000, 64, 48, 1);
    size_t points = 0, spots = 0;
    for (size_t k = 0; k < c.vpls.vpls.size(); ++k) {
        AmcVpl& v = c.vpls.vpls[k];
        if (v.kind != AMC_VPL_SURFACE) continue;
        if (k % 7 == 0) {
            v.kind = AMC_VPL_POINT;
            ++points;
        } else if (k % 11 == 0) {
            v.kind = AMC_VPL_SPOT;  // the cone around the surface normal
            v.cosInner = 0.9f;
            v.cosOuter = 0.5f;
            ++spots;
        }
    }
    ASSERT_GT(points, 100u);
    ASSERT_GT(spots, 100u);
    SliceFile slices = c.slices(400);
    CutFile cuts = c.cuts(slices, 500);
    std::vector<SliceVisibility> all;
    completeVisibility(*c.scene, c.rcv, slices, cuts, CompleteVisOptions{}, [&](const SliceVisibility& v) { all.push_back(v); });
    // Point VPLs, then virtual spherical lights (shadeRows and shadeLanesVsl; the point and spot
    // lights stay points).
    const std::vector<float> radii = vslRadii(c.vpls);
    for (const std::vector<float>& radius : {std::vector<float>{}, radii}) {
        const bool vsl = !radius.empty();
        std::vector<std::array<float, 3>> host(c.rcv.receivers.size(), {0, 0, 0});
        for (const auto& v : all) shadeSliceHost(c.rcv, c.vpls, cuts, v, host, radius);
        size_t lit = 0;
        for (const auto& h : host)
            for (int ch = 0; ch < 3; ++ch) lit += h[ch] > 0;
        EXPECT_GT(lit, host.size());  // most receivers are lit: the comparison is not vacuous
        for (ClKernel kernel : {ClKernel::Rows, ClKernel::Lanes}) {
            ClShader cl("", kernel);
            EXPECT_STREQ(cl.kernelName(vsl), kernel == ClKernel::Rows ? "shadeRows" : vsl ? "shadeLanesVsl" : "shadeLanes");
            // Two launches of several slices each, as shade batches them: one after the other, or
            // the second submitted while the first runs (and the batches gone before the wait).
            std::vector<std::array<float, 3>> dev(c.rcv.receivers.size(), {0, 0, 0});
            std::vector<SliceVisibility> first(all.begin(), all.begin() + all.size() / 2), second(all.begin() + all.size() / 2, all.end());
            if (kernel == ClKernel::Rows) {
                cl.shade(c.rcv, c.vpls, cuts, first, dev, radius);
                cl.shade(c.rcv, c.vpls, cuts, second, dev, radius);
            } else {
                cl.submit(c.rcv, c.vpls, cuts, first, dev, radius);
                first.clear();
                cl.submit(c.rcv, c.vpls, cuts, second, dev, radius);
                second.clear();
                cl.wait();
            }
            EXPECT_EQ(cl.stats().launches, 2u);
            // Both kernels leave out the columns hidden from a whole slice (bamc's proven and
            // constant columns of 0s: here 170 of 4500).
            uint64_t columns = 0, visible = 0;
            for (const auto& v : all) columns += v.cols, visible += visibleColumns(v).size();
            EXPECT_EQ(cl.stats().columns, columns);
            EXPECT_EQ(cl.stats().columnsShaded, visible);
            EXPECT_LT(visible + 100, columns) << "the comparison covers slices with hidden columns left out";
            for (size_t i = 0; i < host.size(); ++i)
                for (int ch = 0; ch < 3; ++ch)
                    ASSERT_NEAR(dev[i][ch], host[i][ch], 1e-4 * std::max(host[i][ch], 1e-3f))
                        << cl.kernelName(vsl) << ", receiver " << i << " channel " << ch;
        }
    }
    // The PoCL device is a CPU: the automatic choice is the lanes kernel.
    EXPECT_STREQ(ClShader("").kernelName(false), "shadeLanes");
}
