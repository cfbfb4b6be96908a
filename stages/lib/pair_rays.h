// The shadow ray between a receiver and a VPL, the same for every stage that traces it
// (reference, complete-vis): the same floats, so their visibility agrees (but for Embree's
// answer on rare rays, about one in a billion, depending on the other rays of a packet).
#pragma once

#include "../../kernels/types.h"
#include "bsdf_host.h"
#include "scene.h"

namespace amc {

// VPLs of these kinds lie on a surface: their end of a shadow ray is offset along their normal.
inline bool orientedKind(uint32_t kind) { return kind == AMC_VPL_AREA || kind == AMC_VPL_SURFACE; }
inline bool orientedVpl(const AmcVpl& v) { return orientedKind(v.kind); }

// False when the segment is too short to hold an occluder (then it counts as visible).
inline bool pairShadowRay(const Scene& s, const AmcReceiver& r, const AmcVpl& v, glm::vec3& org, glm::vec3& dir, float& tfar) {
    return s.shadowRay(load3(r.pos), load3(r.geomNormal), load3(v.pos), orientedVpl(v) ? load3(v.normal) : glm::vec3(0.0f), org, dir, tfar);
}

inline bool pairVisible(const Scene& s, const AmcReceiver& r, const AmcVpl& v) {
    glm::vec3 org, dir;
    float tfar;
    if (!pairShadowRay(s, r, v, org, dir, tfar)) return true;
    return !s.occluded(org, dir, tfar);
}

}  // namespace amc
