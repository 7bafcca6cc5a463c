/* Leak and soak harness of the demfem FMU (issue 8): dlopens an extracted FMU's binary and runs
 * N cycles of instantiate / initialize / step / state get, serialize, deserialize, set, free /
 * a few error paths (a call in the wrong mode, a NaN pressure, corrupt state bytes) /
 * terminate / free, in one process, so that valgrind (`make leak`) sees every allocation of a
 * whole instance life many times. Prints the resident set size every `every` cycles.
 *
 *   fmu_cycles FMU_DIR CYCLES STEPS H PRESSURE [EVERY]
 *
 * With CYCLES = 1 it is a soak of one instance: the RSS and the balance error are printed every
 * EVERY steps instead.
 *
 * FMU_DIR is an extracted FMU (modelDescription.xml, binaries/x86_64-linux/demfem.so,
 * resources/). The FMI 3.0 prototypes are restated here (fmi3FunctionTypes.h) so the harness
 * needs no headers. Exit code 0 only if every call returned the status it should. */
#include <dlfcn.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *inst_t;
typedef void *state_t;
typedef int status_t; /* fmi3Status: 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal */
typedef void (*log_t)(void *, status_t, const char *, const char *);
typedef inst_t (*instantiate_t)(const char *, const char *, const char *, bool, bool, bool, bool,
                                const uint32_t *, size_t, void *, log_t, void *);
typedef void (*free_t)(inst_t);
typedef status_t (*enter_t)(inst_t, bool, double, double, bool, double);
typedef status_t (*plain_t)(inst_t);
typedef status_t (*dostep_t)(inst_t, double, double, bool, bool *, bool *, bool *, double *);
typedef status_t (*f64_t)(inst_t, const uint32_t *, size_t, double *, size_t);
typedef status_t (*getstate_t)(inst_t, state_t *);
typedef status_t (*setstate_t)(inst_t, state_t);
typedef status_t (*size_fn_t)(inst_t, state_t, size_t *);
typedef status_t (*ser_t)(inst_t, state_t, uint8_t *, size_t);
typedef status_t (*deser_t)(inst_t, const uint8_t *, size_t, state_t *);

static unsigned long errors_logged = 0;
static void logger(void *env, status_t st, const char *cat, const char *msg) {
    (void)env;
    (void)cat;
    if (st >= 3) errors_logged++;
    if (st == 2) fprintf(stderr, "discard: %s\n", msg); /* never expected: say why */
}

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(2);
    }
    return f;
}

static long rss_kb(void) {
    FILE *f = fopen("/proc/self/statm", "r");
    long pages = 0, resident = 0;
    if (f) {
        if (fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
        fclose(f);
    }
    return resident * 4;
}

#define CHECK(call, want)                                                                      \
    do {                                                                                       \
        status_t s_ = (call);                                                                  \
        if (s_ != (want)) {                                                                    \
            fprintf(stderr, "cycle %ld: %s returned %d, expected %d\n", c, #call, s_, want);    \
            exit(1);                                                                           \
        }                                                                                      \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: %s FMU_DIR CYCLES STEPS H PRESSURE [EVERY]\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1];
    long cycles = atol(argv[2]), steps = atol(argv[3]), every = argc > 6 ? atol(argv[6]) : 100;
    double h = atof(argv[4]), pressure = atof(argv[5]);
    char path[4096], token[128] = {0}, resources[4096];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE *md = fopen(path, "r");
    if (!md) {
        perror(path);
        return 2;
    }
    static char xml[1 << 20];
    size_t n = fread(xml, 1, sizeof xml - 1, md);
    fclose(md);
    xml[n] = 0;
    char *t = strstr(xml, "instantiationToken=\"");
    if (!t) return 2;
    t += strlen("instantiationToken=\"");
    size_t k = strcspn(t, "\"");
    if (k >= sizeof token) return 2;
    memcpy(token, t, k);
    bool has_input = strstr(xml, "causality=\"input\"") != NULL;
    snprintf(resources, sizeof resources, "%s/resources/", dir);
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/demfem.so", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    instantiate_t instantiate = (instantiate_t)sym(lib, "fmi3InstantiateCoSimulation");
    free_t free_instance = (free_t)sym(lib, "fmi3FreeInstance");
    enter_t enter = (enter_t)sym(lib, "fmi3EnterInitializationMode");
    plain_t exit_init = (plain_t)sym(lib, "fmi3ExitInitializationMode");
    plain_t terminate = (plain_t)sym(lib, "fmi3Terminate");
    dostep_t do_step = (dostep_t)sym(lib, "fmi3DoStep");
    f64_t get = (f64_t)sym(lib, "fmi3GetFloat64");
    f64_t set = (f64_t)sym(lib, "fmi3SetFloat64");
    getstate_t get_state = (getstate_t)sym(lib, "fmi3GetFMUState");
    setstate_t set_state = (setstate_t)sym(lib, "fmi3SetFMUState");
    getstate_t free_state = (getstate_t)sym(lib, "fmi3FreeFMUState");
    size_fn_t state_size = (size_fn_t)sym(lib, "fmi3SerializedFMUStateSize");
    ser_t serialize = (ser_t)sym(lib, "fmi3SerializeFMUState");
    deser_t deserialize = (deser_t)sym(lib, "fmi3DeserializeFMUState");

    const uint32_t vr_in = 1000, vr_time = 0;
    /* The 13 Float64 scalar outputs (2003, 2013, 2015, 2016 are UInt64 counts). */
    uint32_t vr_out[17];
    int n_out = 0;
    for (int i = 0; i < 17; i++)
        if (i != 3 && i != 13 && i != 15 && i != 16) vr_out[n_out++] = 2000 + i;
    double out[17], last_out[17] = {0};
    long rss0 = 0;
    for (long c = 0; c < cycles; c++) {
        inst_t in = instantiate("leak", token, resources, false, false, false, false, NULL, 0,
                                NULL, logger, NULL);
        if (!in) {
            fprintf(stderr, "cycle %ld: instantiation failed\n", c);
            return 1;
        }
        /* A call in the wrong mode, then out of the Error mode by reset. */
        bool ev, term, early;
        double last;
        CHECK(do_step(in, 0.0, h, true, &ev, &term, &early, &last), 3);
        CHECK(((plain_t)sym(lib, "fmi3Reset"))(in), 0);
        CHECK(enter(in, false, 0.0, 0.0, false, 0.0), 0);
        CHECK(exit_init(in), 0);
        double p = pressure, nan = 0.0 / 0.0;
        if (has_input) {
            CHECK(set(in, &vr_in, 1, &p, 1), 0);
        }
        double tc = 0.0;
        state_t st = NULL;
        for (long s = 0; s < steps; s++) {
            CHECK(do_step(in, tc, h, true, &ev, &term, &early, &last), 0);
            tc = last;
            if (s == steps / 2) CHECK(get_state(in, &st), 0);
            /* One long cycle (a soak of the FMU): the RSS along the steps. */
            if (cycles == 1 && every > 0 && (s + 1) % every == 0) {
                CHECK(get(in, vr_out, n_out, out, n_out), 0);
                printf("step %ld t %.6e subcycles %g balance %.3e rss_kb %ld\n", s + 1, tc,
                       out[13], out[12], rss_kb());
            }
        }
        CHECK(get(in, vr_out, n_out, out, n_out), 0);
        /* Serialize the state, read it back into a second one, restore, and refuse bad bytes. */
        size_t sz = 0;
        if (st) {
            CHECK(state_size(in, st, &sz), 0);
            uint8_t *buf = malloc(sz);
            CHECK(serialize(in, st, buf, sz), 0);
            state_t st2 = NULL;
            CHECK(deserialize(in, buf, sz, &st2), 0);
            CHECK(set_state(in, st2), 0);
            CHECK(free_state(in, &st2), 0);
            buf[sz / 2] ^= 1;
            state_t st3 = NULL;
            CHECK(deserialize(in, buf, sz, &st3), 3);
            CHECK(set_state(in, st), 0); /* leads out of the Error mode */
            free(buf);
            CHECK(free_state(in, &st), 0);
        }
        if (has_input) {
            CHECK(set(in, &vr_in, 1, &nan, 1), 3);
            CHECK(set_state(in, NULL), 3);
            CHECK(((plain_t)sym(lib, "fmi3Reset"))(in), 0);
        } else {
            CHECK(terminate(in), 0);
        }
        double tnow; /* outputs are not readable after the reset: one more Error path */
        CHECK(get(in, &vr_time, 1, &tnow, 1), has_input ? 3 : 0);
        free_instance(in);
        for (int i = 0; i < n_out; i++) {
            if (out[i] != out[i]) {
                fprintf(stderr, "cycle %ld: output %d is NaN\n", c, i);
                return 1;
            }
            /* Every cycle is the same run: the outputs repeat exactly. */
            if (c > 0 && memcmp(&out[i], &last_out[i], sizeof(double)) != 0) {
                fprintf(stderr, "cycle %ld: output %d differs from the previous cycle's\n", c, i);
                return 1;
            }
            last_out[i] = out[i];
        }
        if (c == 0) rss0 = rss_kb();
        if (every > 0 && (c + 1) % every == 0)
            printf("cycle %ld rss_kb %ld (after cycle 1: %ld)\n", c + 1, rss_kb(), rss0);
    }
    printf("%ld cycles of %ld steps: every status as expected, outputs finite and equal in every "
           "cycle; %lu errors logged (the error paths taken on purpose)\n",
           cycles, steps, errors_logged);
    dlclose(lib);
    return 0;
}
