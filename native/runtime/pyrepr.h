/*
 * pyrepr.h -- Python's text conventions in C, so that the C models log the same one-line
 * messages as the Python FMUs: repr() of a float and of a str, format(x, "g"), float(text),
 * str.isspace, independent of the C locale (a host may run in a locale whose decimal point is a
 * comma: printf and strtod are adapted to it here).
 */
#ifndef FV_PYREPR_H
#define FV_PYREPR_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Enough for any repr(float) ("-2.2250738585072014e-308") and any "%g". */
#define FV_REPR_SIZE 32

/* repr(x) of a Python float: shortest round-trip digits, "1.0", "1e-05", "1e+16", "inf", "nan". */
void fv_repr_double(double x, char *out, size_t size);

/* format(x, "g") (C's %g with a '.' decimal point whatever the locale). */
void fv_format_g(double x, char *out, size_t size);

/* repr(s) of a Python str given as UTF-8 bytes: quotes chosen as Python does, escapes for
   backslash, the quote, control and non-printable characters (common cases; invalid UTF-8
   bytes are written as \xNN). The output is cut (and stays NUL-terminated) at size. */
void fv_repr_string(const char *text, size_t length, char *out, size_t size);

/* Byte length of the whitespace character at text (str.isspace: ASCII and Unicode spaces),
   0 if none. */
size_t fv_space_length(const char *text, size_t length);

/* Python's float(text) for text already stripped of surrounding whitespace: decimal literals
   with optional single underscores between digits, "inf", "infinity", "nan" (any case, signed).
   Returns 0 and *value, or -1 if Python would raise ValueError (ASCII digits only). */
int fv_parse_float(const char *text, size_t length, double *value);

/* Index of the first byte of the first invalid UTF-8 sequence (Python's UnicodeDecodeError
   start), or length when all of text is valid UTF-8. */
size_t fv_utf8_invalid_at(const char *text, size_t length);

/* strtod of a plain "[-]d.ddde[+-]dd" / "[-]ddd.ddd" string with '.' as the decimal point,
   independent of the locale. */
double fv_strtod_c(const char *text);

#ifdef __cplusplus
}
#endif

#endif /* FV_PYREPR_H */
