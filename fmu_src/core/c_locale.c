/*
 * c_locale.c: strtod and vsnprintf in the C locale (see c_locale.h).
 */
#include "c_locale.h"

#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

/* "inf", "+inf", "-inf", "infinity" (any case): C99's strtod reads them, msvcrt's does not. Returns 1 and
 * sets *v and *end where s is one. */
static int read_infinity(const char *s, char **end, double *v)
{
    const char *p = s;
    while (*p == ' ' || *p == '\t') ++p;
    const int neg = *p == '-';
    if (*p == '-' || *p == '+') ++p;
    static const char inf[] = "infinity";
    int k = 0;
    while (k < 8 && (p[k] | 0x20) == inf[k]) ++k;
    if (k != 3 && k != 8) return 0;
    *v = neg ? -INFINITY : INFINITY;
    if (end) *end = (char *)(p + k);
    return 1;
}

#if defined(_WIN32)

/* MSVCRT / UCRT: the _l variants take a locale object; nothing process- or thread-wide changes. */
double manip_strtod_c(const char *s, char **end)
{
    double inf;
    if (read_infinity(s, end, &inf)) return inf;
    _locale_t c = _create_locale(LC_NUMERIC, "C");
    if (!c) return strtod(s, end); /* out of memory: the host's locale is the only one left */
    const double v = _strtod_l(s, end, c);
    _free_locale(c);
    return v;
}

int manip_vsnprintf_c(char *buf, size_t n, const char *fmt, va_list ap)
{
    if (n == 0) return 0;
    _locale_t c = _create_locale(LC_NUMERIC, "C");
    const int r = c ? _vsnprintf_l(buf, n, fmt, c, ap) : vsnprintf(buf, n, fmt, ap);
    if (c) _free_locale(c);
    buf[n - 1] = '\0'; /* _vsnprintf_l does not terminate a truncated string */
    return r;
}

#else

/* POSIX 2008: uselocale() switches this thread only. glibc serves "C" from a static object,
 * so newlocale allocates nothing here; where it fails (out of memory) the host's locale is
 * used as the only one left. */
#if defined(__APPLE__)
#include <xlocale.h>
#endif

typedef struct {
    locale_t c, previous;
} c_scope;

static c_scope enter_c(void)
{
    c_scope s;
    s.c = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
    s.previous = s.c ? uselocale(s.c) : (locale_t)0;
    return s;
}

static void leave(c_scope s)
{
    if (!s.c) return;
    uselocale(s.previous);
    freelocale(s.c);
}

double manip_strtod_c(const char *s, char **end)
{
    double inf;
    if (read_infinity(s, end, &inf)) return inf;
    const c_scope sc = enter_c();
    const double v = strtod(s, end);
    leave(sc);
    return v;
}

int manip_vsnprintf_c(char *buf, size_t n, const char *fmt, va_list ap)
{
    if (n == 0) return 0;
    const c_scope sc = enter_c();
    const int r = vsnprintf(buf, n, fmt, ap);
    leave(sc);
    return r;
}

#endif

int manip_snprintf_c(char *buf, size_t n, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    const int r = manip_vsnprintf_c(buf, n, fmt, ap);
    va_end(ap);
    return r;
}
