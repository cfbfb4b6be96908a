// Shadow rays 16 at a time straight into Embree's packet layout: the floats of
// Scene::shadowRay, lane by lane (complete-vis's columns, the reference's blocks of receivers).
#pragma once

#include <cstddef>

#include "scene.h"

namespace amc {

// The light end of a packet's rays: the point b, the normal nb it is offset along when hasNb
// (an oriented VPL's; zero otherwise), the scene's ray offset eps.
struct PacketLight {
    float b[3], nb[3];
    bool hasNb;
    float eps;
};

// The light end at b, offset along nb unless nb is zero, by eps (hasNb as Scene::shadowRay's
// test of nb, (x x + y y) + z z > 0).
inline PacketLight packetLight(const float* b, const float* nb, float eps) {
    PacketLight l;
    for (int c = 0; c < 3; ++c) l.b[c] = b[c], l.nb[c] = nb[c];
    l.hasNb = (nb[0] * nb[0] + nb[1] * nb[1]) + nb[2] * nb[2] > 0;
    l.eps = eps;
    return l;
}

// The lanes of a packet that setupShadowPacket leaves alone, set once for packets reused.
void initShadowPacket(Scene::RayPacket16& p);

// Scene::shadowRay for 16 receivers (a, na: positions and geometric normals, field by field)
// toward one light, lane by lane and operation for operation (glm's dot is (x + y) + z), into
// Embree's packet layout; lanes from m on, and segments too short to hold an occluder, are left
// out (valid 0). A loop the compiler vectorizes: cloned for AVX-512 and AVX2 where the compiler
// can, picked at run time (the same floats on every path: IEEE operations, no contraction).
void setupShadowPacket(const float* ax, const float* ay, const float* az, const float* nx, const float* ny, const float* nz,
                       const PacketLight& l, size_t m, Scene::RayPacket16& p, int* valid);

}  // namespace amc
