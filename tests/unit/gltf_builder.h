// Builds small glTF scenes for tests: triangles per material, a camera, punctual lights.
#pragma once

#include <algorithm>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include <glm/glm.hpp>

struct GltfBuilder {
    struct Mat {
        glm::vec3 base{0.5f};
        glm::vec3 emission{0.0f};
        float metallic = 0, roughness = 1, specular = 1;
        bool doubleSided = true;
        float alpha = 1;             // baseColorFactor's fourth component
        std::string alphaMode;       // empty: not written (OPAQUE)
        float alphaCutoff = -1;      // negative: not written
        std::string baseColorImage;  // an image file's uri: the base colour texture (its UVs: quadUV)
        std::string baseColorExtra;  // JSON members added to the base colour texture's reference (",\"texCoord\":1")
        std::string normalImage;     // an image file's uri: the normal texture
        float normalScale = 1;       // written when not 1
        std::string normalExtra;     // JSON members added to the normal texture's reference
        std::string extensionsExtra;  // further material extensions (",\"KHR_materials_transmission\":{...}")
    };
    std::vector<Mat> materials;
    std::vector<std::vector<glm::vec3>> tris;  // per material, 3 vertices a triangle
    std::vector<std::vector<glm::vec2>> uvs;   // per material: none, or one per vertex (TEXCOORD_0)
    std::vector<std::vector<glm::vec2>> uvs1;  // per material: none, or one per vertex (TEXCOORD_1)
    std::vector<std::vector<glm::vec4>> tangents;  // per material: none, or one per vertex (TANGENT)
    std::vector<std::vector<glm::vec4>> colors;    // per material: none, or one per vertex (COLOR_0)
    int colorComponents = 4;                       // COLOR_0 written as VEC4, or VEC3 (or 2, a bad file)
    glm::vec3 meshScale{1.0f};                     // the scale of every mesh node (a negative one mirrors)
    glm::vec3 camPos{0.0f};
    glm::vec4 camRot{0, 0, 0, 1};  // quaternion x y z w
    float yfov = 1.2f;
    float orthoXmag = 0, orthoYmag = 0;  // both non-zero: an orthographic camera of these half-widths instead
    std::string lights;  // KHR_lights_punctual light objects, comma separated
    std::vector<glm::vec3> lightPos;
    std::vector<glm::vec4> lightRot;  // quaternions x y z w, one per light node, or none
    std::string sceneExtras;  // the default scene's extras object (JSON), e.g. yocto_environments
    std::string extensionsUsed = R"("KHR_lights_punctual","KHR_materials_specular","KHR_materials_emissive_strength")";
    std::string extensionsRequired;  // a JSON list's items; empty: none written

    int addMaterial(const Mat& m) {
        materials.push_back(m);
        tris.emplace_back();
        uvs.emplace_back();
        uvs1.emplace_back();
        tangents.emplace_back();
        colors.emplace_back();
        return int(materials.size()) - 1;
    }
    void tri(int m, glm::vec3 a, glm::vec3 b, glm::vec3 c) { tris[m].insert(tris[m].end(), {a, b, c}); }
    void quad(int m, glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d) {
        tri(m, a, b, c);
        tri(m, a, c, d);
    }
    // A quad with texture coordinates at its corners (every triangle of the material needs them).
    void quadUV(int m, glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d, glm::vec2 ua, glm::vec2 ub, glm::vec2 uc, glm::vec2 ud) {
        quad(m, a, b, c, d);
        uvs[m].insert(uvs[m].end(), {ua, ub, uc, ua, uc, ud});
    }
    // Every vertex of material m so far gets tangent t (TANGENT: xyz, then the handedness w).
    void setTangents(int m, glm::vec4 t) { tangents[m].assign(tris[m].size(), t); }
    // An axis-aligned box, faces wound so their front faces look inward.
    void boxInward(int m, glm::vec3 lo, glm::vec3 hi) {
        glm::vec3 p[8];
        for (int i = 0; i < 8; ++i) p[i] = glm::vec3(i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z);
        quad(m, p[0], p[1], p[3], p[2]);  // z = lo, normal +z
        quad(m, p[4], p[6], p[7], p[5]);  // z = hi, normal -z
        quad(m, p[0], p[4], p[5], p[1]);  // y = lo, normal +y
        quad(m, p[2], p[3], p[7], p[6]);  // y = hi, normal -y
        quad(m, p[0], p[2], p[6], p[4]);  // x = lo, normal +x
        quad(m, p[1], p[5], p[7], p[3]);  // x = hi, normal -x
    }
    // A UV sphere of radius r around c, faces wound inward.
    void sphereInward(int m, glm::vec3 c, float r, int nu, int nv) {
        auto P = [&](int i, int j) {
            float th = 3.14159265f * j / nv, ph = 6.28318531f * i / nu;
            return c + r * glm::vec3(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph));
        };
        for (int j = 0; j < nv; ++j)
            for (int i = 0; i < nu; ++i) {
                glm::vec3 a = P(i, j), b = P(i + 1, j), cc = P(i + 1, j + 1), d = P(i, j + 1);
                if (j > 0) tri(m, a, b, cc);
                if (j < nv - 1) tri(m, a, cc, d);
            }
    }

    static std::string b64(const std::vector<uint8_t>& in) {
        static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        std::string out;
        size_t i = 0;
        for (; i + 2 < in.size(); i += 3) {
            uint32_t v = in[i] << 16 | in[i + 1] << 8 | in[i + 2];
            for (int k = 3; k >= 0; --k) out += t[(v >> (6 * k)) & 63];
        }
        size_t rest = in.size() - i;
        if (rest) {
            uint32_t v = in[i] << 16 | (rest > 1 ? in[i + 1] << 8 : 0);
            out += t[(v >> 18) & 63];
            out += t[(v >> 12) & 63];
            out += rest > 1 ? t[(v >> 6) & 63] : '=';
            out += '=';
        }
        return out;
    }

    std::string json() const {
        std::ostringstream s;
        std::vector<uint8_t> buf;
        std::vector<std::pair<size_t, size_t>> views;  // offset, count (vertices)
        for (const auto& t : tris) {
            views.push_back({buf.size(), t.size()});
            size_t o = buf.size();
            buf.resize(o + t.size() * 12);
            memcpy(buf.data() + o, t.data(), t.size() * 12);
        }
        size_t nm = materials.size();
        // The other vertex attributes after the positions, kind after kind (TEXCOORD_0, TEXCOORD_1,
        // TANGENT, COLOR_0), each material's that has them: accessor and view nm + k for the k-th.
        struct View {
            size_t offset, count;
            int comps;
        };
        std::vector<View> extraViews;
        std::vector<std::string> primAttrs(nm);  // each primitive's further "NAME":accessor members
        auto addAttribute = [&](const char* name, int comps, size_t i, const float* data, size_t count) {
            if (count == 0) return;
            primAttrs[i] += ",\"" + std::string(name) + "\":" + std::to_string(nm + extraViews.size());
            extraViews.push_back({buf.size(), count, comps});
            size_t o = buf.size();
            buf.resize(o + count * size_t(comps) * 4);
            for (size_t v = 0; v < count; ++v) memcpy(buf.data() + o + v * size_t(comps) * 4, data + v * 4, size_t(comps) * 4);
        };
        for (const auto* set : {&uvs, &uvs1})
            for (size_t i = 0; i < nm; ++i) {  // uvs are 2 floats apart, not 4: copied through a padded array
                std::vector<glm::vec4> padded;
                for (const glm::vec2& t : (*set)[i]) padded.push_back(glm::vec4(t, 0.0f, 0.0f));
                addAttribute(set == &uvs ? "TEXCOORD_0" : "TEXCOORD_1", 2, i, padded.empty() ? nullptr : &padded[0].x, padded.size());
            }
        for (size_t i = 0; i < nm; ++i) addAttribute("TANGENT", 4, i, tangents[i].empty() ? nullptr : &tangents[i][0].x, tangents[i].size());
        for (size_t i = 0; i < nm; ++i)
            addAttribute("COLOR_0", colorComponents, i, colors[i].empty() ? nullptr : &colors[i][0].x, colors[i].size());
        std::vector<int> texture(nm, -1), normalTexture(nm, -1);
        std::vector<std::string> images;
        for (size_t i = 0; i < nm; ++i) {
            if (!materials[i].baseColorImage.empty()) texture[i] = int(images.size()), images.push_back(materials[i].baseColorImage);
            if (!materials[i].normalImage.empty()) normalTexture[i] = int(images.size()), images.push_back(materials[i].normalImage);
        }
        s << R"({"asset":{"version":"2.0"},"scene":0,"extensionsUsed":[)" << extensionsUsed << "],";
        if (!extensionsRequired.empty()) s << R"("extensionsRequired":[)" << extensionsRequired << "],";
        if (!lights.empty()) s << R"("extensions":{"KHR_lights_punctual":{"lights":[)" << lights << "]}},";
        s << R"("scenes":[{"nodes":[)";
        size_t nodes = nm + 1 + lightPos.size();
        for (size_t i = 0; i < nodes; ++i) s << (i ? "," : "") << i;
        s << "]" << (sceneExtras.empty() ? "" : ",\"extras\":" + sceneExtras) << "}],\"nodes\":[";
        const bool scaled = meshScale != glm::vec3(1.0f);
        for (size_t i = 0; i < nm; ++i)
            s << (i ? "," : "") << "{\"mesh\":" << i
              << (scaled ? ",\"scale\":[" + std::to_string(meshScale.x) + "," + std::to_string(meshScale.y) + "," + std::to_string(meshScale.z) + "]"
                         : std::string())
              << "}";
        s << ",{\"camera\":0,\"translation\":[" << camPos.x << "," << camPos.y << "," << camPos.z << "],\"rotation\":[" << camRot.x
          << "," << camRot.y << "," << camRot.z << "," << camRot.w << "]}";
        for (size_t i = 0; i < lightPos.size(); ++i) {
            s << ",{\"translation\":[" << lightPos[i].x << "," << lightPos[i].y << "," << lightPos[i].z << "],";
            if (i < lightRot.size())
                s << "\"rotation\":[" << lightRot[i].x << "," << lightRot[i].y << "," << lightRot[i].z << "," << lightRot[i].w << "],";
            s << "\"extensions\":{\"KHR_lights_punctual\":{\"light\":" << i << "}}}";
        }
        if (orthoXmag != 0 || orthoYmag != 0)
            s << "],\"cameras\":[{\"type\":\"orthographic\",\"orthographic\":{\"xmag\":" << orthoXmag << ",\"ymag\":" << orthoYmag
              << ",\"znear\":0.01,\"zfar\":100}}],";
        else
            s << "],\"cameras\":[{\"type\":\"perspective\",\"perspective\":{\"yfov\":" << yfov << ",\"aspectRatio\":1,\"znear\":0.01}}],";
        s << "\"meshes\":[";
        for (size_t i = 0; i < nm; ++i)
            s << (i ? "," : "") << "{\"primitives\":[{\"attributes\":{\"POSITION\":" << i << primAttrs[i] << "},\"material\":" << i << "}]}";
        s << "],\"materials\":[";
        for (size_t i = 0; i < nm; ++i) {
            const Mat& m = materials[i];
            float e = std::max({m.emission.x, m.emission.y, m.emission.z, 1e-30f});
            s << (i ? "," : "") << "{\"pbrMetallicRoughness\":{\"baseColorFactor\":[" << m.base.x << "," << m.base.y << "," << m.base.z
              << "," << m.alpha << "],\"metallicFactor\":" << m.metallic << ",\"roughnessFactor\":" << m.roughness
              << (texture[i] >= 0 ? ",\"baseColorTexture\":{\"index\":" + std::to_string(texture[i]) + m.baseColorExtra + "}" : std::string()) << "},"
              << (m.alphaMode.empty() ? std::string() : "\"alphaMode\":\"" + m.alphaMode + "\",")
              << (m.alphaCutoff >= 0 ? "\"alphaCutoff\":" + std::to_string(m.alphaCutoff) + "," : std::string())
              << (normalTexture[i] >= 0 ? "\"normalTexture\":{\"index\":" + std::to_string(normalTexture[i]) +
                                              (m.normalScale != 1 ? ",\"scale\":" + std::to_string(m.normalScale) : std::string()) +
                                              m.normalExtra + "},"
                                        : std::string())
              << "\"doubleSided\":"
              << (m.doubleSided ? "true" : "false") << ",\"emissiveFactor\":[" << m.emission.x / e << "," << m.emission.y / e << ","
              << m.emission.z / e << "],\"extensions\":{\"KHR_materials_specular\":{\"specularFactor\":" << m.specular
              << "},\"KHR_materials_emissive_strength\":{\"emissiveStrength\":" << (e > 1e-29f ? e : 0) << "}" << m.extensionsExtra << "}}";
        }
        s << "],";
        if (!images.empty()) {
            s << "\"textures\":[";
            for (size_t k = 0; k < images.size(); ++k) s << (k ? "," : "") << "{\"source\":" << k << "}";
            s << "],\"images\":[";
            for (size_t k = 0; k < images.size(); ++k) s << (k ? "," : "") << "{\"uri\":\"" << images[k] << "\"}";
            s << "],";
        }
        s << "\"accessors\":[";
        for (size_t i = 0; i < nm; ++i)
            s << (i ? "," : "") << "{\"bufferView\":" << i << ",\"componentType\":5126,\"count\":" << views[i].second << ",\"type\":\"VEC3\"}";
        for (size_t k = 0; k < extraViews.size(); ++k)
            s << ",{\"bufferView\":" << nm + k << ",\"componentType\":5126,\"count\":" << extraViews[k].count << ",\"type\":\"VEC"
              << extraViews[k].comps << "\"}";
        s << "],\"bufferViews\":[";
        for (size_t i = 0; i < nm; ++i)
            s << (i ? "," : "") << "{\"buffer\":0,\"byteOffset\":" << views[i].first << ",\"byteLength\":" << views[i].second * 12 << "}";
        for (const View& v : extraViews)
            s << ",{\"buffer\":0,\"byteOffset\":" << v.offset << ",\"byteLength\":" << v.count * size_t(v.comps) * 4 << "}";
        s << "],\"buffers\":[{\"byteLength\":" << buf.size() << ",\"uri\":\"data:application/octet-stream;base64," << b64(buf) << "\"}]}";
        return s.str();
    }
};
