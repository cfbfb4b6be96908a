// The shadow ray between a receiver and a VPL, the same for every stage that traces it
// (reference, complete-vis), so their visibility agrees bit for bit.
#pragma once

#include "../../kernels/types.h"
#include "bsdf_host.h"
#include "scene.h"

namespace amc {

inline bool orientedVpl(const AmcVpl& v) { return v.kind == AMC_VPL_AREA || v.kind == AMC_VPL_SURFACE; }

// False when the segment is too short to hold an occluder (then it counts as visible).
inline bool pairShadowRay(const Scene& s, const AmcReceiver& r, const AmcVpl& v, glm::vec3& org, glm::vec3& dir, float& tfar) {
    return s.shadowRay(load3(r.pos), load3(r.geomNormal), load3(v.pos), orientedVpl(v) ? load3(v.normal) : glm::vec3(0.0f), org, dir, tfar);
}

// The same toward a cluster's representative, from the copy of its geometry in the node.
inline bool pairShadowRay(const Scene& s, const AmcReceiver& r, const AmcLightNode& n, glm::vec3& org, glm::vec3& dir, float& tfar) {
    bool oriented = n.repKind == AMC_VPL_AREA || n.repKind == AMC_VPL_SURFACE;
    return s.shadowRay(load3(r.pos), load3(r.geomNormal), load3(n.repPos), oriented ? load3(n.repNormal) : glm::vec3(0.0f), org, dir, tfar);
}

inline bool pairVisible(const Scene& s, const AmcReceiver& r, const AmcVpl& v) {
    glm::vec3 org, dir;
    float tfar;
    if (!pairShadowRay(s, r, v, org, dir, tfar)) return true;
    return !s.occluded(org, dir, tfar);
}

}  // namespace amc
