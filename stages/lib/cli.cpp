#include "cli.h"

#include <sys/stat.h>

#include <atomic>
#include <chrono>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <sys/resource.h>
#include <unistd.h>

#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "../../formats/container.h"

namespace amc {

int gVerbosity = 1;
const char* gProgram = "amc";

StageCli::StageCli(const char* program, const std::string& description) : app(description, program) {
    gProgram = program;
    app.set_version_flag("--version", std::string(program) + " " + AMC_VERSION);
    app.add_flag_callback("-q,--quiet", [] { gVerbosity = 0; }, "Print nothing but errors");
    app.add_flag_callback("-v,--verbose", [] { gVerbosity = 2; }, "Print parameters at start and elapsed time at the end");
    app.get_formatter()->column_width(32);
}

void StageCli::addThreads(const std::string& also) {
    app.add_option("--threads", threads, "Threads, the main one and the input readers' among them" + also + " (default: all cores; more than the cores runs that many); results do not depend on it")
        ->check(CLI::Range(0, 4096));
}

void StageCli::addSeed() { app.add_option("--seed", seed, "Random seed")->capture_default_str(); }

int StageCli::run(int argc, char** argv, const std::function<void()>& body) {
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        std::string msg = e.what();
        fprintf(stderr, "%s: error: %s (see %s --help)\n", gProgram, msg.c_str(), gProgram);
        return 2;
    }
    auto t0 = std::chrono::steady_clock::now();
    if (gVerbosity >= 2) {
        // Every option given or defaulted, as the program will use it.
        std::string line;
        for (const CLI::Option* o : app.get_options()) {
            const std::string& n = o->get_single_name();
            if (n == "help" || n == "version" || n == "quiet" || n == "verbose") continue;
            std::string v;
            if (o->count() > 0) {
                for (const auto& r : o->results()) v += (v.empty() ? "" : ",") + r;
            } else if (!o->get_default_str().empty()) {
                v = o->get_default_str();
            } else {
                continue;
            }
            line += " " + (o->get_positional() ? n : "--" + n) + "=" + v;
        }
        fprintf(stderr, "%s: options%s\n", gProgram, line.c_str());
    }
    try {
        // --threads N: exactly N, more than the cores included. The arena of N slots runs the
        // stage's work (the default arena has as many slots as cores), its input readers too
        // (background.h: tasks of the arena, not threads of their own); the global limit lets
        // TBB start that many workers and bounds any TBB work started outside the arena.
        std::unique_ptr<tbb::global_control> gc;
        if (threads > 0) {
            gc.reset(new tbb::global_control(tbb::global_control::max_allowed_parallelism, size_t(threads)));
            tbb::task_arena(threads).execute(body);
        } else {
            body();
        }
    } catch (const UsageError& e) {
        fprintf(stderr, "%s: error: %s (see %s --help)\n", gProgram, e.what(), gProgram);
        return 2;
    } catch (const std::bad_alloc&) {
        fprintf(stderr, "%s: error: out of memory\n", gProgram);
        return 1;
    } catch (const std::exception& e) {
        fprintf(stderr, "%s: error: %s\n", gProgram, e.what());
        return 1;
    }
    if (gVerbosity >= 2) {
        struct rusage u;  // the peak resident memory (Linux: KiB)
        const double peak = getrusage(RUSAGE_SELF, &u) == 0 ? double(u.ru_maxrss) / 1024 : 0.0;
        fprintf(stderr, "%s: done in %.3f s, peak memory %.0f MiB\n", gProgram, secondsSince(t0), peak);
    }
    return 0;
}

void requireWritableOutput(const std::string& path) {
    if (path == "-" || path.empty()) return;
    struct stat st;
    if (stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) throw IoError(path, "is a folder, not a file to write");
    std::string probe = path + ".tmp." + std::to_string(getpid());
    FILE* f = fopen(probe.c_str(), "wb");
    if (!f) throw IoError(path, std::string("cannot create: ") + strerror(errno));
    fclose(f);
    unlink(probe.c_str());
}

double secondsSince(const std::chrono::steady_clock::time_point& t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void note(const std::string& msg) {
    if (gVerbosity >= 1) fprintf(stderr, "%s: %s\n", gProgram, msg.c_str());
}
void detail(const std::string& msg) {
    if (gVerbosity >= 2) fprintf(stderr, "%s: %s\n", gProgram, msg.c_str());
}
void warn(const std::string& msg) {
    if (gVerbosity >= 1) fprintf(stderr, "%s: warning: %s\n", gProgram, msg.c_str());
}

struct Progress::Impl {
    std::string what;
    uint64_t total;
    std::atomic<uint64_t> count{0};
    std::mutex m;
    std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
    std::chrono::steady_clock::time_point last = t0 - std::chrono::seconds(1);  // the first step shows at once
    int lastDecile = 0;
    bool tty = isatty(2), finished = false;
};

Progress::Progress(const std::string& what, uint64_t total) : p_(new Impl) {
    p_->what = what;
    p_->total = total ? total : 1;
}

// Not done() here: a loop left by an exception did not finish.
Progress::~Progress() {
    if (!p_->finished && p_->tty && gVerbosity >= 1) fprintf(stderr, "\n");
}

void Progress::add(uint64_t n) {
    uint64_t c = p_->count += n;
    if (gVerbosity < 1) return;
    auto now = std::chrono::steady_clock::now();
    double frac = double(c) / double(p_->total);
    if (p_->tty) {
        // A thread that finds another one printing skips its update.
        std::unique_lock<std::mutex> lock(p_->m, std::try_to_lock);
        if (!lock.owns_lock() || now - p_->last < std::chrono::milliseconds(200)) return;
        p_->last = now;
        double el = std::chrono::duration<double>(now - p_->t0).count();
        double rate = el > 0 ? double(c) / el : 0;
        double left = rate > 0 ? double(p_->total - std::min(c, p_->total)) / rate : 0;
        fprintf(stderr, "\r%s: %s %5.1f %% (%.3g/s, %.0f s left)   ", gProgram, p_->what.c_str(), 100 * frac, rate, left);
    } else {
        int decile = int(frac * 10);
        std::lock_guard<std::mutex> lock(p_->m);
        // a step that crosses several tenths prints each of them
        while (p_->lastDecile < std::min(decile, 9)) {
            ++p_->lastDecile;
            fprintf(stderr, "%s: %s %d %%\n", gProgram, p_->what.c_str(), p_->lastDecile * 10);
        }
    }
}

void Progress::done() {
    if (p_->finished) return;
    p_->finished = true;
    if (gVerbosity < 1) return;
    double el = secondsSince(p_->t0);
    if (p_->tty) fprintf(stderr, "\r%s: %s 100.0 %% in %.2f s%30s\n", gProgram, p_->what.c_str(), el, "");
    else fprintf(stderr, "%s: %s 100 %% in %.2f s\n", gProgram, p_->what.c_str(), el);
}

}  // namespace amc
