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
        amc::loadScene(path, o);
    } catch (const std::exception&) {
    }
    return 0;
}
