/* A minimal native FMI 2.0 co-simulation host with no Python of its own, for
   tests/test_native_host.py: loads WmrPlant's binary, drives v = 0.2 m/s for 1 s in
   100 steps and prints x. Usage: host BINARY.so GUID RESOURCES_URI */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <stdarg.h>
typedef void* C;
typedef struct { void (*logger)(void*, const char*, int, const char*, const char*, ...);
  void* (*alloc)(size_t, size_t); void (*freem)(void*); void* step; void* env; } CB;
static void logger(void* e, const char* n, int s, const char* c, const char* m, ...) {
  va_list a; va_start(a, m); fprintf(stderr, "[%s %d] ", n, s); vfprintf(stderr, m, a); fprintf(stderr, "\n"); va_end(a); }
int main(int argc, char** argv) {
  /* argv: so, guid, resources-uri */
  void* h = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!h) { printf("dlopen failed: %s\n", dlerror()); return 2; }
  C (*inst)(const char*, int, const char*, const char*, const CB*, int, int) = dlsym(h, "fmi2Instantiate");
  int (*setup)(C, int, double, double, int, double) = dlsym(h, "fmi2SetupExperiment");
  int (*enter)(C) = dlsym(h, "fmi2EnterInitializationMode");
  int (*exit_)(C) = dlsym(h, "fmi2ExitInitializationMode");
  int (*setr)(C, const unsigned*, size_t, const double*) = dlsym(h, "fmi2SetReal");
  int (*getr)(C, const unsigned*, size_t, double*) = dlsym(h, "fmi2GetReal");
  int (*dostep)(C, double, double, int) = dlsym(h, "fmi2DoStep");
  int (*term)(C) = dlsym(h, "fmi2Terminate");
  void (*freei)(C) = dlsym(h, "fmi2FreeInstance");
  CB cb = { logger, calloc, free, 0, 0 };
  C c = inst("native", 1, argv[2], argv[3], &cb, 0, 1);
  if (!c) { printf("fmi2Instantiate failed\n"); return 3; }
  setup(c, 0, 0.0, 0.0, 0, 0.0); enter(c); exit_(c);
  unsigned vr_v = 3, vr_x = 0; double v = 0.2, x = -1;
  for (int k = 0; k < 100; k++) { setr(c, &vr_v, 1, &v); if (dostep(c, k * 0.01, 0.01, 1) > 1) { printf("step failed\n"); return 4; } }
  getr(c, &vr_x, 1, &x);
  printf("x(1 s) = %.15g\n", x);
  term(c); freei(c); return 0;
}
