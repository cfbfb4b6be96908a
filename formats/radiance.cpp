#include "records.h"

namespace amc {

static Header radianceHeader(const RadianceFile& f);

constexpr uint32_t kRadianceChunk = fourcc("RADA");
using Rgb = std::array<float, 3>;
static_assert(sizeof(Rgb) == 12, "RGB triples are packed");

static Header radianceHeader(const RadianceFile& f) {
    Header h = makeHeader(Kind::Radiance, f.info);
    h.meta["counts"] = {{"receivers", f.radiance.size()}};
    h.meta["receivers_id"] = idHex(f.receiversId);
    return h;
}

static void writeBody(ContainerWriter& w, const RadianceFile& f) {
    writeRecords(w, kRadianceChunk, f.radiance);
    w.finish();
}

void writeRadiance(const std::string& path, const RadianceFile& f) {
    ContainerWriter w(path, radianceHeader(f));
    writeBody(w, f);
}

void writeRadiance(FILE* stream, const std::string& name, const RadianceFile& f) {
    ContainerWriter w(stream, name, radianceHeader(f));
    writeBody(w, f);
}

RadianceFile readRadiance(ContainerReader& r) {
    requireNoFlags(r);
    RadianceFile f;
    f.info = infoOf(r);
    f.receiversId = metaId(r, "receivers_id");
    uint64_t n = metaCount(r, "receivers");
    f.radiance = readRecords<Rgb>(r, kRadianceChunk, n, "radiance values", [&](const Rgb& v, uint64_t at) {
        if (!allFinite(v.data(), 3)) r.fail(at, "radiance is not finite");
        if (v[0] < 0 || v[1] < 0 || v[2] < 0) r.fail(at, "radiance is negative");
    });
    return f;
}

RadianceFile readRadiance(FILE* stream, const std::string& name) {
    ContainerReader r(stream, name, Kind::Radiance);
    return readRadiance(r);
}

RadianceFile readRadiance(const std::string& path) {
    ContainerReader r(path, Kind::Radiance);
    return readRadiance(r);
}

}  // namespace amc
