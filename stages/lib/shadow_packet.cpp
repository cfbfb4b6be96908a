#include "shadow_packet.h"

#include <cmath>

namespace amc {

void initShadowPacket(Scene::RayPacket16& p) {
    for (int k = 0; k < 16; ++k) p.tnear[k] = 0.0f, p.time[k] = 0.0f, p.mask[k] = 0xffffffffu, p.id[k] = 0, p.flags[k] = 0;
}

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
void setupShadowPacket(const float* ax, const float* ay, const float* az, const float* nx, const float* ny, const float* nz,
                       const PacketLight& l, size_t m, Scene::RayPacket16& p, int* valid) {
    const float bx = l.b[0], by = l.b[1], bz = l.b[2], nbx = l.nb[0], nby = l.nb[1], nbz = l.nb[2], eps = l.eps;
    const bool hasNb = l.hasNb;
    for (size_t k = 0; k < 16; ++k) {
        float dx = bx - ax[k], dy = by - ay[k], dz = bz - az[k];
        bool hasNa = (nx[k] * nx[k] + ny[k] * ny[k]) + nz[k] * nz[k] > 0;
        float ea = (nx[k] * dx + ny[k] * dy) + nz[k] * dz >= 0 ? eps : -eps;
        float oax = hasNa ? ax[k] + ea * nx[k] : ax[k], oay = hasNa ? ay[k] + ea * ny[k] : ay[k],
              oaz = hasNa ? az[k] + ea * nz[k] : az[k];
        float eb = (nbx * -dx + nby * -dy) + nbz * -dz >= 0 ? eps : -eps;
        float obx = hasNb ? bx + eb * nbx : bx, oby = hasNb ? by + eb * nby : by, obz = hasNb ? bz + eb * nbz : bz;
        float sx = obx - oax, sy = oby - oay, sz = obz - oaz;
        float len = std::sqrt((sx * sx + sy * sy) + sz * sz);
        bool on = k < m && !(len <= eps);
        float qx = sx / len, qy = sy / len, qz = sz / len;  // unconditional, so that the loop vectorizes
        valid[k] = on ? -1 : 0;
        p.orgX[k] = oax, p.orgY[k] = oay, p.orgZ[k] = oaz;
        p.dirX[k] = on ? qx : 0.0f, p.dirY[k] = on ? qy : 0.0f, p.dirZ[k] = on ? qz : 1.0f;
        p.tfar[k] = on ? len - eps : 0.0f;
    }
}

}  // namespace amc
