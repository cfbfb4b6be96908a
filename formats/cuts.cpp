#include "records.h"

namespace amc {

constexpr uint32_t kTreeChunk = fourcc("TREE"), kOrderChunk = fourcc("VORD"), kCutChunk = fourcc("CUTE");

static Header cutHeader(const CutFile& f) {
    Header h = makeHeader(Kind::Cuts, f.info);
    uint64_t clusters = 0;
    for (const auto& c : f.cuts) clusters += c.size();
    h.meta["counts"] = {{"nodes", f.nodes.size()}, {"vpls", f.vplCount}, {"slices", f.cuts.size()}, {"clusters", clusters}};
    h.meta["vpls_id"] = idHex(f.vplsId);
    h.meta["slices_id"] = idHex(f.slicesId);
    return h;
}

static void writeBody(ContainerWriter& w, const CutFile& f) {
    w.writeChunk(kTreeChunk, f.nodes.data(), f.nodes.size() * sizeof(AmcLightNode));
    w.writeChunk(kOrderChunk, f.vplOrder.data(), f.vplOrder.size() * 4);
    for (const auto& c : f.cuts) w.writeChunk(kCutChunk, c.data(), c.size() * 4);
    w.finish();
}

void writeCuts(const std::string& path, const CutFile& f) {
    ContainerWriter w(path, cutHeader(f));
    writeBody(w, f);
}

void writeCuts(FILE* stream, const std::string& name, const CutFile& f) {
    ContainerWriter w(stream, name, cutHeader(f));
    writeBody(w, f);
}

CutFile readCuts(ContainerReader& r) {
    requireNoFlags(r);
    CutFile f;
    f.info = infoOf(r);
    f.vplsId = metaId(r, "vpls_id");
    f.slicesId = metaId(r, "slices_id");
    f.vplCount = metaCount(r, "vpls");
    uint64_t nodes = metaCount(r, "nodes"), slices = metaCount(r, "slices");
    if (nodes == 0 || nodes > 2 * f.vplCount) r.fail(40, "node count does not fit the VPL count");

    Chunk t = expectChunk(r, kTreeChunk, "light tree");
    if (t.data.size() != nodes * sizeof(AmcLightNode))
        r.fail(t.offset - 8, "light tree chunk size does not match " + std::to_string(nodes) + " nodes");
    reserveOnHugePages(f.nodes, nodes);
    f.nodes.resize(nodes);
    memcpy(f.nodes.data(), t.data.data(), t.data.size());
    for (uint64_t i = 0; i < nodes; ++i) {
        const AmcLightNode& n = f.nodes[i];
        uint64_t at = t.offset + i * sizeof(AmcLightNode);
        if (!allFinite(n.bmin, 3) || !allFinite(n.bmax, 3) || !allFinite(n.intensity, 3) || !allFinite(n.coneAxis, 3) ||
            !std::isfinite(n.coneCos) || !allFinite(n.repPos, 3) || !allFinite(n.repNormal, 3))
            r.fail(at, "light tree node " + std::to_string(i) + " holds a non-finite number");
        bool leaf = n.child0 == AMC_NO_CHILD && n.child1 == AMC_NO_CHILD;
        if (!leaf && (n.child0 <= i || n.child1 <= i || n.child0 >= nodes || n.child1 >= nodes))
            r.fail(at, "light tree node " + std::to_string(i) + " has a child index out of range");
        if (n.vplCount == 0 || uint64_t(n.firstVpl) + n.vplCount > f.vplCount || (leaf && n.vplCount != 1))
            r.fail(at, "light tree node " + std::to_string(i) + " has a VPL range out of range");
        if (n.repKind > AMC_VPL_DISTANT) r.fail(at + offsetof(AmcLightNode, repKind), "representative kind is unknown");
        if (n.representative >= f.vplCount)
            r.fail(at + offsetof(AmcLightNode, representative), "representative VPL index out of range");
    }

    Chunk o = expectChunk(r, kOrderChunk, "VPL order");
    if (o.data.size() != f.vplCount * 4) r.fail(o.offset - 8, "VPL order chunk size does not match the VPL count");
    f.vplOrder.resize(f.vplCount);
    memcpy(f.vplOrder.data(), o.data.data(), o.data.size());
    for (uint64_t i = 0; i < f.vplCount; ++i)
        if (f.vplOrder[i] >= f.vplCount) r.fail(o.offset + 4 * i, "VPL index out of range in the VPL order");

    for (uint64_t s = 0; s < slices; ++s) {
        Chunk c = expectChunk(r, kCutChunk, "slice cut");
        if (c.data.size() % 4 != 0 || c.data.empty()) r.fail(c.offset - 8, "cut chunk size is not a whole number of node ids");
        std::vector<uint32_t> cut(c.data.size() / 4);
        memcpy(cut.data(), c.data.data(), c.data.size());
        for (size_t k = 0; k < cut.size(); ++k)
            if (cut[k] >= nodes) r.fail(c.offset + 4 * k, "cut node id " + std::to_string(cut[k]) + " out of range");
        f.cuts.push_back(std::move(cut));
    }
    expectEndOfFile(r);
    return f;
}

CutFile readCuts(FILE* stream, const std::string& name) {
    ContainerReader r(stream, name, Kind::Cuts);
    return readCuts(r);
}

CutFile readCuts(const std::string& path) {
    ContainerReader r(path, Kind::Cuts);
    return readCuts(r);
}

}  // namespace amc
