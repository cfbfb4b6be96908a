// A glTF 2.0 scene flattened to world-space triangles, with materials, light sources, a camera
// and an Embree 3 acceleration structure.
//
// Conventions (README "Scenes"):
// - Surfaces are shaded on both sides: the shading normal is turned toward the incoming direction.
// - Emission leaves the front face (counter-clockwise winding) only, unless the material is doubleSided.
// - Ray offsets: a ray leaving a surface starts at p + eps * n_g (n_g turned to the side it leaves),
//   eps = 1e-4 x the scene's bounding-sphere radius; shadow segments stop eps short of their end.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace amc {

struct Texture {
    int width = 0, height = 0;
    std::vector<glm::vec4> texels;  // linear for colour textures (sRGB decoded), raw for data textures
    // Bilinear, repeating; clampV: clamped in v instead (an environment's poles).
    glm::vec4 sample(glm::vec2 uv, bool clampV = false) const;
};

// KHR_texture_transform of one texture reference: uv' = (c, s; -s, c) (sx u, sy v) + offset
// (the extension's examples; rotation counter-clockwise in the image, whose v runs down).
struct UvTransform {
    glm::vec2 col0{1.0f, 0.0f}, col1{0.0f, 1.0f}, offset{0.0f};
    bool identity = true;
    uint8_t set = 0;  // the texture coordinate set the texture reads: TEXCOORD_0 or TEXCOORD_1
    glm::vec2 apply(glm::vec2 uv) const { return identity ? uv : col0 * uv.x + col1 * uv.y + offset; }
};

struct Material {
    std::string name;
    // Each texture's UV transform (KHR_texture_transform): base colour, metallic-roughness, emissive, normal.
    UvTransform baseColorUv, metallicRoughnessUv, emissiveUv, normalUv;
    glm::vec3 baseColor{1.0f};
    int baseColorTexture = -1;  // index into Scene::textures
    float metallic = 1.0f, roughness = 1.0f;
    int metallicRoughnessTexture = -1;  // G: roughness, B: metallic
    glm::vec3 emission{0.0f};           // emissiveFactor x emissive_strength
    int emissiveTexture = -1;
    bool doubleSided = false;
    float specular = 1.0f;      // KHR_materials_specular specularFactor
    float transmission = 0.0f;  // KHR_materials_transmission
    float ior = 1.5f;
    // KHR_materials_volume of a transmissive material: the absorption coefficient inside it per
    // world unit, -ln(attenuationColor) / attenuationDistance per channel (0: none, the default).
    glm::vec3 attenuation{0.0f};
    // glTF's alpha: baseColorFactor's fourth component times the base colour texture's alpha.
    // mask (alphaMode MASK, and BLEND, which is rendered as MASK): the surface exists where alpha
    // >= alphaCutoff and rays pass through it elsewhere; OPAQUE ignores alpha.
    float alpha = 1.0f;
    bool mask = false;
    float alphaCutoff = 0.5f;
    // normalTexture (linear; at UV0) and its scale: the shading normal is T x + B y + N z with
    // (x, y, z) = (2 texel - 1) x (scale, scale, 1), in the frame of the interpolated normal N and
    // the tangent T (TANGENT, or else the triangle's UV derivative), B = cross(N, T) w (glTF's).
    int normalTexture = -1;
    float normalScale = 1.0f;
};

enum class PunctualType { Point, Spot, Directional };
struct PunctualLight {
    PunctualType type = PunctualType::Point;
    // direction: a spot's axis, a directional light's direction of travel (world space);
    // position: none for a directional light
    glm::vec3 position{0.0f}, direction{0.0f, 0.0f, -1.0f};
    glm::vec3 intensity{1.0f};  // colour x intensity (W/sr; directional: the irradiance it gives a surface facing it, W/m^2)
    float cosInner = 1.0f, cosOuter = 0.0f;
};

// Light arriving from infinitely far away (README "Environments and directional lights"): yocto's environments
// (scene extras yocto_environments: emission, a latitude-longitude emission texture, a frame).
// The radiance from world direction w (unit, pointing away from the scene) is emission x
// texture(u, v), with w in the frame's axes l = (x.w, y.w, z.w), u = atan2(l.z, l.x) / 2 pi
// (wrapped to [0, 1)), v = acos(l.y) / pi (v = 0, the top row, is the frame's +y).
struct Environment {
    glm::vec3 emission{1.0f};
    Texture texture;  // linear RGB; empty (width 0): a constant sky of radiance emission
    std::string textureFile;
    bool textureSkipped = false;  // textureFile not decoded (SceneOptions::environmentTextures): radiance() refuses
    glm::mat3 frame{1.0f};  // columns: the frame's x, y and z axes in world space
    glm::vec3 radiance(glm::vec3 w) const;
    glm::vec3 direction(glm::vec2 uv) const;  // the world direction of texture coordinates uv
    glm::vec2 uv(glm::vec3 w) const;
};

struct Camera {
    std::string name;
    glm::vec3 position{0.0f}, forward{0.0f, 0.0f, -1.0f}, up{0.0f, 1.0f, 0.0f}, right{1.0f, 0.0f, 0.0f};
    float yfov = 0.8f;
    float aspect = 0.0f;  // from the file; 0 when it gives none
    // An orthographic camera: parallel rays along forward from the plane through position, the
    // image ymag above and below the centre (ymag x the image's aspect across), glTF's xmag / ymag
    // the aspect when the image size is not given. yfov is not read.
    bool orthographic = false;
    float ymag = 0.0f;
};

// The surface at a hit, with textures applied.
struct SurfacePoint {
    glm::vec3 position, geomNormal, normal;  // normals unit length, not yet turned toward any side
    glm::vec2 uv;
    glm::vec3 albedo;
    float roughness, metallic, specular, transmission, ior;
    glm::vec3 attenuation;  // Material::attenuation
    glm::vec3 emission;  // emitted radiance leaving the front face (and the back when doubleSided)
    bool doubleSided;
    uint32_t triangle;
};

// Mirror or glass: followed by the path code, never a receiver or a VPL (bsdf_host.h thresholds).
bool isDeltaSurface(const SurfacePoint& sp);
// The geometric and shading normals turned to the side of w (both-sided shading).
void normalsToward(const SurfacePoint& sp, glm::vec3 w, glm::vec3& ng, glm::vec3& ns);

struct Hit {
    bool valid = false;
    float t = 0;
    uint32_t triangle = 0;
    float u = 0, v = 0;
};

struct SceneOptions {
    std::string camera;  // --camera NAME; empty: the first camera (perspective or orthographic)
    bool requireCamera = true;
    bool requireLight = true;
    // Decode the environments' textures; false where a stage never asks their radiance
    // (complete-vis, reference): their files are read and hashed all the same (the scene's id is
    // the same either way), but not decoded, which takes seconds for a large sky.
    bool environmentTextures = true;
};

class Scene {
public:
    ~Scene();
    Scene(const Scene&) = delete;
    Scene& operator=(const Scene&) = delete;

    std::string path;
    uint64_t id = 0;  // content hash of the glTF file and its buffers and images
    std::vector<glm::vec3> positions;   // world space, 3 per triangle
    std::vector<glm::vec3> normals;     // world space, 3 per triangle
    std::vector<glm::vec2> uvs;         // 3 per triangle
    std::vector<glm::vec2> uvs1;        // TEXCOORD_1, 3 per triangle; empty when no texture reads it
    // 3 per triangle where some primitive has TANGENT (xyz world space, w the handedness; zero for
    // the vertices of those without: their triangle's UV derivative is used), else empty.
    std::vector<glm::vec4> tangents;
    // 3 per triangle where some primitive has COLOR_0 (linear RGBA, 1 for the vertices of those
    // without), else empty: it multiplies the base colour and the alpha.
    std::vector<glm::vec4> colors;
    std::vector<uint32_t> triMaterial;  // per triangle
    std::vector<Material> materials;
    std::vector<Texture> textures;
    std::vector<PunctualLight> lights;
    std::vector<Environment> environments;  // their radiances add up
    std::vector<uint32_t> emissiveTriangles;
    Camera camera;
    bool hasCamera = false;
    int filmWidth = 0, filmHeight = 0;  // extras.film, 0 when absent
    glm::vec3 boundsMin{0.0f}, boundsMax{0.0f}, sphereCenter{0.0f};
    float sphereRadius = 0;
    float rayEpsilon = 0;
    size_t skippedPrimitives = 0;  // non-TRIANGLES primitives
    size_t degenerateTriangles = 0;  // zero area: kept, never hit nor sampled
    std::vector<std::string> warnings;

    size_t maskedTriangles = 0;  // of alpha-masked materials (Material::mask)

    size_t triangleCount() const { return triMaterial.size(); }
    // Whether triangle tri's material is alpha-masked, and whether its surface exists at
    // barycentric (u, v) (Embree's: the point (1 - u - v) p0 + u p1 + v p2): alpha >= alphaCutoff,
    // alpha read bilinearly from the base colour texture at the point's uv. Every ray query
    // (intersect, occluded, the packets) passes through the points where it does not.
    bool masked(uint32_t tri) const { return materials[triMaterial[tri]].mask; }
    bool opaqueAt(uint32_t tri, float u, float v) const;
    float triangleArea(uint32_t tri) const;
    SurfacePoint surface(uint32_t tri, float u, float v) const;
    // The shading normal a normal-mapped material gives triangle tri at barycentric (u, v), from
    // the interpolated unit normal n (Material::normalTexture); n itself without a tangent frame.
    glm::vec3 mappedNormal(uint32_t tri, float u, float v, glm::vec3 n) const;
    // The vertices' texture coordinates of set 0 (TEXCOORD_0) or 1 (TEXCOORD_1), 3 per triangle.
    const std::vector<glm::vec2>& uvSet(int set) const { return set == 1 ? uvs1 : uvs; }
    // UV0 (set 1: TEXCOORD_1) at barycentric (u, v) of triangle tri.
    glm::vec2 uvAt(uint32_t tri, float u, float v, int set = 0) const {
        const size_t b = 3 * size_t(tri);
        const std::vector<glm::vec2>& t = uvSet(set);
        return (1.0f - u - v) * t[b] + u * t[b + 1] + v * t[b + 2];
    }
    // The texture coordinates a texture reference reads there, its transform applied.
    glm::vec2 textureUv(const UvTransform& t, uint32_t tri, float u, float v) const { return t.apply(uvAt(tri, u, v, t.set)); }
    // Emitted radiance of a triangle's point toward direction w (unit, pointing away from the surface).
    glm::vec3 emitted(const SurfacePoint& sp, glm::vec3 w) const;
    // Radiance arriving from the environments along direction -w (w unit, pointing away from the
    // scene): what a ray leaving the scene toward w sees.
    glm::vec3 environmentRadiance(glm::vec3 w) const;

    Hit intersect(glm::vec3 origin, glm::vec3 dir, float tmax = 1e30f) const;
    // True when the segment between two surface points is unoccluded. a and b are offset along
    // their geometric normals toward each other.
    bool visible(glm::vec3 a, glm::vec3 na, glm::vec3 b, glm::vec3 nb) const;
    bool occluded(glm::vec3 origin, glm::vec3 dir, float tmax) const;
    // The shadow ray of visible(): false when the segment is too short to be occluded.
    // Inline: the reference sets up hundreds of millions of them (complete-vis sets up the same
    // floats 16 at a time, tests/unit/cluster_test.cpp).
    bool shadowRay(glm::vec3 a, glm::vec3 na, glm::vec3 b, glm::vec3 nb, glm::vec3& org, glm::vec3& dir, float& tfar) const {
        glm::vec3 d = b - a;
        glm::vec3 oa = glm::dot(na, na) > 0 ? offset(a, na, d) : a;
        glm::vec3 ob = glm::dot(nb, nb) > 0 ? offset(b, nb, -d) : b;
        glm::vec3 s = ob - oa;
        float len = glm::length(s);
        if (len <= rayEpsilon) return false;
        org = oa;
        dir = s / len;
        tfar = len - rayEpsilon;
        return true;
    }
    // n shadow rays through Embree's 16-wide packets; blocked[k] = 1 when ray k is occluded.
    // Rays with tfar <= 0 are not traced (not blocked).
    void occludedBatch(size_t n, const glm::vec3* org, const glm::vec3* dir, const float* tfar, uint8_t* blocked) const;
    // 16 rays in Embree's RTCRay16 layout (checked in scene.cpp), for callers that fill packets
    // themselves. occluded16 traces the rays whose valid[k] is -1 (valid aligned to 64 bytes);
    // afterwards tfar[k] < 0 marks an occluded ray.
    struct alignas(64) RayPacket16 {
        float orgX[16], orgY[16], orgZ[16], tnear[16], dirX[16], dirY[16], dirZ[16], time[16], tfar[16];
        uint32_t mask[16], id[16], flags[16];
    };
    void occluded16(const int* valid, RayPacket16& p) const;
    // occluded16 for a packet whose lanes from m on are left out (valid[k] == 0 for k >= m):
    // through an 8-wide packet when m <= 8, which costs Embree less for a packet's tail.
    void occludedFirst(size_t m, const int* valid, RayPacket16& p) const;
    glm::vec3 offset(glm::vec3 p, glm::vec3 ng, glm::vec3 dir) const {  // p moved off the surface toward dir
        return p + (glm::dot(ng, dir) >= 0 ? rayEpsilon : -rayEpsilon) * ng;
    }

    void* embreeScene() const { return scene_; }
    // The triangle of Embree's hit (geometry, primitive): the masked triangles have a geometry
    // of their own, the only one with the alpha filter (buildEmbree).
    static constexpr unsigned kMaskedGeometry = 1;
    uint32_t hitTriangle(unsigned geom, unsigned prim) const { return maskedTriangles ? geometryTriangles_[geom][prim] : prim; }

private:
    friend std::unique_ptr<Scene> loadScene(const std::string&, const SceneOptions&);
    Scene() = default;
    void buildEmbree();
    void* device_ = nullptr;
    void* scene_ = nullptr;
    std::vector<uint32_t> geometryTriangles_[2];  // with masks: each geometry's triangles (primitive -> triangle)
};

// Loads a .gltf or .glb file. Throws IoError / std::runtime_error with "FILE: problem".
std::unique_ptr<Scene> loadScene(const std::string& path, const SceneOptions& options = {});

}  // namespace amc
