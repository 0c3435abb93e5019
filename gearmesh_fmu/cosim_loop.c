/*
 * cosim_loop.c -- the stepping loop of gearmesh_fmu.cosim.CoSimulation in C (built by build_fmu.py
 * into gearmesh_fmu/_cosim_loop.so; loaded with ctypes, so the GIL is released while it runs and
 * every FMU call takes it as a call from any C host would).
 *
 * It makes exactly the FMI calls of the Python loop in CoSimulation.run (that loop is the
 * reference, used when this library is missing and tested against it call for call): per step the
 * FMUs in step order (Gauss-Seidel: each after its inputs from the FMUs that changed since the last
 * full exchange were refreshed; Jacobi: all from the values at t), the full exchange at t + h in the
 * dependency order (snapshot: every output read before any input is set), the recording.  Outputs
 * are read in one getReal per FMU and kept until they can change (after the FMU's doStep, or after
 * an input they depend on was set); an input is set only when its value differs from the one last
 * set.  The Python side builds the tables below from the same structures its own loop uses.
 *
 * Returns 0, or -1 after the first call that answered worse than fmi2Warning (err names it).
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

typedef unsigned int vr_t;
typedef int (*get_real_t)(void *, const vr_t *, size_t, double *);
typedef int (*set_real_t)(void *, const vr_t *, size_t, const double *);
typedef int (*do_step_t)(void *, double, double, int);
typedef int (*get_int_t)(void *, const vr_t *, size_t, int *);

enum { F_GET_REAL = 0, F_SET_REAL = 1, F_DO_STEP = 2, F_GET_INTEGER = 3, F_GET_BOOLEAN = 4 };

typedef struct {
    void *component;
    get_real_t get_real;
    set_real_t set_real;
    do_step_t do_step;
    get_int_t get_integer;
    get_int_t get_boolean;
} Fmu;

/* CSR lists: the items of row k are idx[off[k]] .. idx[off[k + 1] - 1] */
typedef struct {
    int n_fmu;
    Fmu *fmu;
    int *step_order;        /* n_fmu FMU indices */
    int jacobi, snapshot, n_pass;
    /* output slots: every wanted Real output (connected or recorded) -- the value cache */
    int n_slot;
    int *slot_fmu;
    vr_t *slot_vr;
    double *slot_val;
    unsigned char *slot_ok;
    int *linked_off, *linked_idx;   /* per FMU: its connected output slots, in read order */
    /* input slots: every connected input, with the value last set and the slots it invalidates */
    int n_in;
    int *in_fmu;
    vr_t *in_vr;
    double *in_last;
    unsigned char *in_has;
    int *drop_off, *drop_idx;
    /* connections in exchange order: source slot -> input slot */
    int n_link;
    int *link_src, *link_in;
    int *into_off, *into_idx;       /* per FMU: the connections into it (exchange order) */
    /* recording: Real groups (slots), Integer/Boolean groups (value references) */
    int n_rgroup;
    int *rg_fmu, *rg_off, *rg_idx;
    double **rg_rows;               /* (steps + 1) x columns, row-major */
    int n_cgroup;
    int *cg_fmu, *cg_kind, *cg_off; /* kind: F_GET_INTEGER or F_GET_BOOLEAN */
    vr_t *cg_vr;
    double **cg_rows;
    /* work space: n_slot vrs/values, max(n_vr of a call group) ints */
    vr_t *w_vr;
    double *w_val;
    int *w_idx;
    int *w_int;
    uint64_t changed;               /* FMUs whose outputs may differ from the last full exchange */
} Plan;

typedef struct {
    int fmu, function, status;
    double t;
} Err;

#define FAIL(f, fn, st, tt) do { err->fmu = (f); err->function = (fn); err->status = (st); err->t = (tt); return -1; } while (0)

static void forget_all(Plan *p, int f) {
    for (int s = 0; s < p->n_slot; s++)
        if (p->slot_fmu[s] == f) p->slot_ok[s] = 0;
}

/* the value of slot s: when not cached, every connected output of its FMU not cached is read in
 * one getReal (CoSimulation.run: read) */
static int read_slot(Plan *p, int s, double tt, double *out, Err *err) {
    if (!p->slot_ok[s]) {
        int f = p->slot_fmu[s], n = 0;
        for (int k = p->linked_off[f]; k < p->linked_off[f + 1]; k++) {
            int q = p->linked_idx[k];
            if (!p->slot_ok[q]) { p->w_idx[n] = q; p->w_vr[n] = p->slot_vr[q]; n++; }
        }
        if (n == 0) { p->w_idx[0] = s; p->w_vr[0] = p->slot_vr[s]; n = 1; }
        Fmu *m = &p->fmu[f];
        int st = m->get_real(m->component, p->w_vr, (size_t)n, p->w_val);
        if (st > 1) FAIL(f, F_GET_REAL, st, tt);
        for (int k = 0; k < n; k++) { p->slot_val[p->w_idx[k]] = p->w_val[k]; p->slot_ok[p->w_idx[k]] = 1; }
    }
    *out = p->slot_val[s];
    return 0;
}

/* set input i to v unless it holds v already; drop the outputs that depend on it (put) */
static int put(Plan *p, int i, double v, double tt, Err *err) {
    if (p->in_has[i] && p->in_last[i] == v) return 0;
    int f = p->in_fmu[i];
    Fmu *m = &p->fmu[f];
    int st = m->set_real(m->component, &p->in_vr[i], 1, &v);
    if (st > 1) FAIL(f, F_SET_REAL, st, tt);
    p->in_last[i] = v;
    p->in_has[i] = 1;
    p->changed |= (uint64_t)1 << f;
    for (int k = p->drop_off[i]; k < p->drop_off[i + 1]; k++) p->slot_ok[p->drop_idx[k]] = 0;
    return 0;
}

/* the connections links[0..n) (exchange) */
static int exchange(Plan *p, const int *links, int n, int passes, double tt, Err *err) {
    for (int pass = 0; pass < passes; pass++) {
        if (p->snapshot) {  /* read every output first, then set every input */
            for (int k = 0; k < n; k++)
                if (read_slot(p, p->link_src[links[k]], tt, &p->w_val[p->n_slot + k], err)) return -1;
            for (int k = 0; k < n; k++)
                if (put(p, p->link_in[links[k]], p->w_val[p->n_slot + k], tt, err)) return -1;
            continue;
        }
        for (int k = 0; k < n; k++) {
            double v;
            if (read_slot(p, p->link_src[links[k]], tt, &v, err)) return -1;
            if (put(p, p->link_in[links[k]], v, tt, err)) return -1;
        }
    }
    return 0;
}

static int sample(Plan *p, int j, double tt, Err *err) {
    for (int g = 0; g < p->n_rgroup; g++) {  /* read_all: the missing ones in one getReal */
        int f = p->rg_fmu[g], n = 0, a = p->rg_off[g], b = p->rg_off[g + 1];
        for (int k = a; k < b; k++) {
            int q = p->rg_idx[k];
            if (!p->slot_ok[q]) { p->w_idx[n] = q; p->w_vr[n] = p->slot_vr[q]; n++; }
        }
        if (n) {
            Fmu *m = &p->fmu[f];
            int st = m->get_real(m->component, p->w_vr, (size_t)n, p->w_val);
            if (st > 1) FAIL(f, F_GET_REAL, st, tt);
            for (int k = 0; k < n; k++) { p->slot_val[p->w_idx[k]] = p->w_val[k]; p->slot_ok[p->w_idx[k]] = 1; }
        }
        double *row = p->rg_rows[g] + (size_t)j * (size_t)(b - a);
        for (int k = a; k < b; k++) row[k - a] = p->slot_val[p->rg_idx[k]];
    }
    for (int g = 0; g < p->n_cgroup; g++) {
        int f = p->cg_fmu[g], a = p->cg_off[g], b = p->cg_off[g + 1];
        Fmu *m = &p->fmu[f];
        get_int_t fn = p->cg_kind[g] == F_GET_INTEGER ? m->get_integer : m->get_boolean;
        int st = fn(m->component, &p->cg_vr[a], (size_t)(b - a), p->w_int);
        if (st > 1) FAIL(f, p->cg_kind[g], st, tt);
        double *row = p->cg_rows[g] + (size_t)j * (size_t)(b - a);
        for (int k = 0; k < b - a; k++) row[k] = (double)p->w_int[k];
    }
    return 0;
}

/* steps j0 .. j1 - 1 (step j from times[j - 1] to times[j]), the state kept in the plan */
EXPORT int gm_cosim_steps(Plan *p, int j0, int j1, const double *times, double h, Err *err) {
    int all[p->n_link > 0 ? p->n_link : 1], some[p->n_link > 0 ? p->n_link : 1];
    for (int k = 0; k < p->n_link; k++) all[k] = k;
    for (int j = j0; j < j1; j++) {
        double t = times[j - 1];
        for (int o = 0; o < p->n_fmu; o++) {
            int f = p->step_order[o];
            if (!p->jacobi && p->changed) {  /* refresh from the FMUs that changed (the set before) */
                uint64_t ch = p->changed;
                int n = 0;
                for (int k = p->into_off[f]; k < p->into_off[f + 1]; k++) {
                    int l = p->into_idx[k];
                    if (ch & ((uint64_t)1 << p->slot_fmu[p->link_src[l]])) some[n++] = l;
                }
                if (exchange(p, some, n, 1, t, err)) return -1;
            }
            Fmu *m = &p->fmu[f];
            int st = m->do_step(m->component, t, h, 1);  /* noSetFMUStatePriorToCurrentPoint */
            if (st > 1) FAIL(f, F_DO_STEP, st, t);
            forget_all(p, f);
            if (!p->jacobi) p->changed |= (uint64_t)1 << f;
        }
        t = times[j];
        if (exchange(p, all, p->n_link, p->n_pass, t, err)) return -1;
        p->changed = 0;
        if (sample(p, j, t, err)) return -1;
    }
    return 0;
}
