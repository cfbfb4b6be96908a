// Helpers for the unit tests: temporary folders and whole-file I/O.
#pragma once

#include <cstdint>
#include <cstdlib>
#include <dirent.h>
#include <fstream>
#include <iterator>
#include <string>
#include <sys/stat.h>
#include <vector>

struct TempDir {
    std::string dir;
    TempDir() {
        char tmpl[] = "/tmp/amc-test-XXXXXX";
        dir = mkdtemp(tmpl);
    }
    ~TempDir() { std::string cmd = "rm -rf '" + dir + "'"; (void)!system(cmd.c_str()); }
    std::string path(const std::string& name) const { return dir + "/" + name; }
};

inline std::vector<uint8_t> readFileBytes(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

inline void writeFileBytes(const std::string& p, const std::vector<uint8_t>& b) {
    std::ofstream out(p, std::ios::binary);
    out.write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
}

inline void writeFileText(const std::string& p, const std::string& s) {
    std::ofstream out(p, std::ios::binary);
    out << s;
}

inline bool fileExists(const std::string& p) {
    struct stat st;
    return stat(p.c_str(), &st) == 0;
}

inline std::vector<std::string> listDir(const std::string& d) {
    std::vector<std::string> out;
    DIR* dir = opendir(d.c_str());
    if (!dir) return out;
    while (dirent* e = readdir(dir))
        if (std::string(e->d_name) != "." && std::string(e->d_name) != "..") out.push_back(e->d_name);
    closedir(dir);
    return out;
}

// The repository root, from where the tests run (make test runs them there).
inline std::string repoPath(const std::string& rel) { return rel; }
