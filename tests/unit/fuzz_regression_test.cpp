// Every input kept in tests/fuzz/regressions/ goes through its reader: a clean error or a
// successful read, never a crash (the sanitizer build checks the "never" strictly).
#include <cstdio>
#include <exception>

#include <gtest/gtest.h>

#include "formats/files.h"
#include "stages/lib/scene.h"
#include "test_util.h"

using namespace amc;

TEST(FuzzRegressions, KeptInputsNeverCrash) {
    size_t n = 0;
    for (const char* kind : {"vpls", "receivers", "slices", "cuts", "visibility", "radiance", "gltf"}) {
        std::string dir = std::string("tests/fuzz/regressions/") + kind;
        for (const std::string& name : listDir(dir)) {
            if (name[0] == '.') continue;
            std::string p = dir + "/" + name;
            ++n;
            try {
                std::string k = kind;
                if (k == "vpls") readVpls(p);
                else if (k == "receivers") {
                    for (int part = 0; part < 3; ++part) try {
                            if (part == 2) readReceiverPixels(p);
                            else if (part == 1) readReceiverShapes(p);
                            else readReceiverPoints(p);
                        } catch (const std::exception& e) {
                            EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << "error does not name the file: " << e.what();
                        }
                    readReceivers(p);
                }
                else if (k == "slices") readSlices(p);
                else if (k == "cuts") readCuts(p);
                else if (k == "radiance") readRadiance(p);
                else if (k == "visibility") {
                    VisibilityReader r(p);
                    SliceVisibility s;
                    while (r.next(s)) {
                    }
                } else {  // as fuzz_gltf asks a loaded scene
                    SceneOptions o;
                    o.requireCamera = false;
                    auto s = loadScene(p, o);
                    for (uint32_t t = 0; t < s->triangleCount() && t < 64; ++t) {
                        const SurfacePoint sp = s->surface(t, 0.25f, 0.5f);
                        (void)s->opaqueAt(t, 0.5f, 0.25f);
                        (void)s->intersect(sp.position + sp.geomNormal, -sp.geomNormal);
                        (void)s->occluded(sp.position + sp.geomNormal, -sp.geomNormal, 2.0f);
                    }
                }
            } catch (const std::exception& e) {
                EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << "error does not name the file: " << e.what();
            }
        }
    }
    RecordProperty("inputs", int(n));
}
