/* vbi pyshim: the binary of our FMUs on Linux, in front of pythonfmu's own.
 *
 * pythonfmu's libpythonfmu-export.so calls the Python C API but does not link libpython: it
 * expects the host process to be Python (fmpy). A C host (Simulink, OpenModelica, Dymola, an
 * SSP tool) dlopens the FMU with RTLD_LOCAL and the load fails on the first Python symbol. This
 * file is compiled (by orchestrator/shim, at `vbi build` time) into binaries/linux64/<model>.so;
 * pythonfmu's binary moves to binaries/linux64/pythonfmu-export.so beside it.
 *
 * When loaded it makes libpython's symbols global (dlopen RTLD_GLOBAL) unless the process
 * already has them (a Python host), so that Python's own extension modules (numpy, ...) resolve
 * against it too; then it loads pythonfmu's binary and forwards each FMI 2.0 function to it. If
 * either load fails, fmi2Instantiate says why through the host's logger and returns NULL.
 *
 * Direct get/set: while it is instantiated through the shim, a VbiSlave hands over a table of
 * where each of its array variables lives (fmus/common/direct_io.py). fmi2Get/Set of Reals,
 * Integers and Booleans that all lie in that table are then moved here, in C, instead of as
 * Python lists through pythonfmu; the slave's flags (inputs changed, step count) and its
 * feed-through and lazy-output hooks are kept as its Python batch get/set keeps them. Any
 * other call, or a list naming one variable outside the table, goes to pythonfmu as before.
 *
 * libpython is searched as: $VBI_LIBPYTHON (a path), then VBI_PY_SONAME through the dynamic
 * loader's path (LD_LIBRARY_PATH, ld.so.cache), then VBI_PY_LIBDIR/VBI_PY_SONAME of the Python
 * that built the FMU. VBI_PY_SONAME, VBI_PY_LIBDIR, VBI_PY_HOME and VBI_PY_PATH are given with
 * -D at compile time (orchestrator/shim/__init__.py); docs/exchange.md has the whole story.
 */
#define _GNU_SOURCE /* dladdr */
#include <dlfcn.h>
#include <elf.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fmi2Functions.h"

#ifndef VBI_PY_SONAME
#error "compile with -DVBI_PY_SONAME=\"libpython3.X.so.1.0\""
#endif
#ifndef VBI_PY_LIBDIR
#define VBI_PY_LIBDIR ""
#endif

static void *real = NULL;       /* pythonfmu's binary */
static int own_python = 0;      /* we loaded libpython: the host is not Python */
static char problem[2048] = ""; /* why loading failed, for fmi2Instantiate to log */

static int load_libpython(void) {
    const char *env = getenv("VBI_LIBPYTHON");
    char path[1024];
    char tried[1200] = "";
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL) return 1; /* a Python host */
    if (env && *env && dlopen(env, RTLD_NOW | RTLD_GLOBAL)) return 1;
    if (dlopen(VBI_PY_SONAME, RTLD_NOW | RTLD_GLOBAL)) return 1;
    snprintf(tried, sizeof tried, "%s", dlerror());
    if (*VBI_PY_LIBDIR) {
        snprintf(path, sizeof path, "%s/%s", VBI_PY_LIBDIR, VBI_PY_SONAME);
        if (dlopen(path, RTLD_NOW | RTLD_GLOBAL)) return 1;
    }
    snprintf(problem, sizeof problem,
             "vbi pyshim: cannot load %s (%s; also tried %s/%s%s%s). This FMU runs Python: "
             "install that Python version with its shared library, or set VBI_LIBPYTHON to "
             "the path of %s",
             VBI_PY_SONAME, tried, VBI_PY_LIBDIR, VBI_PY_SONAME, env ? " and $VBI_LIBPYTHON=" : "",
             env ? env : "", VBI_PY_SONAME);
    return 0;
}

/* The embedded interpreter finds its standard library from PYTHONHOME, else by searching
 * from the host program's path, which in a C host finds the wrong Python or none. So when we
 * bring libpython in ourselves, default PYTHONHOME to the Python that built the FMU and
 * PYTHONPATH to that build's site-packages (numpy, scipy); a host's own values win. */
static void default_environment(void) {
#ifdef VBI_PY_HOME
    if (getenv("PYTHONHOME") == NULL) setenv("PYTHONHOME", VBI_PY_HOME, 0);
#endif
#ifdef VBI_PY_PATH
    if (getenv("PYTHONPATH") == NULL) setenv("PYTHONPATH", VBI_PY_PATH, 0);
#endif
}

/* pythonfmu 0.7 at exit: an exit handler destroys its static shared_ptr<PyState>, then its
 * ELF destructor finalizePythonInterpreter() resets the same, already destroyed, pointer and
 * so decrements a reference count inside the freed block. In every host, Python ones (fmpy,
 * our master, Dask workers) included: where the freed block sits in one of malloc's lists,
 * that write corrupts the list and a later free aborts the process ("free(): corrupted
 * unsorted chunks", "corrupted double-linked list"); elsewhere it passes unnoticed, so the
 * abort comes and goes with the heap's layout. Our handler, registered after pythonfmu's,
 * runs first and empties that pointer (leaking the object at exit), so both become no-ops; if
 * the host unloads this shim early (fmpy's freeInstance), it runs then, with the same effect.
 * The variable is local to pythonfmu's library, so its address comes from the library's ELF
 * symbol table; not found (another pythonfmu build): no change. */
static void *pystate_slot = NULL;

static void find_pystate(const char *file) {
    static const char wanted[] = "_ZN12_GLOBAL__N_17pyStateE";
    Dl_info info;
    struct stat st;
    const unsigned char *map;
    const Elf64_Ehdr *eh;
    const Elf64_Shdr *sh;
    int fd, i;
    void *any = dlsym(real, "fmi2Instantiate");
    if (any == NULL || !dladdr(any, &info)) return;
    fd = open(file, O_RDONLY);
    if (fd < 0) return;
    if (fstat(fd, &st) != 0 || (size_t)st.st_size < sizeof(Elf64_Ehdr)) {
        close(fd);
        return;
    }
    map = mmap(NULL, (size_t)st.st_size, PROT_READ, MAP_PRIVATE, fd, 0);
    close(fd);
    if (map == MAP_FAILED) return;
    eh = (const Elf64_Ehdr *)map;
    if (memcmp(eh->e_ident, ELFMAG, SELFMAG) == 0 && eh->e_ident[EI_CLASS] == ELFCLASS64 &&
        eh->e_shoff + (size_t)eh->e_shnum * sizeof(Elf64_Shdr) <= (size_t)st.st_size) {
        sh = (const Elf64_Shdr *)(map + eh->e_shoff);
        for (i = 0; i < eh->e_shnum && pystate_slot == NULL; i++) {
            const Elf64_Sym *sym;
            const char *names;
            size_t k, n;
            if (sh[i].sh_type != SHT_SYMTAB || sh[i].sh_link >= eh->e_shnum) continue;
            sym = (const Elf64_Sym *)(map + sh[i].sh_offset);
            names = (const char *)(map + sh[sh[i].sh_link].sh_offset);
            n = sh[i].sh_size / sizeof(Elf64_Sym);
            for (k = 0; k < n; k++) {
                if (sym[k].st_name && strcmp(names + sym[k].st_name, wanted) == 0 &&
                    sym[k].st_size == 2 * sizeof(void *)) {
                    pystate_slot = (char *)info.dli_fbase + sym[k].st_value;
                    break;
                }
            }
        }
    }
    munmap((void *)map, (size_t)st.st_size);
}

static void forget_pystate(void) {
    if (pystate_slot) memset(pystate_slot, 0, 2 * sizeof(void *));
}

__attribute__((constructor)) static void vbi_pyshim_load(void) {
    Dl_info info;
    char path[4096];
    char *slash;
    own_python = dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL;
    if (!load_libpython()) return;
    if (own_python) default_environment();
    if (!dladdr((void *)&vbi_pyshim_load, &info) || info.dli_fname == NULL) {
        snprintf(problem, sizeof problem, "vbi pyshim: cannot find its own file (dladdr)");
        return;
    }
    snprintf(path, sizeof path, "%s", info.dli_fname);
    slash = strrchr(path, '/');
    if (slash) slash[1] = '\0';
    else path[0] = '\0';
    strncat(path, "pythonfmu-export.so", sizeof path - strlen(path) - 1);
    real = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (real == NULL) {
        snprintf(problem, sizeof problem, "vbi pyshim: %s", dlerror());
        return;
    }
    find_pystate(path);
    if (pystate_slot) atexit(forget_pystate);
}

static void *target(const char *name) {
    return real ? dlsym(real, name) : NULL;
}

/* What the host holds: pythonfmu's instance and the slave's direct get/set table. */
typedef struct {
    fmi2Component real;   /* pythonfmu's instance */
    const int64_t *table; /* the slave's table (fmus/common/direct_io.py), or NULL */
} instance;

/* The layout of the table, as fmus/common/direct_io.py writes it: int64 entries, the arrays
 * and hooks given by address. kind[vr] says what lies at address[vr]; lazy[vr] points at the
 * step count its lazy-output group was computed at (NULL: not lazy). */
enum {
    T_ENABLED,    /* 0 until the slave is initialised: every call goes to pythonfmu */
    T_COUNT,      /* number of value references in the arrays below */
    T_ADDRESS,    /* void *address[count] */
    T_KIND,       /* int8_t kind[count] */
    T_LAZY,       /* int64_t *lazy[count] */
    T_FLAGS,      /* int64_t flags[2]: inputs changed since the outputs were updated, steps */
    T_READY,      /* int ready(void): update the feed-through and stale lazy outputs */
    T_FEEDTHROUGH, /* 1: inputs changed means ready must run before a read */
    T_INPUTS_SET, /* int inputs_set(void), called after each set, or 0 */
};
enum { KIND_NONE, KIND_REAL, KIND_INTEGER, KIND_BOOLEAN };
enum { F_DIRTY, F_EPOCH };
typedef int hook(void);

/* pythonfmu's instance behind what the host holds. */
static fmi2Component real_of(fmi2Component c) {
    return c != NULL ? ((instance *)c)->real : NULL;
}

/* The instance pythonfmu is creating on this thread: its slave registers into it. */
static __thread instance *instantiating = NULL;

/* Called by the slave's Python (ctypes) while pythonfmu instantiates it: 1 if taken. */
__attribute__((visibility("default"))) int vbi_pyshim_register(const int64_t *table) {
    if (instantiating == NULL) return 0;
    instantiating->table = table;
    return 1;
}

/* The table of c if every one of vr[0..n) lies there with this kind, else NULL. */
static const int64_t *direct_table(const instance *c, const fmi2ValueReference vr[], size_t n,
                                   int kind) {
    const int64_t *t = c->table;
    const int8_t *kinds;
    size_t i;
    if (t == NULL || !t[T_ENABLED]) return NULL;
    kinds = (const int8_t *)(intptr_t)t[T_KIND];
    for (i = 0; i < n; i++)
        if (vr[i] >= (uint64_t)t[T_COUNT] || kinds[vr[i]] != kind) return NULL;
    return t;
}

/* Bring the outputs vr[0..n) up to date, as the slave's Python get does: its feed-through
 * once inputs changed, a lazy group once per step or change of inputs. 0 if it failed. */
static int direct_ready(const int64_t *t, const fmi2ValueReference vr[], size_t n) {
    int64_t *flags = (int64_t *)(intptr_t)t[T_FLAGS];
    int64_t *const *lazy = (int64_t *const *)(intptr_t)t[T_LAZY];
    int stale = flags[F_DIRTY] && t[T_FEEDTHROUGH];
    size_t i;
    for (i = 0; i < n && !stale; i++)
        stale = lazy[vr[i]] != NULL && *lazy[vr[i]] != flags[F_EPOCH];
    if (stale) return ((hook *)(intptr_t)t[T_READY])() == 0;
    flags[F_DIRTY] = 0; /* no feed-through to update: as the slave's Python get does */
    return 1;
}

/* After values were written: inputs changed, and the slave's hook if it has one. */
static fmi2Status direct_inputs_set(const int64_t *t) {
    int64_t *flags = (int64_t *)(intptr_t)t[T_FLAGS];
    flags[F_DIRTY] = 1;
    flags[F_EPOCH] += 1;
    if (t[T_INPUTS_SET] && ((hook *)(intptr_t)t[T_INPUTS_SET])() != 0) return fmi2Error;
    return fmi2OK;
}

/* Each FMI function: look pythonfmu's up once, call it on pythonfmu's instance; an error
 * status if it is missing. */
#define FORWARD(name, params, args)                                     \
    fmi2Status name params {                                            \
        static name##TYPE *f = NULL;                                    \
        if (f == NULL) f = (name##TYPE *)target(#name);                 \
        if (f == NULL) return fmi2Error;                                \
        c = real_of(c);                                                 \
        return f args;                                                  \
    }

/* fmi2Get<Type> and fmi2Set<Type> of the direct kinds: moved here when the table has every
 * value reference, else forwarded. */
#define DIRECT_GET(name, type, kind, read)                                                    \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, type v[]) {      \
        static name##TYPE *f = NULL;                                                          \
        const int64_t *t = c ? direct_table((instance *)c, vr, n, kind) : NULL;               \
        if (t != NULL) {                                                                      \
            void *const *address = (void *const *)(intptr_t)t[T_ADDRESS];                   \
            size_t i;                                                                         \
            if (!direct_ready(t, vr, n)) return fmi2Error;                                    \
            for (i = 0; i < n; i++) v[i] = read;                                              \
            return fmi2OK;                                                                    \
        }                                                                                     \
        if (f == NULL) f = (name##TYPE *)target(#name);                                       \
        if (f == NULL) return fmi2Error;                                                      \
        return f(real_of(c), vr, n, v);                                                       \
    }
#define DIRECT_SET(name, type, kind, write)                                                   \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, const type v[]) \
    {                                                                                         \
        static name##TYPE *f = NULL;                                                          \
        const int64_t *t = c ? direct_table((instance *)c, vr, n, kind) : NULL;               \
        if (t != NULL) {                                                                      \
            void *const *address = (void *const *)(intptr_t)t[T_ADDRESS];                   \
            size_t i;                                                                         \
            for (i = 0; i < n; i++) write;                                                    \
            return direct_inputs_set(t);                                                      \
        }                                                                                     \
        if (f == NULL) f = (name##TYPE *)target(#name);                                       \
        if (f == NULL) return fmi2Error;                                                      \
        return f(real_of(c), vr, n, v);                                                       \
    }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

/* pythonfmu starts Python on first instantiation and finalises it when its library is
 * unloaded at exit, after which extension modules' own exit handlers (scipy's libgfortran)
 * free memory Python already released and the host aborts. Starting the interpreter here
 * first makes pythonfmu treat it as the host's: it is then never finalised, as in a Python
 * process. The GIL is released for pythonfmu's PyGILState_Ensure calls. */
static void start_python(void) {
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void (*initialize)(int) = (void (*)(int))dlsym(RTLD_DEFAULT, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (!own_python || !is_initialized || !initialize || !save_thread || is_initialized()) return;
    initialize(0); /* 0: leave the host's signal handlers alone */
    save_thread();
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    static fmi2InstantiateTYPE *f = NULL;
    if (f == NULL) f = (fmi2InstantiateTYPE *)target("fmi2Instantiate");
    if (f != NULL) start_python();
    if (f == NULL) {
        if (cb && cb->logger)
            cb->logger(cb->componentEnvironment, name, fmi2Fatal, "logStatusFatal", "%s",
                       *problem ? problem : "vbi pyshim: fmi2Instantiate not found");
        return NULL;
    }
    {
        instance *created = calloc(1, sizeof *created), *outer = instantiating;
        if (created == NULL) return NULL;
        instantiating = created; /* the slave registers its table here (vbi_pyshim_register) */
        created->real = f(name, type, guid, resources, cb, visible, loggingOn);
        instantiating = outer;
        if (created->real == NULL) {
            free(created);
            return NULL;
        }
        return created;
    }
}

void fmi2FreeInstance(fmi2Component c) {
    static fmi2FreeInstanceTYPE *f = NULL;
    if (c == NULL) return;
    if (f == NULL) f = (fmi2FreeInstanceTYPE *)target("fmi2FreeInstance");
    ((instance *)c)->table = NULL;
    if (f) f(real_of(c)); /* frees the slave, and its table with it */
    free(c);
}

FORWARD(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]),
        (c, on, n, cat))
FORWARD(fmi2SetupExperiment,
        (fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1),
        (c, td, tol, t0, sd, t1))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2Terminate, (fmi2Component c), (c))
/* pythonfmu's reset makes a new slave: the old table goes with the old one, the new slave
 * registers its own. */
fmi2Status fmi2Reset(fmi2Component c) {
    static fmi2ResetTYPE *f = NULL;
    instance *outer = instantiating;
    fmi2Status status;
    if (f == NULL) f = (fmi2ResetTYPE *)target("fmi2Reset");
    if (f == NULL || c == NULL) return fmi2Error;
    ((instance *)c)->table = NULL;
    instantiating = (instance *)c;
    status = f(real_of(c));
    instantiating = outer;
    return status;
}
DIRECT_GET(fmi2GetReal, fmi2Real, KIND_REAL, *(const double *)address[vr[i]])
DIRECT_GET(fmi2GetInteger, fmi2Integer, KIND_INTEGER,
           (fmi2Integer) * (const int64_t *)address[vr[i]])
DIRECT_GET(fmi2GetBoolean, fmi2Boolean, KIND_BOOLEAN,
           *(const unsigned char *)address[vr[i]] != 0)
FORWARD(fmi2GetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (c, vr, n, v))
DIRECT_SET(fmi2SetReal, fmi2Real, KIND_REAL, *(double *)address[vr[i]] = v[i])
DIRECT_SET(fmi2SetInteger, fmi2Integer, KIND_INTEGER, *(int64_t *)address[vr[i]] = v[i])
DIRECT_SET(fmi2SetBoolean, fmi2Boolean, KIND_BOOLEAN,
           *(unsigned char *)address[vr[i]] = v[i] != 0)
FORWARD(fmi2SetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
        (c, vr, n, v))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n), (c, s, n))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n),
        (c, s, b, n))
FORWARD(fmi2DeSerializeFMUstate,
        (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s), (c, b, n, s))
FORWARD(fmi2GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
         size_t nz, const fmi2Real du[], fmi2Real dz[]),
        (c, u, nu, z, nz, du, dz))
FORWARD(fmi2SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
         const fmi2Real v[]),
        (c, vr, n, o, v))
FORWARD(fmi2GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
         fmi2Real v[]),
        (c, vr, n, o, v))
FORWARD(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior),
        (c, t, h, noSetPrior))
FORWARD(fmi2CancelStep, (fmi2Component c), (c))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *v), (c, s, v))
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *v), (c, s, v))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *v),
        (c, s, v))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v),
        (c, s, v))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *v),
        (c, s, v))
