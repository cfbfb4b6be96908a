// Background work (formats/background.h): its value or its error from get(), within the thread
// count of the arena it runs in, and cancelled when it is dropped.
#include <atomic>
#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "formats/background.h"

using namespace amc;

TEST(Background, GetReturnsTheValueOrRethrowsTheError) {
    auto ok = background([] { return std::string("value"); });
    EXPECT_EQ(ok.get(), "value");
    auto bad = background([]() -> int { throw std::invalid_argument("bad input"); });
    try {
        bad.get();
        FAIL() << "no exception";
    } catch (const std::invalid_argument& e) {
        EXPECT_STREQ(e.what(), "bad input");
    }
    int ran = 0;
    auto nothing = background([&] { ++ran; });
    nothing.get();
    EXPECT_EQ(ran, 1);
}

// In an arena of one slot the work waits for get() and runs there, on the caller's thread.
TEST(Background, OneSlotRunsTheWorkInGetOnTheCallersThread) {
    tbb::task_arena(1).execute([] {
        const std::thread::id caller = std::this_thread::get_id();
        std::atomic<bool> ran{false};
        std::thread::id where;
        auto b = background([&] {
            where = std::this_thread::get_id();
            ran = true;
            return 7;
        });
        EXPECT_FALSE(ran.load());  // not started before get()
        EXPECT_EQ(b.get(), 7);
        EXPECT_TRUE(ran.load());
        EXPECT_EQ(where, caller);
    });
}

// Two slots: the work runs beside the caller, which waits here for it to begin (the global limit
// lets TBB start the second thread on a machine of one core too).
TEST(Background, TwoSlotsRunTheWorkBesideTheCaller) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    tbb::task_arena(2).execute([] {
        std::atomic<bool> started{false};
        auto b = background([&] {
            started = true;
            return std::this_thread::get_id();
        });
        for (int i = 0; i < 2000 && !started; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
        EXPECT_TRUE(started.load());  // begun before get(), so on another thread
        EXPECT_NE(b.get(), std::this_thread::get_id());
    });
}

// Dropped before it began (an error on its way past it): it never runs.
TEST(Background, DroppedUnstartedWorkNeverRuns) {
    tbb::task_arena(1).execute([] {
        int ran = 0;
        { auto b = background([&] { ++ran; }); }
        EXPECT_EQ(ran, 0);
        try {
            auto b = background([&] { ++ran; });
            throw std::runtime_error("an earlier error");
        } catch (const std::runtime_error& e) {
            EXPECT_STREQ(e.what(), "an earlier error");
        }
        EXPECT_EQ(ran, 0);
    });
}
