// The structs of kernels/types.h are stored in files and uploaded to OpenCL devices as they
// are: their sizes and offsets are part of the format (formats/README.md).
#include <cstddef>

#include "../kernels/types.h"

#define AMC_CHECK(T, field, off) static_assert(offsetof(T, field) == off, #T "." #field " moved")

static_assert(sizeof(AmcVpl) == 96, "AmcVpl size");
AMC_CHECK(AmcVpl, pos, 0);
AMC_CHECK(AmcVpl, kind, 12);
AMC_CHECK(AmcVpl, normal, 16);
AMC_CHECK(AmcVpl, depth, 28);
AMC_CHECK(AmcVpl, power, 32);
AMC_CHECK(AmcVpl, roughness, 44);
AMC_CHECK(AmcVpl, win, 48);
AMC_CHECK(AmcVpl, metallic, 60);
AMC_CHECK(AmcVpl, albedo, 64);
AMC_CHECK(AmcVpl, cosInner, 76);
AMC_CHECK(AmcVpl, cosOuter, 80);
AMC_CHECK(AmcVpl, specular, 84);

static_assert(sizeof(AmcReceiver) == 128, "AmcReceiver size");
AMC_CHECK(AmcReceiver, pos, 0);
AMC_CHECK(AmcReceiver, flags, 12);
AMC_CHECK(AmcReceiver, normal, 16);
AMC_CHECK(AmcReceiver, pixel, 28);
AMC_CHECK(AmcReceiver, geomNormal, 32);
AMC_CHECK(AmcReceiver, sample, 44);
AMC_CHECK(AmcReceiver, wo, 48);
AMC_CHECK(AmcReceiver, roughness, 60);
AMC_CHECK(AmcReceiver, albedo, 64);
AMC_CHECK(AmcReceiver, metallic, 76);
AMC_CHECK(AmcReceiver, throughput, 80);
AMC_CHECK(AmcReceiver, specular, 92);
AMC_CHECK(AmcReceiver, emission, 96);

static_assert(sizeof(AmcLightNode) == 112, "AmcLightNode size");
AMC_CHECK(AmcLightNode, bmin, 0);
AMC_CHECK(AmcLightNode, child0, 12);
AMC_CHECK(AmcLightNode, bmax, 16);
AMC_CHECK(AmcLightNode, child1, 28);
AMC_CHECK(AmcLightNode, intensity, 32);
AMC_CHECK(AmcLightNode, representative, 44);
AMC_CHECK(AmcLightNode, coneAxis, 48);
AMC_CHECK(AmcLightNode, coneCos, 60);
AMC_CHECK(AmcLightNode, firstVpl, 64);
AMC_CHECK(AmcLightNode, vplCount, 68);
AMC_CHECK(AmcLightNode, repKind, 72);
AMC_CHECK(AmcLightNode, repPos, 80);
AMC_CHECK(AmcLightNode, repNormal, 96);
