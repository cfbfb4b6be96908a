/* Structs shared by the host (C++) and the OpenCL kernels.
 *
 * Written in the subset of C that both OpenCL C and C++ compile: fixed-width
 * scalars, float arrays instead of float3 (whose size differs between the two),
 * explicit padding. Every struct's size and field offsets are checked by
 * static_assert in formats/layout_check.cpp, and the same bytes are what the
 * file formats store (formats/README.md), so a file's payload can be uploaded
 * to a device unchanged.
 */
#ifndef AMC_KERNELS_TYPES_H
#define AMC_KERNELS_TYPES_H

#ifdef __OPENCL_C_VERSION__
#pragma OPENCL FP_CONTRACT OFF /* no fused multiply-adds, as the C++ path: the two agree */
typedef uint amc_u32;
#else
#include <stdint.h>
typedef uint32_t amc_u32;
#endif

/* VPL kinds (Vpl.kind). */
#define AMC_VPL_AREA 0u    /* sample on an emissive triangle, depth 0 */
#define AMC_VPL_POINT 1u   /* KHR_lights_punctual point light */
#define AMC_VPL_SPOT 2u    /* KHR_lights_punctual spot light */
#define AMC_VPL_SURFACE 3u /* a bounce vertex of a light path */
/* A distant light (an environment sample, a directional light): a point light far out, shaded
 * as one (README "Environments and directional lights"). */
#define AMC_VPL_DISTANT 4u
/* Lights that emit the same in every direction but for a spot's cone: no normal, no clamping. */
#define AMC_VPL_OMNI(kind) ((kind) == AMC_VPL_POINT || (kind) == AMC_VPL_SPOT || (kind) == AMC_VPL_DISTANT)

/* A virtual point light: 96 bytes. */
typedef struct AmcVpl {
    float pos[3];
    amc_u32 kind;
    float normal[3];   /* surface/area: front normal; spot: cone axis; point: unused (0) */
    amc_u32 depth;     /* 0 at the emitter */
    float power[3];    /* RGB; point/spot: intensity (W/sr) */
    float roughness;   /* BSDF at the vertex (surface VPLs) */
    float win[3];      /* direction the light arrived from, pointing away from the vertex */
    float metallic;
    float albedo[3];   /* base colour at the vertex */
    float cosInner;    /* spot cone: full intensity inside, 0 outside cosOuter */
    float cosOuter;
    float specular;    /* dielectric specular weight (KHR_materials_specular specularFactor, default 1) */
    float pad[2];
} AmcVpl;

/* Receiver flags. */
#define AMC_RCV_BACKGROUND 1u /* the camera path left the scene: no shading, slicing skips it */

/* A receiver (camera path's first non-specular hit): 128 bytes. */
typedef struct AmcReceiver {
    float pos[3];
    amc_u32 flags;
    float normal[3];     /* shading normal, turned toward wo */
    amc_u32 pixel;       /* y * width + x */
    float geomNormal[3]; /* geometric normal, turned toward wo */
    amc_u32 sample;      /* sample index inside the pixel */
    float wo[3];         /* toward the viewer (previous path vertex) */
    float roughness;
    float albedo[3];
    float metallic;
    float throughput[3]; /* product of the specular bounces' weights */
    float specular;      /* dielectric specular weight (KHR_materials_specular specularFactor) */
    float emission[3];   /* emission seen along the camera path, times throughput */
    float pad1;
    float pad2[4];
} AmcReceiver;

/* A node of the light tree: 112 bytes. Leaves have child0 == child1 == AMC_NO_CHILD. The
 * representative's position, normal and kind are copied into the node, so that visibility can
 * be traced from the cut file alone. */
#define AMC_NO_CHILD 0xffffffffu
typedef struct AmcLightNode {
    float bmin[3];
    amc_u32 child0;
    float bmax[3];
    amc_u32 child1;
    float intensity[3];   /* sum of the VPL powers below */
    amc_u32 representative; /* VPL index, drawn in proportion to intensity */
    float coneAxis[3];
    float coneCos;        /* cosine of the normal cone's half-angle; -1: omni or unbounded */
    amc_u32 firstVpl;     /* VPLs below are a contiguous range of the tree's VPL order */
    amc_u32 vplCount;
    amc_u32 repKind;      /* the representative's AMC_VPL_* kind */
    amc_u32 pad0;
    float repPos[3];
    float pad1;
    float repNormal[3];
    float pad2;
} AmcLightNode;

#endif
