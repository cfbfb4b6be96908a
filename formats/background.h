// Work run beside the caller, within the thread count the caller runs under.
#pragma once

#include <optional>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include <tbb/task_group.h>

namespace amc {

// f() run as a task of the current TBB arena, so that a stage's --threads N bounds it like the
// stage's other work: in an arena of N slots at most N threads run at once, readers included,
// and in one of one slot f runs inside get(), on the caller's thread. get() returns f's value or
// rethrows its exception: a stage reading its inputs side by side takes them in the order of its
// arguments, so that for several bad inputs it reports the error the one-after-the-other order
// would. Not copyable nor movable (the task writes into the object): build it in
// place (`Background<T> b(f)`, `auto b = background(f)`, `std::optional::emplace`).
template <class R>
class Background {
public:
    template <class F>
    explicit Background(F&& f) {
        group_.run([this, f = std::forward<F>(f)] {
            if constexpr (std::is_void_v<R>) {
                f();
                value_.emplace();
            } else {
                value_.emplace(f());
            }
        });
    }
    Background(const Background&) = delete;
    Background& operator=(const Background&) = delete;
    // Not taken (an error on its way past it): f is cancelled where it has not started, else
    // waited for, and its error dropped.
    ~Background() {
        if (taken_) return;
        group_.cancel();
        try {
            group_.wait();
        } catch (...) {
        }
    }

    R get() {
        taken_ = true;
        group_.wait();  // runs f here when no other thread has taken it; rethrows its exception
        // Cancelled with the work around it (that work's error is on its way): no value.
        if (!value_) throw std::runtime_error("background work cancelled");
        if constexpr (!std::is_void_v<R>) return std::move(*value_);
    }

private:
    struct Done {};
    tbb::task_group group_;
    std::optional<std::conditional_t<std::is_void_v<R>, Done, R>> value_;
    bool taken_ = false;
};

template <class F>
Background<std::invoke_result_t<F&>> background(F&& f) {
    return Background<std::invoke_result_t<F&>>(std::forward<F>(f));
}

}  // namespace amc
