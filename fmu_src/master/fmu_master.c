/*
 * fmu_master.c: a small FMI 2.0 / 3.0 Co-Simulation master, the project's own, for
 * running an FMU's binary as a foreign host would: compiled for every target
 * (native, and under qemu or wine for the cross builds), optionally inside a host
 * locale such as de_DE.UTF-8 (setlocale before loading, as GUI importers do).
 *
 *   fmu_master --fmi 2|3 --binary LIB --resources DIR --token GUID --stop T --step H
 *              [--tolerance TOL] [--locale NAME] [--check-thread-locale]
 *              [--set VR=VALUE ...] [--get VR[,VR...]]
 *
 * Every --set is a Float64 (fmi2Real) written after instantiation; inputs keep their value
 * over the run. At the stop time the --get variables are printed one per line as
 * "VR 0x<IEEE-754 bits>", which is exact and independent of any locale.
 * --check-thread-locale runs a second thread that reads localeconv()->decimal_point while
 * the FMU is instantiated and simulated, and fails if it ever changes.
 * Exit status: 0 success, 1 an FMI call failed, 2 bad arguments, 3 the locale is missing.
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

#define SYMBOL(T, name)                                                         \
    T *name = (T *)LOAD_SYMBOL(lib, #name);                                     \
    if (!name) { fprintf(stderr, "fmu_master: %s is missing\n", #name); return 1; }
#define CHECK(call)                                                             \
    do {                                                                        \
        const int status_ = (int)(call);                                        \
        if (status_ > 1) { fprintf(stderr, "fmu_master: %s returned %d\n", #call, status_); return 1; } \
    } while (0)

static int run_fmi2(void *lib, const options *o, double *values)
{
    SYMBOL(fmi2InstantiateTYPE, fmi2Instantiate)
    SYMBOL(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    SYMBOL(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    SYMBOL(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    SYMBOL(fmi2SetRealTYPE, fmi2SetReal)
    SYMBOL(fmi2GetRealTYPE, fmi2GetReal)
    SYMBOL(fmi2DoStepTYPE, fmi2DoStep)
    SYMBOL(fmi2TerminateTYPE, fmi2Terminate)
    SYMBOL(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    /* fmuResourceLocation is a URI: file:///abs/path (drive letters as file:///C:/...) */
    char uri[4200];
    const char *r = o->resources;
    snprintf(uri, sizeof uri, "file://%s%s", r[0] == '/' ? "" : "/", r);
    for (char *p = uri; *p; ++p)
        if (*p == '\\') *p = '/';
    const fmi2CallbackFunctions cb = {log_fmi2, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("master", fmi2CoSimulation, o->token, uri, &cb, fmi2False, fmi2False);
    if (!c) { fprintf(stderr, "fmu_master: fmi2Instantiate failed\n"); return 1; }
    for (int k = 0; k < o->nset; ++k) CHECK(fmi2SetReal(c, &o->set_vr[k], 1, &o->set_value[k]));
    CHECK(fmi2SetupExperiment(c, fmi2True, o->tolerance, 0.0, fmi2True, o->stop));
    CHECK(fmi2EnterInitializationMode(c));
    CHECK(fmi2ExitInitializationMode(c));
    const long steps = (long)(o->stop / o->step + 0.5);
    for (long k = 0; k < steps; ++k) CHECK(fmi2DoStep(c, (double)k * o->step, o->step, fmi2True));
    if (o->nget) CHECK(fmi2GetReal(c, o->get_vr, (size_t)o->nget, values));
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    return 0;
}

static int run_fmi3(void *lib, const options *o, double *values)
{
    SYMBOL(fmi3InstantiateCoSimulationTYPE, fmi3InstantiateCoSimulation)
    SYMBOL(fmi3EnterInitializationModeTYPE, fmi3EnterInitializationMode)
    SYMBOL(fmi3ExitInitializationModeTYPE, fmi3ExitInitializationMode)
    SYMBOL(fmi3SetFloat64TYPE, fmi3SetFloat64)
    SYMBOL(fmi3GetFloat64TYPE, fmi3GetFloat64)
    SYMBOL(fmi3DoStepTYPE, fmi3DoStep)
    SYMBOL(fmi3TerminateTYPE, fmi3Terminate)
    SYMBOL(fmi3FreeInstanceTYPE, fmi3FreeInstance)
    fmi3Instance c = fmi3InstantiateCoSimulation("master", o->token, o->resources, fmi3False, fmi3False, fmi3False,
                                                 fmi3False, NULL, 0, NULL, log_fmi3, NULL);
    if (!c) { fprintf(stderr, "fmu_master: fmi3InstantiateCoSimulation failed\n"); return 1; }
    for (int k = 0; k < o->nset; ++k) CHECK(fmi3SetFloat64(c, &o->set_vr[k], 1, &o->set_value[k], 1));
    CHECK(fmi3EnterInitializationMode(c, fmi3True, o->tolerance, 0.0, fmi3True, o->stop));
    CHECK(fmi3ExitInitializationMode(c));
    const long steps = (long)(o->stop / o->step + 0.5);
    for (long k = 0; k < steps; ++k) {
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = 0.0;
        CHECK(fmi3DoStep(c, (double)k * o->step, o->step, fmi3True, &event, &terminate, &early, &last));
        if (terminate) { fprintf(stderr, "fmu_master: the FMU asked to terminate at t = %ld steps\n", k); return 1; }
    }
    if (o->nget) CHECK(fmi3GetFloat64(c, o->get_vr, (size_t)o->nget, values, (size_t)o->nget));
    CHECK(fmi3Terminate(c));
    fmi3FreeInstance(c);
    return 0;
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
    else rc = o.fmi == 2 ? run_fmi2(lib, &o, values) : run_fmi3(lib, &o, values);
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
