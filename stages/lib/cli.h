// The command-line contract every stage follows (README "Command-line contract"):
// positional inputs, -o FILE ('-' = stdout), --help, --version, -q / -v, --threads, --seed;
// exit 0 on success, 1 on bad input or run-time failure, 2 on a usage error; errors are one
// line "PROGRAM: error: FILE: what is wrong".
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

namespace amc {

// Verbosity shared by a stage's code: 0 with -q, 1 by default, 2 with -v.
extern int gVerbosity;
extern const char* gProgram;

// A usage error found after parsing (incompatible options, ...): exit code 2.
struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

struct StageCli {
    CLI::App app;
    int threads = 0;  // 0: all cores
    uint64_t seed = 1;
    explicit StageCli(const char* program, const std::string& description);
    void addThreads(const std::string& also = "");  // also: what else the count sizes, for --help
    void addSeed();
    // Parses argv, then runs body inside the error wrapper; returns the exit code.
    int run(int argc, char** argv, const std::function<void()>& body);
};

// Messages on stderr, prefixed with the program name; note() is silenced by -q, detail() needs -v.
void note(const std::string& msg);
void detail(const std::string& msg);
void warn(const std::string& msg);

// Progress on stderr for long loops: a live line on a terminal, one line per 10 % otherwise,
// nothing with -q. Thread-safe: add() may be called from worker threads.
class Progress {
public:
    Progress(const std::string& what, uint64_t total);
    ~Progress();
    void add(uint64_t n);
    void done();
private:
    struct Impl;
    std::unique_ptr<Impl> p_;
};

// Fails early, before any work, when the output cannot be created (missing folder, no permission).
void requireWritableOutput(const std::string& path);

double secondsSince(const std::chrono::steady_clock::time_point& t0);

}  // namespace amc
