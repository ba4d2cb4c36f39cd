/*
 * fmu_master.c: a small FMI 2.0 / 3.0 Co-Simulation master, the project's own, for
 * running an FMU's binary as a foreign host would: compiled for every target
 * (native, and under qemu or wine for the cross builds), optionally inside a host
 * locale such as de_DE.UTF-8 (setlocale before loading, as GUI importers do).
 *
 *   fmu_master --fmi 2|3 --binary LIB --resources DIR --token GUID --stop T --step H
 *              [--tolerance TOL] [--locale NAME] [--check-thread-locale]
 *              [--set VR=VALUE ...] [--get VR[,VR...]] [--cycles N [--rss-every K]] [--threads T]
 *
 * Every --set is a Float64 (fmi2Real) written after instantiation; inputs keep their value
 * over the run. At the stop time the --get variables are printed one per line as
 * "VR 0x<IEEE-754 bits>", which is exact and independent of any locale.
 * --check-thread-locale runs a second thread that reads localeconv()->decimal_point while
 * the FMU is instantiated and simulated, and fails if it ever changes.
 * --cycles N repeats instantiate -> simulate -> reset -> simulate -> terminate -> free N times: every
 * simulation must give the first one's --get values bitwise (a reset instance runs as a new one), and
 * --rss-every K prints "rss CYCLE KIB" (the resident memory, Linux) every K cycles.
 * --threads T runs the cycles in T threads at once, each with its own instance: all bitwise equal.
 * Exit status: 0 success, 1 an FMI call failed or a result differed, 2 bad arguments, 3 the locale is missing.
 */
#include <locale.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if defined(_WIN32)
#include <windows.h>
#define LOAD_LIBRARY(path) ((void *)LoadLibraryA(path))
#define LOAD_SYMBOL(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#else
#include <dlfcn.h>
#include <pthread.h>
#include <unistd.h>
#define LOAD_LIBRARY(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define LOAD_SYMBOL(lib, name) dlsym(lib, name)
#endif

#include "fmi2Functions.h"
#include "fmi3Functions.h"

enum { MAX_VARS = 256 };

typedef struct {
    int fmi;
    const char *binary, *resources, *token, *locale;
    double stop, step, tolerance;
    int check_thread;
    long cycles, rss_every;
    int threads;
    int nset, nget;
    unsigned set_vr[MAX_VARS], get_vr[MAX_VARS];
    double set_value[MAX_VARS];
} options;

static int usage(const char *why)
{
    fprintf(stderr, "fmu_master: %s\n", why);
    fprintf(stderr, "usage: fmu_master --fmi 2|3 --binary LIB --resources DIR --token GUID --stop T --step H "
                    "[--tolerance TOL] [--locale NAME] [--check-thread-locale] [--set VR=VALUE ...] "
                    "[--get VR[,VR...]]\n");
    return 2;
}

/* Numbers on the command line are read before any --locale takes effect (C locale). */
static int parse_double(const char *s, double *out)
{
    char *end;
    *out = strtod(s, &end);
    return *s && !*end;
}

static int parse_vr(const char *s, unsigned *out, const char **rest)
{
    char *end;
    const unsigned long v = strtoul(s, &end, 10);
    if (end == s || v > 0xffffffffUL) return 0;
    *out = (unsigned)v;
    *rest = end;
    return 1;
}

static int parse_args(int argc, char **argv, options *o)
{
    memset(o, 0, sizeof *o);
    o->tolerance = 1e-6;
    o->cycles = 1;
    o->threads = 1;
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--check-thread-locale")) { o->check_thread = 1; continue; }
        if (!v) return usage("an option is missing its value");
        ++i;
        if (!strcmp(a, "--fmi")) o->fmi = atoi(v);
        else if (!strcmp(a, "--binary")) o->binary = v;
        else if (!strcmp(a, "--resources")) o->resources = v;
        else if (!strcmp(a, "--token")) o->token = v;
        else if (!strcmp(a, "--locale")) o->locale = v;
        else if (!strcmp(a, "--cycles")) { if ((o->cycles = atol(v)) < 1) return usage("bad --cycles"); }
        else if (!strcmp(a, "--rss-every")) { if ((o->rss_every = atol(v)) < 1) return usage("bad --rss-every"); }
        else if (!strcmp(a, "--threads")) { if ((o->threads = atoi(v)) < 1 || o->threads > 64) return usage("bad --threads"); }
        else if (!strcmp(a, "--stop")) { if (!parse_double(v, &o->stop) || !(o->stop >= 0)) return usage("bad --stop"); }
        else if (!strcmp(a, "--step")) { if (!parse_double(v, &o->step) || !(o->step > 0)) return usage("bad --step"); }
        else if (!strcmp(a, "--tolerance")) {
            if (!parse_double(v, &o->tolerance) || !(o->tolerance > 0)) return usage("bad --tolerance");
        } else if (!strcmp(a, "--set")) {
            const char *rest;
            if (o->nset == MAX_VARS || !parse_vr(v, &o->set_vr[o->nset], &rest) || *rest != '=' ||
                !parse_double(rest + 1, &o->set_value[o->nset]))
                return usage("--set takes VR=VALUE");
            ++o->nset;
        } else if (!strcmp(a, "--get")) {
            const char *p = v;
            while (*p) {
                if (o->nget == MAX_VARS || !parse_vr(p, &o->get_vr[o->nget], &p)) return usage("--get takes VR[,VR...]");
                ++o->nget;
                if (*p == ',') ++p;
                else if (*p) return usage("--get takes VR[,VR...]");
            }
        } else return usage("unknown option");
    }
    if ((o->fmi != 2 && o->fmi != 3) || !o->binary || !o->resources || !o->token || !(o->step > 0))
        return usage("--fmi, --binary, --resources, --token and --step are required");
    return 0;
}

/* ---- a second host thread that must keep the host's locale ------------------------- */

typedef struct {
    atomic_int stop, running;
    char expected;
    long reads, changed;
} watcher;

static void watch_once(watcher *w)
{
    const char c = localeconv()->decimal_point[0];
    ++w->reads;
    if (c != w->expected) ++w->changed;
}

#if defined(_WIN32)
static DWORD WINAPI watch(LPVOID arg)
{
    watcher *w = arg;
    do {
        watch_once(w);
        atomic_store(&w->running, 1);
    } while (!atomic_load(&w->stop));
    return 0;
}
#else
static void *watch(void *arg)
{
    watcher *w = arg;
    do {
        watch_once(w);
        atomic_store(&w->running, 1);
    } while (!atomic_load(&w->stop));
    return NULL;
}
#endif

/* ---- FMI ------------------------------------------------------------------------ */

static void log_fmi2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                 fmi2String message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s] %s %d: ", category, name, (int)status);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void log_fmi3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
    fprintf(stderr, "[%s] %d: %s\n", category, (int)status, message);
}

#define CHECK(call)                                                             \
    do {                                                                        \
        const int status_ = (int)(call);                                        \
        if (status_ > 1) { fprintf(stderr, "fmu_master: %s returned %d\n", #call, status_); return 1; } \
    } while (0)

/* The FMI functions a run calls, looked up once (threads share them). */
typedef struct {
    int fmi;
    fmi2InstantiateTYPE *fmi2Instantiate;
    fmi2SetupExperimentTYPE *fmi2SetupExperiment;
    fmi2EnterInitializationModeTYPE *fmi2EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *fmi2ExitInitializationMode;
    fmi2SetRealTYPE *fmi2SetReal;
    fmi2GetRealTYPE *fmi2GetReal;
    fmi2DoStepTYPE *fmi2DoStep;
    fmi2ResetTYPE *fmi2Reset;
    fmi2TerminateTYPE *fmi2Terminate;
    fmi2FreeInstanceTYPE *fmi2FreeInstance;
    fmi3InstantiateCoSimulationTYPE *fmi3InstantiateCoSimulation;
    fmi3EnterInitializationModeTYPE *fmi3EnterInitializationMode;
    fmi3ExitInitializationModeTYPE *fmi3ExitInitializationMode;
    fmi3SetFloat64TYPE *fmi3SetFloat64;
    fmi3GetFloat64TYPE *fmi3GetFloat64;
    fmi3DoStepTYPE *fmi3DoStep;
    fmi3ResetTYPE *fmi3Reset;
    fmi3TerminateTYPE *fmi3Terminate;
    fmi3FreeInstanceTYPE *fmi3FreeInstance;
} api;

#define SYMBOL(name)                                                            \
    if (!(a->name = (void *)LOAD_SYMBOL(lib, #name))) {                         \
        fprintf(stderr, "fmu_master: %s is missing\n", #name);                  \
        return 1;                                                               \
    }

static int load_api(void *lib, int fmi, api *a)
{
    memset(a, 0, sizeof *a);
    a->fmi = fmi;
    if (fmi == 2) {
        SYMBOL(fmi2Instantiate) SYMBOL(fmi2SetupExperiment) SYMBOL(fmi2EnterInitializationMode)
        SYMBOL(fmi2ExitInitializationMode) SYMBOL(fmi2SetReal) SYMBOL(fmi2GetReal) SYMBOL(fmi2DoStep)
        SYMBOL(fmi2Reset) SYMBOL(fmi2Terminate) SYMBOL(fmi2FreeInstance)
    } else {
        SYMBOL(fmi3InstantiateCoSimulation) SYMBOL(fmi3EnterInitializationMode) SYMBOL(fmi3ExitInitializationMode)
        SYMBOL(fmi3SetFloat64) SYMBOL(fmi3GetFloat64) SYMBOL(fmi3DoStep) SYMBOL(fmi3Reset) SYMBOL(fmi3Terminate)
        SYMBOL(fmi3FreeInstance)
    }
    return 0;
}

static void *instantiate(const api *a, const options *o)
{
    if (a->fmi == 3)
        return a->fmi3InstantiateCoSimulation("master", o->token, o->resources, fmi3False, fmi3False, fmi3False,
                                              fmi3False, NULL, 0, NULL, log_fmi3, NULL);
    /* fmuResourceLocation is a URI: file:///abs/path (drive letters as file:///C:/...) */
    char uri[4200];
    const char *r = o->resources;
    snprintf(uri, sizeof uri, "file://%s%s", r[0] == '/' ? "" : "/", r);
    for (char *p = uri; *p; ++p)
        if (*p == '\\') *p = '/';
    static const fmi2CallbackFunctions cb = {log_fmi2, calloc, free, NULL, NULL};
    return a->fmi2Instantiate("master", fmi2CoSimulation, o->token, uri, &cb, fmi2False, fmi2False);
}

/* One simulation of an instance just instantiated or reset: the --get values at the stop time. */
static int simulate(const api *a, const options *o, void *c, double *values)
{
    const long steps = (long)(o->stop / o->step + 0.5);
    if (a->fmi == 2) {
        for (int k = 0; k < o->nset; ++k) CHECK(a->fmi2SetReal(c, &o->set_vr[k], 1, &o->set_value[k]));
        CHECK(a->fmi2SetupExperiment(c, fmi2True, o->tolerance, 0.0, fmi2True, o->stop));
        CHECK(a->fmi2EnterInitializationMode(c));
        CHECK(a->fmi2ExitInitializationMode(c));
        for (long k = 0; k < steps; ++k) CHECK(a->fmi2DoStep(c, (double)k * o->step, o->step, fmi2True));
        if (o->nget) CHECK(a->fmi2GetReal(c, o->get_vr, (size_t)o->nget, values));
        return 0;
    }
    for (int k = 0; k < o->nset; ++k) CHECK(a->fmi3SetFloat64(c, &o->set_vr[k], 1, &o->set_value[k], 1));
    CHECK(a->fmi3EnterInitializationMode(c, fmi3True, o->tolerance, 0.0, fmi3True, o->stop));
    CHECK(a->fmi3ExitInitializationMode(c));
    for (long k = 0; k < steps; ++k) {
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = 0.0;
        CHECK(a->fmi3DoStep(c, (double)k * o->step, o->step, fmi3True, &event, &terminate, &early, &last));
        if (terminate) { fprintf(stderr, "fmu_master: the FMU asked to terminate at t = %ld steps\n", k); return 1; }
    }
    if (o->nget) CHECK(a->fmi3GetFloat64(c, o->get_vr, (size_t)o->nget, values, (size_t)o->nget));
    return 0;
}

static long resident_kib(void)
{
#if defined(__linux__)
    long pages = -1, resident = -1;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f) return -1;
    const int got = fscanf(f, "%ld %ld", &pages, &resident);
    fclose(f);
    return got == 2 ? resident * (sysconf(_SC_PAGESIZE) / 1024) : -1;
#else
    return -1;
#endif
}

/* The cycles of one thread: every simulation's values equal the first's (values[]) bitwise.
 * first = 1: this thread's first simulation sets them. */
static int cycles(const api *a, const options *o, double *values, int first, int print_rss)
{
    double got[MAX_VARS];
    const int passes = o->cycles > 1 ? 2 : 1; /* with --cycles: simulate, reset, simulate again */
    for (long cyc = 0; cyc < o->cycles; ++cyc) {
        void *c = instantiate(a, o);
        if (!c) { fprintf(stderr, "fmu_master: instantiation failed in cycle %ld\n", cyc + 1); return 1; }
        for (int pass = 0; pass < passes; ++pass) {
            if (pass) CHECK(a->fmi == 2 ? a->fmi2Reset(c) : a->fmi3Reset(c));
            const int rc = simulate(a, o, c, first ? values : got);
            if (rc) return rc;
            if (!first && memcmp(got, values, (size_t)o->nget * sizeof(double)) != 0) {
                fprintf(stderr, "fmu_master: cycle %ld, simulation %d differs from the first bitwise\n", cyc + 1,
                        pass + 1);
                return 1;
            }
            first = 0;
        }
        CHECK(a->fmi == 2 ? a->fmi2Terminate(c) : a->fmi3Terminate(c));
        if (a->fmi == 2) a->fmi2FreeInstance(c);
        else a->fmi3FreeInstance(c);
        if (print_rss && o->rss_every && (cyc + 1) % o->rss_every == 0) printf("rss %ld %ld\n", cyc + 1, resident_kib());
    }
    return 0;
}

typedef struct {
    const api *a;
    const options *o;
    const double *reference;
    int rc;
} worker;

#if defined(_WIN32)
static DWORD WINAPI run_worker(LPVOID arg)
#else
static void *run_worker(void *arg)
#endif
{
    worker *w = arg;
    double values[MAX_VARS];
    memcpy(values, w->reference, sizeof values);
    w->rc = cycles(w->a, w->o, values, 0, 0);
#if defined(_WIN32)
    return 0;
#else
    return NULL;
#endif
}

/* The run: a first simulation sets the reference values; then the cycles, in --threads threads. */
static int run(void *lib, const options *o, double *values)
{
    api a;
    if (load_api(lib, o->fmi, &a)) return 1;
    if (o->threads == 1) return cycles(&a, o, values, 1, 1);
    options one = *o;
    one.cycles = 1;
    int rc = cycles(&a, &one, values, 1, 0);
    if (rc) return rc;
    worker w[64];
#if defined(_WIN32)
    HANDLE th[64];
#else
    pthread_t th[64];
#endif
    int started = 0;
    for (int k = 0; k < o->threads; ++k) {
        w[k] = (worker){&a, o, values, 0};
#if defined(_WIN32)
        if (!(th[k] = CreateThread(NULL, 0, run_worker, &w[k], 0, NULL))) { rc = 1; break; }
#else
        if (pthread_create(&th[k], NULL, run_worker, &w[k])) { rc = 1; break; }
#endif
        ++started;
    }
    for (int k = 0; k < started; ++k) {
#if defined(_WIN32)
        WaitForSingleObject(th[k], INFINITE);
        CloseHandle(th[k]);
#else
        pthread_join(th[k], NULL);
#endif
        if (w[k].rc) rc = w[k].rc;
    }
    if (!rc) printf("threads %d agree bitwise\n", o->threads);
    return rc;
}

int main(int argc, char **argv)
{
    options o;
    if (parse_args(argc, argv, &o)) return 2;
    if (o.locale && !setlocale(LC_ALL, o.locale)) {
        fprintf(stderr, "fmu_master: locale %s is not installed\n", o.locale);
        return 3;
    }
    const char decimal_point = localeconv()->decimal_point[0];
    printf("host_decimal_point %c\n", decimal_point);
    watcher w = {.expected = decimal_point};
    atomic_init(&w.stop, 0);
    atomic_init(&w.running, 0);
#if defined(_WIN32)
    HANDLE thread = NULL;
    if (o.check_thread && !(thread = CreateThread(NULL, 0, watch, &w, 0, NULL))) return 1;
#else
    pthread_t thread;
    if (o.check_thread && pthread_create(&thread, NULL, watch, &w)) return 1;
#endif
    /* the watcher reads before the FMU is loaded, and goes on reading while it runs */
    while (o.check_thread && !atomic_load(&w.running)) {
    }
    void *lib = LOAD_LIBRARY(o.binary);
    double values[MAX_VARS];
    int rc = 1;
    if (!lib) {
#if defined(_WIN32)
        fprintf(stderr, "fmu_master: cannot load %s (error %lu)\n", o.binary, (unsigned long)GetLastError());
#else
        fprintf(stderr, "fmu_master: cannot load %s: %s\n", o.binary, dlerror());
#endif
    }
    else rc = run(lib, &o, values);
    if (o.check_thread) {
        atomic_store(&w.stop, 1);
#if defined(_WIN32)
        WaitForSingleObject(thread, INFINITE);
        CloseHandle(thread);
#else
        pthread_join(thread, NULL);
#endif
        printf("thread_locale_reads %ld changed %ld\n", w.reads, w.changed);
        if (w.changed) rc = rc ? rc : 1;
    }
    /* the host's own locale is the host's: the FMU must have left it alone */
    printf("decimal_point %s\n", localeconv()->decimal_point[0] == decimal_point ? "kept" : "changed");
    if (localeconv()->decimal_point[0] != decimal_point) rc = rc ? rc : 1;
    if (rc == 0)
        for (int k = 0; k < o.nget; ++k) {
            uint64_t bits;
            memcpy(&bits, &values[k], sizeof bits);
            printf("%u 0x%016llx\n", o.get_vr[k], (unsigned long long)bits);
        }
    return rc;
}
