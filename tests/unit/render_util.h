// Brute-force renders for tests with known answers: every VPL with full visibility.
#pragma once

#include <glm/glm.hpp>

#include "stages/combine/combine.h"
#include "stages/receivergen/receivergen.h"
#include "stages/reference/reference.h"
#include "stages/vplgen/vplgen.h"

// The scene rendered size x size at 1 spp from `vpls` VPLs (no clamping), every VPL with full visibility.
inline amc::Image renderBruteForce(const amc::Scene& s, uint64_t vpls, uint32_t size) {
    amc::VplgenOptions vo;
    vo.count = vpls;
    vo.clamping = 0.0f;
    amc::ReceivergenOptions ro;
    ro.width = ro.height = size;
    ro.spp = 1;
    amc::VplFile v = amc::generateVpls(s, vo);
    amc::ReceiverFile r = amc::generateReceivers(s, ro);
    return amc::combineImage(r, amc::renderReference(s, v, r));
}

// The mean radiance of the image's pixels.
inline glm::dvec3 meanPixel(const amc::Image& img) {
    glm::dvec3 m(0.0);
    for (size_t p = 0; p < img.rgb.size(); p += 3) m += glm::dvec3(img.rgb[p], img.rgb[p + 1], img.rgb[p + 2]);
    return m / double(img.rgb.size() / 3);
}
