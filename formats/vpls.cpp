#include "records.h"

namespace amc {

static Header vplHeader(const VplFile& f);

constexpr uint32_t kVplChunk = fourcc("VPLA");

static void writeBody(ContainerWriter& w, const VplFile& f) {
    writeRecords(w, kVplChunk, f.vpls);
    w.finish();
}

static Header vplHeader(const VplFile& f) {
    Header h = makeHeader(Kind::Vpls, f.info);
    h.meta["counts"] = {{"vpls", f.vpls.size()}, {"paths", f.paths}};
    h.meta["scene_id"] = idHex(f.sceneId);
    h.meta["clamp_distance"] = f.clampDistance;
    return h;
}

void writeVpls(const std::string& path, const VplFile& f) {
    ContainerWriter w(path, vplHeader(f));
    writeBody(w, f);
}

void writeVpls(FILE* stream, const std::string& name, const VplFile& f) {
    ContainerWriter w(stream, name, vplHeader(f));
    writeBody(w, f);
}

VplFile readVpls(ContainerReader& r) {
    requireNoFlags(r);
    VplFile f;
    f.info = infoOf(r);
    f.sceneId = metaId(r, "scene_id");
    f.clampDistance = float(metaNumber(r, "clamp_distance"));
    if (f.clampDistance < 0) r.fail(40, "metadata 'clamp_distance' is negative");
    f.paths = metaCount(r, "paths");
    uint64_t n = metaCount(r, "vpls");
    f.vpls = readRecords<AmcVpl>(r, kVplChunk, n, "VPLs", [&](const AmcVpl& v, uint64_t at) {
        if (v.kind > AMC_VPL_DISTANT) r.fail(at + offsetof(AmcVpl, kind), "VPL kind " + std::to_string(v.kind) + " is unknown");
        if (!allFinite(v.pos, 3) || !allFinite(v.normal, 3) || !allFinite(v.power, 3) || !allFinite(v.win, 3) ||
            !allFinite(v.albedo, 3) || !std::isfinite(v.roughness) || !std::isfinite(v.metallic) ||
            !std::isfinite(v.cosInner) || !std::isfinite(v.cosOuter))
            r.fail(at, "VPL holds a non-finite number");
        if (v.power[0] < 0 || v.power[1] < 0 || v.power[2] < 0) r.fail(at + offsetof(AmcVpl, power), "VPL power is negative");
    });
    return f;
}

VplFile readVpls(FILE* stream, const std::string& name) {
    ContainerReader r(stream, name, Kind::Vpls);
    return readVpls(r);
}

VplFile readVpls(const std::string& path) {
    ContainerReader r(path, Kind::Vpls);
    return readVpls(r);
}

}  // namespace amc
