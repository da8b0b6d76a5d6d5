/* The FMI 2.0 logger callback is variadic (printf-style), which stable Rust cannot define.
   This shim formats the message and hands the finished text to Rust. */
#include <stdarg.h>
#include <stdio.h>

extern void tibiafmu_log_sink(void *env, const char *instance, int status, const char *category, const char *text);

void tibiafmu_logger(void *env, const char *instance, int status, const char *category, const char *message, ...) {
    char buf[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message ? message : "", ap);
    va_end(ap);
    tibiafmu_log_sink(env, instance, status, category, buf);
}
