// libFuzzer target: the glTF loader (tinygltf + our checks + the Embree build) on arbitrary bytes.
#include <cstdio>
#include <exception>
#include <string>
#include <unistd.h>

#include "stages/lib/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const std::string path = "/tmp/amc-fuzz-" + std::to_string(getpid()) + ".gltf";
    FILE* f = fopen(path.c_str(), "wb");
    if (!f) return 0;
    fwrite(data, 1, size, f);
    fclose(f);
    try {
        amc::SceneOptions o;
        o.requireCamera = false;
        auto s = amc::loadScene(path, o);
        // What a loaded scene is asked: the surface (textures, normal maps, vertex colours) and
        // the alpha mask at a few points of its first triangles, and a ray through each (Embree's
        // filter for masked triangles).
        for (uint32_t t = 0; t < s->triangleCount() && t < 64; ++t) {
            const amc::SurfacePoint sp = s->surface(t, 0.25f, 0.5f);
            (void)s->opaqueAt(t, 0.5f, 0.25f);
            const glm::vec3 d = sp.geomNormal;
            (void)s->intersect(sp.position + d, -d);
            (void)s->occluded(sp.position + d, -d, 2.0f);
        }
    } catch (const std::exception&) {
    }
    return 0;
}
