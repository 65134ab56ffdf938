/* pyrepr.c -- Python's repr / format / float() conventions in C (see pyrepr.h). */
#include "pyrepr.h"

#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Replace the locale's decimal point (printf's output) by '.', in place. */
static void to_c_decimal_point(char *text)
{
    const char *point = localeconv()->decimal_point;
    size_t width;
    char *found;
    if (point == NULL || point[0] == '\0' || (point[0] == '.' && point[1] == '\0')) {
        return;
    }
    width = strlen(point);
    found = strstr(text, point);
    if (found != NULL) {
        found[0] = '.';
        memmove(found + 1, found + width, strlen(found + width) + 1);
    }
}

double fv_strtod_c(const char *text)
{
    const char *point = localeconv()->decimal_point;
    char buffer[512];
    size_t length = strlen(text), width, i, j;
    if (point == NULL || point[0] == '\0' || (point[0] == '.' && point[1] == '\0')) {
        return strtod(text, NULL);
    }
    width = strlen(point);
    if (length + width >= sizeof buffer) {
        return strtod(text, NULL);
    }
    for (i = 0, j = 0; i < length; ++i) {
        if (text[i] == '.') {
            memcpy(buffer + j, point, width);
            j += width;
        } else {
            buffer[j++] = text[i];
        }
    }
    buffer[j] = '\0';
    return strtod(buffer, NULL);
}

void fv_format_g(double x, char *out, size_t size)
{
    if (size == 0) {
        return;
    }
    if (isnan(x)) {
        (void)snprintf(out, size, "nan");
        return;
    }
    if (isinf(x)) {
        (void)snprintf(out, size, x > 0 ? "inf" : "-inf");
        return;
    }
    (void)snprintf(out, size, "%g", x);
    to_c_decimal_point(out);
}

void fv_repr_double(double x, char *out, size_t size)
{
    char sci[40], digits[24], result[48];
    int precision, exponent, n_digits, decpt, k, negative;
    const char *mantissa;
    char *e;
    size_t pos = 0;

    if (size == 0) {
        return;
    }
    if (isnan(x)) {
        (void)snprintf(out, size, "nan");
        return;
    }
    if (isinf(x)) {
        (void)snprintf(out, size, x > 0 ? "inf" : "-inf");
        return;
    }
    if (x == 0.0) {
        (void)snprintf(out, size, signbit(x) ? "-0.0" : "0.0");
        return;
    }
    /* shortest correctly rounded digits that read back as x */
    for (precision = 0; precision <= 16; ++precision) {
        (void)snprintf(sci, sizeof sci, "%.*e", precision, x);
        to_c_decimal_point(sci);
        if (fv_strtod_c(sci) == x) {
            break;
        }
    }
    negative = sci[0] == '-';
    mantissa = sci + negative;
    e = strchr(sci, 'e');
    exponent = atoi(e + 1);
    n_digits = 0;
    for (k = 0; mantissa + k < e; ++k) {
        if (mantissa[k] >= '0' && mantissa[k] <= '9') {
            digits[n_digits++] = mantissa[k];
        }
    }
    while (n_digits > 1 && digits[n_digits - 1] == '0') {
        --n_digits;
    }
    digits[n_digits] = '\0';
    decpt = exponent + 1;
    if (negative) {
        result[pos++] = '-';
    }
    if (decpt <= -4 || decpt > 16) {  /* exponent notation, as float_repr_style 'short' */
        result[pos++] = digits[0];
        if (n_digits > 1) {
            result[pos++] = '.';
            memcpy(result + pos, digits + 1, (size_t)(n_digits - 1));
            pos += (size_t)(n_digits - 1);
        }
        (void)snprintf(result + pos, sizeof result - pos, "e%c%02d", exponent < 0 ? '-' : '+',
                       exponent < 0 ? -exponent : exponent);
    } else if (decpt <= 0) {
        result[pos++] = '0';
        result[pos++] = '.';
        for (k = 0; k < -decpt; ++k) {
            result[pos++] = '0';
        }
        memcpy(result + pos, digits, (size_t)n_digits);
        pos += (size_t)n_digits;
        result[pos] = '\0';
    } else {
        for (k = 0; k < decpt; ++k) {
            result[pos++] = k < n_digits ? digits[k] : '0';
        }
        result[pos++] = '.';
        if (n_digits > decpt) {
            memcpy(result + pos, digits + decpt, (size_t)(n_digits - decpt));
            pos += (size_t)(n_digits - decpt);
        } else {
            result[pos++] = '0';
        }
        result[pos] = '\0';
    }
    (void)snprintf(out, size, "%s", result);
}

/* Decode one UTF-8 character; returns its byte length (0 for an invalid sequence). */
static size_t utf8_decode(const unsigned char *s, size_t length, unsigned long *code)
{
    size_t n, i;
    unsigned long c;
    if (length == 0) {
        return 0;
    }
    if (s[0] < 0x80) {
        *code = s[0];
        return 1;
    }
    if (s[0] >= 0xC2 && s[0] <= 0xDF) {
        n = 2;
        c = s[0] & 0x1Fu;
    } else if (s[0] >= 0xE0 && s[0] <= 0xEF) {
        n = 3;
        c = s[0] & 0x0Fu;
    } else if (s[0] >= 0xF0 && s[0] <= 0xF4) {
        n = 4;
        c = s[0] & 0x07u;
    } else {
        return 0;
    }
    if (length < n) {
        return 0;
    }
    for (i = 1; i < n; ++i) {
        if ((s[i] & 0xC0u) != 0x80u) {
            return 0;
        }
        c = (c << 6) | (s[i] & 0x3Fu);
    }
    if ((n == 3 && (c < 0x800 || (c >= 0xD800 && c <= 0xDFFF))) || (n == 4 && (c < 0x10000 || c > 0x10FFFF))) {
        return 0;
    }
    *code = c;
    return n;
}

size_t fv_utf8_invalid_at(const char *text, size_t length)
{
    const unsigned char *s = (const unsigned char *)text;
    size_t i = 0;
    unsigned long code;
    while (i < length) {
        size_t n;
        if (s[i] < 0x80) {
            ++i;
            continue;
        }
        n = utf8_decode(s + i, length - i, &code);
        if (n == 0) {
            return i;
        }
        i += n;
    }
    return length;
}

static int unicode_space(unsigned long c)
{
    return (c >= 0x09 && c <= 0x0D) || (c >= 0x1C && c <= 0x20) || c == 0x85 || c == 0xA0 || c == 0x1680
        || (c >= 0x2000 && c <= 0x200A) || c == 0x2028 || c == 0x2029 || c == 0x202F || c == 0x205F
        || c == 0x3000;
}

size_t fv_space_length(const char *text, size_t length)
{
    unsigned long code = 0;
    size_t n = utf8_decode((const unsigned char *)text, length, &code);
    return (n > 0 && unicode_space(code)) ? n : 0;
}

/* str.isprintable for the characters a thrust file or a file name plausibly holds: ASCII
   controls, C1 controls, the Unicode spaces other than ' ', format characters and private use
   are not printable. */
static int unicode_printable(unsigned long c)
{
    if (c < 0x20 || c == 0x7F || (c >= 0x80 && c <= 0xA0) || c == 0xAD) {
        return 0;
    }
    if (c == 0x20) {
        return 1;
    }
    if (unicode_space(c) || (c >= 0x200B && c <= 0x200F) || (c >= 0x202A && c <= 0x202E)
        || (c >= 0x2060 && c <= 0x206F) || c == 0xFEFF || (c >= 0xE000 && c <= 0xF8FF)
        || (c >= 0xFFF9 && c <= 0xFFFB) || c >= 0xF0000) {
        return 0;
    }
    return 1;
}

void fv_repr_string(const char *text, size_t length, char *out, size_t size)
{
    const unsigned char *s = (const unsigned char *)text;
    int has_single = 0, has_double = 0;
    char quote;
    size_t i, pos = 0;
    char piece[24];

    if (size == 0) {
        return;
    }
    for (i = 0; i < length; ++i) {
        has_single |= s[i] == '\'';
        has_double |= s[i] == '"';
    }
    quote = (has_single && !has_double) ? '"' : '\'';
#define FV_PUT(str) do { size_t w_ = strlen(str); if (pos + w_ + 1 >= size) goto done; \
    memcpy(out + pos, (str), w_); pos += w_; } while (0)
    piece[0] = quote;
    piece[1] = '\0';
    FV_PUT(piece);
    i = 0;
    while (i < length) {
        unsigned long code = 0;
        size_t n = utf8_decode(s + i, length - i, &code);
        if (n == 0) {
            (void)snprintf(piece, sizeof piece, "\\x%02x", (unsigned)s[i]);
            FV_PUT(piece);
            ++i;
            continue;
        }
        if (code == '\\' || code == (unsigned long)quote) {
            piece[0] = '\\';
            piece[1] = (char)code;
            piece[2] = '\0';
        } else if (code == '\t') {
            (void)snprintf(piece, sizeof piece, "\\t");
        } else if (code == '\n') {
            (void)snprintf(piece, sizeof piece, "\\n");
        } else if (code == '\r') {
            (void)snprintf(piece, sizeof piece, "\\r");
        } else if (!unicode_printable(code)) {
            if (code <= 0xFF) {
                (void)snprintf(piece, sizeof piece, "\\x%02lx", code);
            } else if (code <= 0xFFFF) {
                (void)snprintf(piece, sizeof piece, "\\u%04lx", code);
            } else {
                (void)snprintf(piece, sizeof piece, "\\U%08lx", code);
            }
        } else {
            memcpy(piece, s + i, n);
            piece[n] = '\0';
        }
        FV_PUT(piece);
        i += n;
    }
    piece[0] = quote;
    piece[1] = '\0';
    FV_PUT(piece);
done:
#undef FV_PUT
    out[pos] = '\0';
}

static int lower(int c)
{
    return (c >= 'A' && c <= 'Z') ? c - 'A' + 'a' : c;
}

static int equal_nocase(const char *text, size_t length, const char *word)
{
    size_t i;
    if (strlen(word) != length) {
        return 0;
    }
    for (i = 0; i < length; ++i) {
        if (lower((unsigned char)text[i]) != word[i]) {
            return 0;
        }
    }
    return 1;
}

/* digitpart: digit (["_"] digit)*; returns the index after it (start if none), copies digits */
static size_t digit_part(const char *text, size_t length, size_t i, char *copy, size_t *n_copy, size_t cap)
{
    size_t start = i;
    while (i < length) {
        if (text[i] >= '0' && text[i] <= '9') {
            if (*n_copy + 1 < cap) {
                copy[(*n_copy)++] = text[i];
            } else {
                return (size_t)-1;
            }
            ++i;
        } else if (text[i] == '_' && i > start && i + 1 < length && text[i + 1] >= '0' && text[i + 1] <= '9') {
            ++i;
        } else {
            break;
        }
    }
    return i;
}

int fv_parse_float(const char *text, size_t length, double *value)
{
    char copy[512];
    size_t n = 0, i = 0, before, after;
    int negative = 0, mantissa_digits = 0;

    if (length == 0) {
        return -1;
    }
    if (text[0] == '+' || text[0] == '-') {
        negative = text[0] == '-';
        copy[n++] = text[0];
        ++i;
    }
    if (equal_nocase(text + i, length - i, "inf") || equal_nocase(text + i, length - i, "infinity")) {
        *value = negative ? -HUGE_VAL : HUGE_VAL;
        return 0;
    }
    if (equal_nocase(text + i, length - i, "nan")) {
        *value = negative ? -NAN : NAN;
        return 0;
    }
    before = i;
    i = digit_part(text, length, i, copy, &n, sizeof copy);
    if (i == (size_t)-1) {
        return -1;
    }
    mantissa_digits += i > before;
    if (i < length && text[i] == '.') {
        copy[n++] = '.';
        ++i;
        after = i;
        i = digit_part(text, length, i, copy, &n, sizeof copy);
        if (i == (size_t)-1) {
            return -1;
        }
        mantissa_digits += i > after;
    }
    if (mantissa_digits == 0) {
        return -1;
    }
    if (i < length && (text[i] == 'e' || text[i] == 'E')) {
        copy[n++] = 'e';
        ++i;
        if (i < length && (text[i] == '+' || text[i] == '-')) {
            copy[n++] = text[i];
            ++i;
        }
        before = i;
        i = digit_part(text, length, i, copy, &n, sizeof copy);
        if (i == (size_t)-1 || i == before) {
            return -1;
        }
    }
    if (i != length || n + 1 >= sizeof copy) {
        return -1;
    }
    copy[n] = '\0';
    *value = fv_strtod_c(copy);
    return 0;
}
