/* The FMI 2.0 logger callback is variadic (printf-style), which stable Rust cannot define.
   This shim formats the message and hands the finished text to the Rust sink whose address
   the driver stores, with its context, in the componentEnvironment it registers. */
#include <stdarg.h>
#include <stdio.h>

typedef void (*tibiafmu_sink)(void *ctx, const char *instance, int status, const char *category, const char *text);

struct tibiafmu_log_env {
    tibiafmu_sink sink;
    void *ctx;
};

void tibiafmu_logger(void *env, const char *instance, int status, const char *category, const char *message, ...) {
    struct tibiafmu_log_env *e = env;
    char buf[4096];
    va_list ap;
    if (!e || !e->sink) {
        return;
    }
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message ? message : "", ap);
    va_end(ap);
    e->sink(e->ctx, instance, status, category, buf);
}
