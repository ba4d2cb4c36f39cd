/*
 * c_locale.h: numbers read and written in the C locale, whatever the host process
 * has set with setlocale (a German host's decimal comma must not change "0.5").
 *
 * POSIX: a thread-local uselocale() around the call, so the host's other threads keep
 * their locale; Windows: the _l variants with a "C" _locale_t. Never setlocale().
 * Doubles round-trip exactly with "%.17g".
 */
#ifndef MANIP_C_LOCALE_H
#define MANIP_C_LOCALE_H

#include <stdarg.h>
#include <stddef.h>

/* strtod in the C locale. */
double manip_strtod_c(const char *s, char **end);

/* vsnprintf / snprintf in the C locale; the output is always terminated (n > 0). */
int manip_vsnprintf_c(char *buf, size_t n, const char *fmt, va_list ap);
int manip_snprintf_c(char *buf, size_t n, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

#endif
