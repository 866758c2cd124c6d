/* The Python loader of formation-cosim's FMUs: finds and loads a CPython 3 shared
   library for pythonfmu's bridge when the host process has none (docs/interop.md).

   Order, first that loads wins:
   1. FORMATION_COSIM_LIBPYTHON, a path to a libpython3.X.so (when it is set and does
      not load, the FMU refuses: it does not quietly take another Python);
   2. the interpreter the FMU was built with, as fmus/build.py recorded it in
      resources/formation_cosim_python.txt (its library and its sys.base_prefix);
   3. the python3 on the host's PATH, asked for its library and prefix;
   4. libpython3.X.so.1.0 (X = 20 down to 6) by the dynamic loader's own search.
   The library is loaded with RTLD_GLOBAL, so the bridge and Python's own extension
   modules find its symbols. Its home (Py_SetPythonHome) is the prefix of 2 and 3, and
   for 1 and 4 the first folder above the library that holds lib/python3.X/os.py;
   PYTHONHOME in the environment, when set, is left to Python and wins. A host with
   Python loaded already (fmpy, libcosimpy: Py_IsInitialized is in its global scope) is
   used as it is. */
#define _GNU_SOURCE
#include "loader.h"

#include <ctype.h>
#include <dlfcn.h>
#include <fcntl.h>
#include <limits.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <wchar.h>

extern char **environ;

#define LOCAL __attribute__((visibility("hidden")))

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static int loaded;              /* read with __atomic_load_n */
static void *bridge;
static char here[PATH_MAX];     /* the folder of this library: binaries/<platform> */

__attribute__((constructor)) static void find_here(void)
{
    Dl_info info;
    char real[PATH_MAX];
    if (dladdr((void *)&find_here, &info) && info.dli_fname
            && realpath(info.dli_fname, real)) {
        char *slash = strrchr(real, '/');
        if (slash) {
            *slash = '\0';
            snprintf(here, sizeof here, "%s", real);
        }
    }
}

/* the host unloads the FMU: unload the bridge with it, as when the bridge was the
   FMU's binary (its own destructor finalizes a Python it initialized) */
__attribute__((destructor)) static void close_bridge(void)
{
    if (bridge)
        dlclose(bridge);
}

static void append(char *buf, size_t n, const char *fmt, ...)
{
    size_t used = strlen(buf);
    va_list ap;
    if (used + 1 >= n)
        return;
    va_start(ap, fmt);
    vsnprintf(buf + used, n - used, fmt, ap);
    va_end(ap);
}

static int is_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* "3.11" of Py_GetVersion()'s "3.11.7 (main, ...)" into out; 0 unless CPython 3 */
static int python_version(void *h, char *out, size_t n)
{
    const char *(*version)(void) = (const char *(*)(void))dlsym(h, "Py_GetVersion");
    const char *v = version ? version() : NULL;
    size_t k = 0;
    int dots = 0;
    if (!v || v[0] != '3' || v[1] != '.')
        return 0;
    while (v[k] && k + 1 < n && (v[k] == '.' || (v[k] >= '0' && v[k] <= '9'))) {
        if (v[k] == '.' && ++dots == 2)
            break;
        out[k] = v[k];
        k++;
    }
    out[k] = '\0';
    return 1;
}

/* the first folder above the library that holds lib/pythonX.Y/os.py (Python's own
   landmark): /usr for /usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0, the prefix for
   <prefix>/lib/libpython3.11.so */
static int home_above(void *h, const char *version, char *home, size_t n)
{
    Dl_info info;
    char dir[PATH_MAX], landmark[PATH_MAX + 32];
    void *sym = dlsym(h, "Py_IsInitialized");
    if (!sym || !dladdr(sym, &info) || !info.dli_fname || !realpath(info.dli_fname, dir))
        return 0;
    for (int up = 0; up < 5; up++) {
        char *slash = strrchr(dir, '/');
        if (!slash)
            return 0;
        *slash = '\0';
        snprintf(landmark, sizeof landmark, "%s/lib/python%s/os.py", dir, version);
        if (is_file(landmark)) {
            snprintf(home, n, "%s", dir[0] ? dir : "/");
            return 1;
        }
    }
    return 0;
}

/* Tell the not yet initialized Python h its home, unless PYTHONHOME is set (Python
   reads it itself). home NULL: the landmark above the library. */
static void set_home(void *h, const char *home, const char *version, char *note, size_t nnote)
{
    char found[PATH_MAX];
    void (*set)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(h, "Py_SetPythonHome");
    wchar_t *(*decode)(const char *, size_t *) =
        (wchar_t *(*)(const char *, size_t *))dlsym(h, "Py_DecodeLocale");
    const char *env = getenv("PYTHONHOME");
    if (env && *env) {
        append(note, nnote, ", home %s from PYTHONHOME", env);
        return;
    }
    if (!home || !*home) {
        if (!home_above(h, version, found, sizeof found)) {
            append(note, nnote, ", home left to Python (no lib/python%s/os.py above it)",
                   version);
            return;
        }
        home = found;
    }
    if (!set || !decode) {
        append(note, nnote, ", home left to Python (it has no Py_SetPythonHome)");
        return;
    }
    /* Python keeps the pointer: it lives as long as the process */
    wchar_t *w = decode(home, NULL);
    if (w) {
        set(w);
        append(note, nnote, ", home %s", home);
    }
}

/* Load the CPython 3 library lib with its symbols global; 1 when it loaded (note says
   which), else 0 with the reason in err. */
static int try_python(const char *lib, const char *home, const char *from,
                      char *err, size_t nerr, char *note, size_t nnote)
{
    char version[16];
    void *h = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
    int (*initialized)(void);
    if (!h) {
        const char *e = dlerror();
        snprintf(err, nerr, "%s", e ? e : "cannot be loaded");
        return 0;
    }
    initialized = (int (*)(void))dlsym(h, "Py_IsInitialized");
    if (!initialized || !python_version(h, version, sizeof version)) {
        snprintf(err, nerr, "%s is not a CPython 3 shared library", lib);
        dlclose(h);
        return 0;
    }
    {
        const char *(*full)(void) = (const char *(*)(void))dlsym(h, "Py_GetVersion");
        const char *v = full();
        snprintf(note, nnote, "Python %.*s from %s (%s)", (int)strcspn(v, " "), v, lib, from);
    }
    if (!initialized())
        set_home(h, home, version, note, nnote);
    return 1;
}

/* "/a b/resources" of "file:///a%20b/resources/", "file:/a", "file://localhost/a" or a
   plain path */
static void resource_dir(const char *location, char *out, size_t n)
{
    const char *p = location;
    size_t k = 0;
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            if (*p != '/') {            /* an authority: localhost */
                const char *slash = strchr(p, '/');
                p = slash ? slash : p + strlen(p);
            }
        }
        for (; *p && k + 1 < n; p++) {
            unsigned v;
            if (p[0] == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])
                    && sscanf(p + 1, "%2x", &v) == 1) {
                out[k++] = (char)v;
                p += 2;
            } else {
                out[k++] = *p;
            }
        }
        out[k] = '\0';
    } else {
        snprintf(out, n, "%s", p);
    }
    k = strlen(out);
    while (k > 1 && out[k - 1] == '/')
        out[--k] = '\0';
}

/* the three lines of ask_python.py's answer (the record, or python3's): its library
   (may be empty), its home, its executable; 0 unless it has the home */
static int parse_answer(const char *text, char *lib, char *home, char *exe, size_t n)
{
    char *out[3] = {lib, home, exe};
    const char *line = text;
    for (int k = 0; k < 3; k++) {
        size_t len = line ? strcspn(line, "\r\n") : 0;
        snprintf(out[k], n, "%.*s", (int)(len < n ? len : n - 1), line ? line : "");
        line = line ? strchr(line, '\n') : NULL;
        if (line)
            line++;
    }
    return home[0] != '\0';
}

static size_t read_all(FILE *f, char *buf, size_t n)
{
    size_t got = 0, k;
    while (got + 1 < n && (k = fread(buf + got, 1, n - 1 - got, f)) > 0)
        got += k;
    buf[got] = '\0';
    return got;
}

/* python3 on PATH runs ask_python.py (compiled in as FCOSIM_ASK_PYTHON): its answer,
   or "" when there is no python3 */
static void ask_python3(char *answer, size_t n)
{
    char *argv[] = {"python3", "-c", FCOSIM_ASK_PYTHON, NULL};
    posix_spawn_file_actions_t actions;
    int fds[2];
    pid_t pid;
    answer[0] = '\0';
    if (pipe(fds) != 0)
        return;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], 1);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
    if (posix_spawnp(&pid, "python3", &actions, NULL, argv, environ) == 0) {
        FILE *f;
        close(fds[1]);
        f = fdopen(fds[0], "r");
        if (f) {
            read_all(f, answer, n);
            fclose(f);
        } else {
            close(fds[0]);
        }
        waitpid(pid, NULL, 0);
    } else {
        close(fds[0]);
        close(fds[1]);
    }
    posix_spawn_file_actions_destroy(&actions);
}

static int find_python(const char *resources, char *why, size_t nwhy, char *note, size_t nnote)
{
    char searched[3072] = "", err[1024], dir[PATH_MAX], path[PATH_MAX + 64];
    char lib[PATH_MAX], home[PATH_MAX], exe[PATH_MAX], answer[3 * PATH_MAX + 8];
    const char *env = getenv(FCOSIM_ENV_LIBPYTHON);

    /* 1. the environment variable */
    if (env && *env) {
        if (try_python(env, NULL, FCOSIM_ENV_LIBPYTHON, err, sizeof err, note, nnote))
            return 0;
        snprintf(why, nwhy, "%s=%s: %s; set it to a CPython 3 shared library "
                 "(libpython3.X.so), or unset it to let the FMU search", FCOSIM_ENV_LIBPYTHON,
                 env, err);
        return -1;
    }
    append(searched, sizeof searched, "%s (not set)", FCOSIM_ENV_LIBPYTHON);

    /* 2. the interpreter the FMU was built with */
    if (resources && *resources) {
        FILE *f;
        resource_dir(resources, dir, sizeof dir);
        snprintf(path, sizeof path, "%s/%s", dir, FCOSIM_RECORD);
        f = fopen(path, "r");
        if (!f) {
            append(searched, sizeof searched, "; %s (none)", path);
        } else {
            read_all(f, answer, sizeof answer);
            fclose(f);
            if (!parse_answer(answer, lib, home, exe, PATH_MAX) || !*lib) {
                append(searched, sizeof searched, "; the Python the FMU was built with, "
                       "%s (no shared library)", *exe ? exe : path);
            } else if (try_python(lib, home, "the Python the FMU was built with", err,
                                  sizeof err, note, nnote)) {
                return 0;
            } else {
                append(searched, sizeof searched, "; the Python the FMU was built with, "
                       "%s (%s)", lib, err);
            }
        }
    } else {
        append(searched, sizeof searched, "; the recorded Python (the host gave no "
               "resource location)");
    }

    /* 3. python3 on PATH */
    ask_python3(answer, sizeof answer);
    if (!parse_answer(answer, lib, home, exe, PATH_MAX)) {
        const char *path_env = getenv("PATH");
        append(searched, sizeof searched, "; python3 on PATH (none on %s)",
               path_env ? path_env : "an unset PATH");
    } else if (!*lib) {
        append(searched, sizeof searched, "; python3 on PATH, %s (no shared library)", exe);
    } else {
        char from[PATH_MAX + 32];
        snprintf(from, sizeof from, "python3 on PATH, %s", exe);
        if (try_python(lib, home, from, err, sizeof err, note, nnote))
            return 0;
        append(searched, sizeof searched, "; python3 on PATH, %s (%s)", lib, err);
    }

    /* 4. the dynamic loader's search */
    for (int minor = 20; minor >= 6; minor--) {
        char soname[32];
        snprintf(soname, sizeof soname, "libpython3.%d.so.1.0", minor);
        if (try_python(soname, NULL, "the dynamic loader's search", err, sizeof err,
                       note, nnote))
            return 0;
    }
    append(searched, sizeof searched, "; libpython3.20.so.1.0 to libpython3.6.so.1.0 on "
           "the dynamic loader's path (none)");
    snprintf(why, nwhy, "no CPython 3 shared library found for this FMU's Python code; "
             "searched %s. Set %s to a libpython3.X.so (for example "
             "/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0), or install a python3 with "
             "its shared library (Debian, Ubuntu: the package libpython3.X)", searched,
             FCOSIM_ENV_LIBPYTHON);
    return -1;
}

LOCAL int fcosim_loaded(void)
{
    return __atomic_load_n(&loaded, __ATOMIC_ACQUIRE);
}

LOCAL int fcosim_load(const char *resources, const char *const names[], void *table[],
                      size_t n, char *why, size_t nwhy, char *note, size_t nnote)
{
    char path[PATH_MAX + 64], found[2048];
    int status = 0;
    why[0] = note[0] = found[0] = '\0';
    pthread_mutex_lock(&lock);
    if (loaded)
        goto done;
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        status = find_python(resources, why, nwhy, found, sizeof found);
        if (status)
            goto done;
        snprintf(note, nnote, "formation-cosim loader: %s", found);
    }
    snprintf(path, sizeof path, "%s/%s", here, FCOSIM_BRIDGE);
    if (!bridge)
        bridge = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!bridge) {
        const char *e = dlerror();
        snprintf(why, nwhy, "cannot load pythonfmu's bridge: %s; the FMU is incomplete "
                 "(rebuild it)", e ? e : path);
        status = -1;
        goto done;
    }
    for (size_t k = 0; k < n; k++) {
        table[k] = dlsym(bridge, names[k]);
        if (!table[k]) {
            snprintf(why, nwhy, "pythonfmu's bridge %s has no %s; rebuild the FMU", path,
                     names[k]);
            status = -1;
            goto done;
        }
    }
    __atomic_store_n(&loaded, 1, __ATOMIC_RELEASE);
done:
    pthread_mutex_unlock(&lock);
    if (status) {
        /* one line, said by whom */
        char line[4096];
        snprintf(line, sizeof line, "formation-cosim loader: %s", why);
        snprintf(why, nwhy, "%s", line);
    }
    return status;
}
