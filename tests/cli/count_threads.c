// A preload library for the CLI tests: counts the threads a program starts (pthread_create) and
// the most of them alive at once, and writes "STARTED PEAK" to $COUNT_THREADS_OUT at exit.
// Usage: COUNT_THREADS_OUT=f LD_PRELOAD=build/lib/count_threads.so PROGRAM ...
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>

typedef int (*create_fn)(pthread_t*, const pthread_attr_t*, void* (*)(void*), void*);

static atomic_int started, alive, peak;

struct start {
    void* (*fn)(void*);
    void* arg;
};

static void* run(void* p) {
    struct start s = *(struct start*)p;
    free(p);
    int now = atomic_fetch_add(&alive, 1) + 1;
    int most = atomic_load(&peak);
    while (now > most && !atomic_compare_exchange_weak(&peak, &most, now)) {
    }
    void* r = s.fn(s.arg);
    atomic_fetch_sub(&alive, 1);
    return r;
}

int pthread_create(pthread_t* t, const pthread_attr_t* attr, void* (*fn)(void*), void* arg) {
    static create_fn real;
    if (!real) real = (create_fn)dlsym(RTLD_NEXT, "pthread_create");
    struct start* s = malloc(sizeof *s);
    if (!s) return EAGAIN;
    s->fn = fn;
    s->arg = arg;
    atomic_fetch_add(&started, 1);
    int rc = real(t, attr, run, s);
    if (rc != 0) {
        atomic_fetch_sub(&started, 1);
        free(s);
    }
    return rc;
}

__attribute__((destructor)) static void report(void) {
    const char* path = getenv("COUNT_THREADS_OUT");
    if (!path) return;
    FILE* f = fopen(path, "w");
    if (!f) return;
    fprintf(f, "%d %d\n", atomic_load(&started), atomic_load(&peak));
    fclose(f);
}
