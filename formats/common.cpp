#include "records.h"

namespace amc {

double metaNumber(const ContainerReader& r, const char* key) {
    const Json& m = r.header().meta;
    auto it = m.find(key);
    if (it == m.end() || !it->is_number()) r.fail(40, std::string("metadata lacks the number '") + key + "'");
    double v = it->get<double>();
    if (!std::isfinite(v)) r.fail(40, std::string("metadata '") + key + "' is not finite");
    return v;
}

uint64_t metaCount(const ContainerReader& r, const char* key) {
    const Json& m = r.header().meta;
    auto it = m.find("counts");
    if (it == m.end() || !it->is_object()) r.fail(40, "metadata lacks 'counts'");
    auto c = it->find(key);
    if (c == it->end() || !c->is_number_unsigned()) r.fail(40, std::string("metadata lacks the count '") + key + "'");
    return c->get<uint64_t>();
}

uint64_t metaId(const ContainerReader& r, const char* key) {
    const Json& m = r.header().meta;
    auto it = m.find(key);
    if (it == m.end() || !it->is_string() || it->get<std::string>().size() != 16)
        r.fail(40, std::string("metadata lacks the id '") + key + "'");
    const std::string s = it->get<std::string>();
    uint64_t v = 0;
    for (char ch : s) {
        int d = ch >= '0' && ch <= '9' ? ch - '0' : ch >= 'a' && ch <= 'f' ? ch - 'a' + 10 : -1;
        if (d < 0) r.fail(40, std::string("metadata id '") + key + "' is not hexadecimal");
        v = v << 4 | uint64_t(d);
    }
    return v;
}

Header makeHeader(Kind kind, const FileInfo& info) {
    Header h;
    h.kind = kind;
    h.id = info.id;
    h.meta = info.meta.is_object() ? info.meta : Json::object();
    return h;
}

void requireNoFlags(const ContainerReader& r) {
    if (r.header().flags != 0)
        r.fail(16, "unknown flags 0x" + idHex(r.header().flags).substr(8) + " (this program knows none for " +
                       kindName(r.header().kind) + " files)");
}

FileInfo infoOf(const ContainerReader& r) {
    FileInfo i;
    i.id = r.header().id;
    i.meta = r.header().meta;
    i.name = r.name();
    return i;
}

void expectEndOfFile(ContainerReader& r) {
    Chunk c;
    if (r.next(c)) r.fail(c.offset - 16, "unexpected chunk '" + fourccString(c.tag) + "' after the payload");
}

Chunk expectChunk(ContainerReader& r, uint32_t tag, const char* what) {
    Chunk c;
    uint64_t at = r.offset();
    if (!r.next(c)) r.fail(at, std::string("file ends before the ") + what);
    if (c.tag != tag)
        r.fail(c.offset - 16, "expected a '" + fourccString(tag) + "' chunk (" + what + "), found '" +
                                  fourccString(c.tag) + "'");
    return c;
}

}  // namespace amc
