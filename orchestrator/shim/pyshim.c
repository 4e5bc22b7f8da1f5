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
 * libpython is searched as: $VBI_LIBPYTHON (a path), then VBI_PY_SONAME through the dynamic
 * loader's path (LD_LIBRARY_PATH, ld.so.cache), then VBI_PY_LIBDIR/VBI_PY_SONAME of the Python
 * that built the FMU. VBI_PY_SONAME, VBI_PY_LIBDIR, VBI_PY_HOME and VBI_PY_PATH are given with
 * -D at compile time (orchestrator/shim/__init__.py); docs/exchange.md has the whole story.
 */
#define _GNU_SOURCE /* dladdr */
#include <dlfcn.h>
#include <elf.h>
#include <fcntl.h>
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

/* Each FMI function: look pythonfmu's up once, call it; an error status if it is missing. */
#define FORWARD(name, params, args)                                     \
    fmi2Status name params {                                            \
        static name##TYPE *f = NULL;                                    \
        if (f == NULL) f = (name##TYPE *)target(#name);                 \
        if (f == NULL) return fmi2Error;                                \
        return f args;                                                  \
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
    return f(name, type, guid, resources, cb, visible, loggingOn);
}

void fmi2FreeInstance(fmi2Component c) {
    static fmi2FreeInstanceTYPE *f = NULL;
    if (f == NULL) f = (fmi2FreeInstanceTYPE *)target("fmi2FreeInstance");
    if (f) f(c);
}

FORWARD(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]),
        (c, on, n, cat))
FORWARD(fmi2SetupExperiment,
        (fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1),
        (c, td, tol, t0, sd, t1))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2Terminate, (fmi2Component c), (c))
FORWARD(fmi2Reset, (fmi2Component c), (c))
FORWARD(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]),
        (c, vr, n, v))
FORWARD(fmi2GetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (c, vr, n, v))
FORWARD(fmi2GetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (c, vr, n, v))
FORWARD(fmi2GetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (c, vr, n, v))
FORWARD(fmi2SetReal,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]),
        (c, vr, n, v))
FORWARD(fmi2SetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(fmi2SetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
        (c, vr, n, v))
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
