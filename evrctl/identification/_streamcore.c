/*
 * Compiled core of evrctl.identification.streaming.SlidingWindowEstimator.
 *
 * The same algorithm, in the same order of floating-point operations, as the pure-Python
 * reference implementation in streaming.py (which documents the mathematics:
 * eq. 11 (unbiased embodied estimator) and eq. 10 (biased embodied estimator) of the paper solved
 * over the trailing window from block-wise re-centred running sums). The Python class
 * validates its configuration, then binds add_control / add_frame / estimate of one
 * instance of this type; tests run every streaming test on both implementations and
 * require agreement to rounding.
 *
 * Nothing here is numerically new: see streaming.py for the derivation of every formula.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ FIFO of pairs */
typedef struct {
    double *a;
    double *b;
    Py_ssize_t head, len, cap;
} Fifo;

static int fifo_push(Fifo *f, double a, double b) {
    if (f->len == f->cap) {
        Py_ssize_t nc = f->cap ? 2 * f->cap : 64;
        double *na = PyMem_Malloc(nc * sizeof(double));
        double *nb = PyMem_Malloc(nc * sizeof(double));
        if (!na || !nb) {
            PyMem_Free(na);
            PyMem_Free(nb);
            PyErr_NoMemory();
            return -1;
        }
        for (Py_ssize_t i = 0; i < f->len; i++) { /* len > 0 implies cap > 0 */
            Py_ssize_t j = (f->head + i) % f->cap;
            na[i] = f->a[j];
            nb[i] = f->b[j];
        }
        PyMem_Free(f->a);
        PyMem_Free(f->b);
        f->a = na;
        f->b = nb;
        f->head = 0;
        f->cap = nc;
    }
    Py_ssize_t k = f->head + f->len;
    if (k >= f->cap) k -= f->cap;
    f->a[k] = a;
    f->b[k] = b;
    f->len++;
    return 0;
}

static inline double fifo_a(const Fifo *f, Py_ssize_t i) {
    Py_ssize_t k = f->head + i;
    if (k >= f->cap) k -= f->cap;
    return f->a[k];
}

static inline double fifo_b(const Fifo *f, Py_ssize_t i) {
    Py_ssize_t k = f->head + i;
    if (k >= f->cap) k -= f->cap;
    return f->b[k];
}

static inline void fifo_pop(Fifo *f) {
    f->head++;
    if (f->head >= f->cap) f->head = 0;
    f->len--;
    if (f->len == 0) f->head = 0;
}

static void fifo_free(Fifo *f) {
    PyMem_Free(f->a);
    PyMem_Free(f->b);
    f->a = f->b = NULL;
    f->head = f->len = f->cap = 0;
}

/* ------------------------------------------------------------------ block records */
typedef struct {
    double t, tl, i1, i2, yl;
    long long nz;
} Rec;

typedef struct {
    double s[10];
} Sum10;

static int grow(void **p, Py_ssize_t *cap, Py_ssize_t need, size_t size) {
    if (need <= *cap) return 0;
    Py_ssize_t nc = *cap ? *cap : 128;
    while (nc < need) nc *= 2;
    void *q = PyMem_Realloc(*p, nc * size);
    if (!q) {
        PyErr_NoMemory();
        return -1;
    }
    *p = q;
    *cap = nc;
    return 0;
}

/* ------------------------------------------------------------------ module state */
static PyObject *ArgumentError, *NonFiniteError, *NonIncreasingTimeError;
static PyObject *real_number; /* evrctl.models._simulate.real_number: the typed slow path */

/* evrctl.identification.embodied.CONSTANT_RTOL and excitation.ROUNDING_FLOOR (64 and 256
   machine epsilons; the test suite checks that they agree) */
#define CONSTANT_RTOL 0x1p-46
#define ROUNDING_FLOOR 0x1p-44
static PyObject *k_bod, *k_dob, *k_xod, *k_vod, *k_xob, *k_vob, *k_tref, *k_ns, *k_nd,
    *k_ts, *k_te, *k_lazy, *k_hold, *s_dict;

#define NINTERVALS 64

typedef struct {
    PyObject_HEAD
    /* configuration */
    double window, wthr, threshold, ratio, expected_rate; /* expected_rate NaN = None */
    int zoh, unbiased;
    PyObject *etype; /* estimate class */
    PyObject *hold;  /* hold string, stored on linear-hold estimates */
    /* command knots */
    int has_tk;
    double tk, uk;
    Fifo knots;
    double t_last_knot;
    /* integration chain */
    int has_tc;
    double tc, i1, i2;
    long long nz;
    /* frames waiting for their command history; dropped frame times */
    Fifo pending;
    Fifo dropped;
    double t_last_frame, t_done;
    /* blocks */
    double T0, Y0;
    Rec *cur;
    Sum10 *ccum;
    Py_ssize_t ncur, capcur, capccum;
    Rec *prev;
    Sum10 *psuf;
    Py_ssize_t nprev, capprev, cappsuf;
    Py_ssize_t ps, cs;
    double intervals[NINTERVALS];
    int nint, collect;
    PyObject *cache; /* last estimate (or NULL = None) */
    int dirty;
    Py_ssize_t n_frames, n_controls;
    long long need; /* -1 = not yet fixed */
} Core;

static void core_reset_state(Core *c) {
    c->has_tk = 0;
    c->tk = 0.0;
    c->uk = 0.0;
    c->knots.head = c->knots.len = 0;
    c->t_last_knot = -INFINITY;
    c->has_tc = 0;
    c->tc = c->i1 = c->i2 = 0.0;
    c->nz = 0;
    c->pending.head = c->pending.len = 0;
    c->dropped.head = c->dropped.len = 0;
    c->t_last_frame = -INFINITY;
    c->t_done = -INFINITY;
    c->T0 = c->Y0 = 0.0;
    c->ncur = 0;
    c->nprev = 0;
    c->ps = c->cs = 0;
    c->nint = 0;
    c->collect = 1;
    Py_CLEAR(c->cache);
    c->dirty = 1;
    c->n_frames = 0;
    c->n_controls = 0;
    c->need = -1;
}

static void core_dealloc(Core *c) {
    fifo_free(&c->knots);
    fifo_free(&c->pending);
    fifo_free(&c->dropped);
    PyMem_Free(c->cur);
    PyMem_Free(c->ccum);
    PyMem_Free(c->prev);
    PyMem_Free(c->psuf);
    Py_CLEAR(c->cache);
    Py_CLEAR(c->etype);
    Py_CLEAR(c->hold);
    Py_TYPE(c)->tp_free((PyObject *)c);
}

static int core_init(Core *c, PyObject *args, PyObject *kwds) {
    static char *kw[] = {"window", "wthr", "threshold", "min_sample_ratio", "expected_rate",
                         "hold", "unbiased", "etype", NULL};
    double window, wthr, thr, ratio;
    PyObject *er, *hold, *etype;
    int unbiased;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "ddddOUpO", kw, &window, &wthr, &thr, &ratio,
                                     &er, &hold, &unbiased, &etype))
        return -1;
    c->window = window;
    c->wthr = wthr;
    c->threshold = thr;
    c->ratio = ratio;
    if (er == Py_None) {
        c->expected_rate = NAN;
    } else {
        c->expected_rate = PyFloat_AsDouble(er);
        if (c->expected_rate == -1.0 && PyErr_Occurred()) return -1;
    }
    c->zoh = PyUnicode_CompareWithASCIIString(hold, "zoh") == 0;
    c->unbiased = unbiased;
    Py_INCREF(etype);
    Py_XSETREF(c->etype, etype);
    Py_INCREF(hold);
    Py_XSETREF(c->hold, hold);
    core_reset_state(c);
    return 0;
}

/* ------------------------------------------------------------------ errors */
static void raise_arg(PyObject *cls, const char *argument, PyObject *msg) {
    if (!msg) return;
    PyObject *e = PyObject_CallFunction(cls, "sOO", argument, Py_None, msg);
    Py_DECREF(msg);
    if (e) {
        PyErr_SetObject((PyObject *)Py_TYPE(e), e);
        Py_DECREF(e);
    }
}

static PyObject *fl(double x) { return PyFloat_FromDouble(x); }

static PyObject *fmt2(const char *f, double a, double b) {
    PyObject *x = fl(a), *y = fl(b), *r = NULL;
    if (x && y) r = PyUnicode_FromFormat(f, x, y);
    Py_XDECREF(x);
    Py_XDECREF(y);
    return r;
}

/* ------------------------------------------------------------------ integration */
static void advance(Core *c, double t) {
    if (!c->has_tc) return;
    double tc = c->tc, L = t - tc;
    if (L <= 0.0) return;
    double u0, m;
    if (!c->has_tk) {
        u0 = 0.0;
        m = 0.0;
    } else {
        m = 0.0;
        if (!c->zoh && c->knots.len) {
            double tn = fifo_a(&c->knots, 0), un = fifo_b(&c->knots, 0);
            m = (un - c->uk) / (tn - c->tk);
        }
        u0 = c->uk + m * (tc - c->tk);
    }
    double i1 = c->i1;
    c->i2 += i1 * L + L * L * (u0 / 2.0 + m * L / 6.0);
    c->i1 = i1 + L * (u0 + m * L / 2.0);
    if (u0 != 0.0 || m != 0.0) c->nz++;
    c->tc = t;
}

static void integrate_to(Core *c, double t) {
    Fifo *k = &c->knots;
    if (!c->has_tc) {
        while (k->len && fifo_a(k, 0) <= t) {
            c->tk = fifo_a(k, 0);
            c->uk = fifo_b(k, 0);
            c->has_tk = 1;
            fifo_pop(k);
        }
        return;
    }
    while (k->len && fifo_a(k, 0) <= t) {
        double tk = fifo_a(k, 0), uk = fifo_b(k, 0);
        advance(c, tk);
        fifo_pop(k);
        c->tk = tk;
        c->uk = uk;
        c->has_tk = 1;
    }
    advance(c, t);
}

static int new_block(Core *c, double t, double phi) {
    double dT = t - c->T0, c1 = c->i1, c2 = c->i2, dY = phi - c->Y0;
    Py_ssize_t n = c->ncur;
    if (grow((void **)&c->prev, &c->capprev, n, sizeof(Rec)) < 0) return -1;
    if (grow((void **)&c->psuf, &c->cappsuf, n + 1, sizeof(Sum10)) < 0) return -1;
    for (Py_ssize_t j = 0; j < n; j++) {
        const Rec *r = &c->cur[j];
        Rec *p = &c->prev[j];
        double tn = r->tl - dT;
        p->t = r->t;
        p->tl = tn;
        p->i1 = r->i1 - c1;
        p->i2 = r->i2 - c2 - c1 * tn;
        p->yl = r->yl - dY;
        p->nz = r->nz;
    }
    double acc[10] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    memset(&c->psuf[n], 0, sizeof(Sum10));
    for (Py_ssize_t j = n - 1; j >= 0; j--) {
        double a = c->prev[j].tl, b = c->prev[j].i2, d = c->prev[j].yl;
        acc[0] += 1.0;
        acc[1] += a;
        acc[2] += b;
        acc[3] += d;
        acc[4] += a * a;
        acc[5] += a * b;
        acc[6] += a * d;
        acc[7] += b * b;
        acc[8] += b * d;
        acc[9] += d * d;
        memcpy(c->psuf[j].s, acc, sizeof(acc));
    }
    c->nprev = n;
    c->ps = 0;
    c->ncur = 0;
    c->cs = 0;
    c->T0 = t;
    c->Y0 = phi;
    c->i1 = 0.0;
    c->i2 = 0.0;
    return 0;
}

static int ingest(Core *c, double t, double phi) {
    int had_tc = c->has_tc;
    double i1, i2;
    long long nz;
    if (had_tc && c->zoh) {
        Fifo *k = &c->knots;
        double tc = c->tc, uk = c->uk;
        i1 = c->i1;
        i2 = c->i2;
        nz = c->nz;
        while (k->len && fifo_a(k, 0) <= t) {
            double tn = fifo_a(k, 0), un = fifo_b(k, 0);
            fifo_pop(k);
            double L = tn - tc;
            if (L > 0.0) {
                i2 += L * (i1 + 0.5 * L * uk);
                i1 += L * uk;
                if (uk != 0.0) nz++;
                tc = tn;
            }
            c->tk = tn;
            c->has_tk = 1;
            uk = un;
        }
        double L = t - tc;
        if (L > 0.0) {
            i2 += L * (i1 + 0.5 * L * uk);
            i1 += L * uk;
            if (uk != 0.0) nz++;
        }
        c->tc = t;
        c->i1 = i1;
        c->i2 = i2;
        c->nz = nz;
        c->uk = uk;
    } else {
        integrate_to(c, t);
        i1 = c->i1;
        i2 = c->i2;
        nz = c->nz;
    }
    c->t_done = t;
    c->dirty = 1;
    if (!had_tc) {
        c->has_tc = 1;
        c->tc = t;
        c->i1 = c->i2 = 0.0;
        c->T0 = t;
        c->Y0 = phi;
        i1 = i2 = 0.0;
    } else if (t - c->T0 >= c->window) {
        if (new_block(c, t, phi) < 0) return -1;
        i1 = i2 = 0.0;
    }
    double tl = t - c->T0, yl = phi - c->Y0;
    Py_ssize_t n = c->ncur;
    if (grow((void **)&c->cur, &c->capcur, n + 1, sizeof(Rec)) < 0) return -1;
    if (grow((void **)&c->ccum, &c->capccum, n + 1, sizeof(Sum10)) < 0) return -1;
    Rec *r = &c->cur[n];
    r->t = t;
    r->tl = tl;
    r->i1 = i1;
    r->i2 = i2;
    r->yl = yl;
    r->nz = nz;
    double *s = c->ccum[n].s;
    if (n) {
        const double *p = c->ccum[n - 1].s;
        s[0] = p[0] + 1.0;
        s[1] = p[1] + tl;
        s[2] = p[2] + i2;
        s[3] = p[3] + yl;
        s[4] = p[4] + tl * tl;
        s[5] = p[5] + tl * i2;
        s[6] = p[6] + tl * yl;
        s[7] = p[7] + i2 * i2;
        s[8] = p[8] + i2 * yl;
        s[9] = p[9] + yl * yl;
    } else {
        s[0] = 1.0;
        s[1] = tl;
        s[2] = i2;
        s[3] = yl;
        s[4] = tl * tl;
        s[5] = tl * i2;
        s[6] = tl * yl;
        s[7] = i2 * i2;
        s[8] = i2 * yl;
        s[9] = yl * yl;
    }
    c->ncur = n + 1;
    return 0;
}

/* ------------------------------------------------------------------ argument parsing */
static int unpack2(const char *fname, const char *n0, const char *n1, PyObject *const *args,
                   Py_ssize_t nargs, PyObject *kwnames, PyObject **a0, PyObject **a1) {
    PyObject *v[2] = {NULL, NULL};
    if (nargs > 2) {
        PyErr_Format(PyExc_TypeError, "%s() takes 2 positional arguments but %zd were given",
                     fname, nargs);
        return -1;
    }
    for (Py_ssize_t i = 0; i < nargs; i++) v[i] = args[i];
    if (kwnames) {
        Py_ssize_t nk = PyTuple_GET_SIZE(kwnames);
        for (Py_ssize_t i = 0; i < nk; i++) {
            PyObject *key = PyTuple_GET_ITEM(kwnames, i);
            int slot = -1;
            if (PyUnicode_CompareWithASCIIString(key, n0) == 0)
                slot = 0;
            else if (PyUnicode_CompareWithASCIIString(key, n1) == 0)
                slot = 1;
            if (slot < 0) {
                PyErr_Format(PyExc_TypeError, "%s() got an unexpected keyword argument '%U'",
                             fname, key);
                return -1;
            }
            if (v[slot]) {
                PyErr_Format(PyExc_TypeError, "%s() got multiple values for argument '%s'",
                             fname, slot ? n1 : n0);
                return -1;
            }
            v[slot] = args[nargs + i];
        }
    }
    if (!v[0] || !v[1]) {
        PyErr_Format(PyExc_TypeError, "%s() missing required argument '%s'", fname,
                     v[0] ? n1 : n0);
        return -1;
    }
    *a0 = v[0];
    *a1 = v[1];
    return 0;
}

static inline int as_double(PyObject *o, double *x, const char *name) {
    if (PyFloat_Check(o)) { /* float and its subclasses (numpy.float64) */
        *x = PyFloat_AS_DOUBLE(o);
        return 0;
    }
    if (PyLong_CheckExact(o)) {
        *x = PyLong_AsDouble(o);
        if (!(*x == -1.0 && PyErr_Occurred())) return 0;
        PyErr_Clear(); /* beyond the float range: the validator names it */
    }
    /* anything else goes through the Python validator: ints (and NumPy reals) become
       floats, bools, complex numbers, strings, None and sequences are typed errors */
    PyObject *f = PyObject_CallFunction(real_number, "Os", o, name);
    if (!f) return -1;
    *x = PyFloat_AsDouble(f);
    Py_DECREF(f);
    return (*x == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

/* ------------------------------------------------------------------ input */
static PyObject *core_add_control(Core *c, PyObject *const *args, Py_ssize_t nargs,
                                  PyObject *kwnames) {
    PyObject *ot, *ou;
    double tt, uu;
    if (unpack2("add_control", "t", "u", args, nargs, kwnames, &ot, &ou) < 0) return NULL;
    if (as_double(ot, &tt, "t") < 0 || as_double(ou, &uu, "u") < 0) return NULL;
    if (!isfinite(tt) || !isfinite(uu)) {
        PyObject *st = PyObject_Str(ot), *su = PyObject_Str(ou), *msg = NULL;
        if (st && su) msg = PyUnicode_FromFormat("control sample (%U, %U) is not finite", st, su);
        Py_XDECREF(st);
        Py_XDECREF(su);
        raise_arg(NonFiniteError, isfinite(tt) ? "u" : "t", msg);
        return NULL;
    }
    if (tt <= c->t_last_knot) {
        raise_arg(NonIncreasingTimeError, "t",
                  fmt2("control times must increase: %R after %R", tt, c->t_last_knot));
        return NULL;
    }
    if (tt < c->t_done) {
        raise_arg(ArgumentError, "t",
                  fmt2("control sample at t = %R is older than the frame at %R that was already "
                       "integrated; add commands before the frames that follow them",
                       tt, c->t_done));
        return NULL;
    }
    if (fifo_push(&c->knots, tt, uu) < 0) return NULL;
    c->t_last_knot = tt;
    c->n_controls++;
    Fifo *p = &c->pending;
    while (p->len && fifo_a(p, 0) <= tt) {
        double tf = fifo_a(p, 0), ph = fifo_b(p, 0);
        fifo_pop(p);
        if (ingest(c, tf, ph) < 0) return NULL;
    }
    Py_RETURN_NONE;
}

static PyObject *core_add_frame(Core *c, PyObject *const *args, Py_ssize_t nargs,
                                PyObject *kwnames) {
    PyObject *ot, *op;
    double tt, ph;
    if (unpack2("add_frame", "t", "phi", args, nargs, kwnames, &ot, &op) < 0) return NULL;
    if (as_double(ot, &tt, "t") < 0) return NULL;
    if (!isfinite(tt)) {
        PyObject *r = PyObject_Repr(ot), *msg = NULL;
        if (r) msg = PyUnicode_FromFormat("frame time %U is not finite", r);
        Py_XDECREF(r);
        raise_arg(NonFiniteError, "t", msg);
        return NULL;
    }
    double last = c->t_last_frame;
    if (tt <= last) {
        raise_arg(NonIncreasingTimeError, "t",
                  fmt2("frame times must increase: %R after %R", tt, last));
        return NULL;
    }
    if (op != Py_None && as_double(op, &ph, "phi") < 0) return NULL;
    if (c->collect && c->n_frames) {
        c->intervals[c->nint++] = tt - last;
        if (c->nint >= NINTERVALS) c->collect = 0;
    }
    c->t_last_frame = tt;
    c->n_frames++;
    c->dirty = 1;
    if (op == Py_None || !isfinite(ph)) {
        if (fifo_push(&c->dropped, tt, 0.0) < 0) return NULL;
        Py_RETURN_NONE;
    }
    if (tt > c->t_last_knot || c->pending.len) {
        if (fifo_push(&c->pending, tt, ph) < 0) return NULL;
        Py_RETURN_NONE;
    }
    if (ingest(c, tt, ph) < 0) return NULL;
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ output */
static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double core_rate_value(Core *c) {
    if (!isnan(c->expected_rate)) return c->expected_rate;
    if (!c->nint) return NAN;
    double v[NINTERVALS];
    memcpy(v, c->intervals, c->nint * sizeof(double));
    qsort(v, c->nint, sizeof(double), cmp_double);
    int n = c->nint;
    double med = (n % 2) ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
    return 1.0 / med;
}

static void min_eig_unit3(double a, double b, double cc, double *lmin, double *lmax) {
    double p = a * a + b * b + cc * cc;
    if (p <= 0.0) {
        *lmin = *lmax = 1.0;
        return;
    }
    double r = sqrt(p / 3.0);
    double arg = (a * b * cc) / (r * r * r);
    arg = arg < -1.0 ? -1.0 : (arg > 1.0 ? 1.0 : arg);
    double th = acos(arg);
    *lmin = 1.0 + 2.0 * r * cos((th + 2.0 * Py_MATH_PI) / 3.0);
    *lmax = 1.0 + 2.0 * r * cos(th / 3.0);
}

/* Unit-diagonal-scaled Cholesky of a SPD 3x3 system (as streaming._chol3); 0 = not SPD. */
static int chol3(double a00, double a01, double a02, double a11, double a12, double a22,
                 double b0, double b1, double b2, double x[3], double f[8]) {
    if (a00 <= 0.0 || a11 <= 0.0 || a22 <= 0.0) return 0;
    double d0 = sqrt(a00), d1 = sqrt(a11), d2 = sqrt(a22);
    double l10 = a01 / (d0 * d1);
    double l20 = a02 / (d0 * d2);
    double s11 = 1.0 - l10 * l10;
    if (s11 <= 0.0) return 0;
    double l11 = sqrt(s11);
    double l21 = (a12 / (d1 * d2) - l20 * l10) / l11;
    double s22 = 1.0 - l20 * l20 - l21 * l21;
    if (s22 <= 0.0) return 0;
    double l22 = sqrt(s22);
    double z0 = b0 / d0;
    double z1 = (b1 / d1 - l10 * z0) / l11;
    double z2 = (b2 / d2 - l20 * z0 - l21 * z1) / l22;
    double x2 = z2 / l22;
    double x1 = (z1 - l21 * x2) / l11;
    double x0 = z0 - l10 * x1 - l20 * x2;
    const double xs[3] = {x0 / d0, x1 / d1, x2 / d2};
    const double fs[8] = {l10, l20, l11, l21, l22, d0, d1, d2};
    memcpy(x, xs, sizeof xs);
    memcpy(f, fs, sizeof fs);
    return 1;
}

static PyObject *dtuple(const double *v, Py_ssize_t n) {
    PyObject *t = PyTuple_New(n);
    if (!t) return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *x = fl(v[i]);
        if (!x) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, x);
    }
    return t;
}

static int put(PyObject *d, PyObject *k, PyObject *v) {
    if (!v) return -1;
    int r = PyDict_SetItem(d, k, v);
    Py_DECREF(v);
    return r;
}


/* ------------------------------------------------------------------ deferred diagnostics */
/* The record a streaming estimate computes its diagnostics from (streaming._Lazy): one
 * allocation instead of a tuple of ~25 objects per frame. std() and matrices() mirror
 * streaming._std_numbers and streaming._matrix_numbers operation by operation; a Lazy
 * pickles as the equivalent tuple, which the pure-Python functions accept. */
typedef struct {
    PyObject_HEAD
    int unbiased;
    double s_nat, X, V, s2;
    double inv[8];
    int ninv;
    double m[3];
    int nm;
    double ex[4]; /* a, b, c, threshold */
    Py_ssize_t ex_n;
    double ex_t0, rss_phi;
    Py_ssize_t n;
    double sst;
} Lazy;

static PyTypeObject LazyType;

static double bil(const double a[3], const double b[3], const double i[6]) {
    double b0 = b[0], b1 = b[1], b2 = b[2];
    return a[0] * (i[0] * b0 + i[1] * b1 + i[2] * b2) + a[1] * (i[1] * b0 + i[3] * b1 + i[4] * b2) +
           a[2] * (i[2] * b0 + i[4] * b1 + i[5] * b2);
}

static void covariance_entries(const Lazy *z, double cv[6]) {
    double i[6];
    if (z->ninv == 7) { /* streaming._inverse_from_correlation */
        double a = z->inv[0], b = z->inv[1], c = z->inv[2], det = z->inv[3], q0 = z->inv[4],
               q1 = z->inv[5], q2 = z->inv[6];
        i[0] = (1.0 - c * c) / (det * q0 * q0);
        i[1] = (b * c - a) / (det * q0 * q1);
        i[2] = (a * c - b) / (det * q0 * q2);
        i[3] = (1.0 - b * b) / (det * q1 * q1);
        i[4] = (a * b - c) / (det * q1 * q2);
        i[5] = (1.0 - a * a) / (det * q2 * q2);
    } else { /* streaming._chol3_inverse */
        double l10 = z->inv[0], l20 = z->inv[1], l11 = z->inv[2], l21 = z->inv[3],
               l22 = z->inv[4], d0 = z->inv[5], d1 = z->inv[6], d2 = z->inv[7];
        double m11 = 1.0 / l11;
        double m22 = 1.0 / l22;
        double m10 = -l10 * m11;
        double m21 = -l21 * m11 * m22;
        double m20 = -(l20 + l21 * m10) * m22;
        i[0] = (1.0 + m10 * m10 + m20 * m20) / (d0 * d0);
        i[1] = (m10 * m11 + m20 * m21) / (d0 * d1);
        i[2] = (m20 * m22) / (d0 * d2);
        i[3] = (m11 * m11 + m21 * m21) / (d1 * d1);
        i[4] = (m21 * m22) / (d1 * d2);
        i[5] = (m22 * m22) / (d2 * d2);
    }
    double rs[3], rx[3], rv[3];
    if (z->unbiased) {
        const double s_[3] = {0.0, 0.0, 1.0}, x_[3] = {1.0, z->m[0], z->m[1]},
                     v_[3] = {0.0, 1.0, z->m[2]};
        memcpy(rs, s_, sizeof rs);
        memcpy(rx, x_, sizeof rx);
        memcpy(rv, v_, sizeof rv);
    } else {
        const double s_[3] = {1.0, 0.0, 0.0}, x_[3] = {z->m[0], -1.0, -z->m[1]},
                     v_[3] = {0.0, 0.0, -1.0};
        memcpy(rs, s_, sizeof rs);
        memcpy(rx, x_, sizeof rx);
        memcpy(rv, v_, sizeof rv);
    }
    double s2 = z->s2;
    cv[0] = s2 * bil(rs, rs, i);
    cv[1] = s2 * bil(rs, rx, i);
    cv[2] = s2 * bil(rs, rv, i);
    cv[3] = s2 * bil(rx, rx, i);
    cv[4] = s2 * bil(rx, rv, i);
    cv[5] = s2 * bil(rv, rv, i);
}

static double sq(double v) { return v >= 0 ? sqrt(v) : NAN; }

static double rsd(double s_nat, double c00, double val, double var, double cvs) {
    double p2 = s_nat * s_nat, p3 = p2 * s_nat, p4 = p2 * p2;
    return sq(var / p2 - 2.0 * val * cvs / p3 + val * val * c00 / p4);
}

static PyObject *lazy_std(Lazy *z, PyObject *Py_UNUSED(ignored)) {
    double cv[6];
    covariance_entries(z, cv);
    double s_nat = z->s_nat, c00 = cv[0];
    double sd_s = sq(c00);
    double sd_inv = sd_s / (s_nat * s_nat);
    double sd_Xr = rsd(s_nat, c00, z->X, cv[3], cv[1]);
    double sd_Vr = rsd(s_nat, c00, z->V, cv[5], cv[2]);
    double sd_X = sq(cv[3]), sd_V = sq(cv[5]);
    double rms = sqrt(z->rss_phi / (double)z->n);
    double fit = z->sst > 0 ? 100.0 * (1.0 - sqrt(z->rss_phi / z->sst)) : NAN;
    if (z->unbiased) {
        const double v[8] = {sd_s, sd_inv, sd_X, sd_V, sd_Xr, sd_Vr, rms, fit};
        return dtuple(v, 8);
    }
    const double v[8] = {sd_inv, sd_s, sd_Xr, sd_Vr, sd_X, sd_V, rms, fit};
    return dtuple(v, 8);
}

static PyObject *lazy_matrices(Lazy *z, PyObject *Py_UNUSED(ignored)) {
    double cv[6], lmin, lmax;
    covariance_entries(z, cv);
    min_eig_unit3(z->ex[0], z->ex[1], z->ex[2], &lmin, &lmax);
    return Py_BuildValue("(ddddddddddddnd)", cv[0], cv[1], cv[2], cv[3], cv[4], cv[5], z->ex[0],
                         z->ex[1], z->ex[2], lmin, lmax, z->ex[3], z->ex_n, z->ex_t0);
}

static PyObject *lazy_args(Lazy *z, PyObject *Py_UNUSED(ignored)) {
    PyObject *inv = dtuple(z->inv, z->ninv), *m = dtuple(z->m, z->nm);
    PyObject *r = NULL;
    if (inv && m)
        r = Py_BuildValue("(OddddOO(ddddnd)dnd)", z->unbiased ? Py_True : Py_False, z->s_nat,
                          z->X, z->V, z->s2, inv, m, z->ex[0], z->ex[1], z->ex[2], z->ex[3],
                          z->ex_n, z->ex_t0, z->rss_phi, z->n, z->sst);
    Py_XDECREF(inv);
    Py_XDECREF(m);
    return r;
}

static PyObject *lazy_reduce(Lazy *z, PyObject *Py_UNUSED(ignored)) {
    PyObject *args = lazy_args(z, NULL);
    if (!args) return NULL;
    return Py_BuildValue("(O(N))", (PyObject *)&PyTuple_Type, args);
}

static PyMethodDef lazy_methods[] = {
    {"std", (PyCFunction)lazy_std, METH_NOARGS,
     "std()\n--\n\nThe numbers of streaming._std_numbers."},
    {"matrices", (PyCFunction)lazy_matrices, METH_NOARGS,
     "matrices()\n--\n\nThe numbers of streaming._matrix_numbers."},
    {"args", (PyCFunction)lazy_args, METH_NOARGS,
     "args()\n--\n\nThe record as the tuple the pure-Python implementation stores."},
    {"__reduce__", (PyCFunction)lazy_reduce, METH_NOARGS, "Pickle as the equivalent tuple."},
    {NULL, NULL, 0, NULL}};

static PyTypeObject LazyType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "evrctl.identification._streamcore.Lazy",
    .tp_basicsize = sizeof(Lazy),
    .tp_itemsize = 0,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Deferred diagnostics of a streaming estimate (internal).",
    .tp_methods = lazy_methods,
};

static PyObject *core_estimate(Core *c, PyObject *Py_UNUSED(ignored)) {
    Fifo *pend = &c->pending;
    if (pend->len && c->zoh) {
        while (pend->len) {
            double tf = fifo_a(pend, 0), ph = fifo_b(pend, 0);
            fifo_pop(pend);
            if (ingest(c, tf, ph) < 0) return NULL;
        }
    }
    if (!c->dirty) {
        if (c->cache) {
            Py_INCREF(c->cache);
            return c->cache;
        }
        Py_RETURN_NONE;
    }
    c->dirty = 0;
    Py_CLEAR(c->cache);
    Py_ssize_t ncur = c->ncur, npv = c->nprev;
    if (!ncur) Py_RETURN_NONE;
    const Rec *last = &c->cur[ncur - 1];
    double t_e = last->t;
    double thr = t_e - c->wthr;
    Py_ssize_t ps = c->ps, cs = c->cs;
    while (ps < npv && c->prev[ps].t <= thr) ps++;
    c->ps = ps;
    double s[10];
    const Rec *first;
    Py_ssize_t n;
    const double *cl = c->ccum[ncur - 1].s;
    if (ps < npv) {
        const double *q = c->psuf[ps].s;
        for (int i = 0; i < 10; i++) s[i] = cl[i] + q[i];
        first = &c->prev[ps];
        n = npv - ps + ncur;
    } else {
        while (cs < ncur - 1 && c->cur[cs].t <= thr) cs++; /* holds its last frame */
        c->cs = cs;
        if (cs > 0) {
            const double *q = c->ccum[cs - 1].s;
            for (int i = 0; i < 10; i++) s[i] = cl[i] - q[i];
        } else {
            memcpy(s, cl, sizeof(s));
        }
        first = &c->cur[cs];
        n = ncur - cs;
    }
    double s00 = s[0], s01 = s[1], s02 = s[2], s03 = s[3], s11 = s[4], s12 = s[5], s13 = s[6],
           s22 = s[7], s23 = s[8], s33 = s[9];
    long long need = c->need;
    if (need < 0) {
        double rate = core_rate_value(c);
        need = 4;
        if (isfinite(rate)) {
            double v = ceil(c->ratio * c->window * rate - 1e-9);
            if (v > 4) need = (long long)v;
        }
        if (!isnan(c->expected_rate) || !c->collect) c->need = need;
    }
    Py_ssize_t n_drop = 0;
    Fifo *dq = &c->dropped;
    if (dq->len) {
        while (dq->len && fifo_a(dq, 0) <= thr) fifo_pop(dq);
        for (Py_ssize_t i = 0; i < dq->len; i++) {
            if (fifo_a(dq, i) > t_e) break;
            n_drop++;
        }
    }
    if (n < need) Py_RETURN_NONE;
    double t_latest = c->t_last_frame;
    if (t_latest > t_e) {
        double thr2 = t_latest - c->wthr;
        Py_ssize_t gone = 0, j = ps;
        while (j < npv && c->prev[j].t <= thr2) {
            gone++;
            j++;
        }
        if (j >= npv) {
            j = ps >= npv ? cs : 0;
            while (j < ncur && c->cur[j].t <= thr2) {
                gone++;
                j++;
            }
        }
        if (n - gone + pend->len < need) Py_RETURN_NONE;
    }
    if (last->nz - first->nz <= 0) Py_RETURN_NONE;
    if (!(s22 - s22 == 0.0 && s33 - s33 == 0.0)) Py_RETURN_NONE; /* sums beyond range */
    double sst = s33 - s03 * s03 / s00;
    if (sst <= CONSTANT_RTOL * s33) Py_RETURN_NONE; /* phi constant to rounding: no motion */
    Py_ssize_t jm = (n - 1) / 2;
    const Rec *mrec;
    if (ps < npv)
        mrec = jm < npv - ps ? &c->prev[ps + jm] : &c->cur[jm - (npv - ps)];
    else
        mrec = &c->cur[cs + jm];
    double tm = mrec->tl, i1m = mrec->i1, i2m = mrec->i2;
    double k20 = i1m * tm - i2m;
    double g10 = s01 - tm * s00;
    double g11 = s11 - 2.0 * tm * s01 + tm * tm * s00;
    double r0 = k20 * s00 - i1m * s01 + s02;
    double r1 = k20 * s01 - i1m * s11 + s12;
    double g21 = r1 - tm * r0;
    double g22 = k20 * r0 - i1m * r1 + k20 * s02 - i1m * s12 + s22;
    if (g11 <= 0.0 || g22 <= 0.0) Py_RETURN_NONE;
    /* the re-anchored regressor is rounding noise: affine, no acceleration seen */
    if (g22 <= ROUNDING_FLOOR * (s22 + s00 * i2m * i2m + i1m * i1m * g11)) Py_RETURN_NONE;
    double q0 = sqrt(s00), q1 = sqrt(g11), q2 = sqrt(g22);
    double a = g10 / (q0 * q1);
    double b = r0 / (q0 * q2);
    double cc = g21 / (q1 * q2);
    double det = 1.0 + 2.0 * a * b * cc - a * a - b * b - cc * cc;
    if (det <= 0.0) Py_RETURN_NONE;
    double ex_thr = c->threshold;
    if (4.0 * det < 9.0 * ex_thr) {
        double lmin, lmax;
        min_eig_unit3(a, b, cc, &lmin, &lmax);
        if (!(lmin >= ex_thr)) Py_RETURN_NONE;
    }
    double tle = last->tl, i1e = last->i1, i2e = last->i2, Y0 = c->Y0;
    double s_nat, X_nat, V_nat, rss, rss_phi, bod, dob, xod, vod, xob, vob;
    double mv[3], inv[8];
    Py_ssize_t nm, ninv;
    if (c->unbiased) {
        double rh0 = s03;
        double rh1 = s13 - tm * s03;
        double rh2 = k20 * s03 - i1m * s13 + s23;
        double z0 = rh0 / q0, z1 = rh1 / q1, z2 = rh2 / q2;
        double m01 = b * cc - a, m02 = a * cc - b, m12 = a * b - cc;
        double p0 = ((1.0 - cc * cc) * z0 + m01 * z1 + m02 * z2) / (det * q0);
        double p1 = (m01 * z0 + (1.0 - b * b) * z1 + m12 * z2) / (det * q1);
        s_nat = (m02 * z0 + m12 * z1 + (1.0 - a * a) * z2) / (det * q2);
        rss = s33 - (p0 * rh0 + p1 * rh1 + s_nat * rh2);
        if (rss < 0.0) rss = 0.0;
        double dte = tle - tm;
        double h2e = i2e - i2m - i1m * dte;
        double dv = i1e - i1m;
        X_nat = p0 + p1 * dte + s_nat * h2e + Y0;
        V_nat = p1 + s_nat * dv;
        const double ms[3] = {dte, h2e, dv};
        const double is[7] = {a, b, cc, det, q0, q1, q2}; /* streaming._inverse_from_correlation */
        memcpy(mv, ms, sizeof ms);
        memcpy(inv, is, sizeof is);
        nm = 3;
        ninv = 7;
        rss_phi = rss;
        if (s_nat == 0.0) Py_RETURN_NONE; /* 1 / s_nat (Python: ZeroDivisionError -> None) */
        bod = s_nat;
        dob = 1.0 / s_nat;
        xod = X_nat;
        vod = V_nat;
        xob = X_nat * dob;
        vob = V_nat * dob;
    } else {
        double x[3];
        if (!chol3(s33, s03, s13, s00, s01, s11, s23, s02, s12, x, inv)) Py_RETURN_NONE;
        double delta = x[0], k0 = x[1], k1 = x[2];
        rss = s22 - (delta * s23 + k0 * s02 + k1 * s12);
        if (rss < 0.0) rss = 0.0;
        V_nat = i1e - k1;
        X_nat = delta * Y0 + V_nat * tle + i2e - i1e * tle - k0;
        mv[0] = Y0;
        mv[1] = tle;
        nm = 2;
        ninv = 8;
        s_nat = delta;
        if (delta == 0.0) Py_RETURN_NONE;
        rss_phi = rss / (delta * delta);
        dob = s_nat;
        bod = 1.0 / s_nat;
        xob = X_nat;
        vob = V_nat;
        xod = X_nat * bod;
        vod = V_nat * bod;
    }
    double p4 = s_nat * s_nat;
    p4 = p4 * p4;
    double chk = xob + vob + xod + vod; /* NaN or inf if any is (p4 bounds b/d and d/b) */
    if (!(chk - chk == 0.0 && p4 >= DBL_MIN && p4 < INFINITY))
        Py_RETURN_NONE; /* estimate (or its 1-sigma) beyond the floating-point range */
    Py_ssize_t dof = n - 3;
    double s2 = dof > 0 ? rss / (double)dof : NAN;

    PyObject *d = PyDict_New();
    if (!d) return NULL;
    PyObject *lazy = NULL, *est = NULL, *te = NULL;
    if (put(d, k_bod, fl(bod)) || put(d, k_dob, fl(dob)) || put(d, k_xod, fl(xod)) ||
        put(d, k_vod, fl(vod)) || put(d, k_xob, fl(xob)) || put(d, k_vob, fl(vob)))
        goto fail;
    te = fl(t_e);
    if (!te) goto fail;
    if (PyDict_SetItem(d, k_tref, te) || put(d, k_ns, PyLong_FromSsize_t(n)) ||
        put(d, k_nd, PyLong_FromSsize_t(n_drop)) || put(d, k_ts, fl(first->t)) ||
        PyDict_SetItem(d, k_te, te))
        goto fail;
    {
        Lazy *z = PyObject_New(Lazy, &LazyType);
        if (!z) goto fail;
        z->unbiased = c->unbiased;
        z->s_nat = s_nat;
        z->X = X_nat;
        z->V = V_nat;
        z->s2 = s2;
        memcpy(z->inv, inv, sizeof inv);
        z->ninv = (int)ninv;
        memcpy(z->m, mv, sizeof mv);
        z->nm = (int)nm;
        const double exv[4] = {a, b, cc, ex_thr};
        memcpy(z->ex, exv, sizeof exv);
        z->ex_n = n;
        z->ex_t0 = mrec->t;
        z->rss_phi = rss_phi;
        z->n = n;
        z->sst = sst;
        lazy = (PyObject *)z;
    }
    if (PyDict_SetItem(d, k_lazy, lazy)) goto fail;
    Py_CLEAR(lazy);
    if (!c->zoh && PyDict_SetItem(d, k_hold, c->hold)) goto fail;
    est = ((PyTypeObject *)c->etype)->tp_alloc((PyTypeObject *)c->etype, 0);
    if (!est) goto fail;
    if (PyObject_GenericSetAttr(est, s_dict, d) < 0) goto fail;
    Py_DECREF(d);
    Py_DECREF(te);
    Py_INCREF(est);
    c->cache = est;
    return est;
fail:
    Py_XDECREF(est);
    Py_XDECREF(lazy);
    Py_XDECREF(te);
    Py_DECREF(d);
    return NULL;
}

static PyObject *core_reset(Core *c, PyObject *Py_UNUSED(ignored)) {
    core_reset_state(c);
    Py_RETURN_NONE;
}

static PyObject *core_get_rate(Core *c, void *Py_UNUSED(closure)) {
    return PyFloat_FromDouble(core_rate_value(c));
}

static PyObject *core_get_n_frames(Core *c, void *Py_UNUSED(closure)) {
    return PyLong_FromSsize_t(c->n_frames);
}

static PyObject *core_get_n_controls(Core *c, void *Py_UNUSED(closure)) {
    return PyLong_FromSsize_t(c->n_controls);
}

static PyMethodDef core_methods[] = {
    {"add_control", (PyCFunction)(void (*)(void))core_add_control,
     METH_FASTCALL | METH_KEYWORDS,
     "add_control(t, u)\n--\n\nAdd a command sample (see SlidingWindowEstimator.add_control)."},
    {"add_frame", (PyCFunction)(void (*)(void))core_add_frame, METH_FASTCALL | METH_KEYWORDS,
     "add_frame(t, phi)\n--\n\nAdd a camera measurement (see SlidingWindowEstimator.add_frame)."},
    {"estimate", (PyCFunction)core_estimate, METH_NOARGS,
     "estimate()\n--\n\nEstimate over the trailing window (see SlidingWindowEstimator.estimate)."},
    {"reset", (PyCFunction)core_reset, METH_NOARGS, "reset()\n--\n\nForget all data."},
    {NULL, NULL, 0, NULL}};

static PyGetSetDef core_getset[] = {
    {"rate", (getter)core_get_rate, NULL, "Expected frame rate in use (Hz).", NULL},
    {"n_frames", (getter)core_get_n_frames, NULL, "Frames added (dropped ones included).", NULL},
    {"n_controls", (getter)core_get_n_controls, NULL, "Command samples added.", NULL},
    {NULL, NULL, NULL, NULL, NULL}};

static PyTypeObject CoreType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "evrctl.identification._streamcore.Core",
    .tp_basicsize = sizeof(Core),
    .tp_itemsize = 0,
    .tp_dealloc = (destructor)core_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Compiled state of a SlidingWindowEstimator (internal).",
    .tp_methods = core_methods,
    .tp_getset = core_getset,
    .tp_init = (initproc)core_init,
    .tp_new = PyType_GenericNew,
};

/* first_order_scan(r, n, a): z_k = a z_{k-1} + r_k along each row of length n, in place
 * on a writable C-contiguous float64 buffer (the recursion of the exact discretisation
 * of a first-order lag; O(M), against the O(M log M) doubling scan in Python). */
static PyObject *mod_first_order_scan(PyObject *self, PyObject *const *args,
                                      Py_ssize_t nargs) {
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "first_order_scan(r, n, a) takes 3 arguments");
        return NULL;
    }
    Py_ssize_t n = PyLong_AsSsize_t(args[1]);
    if (n == -1 && PyErr_Occurred()) return NULL;
    double a = PyFloat_AsDouble(args[2]);
    if (a == -1.0 && PyErr_Occurred()) return NULL;
    Py_buffer view;
    if (PyObject_GetBuffer(args[0], &view,
                           PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return NULL;
    if (view.itemsize != (Py_ssize_t)sizeof(double) || !view.format ||
        strcmp(view.format, "d") != 0 || n <= 0 ||
        (view.len / (Py_ssize_t)sizeof(double)) % n != 0) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_ValueError, "first_order_scan: a float64 buffer of rows of n");
        return NULL;
    }
    double *z = (double *)view.buf;
    Py_ssize_t rows = view.len / (Py_ssize_t)sizeof(double) / n;
    for (Py_ssize_t i = 0; i < rows; i++) {
        double *row = z + i * n;
        for (Py_ssize_t k = 1; k < n; k++) row[k] += a * row[k - 1];
    }
    PyBuffer_Release(&view);
    Py_RETURN_NONE;
}

static PyMethodDef module_methods[] = {
    {"first_order_scan", (PyCFunction)(void (*)(void))mod_first_order_scan, METH_FASTCALL,
     "first_order_scan(r, n, a)\n--\n\nz_k = a z_{k-1} + r_k along rows of n, in place."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef moduledef = {
    PyModuleDef_HEAD_INIT, "_streamcore",
    "Compiled core of evrctl.identification.streaming (internal).", -1, module_methods};

static int add_type(PyObject *m, const char *name, PyTypeObject *type) {
    if (PyType_Ready(type) < 0) return -1;
    Py_INCREF(type);
    if (PyModule_AddObject(m, name, (PyObject *)type) < 0) {
        Py_DECREF(type);
        return -1;
    }
    return 0;
}

PyMODINIT_FUNC PyInit__streamcore(void) {
    PyObject *exc = PyImport_ImportModule("evrctl.exceptions");
    if (!exc) return NULL;
    ArgumentError = PyObject_GetAttrString(exc, "ArgumentError");
    NonFiniteError = PyObject_GetAttrString(exc, "NonFiniteError");
    NonIncreasingTimeError = PyObject_GetAttrString(exc, "NonIncreasingTimeError");
    Py_DECREF(exc);
    if (!ArgumentError || !NonFiniteError || !NonIncreasingTimeError) return NULL;
    PyObject *sim = PyImport_ImportModule("evrctl.models._simulate");
    if (!sim) return NULL;
    real_number = PyObject_GetAttrString(sim, "real_number");
    Py_DECREF(sim);
    if (!real_number) return NULL;
#define INTERN(var, s)                                  \
    if (!(var = PyUnicode_InternFromString(s))) return NULL;
    INTERN(k_bod, "b_over_d");
    INTERN(k_dob, "d_over_b");
    INTERN(k_xod, "x0_over_d");
    INTERN(k_vod, "v0_over_d");
    INTERN(k_xob, "x0_over_b");
    INTERN(k_vob, "v0_over_b");
    INTERN(k_tref, "t_ref");
    INTERN(k_ns, "n_samples");
    INTERN(k_nd, "n_dropped");
    INTERN(k_ts, "t_start");
    INTERN(k_te, "t_end");
    INTERN(k_lazy, "_lazy");
    INTERN(k_hold, "hold");
    INTERN(s_dict, "__dict__");
#undef INTERN
    PyObject *m = PyModule_Create(&moduledef);
    if (!m) return NULL;
    if (add_type(m, "Core", &CoreType) < 0 || add_type(m, "Lazy", &LazyType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
