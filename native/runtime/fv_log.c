/* fv_log.c -- bounded printf-style logging through the sink an entry layer gives a model. */
#include "fv_model.h"

#include <stdarg.h>
#include <stdio.h>

void fv_log(const fv_log_sink *sink, fv_status status, const char *category, const char *format, ...)
{
    char message[1024];
    va_list args;
    if (sink == NULL || sink->log == NULL) {
        return;
    }
    va_start(args, format);
    (void)vsnprintf(message, sizeof message, format, args);
    va_end(args);
    sink->log(sink->env, status, category, message);
}

void fv_format(char *out, size_t size, const char *format, ...)
{
    va_list args;
    if (out == NULL || size == 0) {
        return;
    }
    va_start(args, format);
    (void)vsnprintf(out, size, format, args);
    va_end(args);
}
