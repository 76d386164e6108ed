/* trackcore native FMU core (see trackcore_core.h). */
#include "trackcore_core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const PHASE_NAMES[] = {"instantiated", "initialization mode", "step mode", "terminated"};
static const char *const TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};
static const char *const CATEGORY_NAMES[] = {"logStatusError", "logStatusDiscard", "logStatusWarning", "logAll"};

/* ------------------------------------------------------------------ logging */

static const char *category_of(int status, unsigned *bit) {
    if (status >= TC_ERROR) { *bit = TC_LOG_ERROR; return CATEGORY_NAMES[0]; }
    if (status == TC_DISCARD) { *bit = TC_LOG_DISCARD; return CATEGORY_NAMES[1]; }
    if (status == TC_WARNING) { *bit = TC_LOG_WARNING; return CATEGORY_NAMES[2]; }
    *bit = TC_LOG_INFO;
    return CATEGORY_NAMES[3];
}

/* Deliver a message: with debug logging on, when its category is enabled; with it off,
 * warnings, discards and errors only (both wrappers ask for that: a refused call is
 * never silent when the host gave a logger). */
static void deliver(tc_instance *inst, int status, const char *message) {
    unsigned bit;
    const char *category = category_of(status, &bit);
    int on = inst->logging_on ? (inst->log_categories & bit) != 0 : (inst->log_when_off && status >= TC_WARNING);
    if (inst->logger != NULL && on) inst->logger(inst, status, category, message);
}

void tc_log(tc_instance *inst, int status, const char *format, ...) {
    va_list args;
    if (inst == NULL) return;
    va_start(args, format);
    vsnprintf(inst->message, sizeof inst->message, format, args);
    va_end(args);
    inst->message[sizeof inst->message - 1] = '\0';
    deliver(inst, status, inst->message);
}

int tc_valid(const void *instance) {
    return instance != NULL && ((const tc_instance *)instance)->magic == TC_MAGIC;
}

int tc_check_phase(tc_instance *inst, unsigned allowed, const char *function) {
    if (allowed & TC_IN(inst->phase)) return TC_OK;
    tc_log(inst, TC_ERROR, "%s: not allowed in %s; call refused", function, PHASE_NAMES[inst->phase]);
    return TC_ERROR;
}

int tc_set_debug_logging(tc_instance *inst, int logging_on, size_t n, const char *const categories[],
                         const char *const names[4], const char *function) {
    unsigned mask = 0;
    size_t i;
    int k;
    if (n > 0 && categories == NULL) {
        tc_log(inst, TC_ERROR, "%s: %lu categories but no array; call refused", function, (unsigned long)n);
        return TC_ERROR;
    }
    if (names == NULL) names = CATEGORY_NAMES;
    for (i = 0; i < n; i++) {
        int found = 0;
        for (k = 0; k < 4 && categories[i] != NULL; k++) {
            if (strcmp(categories[i], names[k]) == 0) {
                mask |= 1u << k;
                found = 1;
            }
        }
        if (!found) {
            tc_log(inst, TC_ERROR, "%s: unknown log category '%s' (known: %s, %s, %s, %s); call refused", function,
                   categories[i] ? categories[i] : "(null)", names[0], names[1], names[2], names[3]);
            return TC_ERROR;
        }
    }
    inst->log_categories = n == 0 ? (TC_LOG_ERROR | TC_LOG_DISCARD | TC_LOG_WARNING | TC_LOG_INFO) : mask;
    inst->logging_on = logging_on ? 1 : 0;
    return TC_OK;
}

/* ------------------------------------------------------------------ model arithmetic */

/* (a + i b) / (c + i d) by Smith's algorithm (the one numpy uses). */
static void complex_divide(double a, double b, double c, double d, double *re, double *im) {
    if (fabs(c) >= fabs(d)) {
        double rat = d / c, scl = 1.0 / (c + d * rat);
        *re = (a + b * rat) * scl;
        *im = (b - a * rat) * scl;
    } else {
        double rat = c / d, scl = 1.0 / (d + c * rat);
        *re = (a * rat + b) * scl;
        *im = (b * rat - a) * scl;
    }
}

static size_t pair_stride(const tc_model *m) { return 2 + 2 * (size_t)m->n_inputs; }
static size_t real_stride(const tc_model *m) { return 1 + (size_t)m->n_inputs; }
/* Wheel-on-track coefficients per mode: Re, Im Phi, then per contact Re, Im GD and Re, Im
 * G1; after the modes the rail compliances s1[a][b] = Re(cd_a . G1_b) [m/N]. */
static size_t wheel_stride(const tc_wheel *w) { return 2 + 4 * (size_t)w->n_contacts; }
static size_t coef_size(const tc_model *m) {
    if (m->wheel != NULL) return wheel_stride(m->wheel) * (size_t)m->wheel->n_modes + 4;
    return (size_t)m->n_pairs * pair_stride(m) + (size_t)m->n_real * real_stride(m);
}

/* Phi = e^{lambda h} and Gamma = (e^{lambda h} - 1) / lambda (V^-1 B) for step h, with
 * e^{lambda h} - 1 = expm1(sigma h) cos(omega h) - 2 sin^2(omega h / 2) + i e^{sigma h} sin(omega h)
 * (accurate for small h). Layout per pair: Re Phi, Im Phi, then Re, Im Gamma per input;
 * per real mode: Phi, then Gamma per input. */
static void compute_coefficients(tc_instance *inst, double h) {
    const tc_model *m = inst->model;
    const int ni = m->n_inputs;
    double *cf = inst->coef;
    int k, j;
    for (k = 0; k < m->n_pairs; k++) {
        const double sigma = m->pair_lambda[2 * k], omega = m->pair_lambda[2 * k + 1];
        const double sh = sigma * h, wh = omega * h;
        const double e = exp(sh), c = cos(wh), s = sin(wh), s2 = sin(wh / 2.0);
        const double em1_re = expm1(sh) * c - 2.0 * s2 * s2, em1_im = e * s;
        const double *b = m->pair_b + (size_t)k * 2 * ni;
        double g_re, g_im;
        complex_divide(em1_re, em1_im, sigma, omega, &g_re, &g_im);
        cf[0] = e * c;
        cf[1] = e * s;
        for (j = 0; j < ni; j++) {
            cf[2 + 2 * j] = g_re * b[2 * j] - g_im * b[2 * j + 1];
            cf[3 + 2 * j] = g_re * b[2 * j + 1] + g_im * b[2 * j];
        }
        cf += pair_stride(m);
    }
    for (k = 0; k < m->n_real; k++) {
        const double lambda = m->real_lambda[k], sh = lambda * h;
        const double g = expm1(sh) * (1.0 / lambda);
        const double *b = m->real_b + (size_t)k * ni;
        cf[0] = exp(sh);
        for (j = 0; j < ni; j++) cf[1 + j] = g * b[j];
        cf += real_stride(m);
    }
    inst->h = h;
}

/* y = outputs of modal state x. */
static void compute_outputs(const tc_model *m, const double *x, double *y) {
    const int no = m->n_outputs;
    int k, o;
    for (o = 0; o < no; o++) y[o] = 0.0;
    for (k = 0; k < m->n_pairs; k++) {
        const double a = x[2 * k], b = x[2 * k + 1];
        const double *c = m->pair_c + (size_t)k * 2 * no;
        for (o = 0; o < no; o++) y[o] += c[2 * o] * a + c[2 * o + 1] * b;
    }
    for (k = 0; k < m->n_real; k++) {
        const double a = x[2 * m->n_pairs + k];
        const double *c = m->real_c + (size_t)k * no;
        for (o = 0; o < no; o++) y[o] += c[o] * a;
    }
}

/* One step with the coefficients in inst->coef: x_next, y_next from x, u.  Returns a
 * sum of the new outputs and states that is not finite if any of them is not. */
static double step_into(const tc_instance *inst) {
    const tc_model *m = inst->model;
    const int ni = m->n_inputs, no = m->n_outputs, np = m->n_pairs;
    const double *x = inst->x, *u = inst->u, *cf = inst->coef, *c = m->pair_c;
    double *xn = inst->x_next, *y = inst->y_next;
    double check = 0.0;
    int k, j, o;
    if (ni == 1 && no == 2) { /* one wheel force, displacement and velocity: the common case */
        const double u0 = u[0];
        double y0 = 0.0, y1 = 0.0;
        for (k = 0; k < np; k++, cf += 4, c += 4) {
            const double a = x[2 * k], b = x[2 * k + 1];
            const double na = (cf[0] * a - cf[1] * b) + cf[2] * u0;
            const double nb = (cf[0] * b + cf[1] * a) + cf[3] * u0;
            xn[2 * k] = na;
            xn[2 * k + 1] = nb;
            y0 += c[0] * na + c[1] * nb;
            y1 += c[2] * na + c[3] * nb;
            check += na + nb;
        }
        y[0] = y0;
        y[1] = y1;
    } else {
        for (o = 0; o < no; o++) y[o] = 0.0;
        for (k = 0; k < np; k++, cf += pair_stride(m), c += 2 * no) {
            const double a = x[2 * k], b = x[2 * k + 1];
            double na = cf[0] * a - cf[1] * b, nb = cf[0] * b + cf[1] * a;
            for (j = 0; j < ni; j++) {
                na += cf[2 + 2 * j] * u[j];
                nb += cf[3 + 2 * j] * u[j];
            }
            xn[2 * k] = na;
            xn[2 * k + 1] = nb;
            for (o = 0; o < no; o++) y[o] += c[2 * o] * na + c[2 * o + 1] * nb;
            check += na + nb;
        }
    }
    for (k = 0; k < m->n_real; k++, cf += real_stride(m)) {
        double na = cf[0] * x[2 * np + k];
        const double *cr = m->real_c + (size_t)k * no;
        for (j = 0; j < ni; j++) na += cf[1 + j] * u[j];
        xn[2 * np + k] = na;
        for (o = 0; o < no; o++) y[o] += cr[o] * na;
        check += na;
    }
    /* 0 * check: NaN if a state is infinite or NaN, 0 otherwise (an overflowing sum of
     * finite states would be a false alarm, and cannot happen for a bounded input). */
    check *= 0.0;
    for (o = 0; o < no; o++) check += y[o];
    return check;
}

/* ------------------------------------------------------------------ wheel on track */

/* Complex helpers (Re, Im in two doubles). */
static void cmul(double a, double b, double c, double d, double *re, double *im) {
    *re = a * c - b * d;
    *im = a * d + b * c;
}

/* Offset of per-contact state value q of contact i among the extras. */
#define WX(q, i) (1 + (q) * nc + (i))

/* The built-in irregularity [m] of contact i at distance s [m]: linear interpolation of
 * its table, zero outside it. */
static double wheel_table(const tc_wheel *w, int i, double s) {
    double u, frac;
    long k;
    const double *t = w->table[i];
    if (w->n_table[i] < 2) return 0.0;
    u = (s - w->table_start[i]) / w->table_step[i];
    if (!(u > 0.0 && u < (double)(w->n_table[i] - 1))) return 0.0;
    k = (long)floor(u);
    if (k > w->n_table[i] - 2) k = w->n_table[i] - 2;
    frac = u - (double)k;
    return t[k] + frac * (t[k + 1] - t[k]);
}


/* First-order-hold coefficients of every mode for the internal step hs: Phi = e^x,
 * GD = g0 bm - G1, G1 = g1 bm with g0 = hs (e^x - 1)/x, g1 = hs (e^x - 1 - x)/x^2,
 * x = lambda hs (series for |x| < 1e-2, as the library). */
static void wheel_coefficients(tc_instance *inst, double hs) {
    const tc_wheel *w = inst->model->wheel;
    const int nc = w->n_contacts, nm = w->n_modes;
    const size_t stride = wheel_stride(w);
    double *cf = inst->coef, *s1 = inst->coef + (size_t)nm * stride;
    int k, a, b;
    for (a = 0; a < nc * nc; a++) s1[a] = 0.0;
    for (k = 0; k < nm; k++, cf += stride) {
        const double xr = w->lam[2 * k] * hs, xi = w->lam[2 * k + 1] * hs;
        double e = exp(xr), g0r, g0i, g1r, g1i, tr, ti;
        if (hypot(xr, xi) < 1e-2) {
            /* s0 = 1 + x (1/2 + x (1/6 + x (1/24 + x (1/120 + x / 720)))), s1 likewise */
            double pr = 1.0 / 120 + xr / 720, pi = xi / 720;
            cmul(xr, xi, pr, pi, &tr, &ti); pr = 1.0 / 24 + tr; pi = ti;
            cmul(xr, xi, pr, pi, &tr, &ti); pr = 1.0 / 6 + tr; pi = ti;
            cmul(xr, xi, pr, pi, &tr, &ti); pr = 1.0 / 2 + tr; pi = ti;
            cmul(xr, xi, pr, pi, &tr, &ti); g0r = 1 + tr; g0i = ti;
            pr = 1.0 / 720 + xr / 5040; pi = xi / 5040;
            cmul(xr, xi, pr, pi, &tr, &ti); pr = 1.0 / 120 + tr; pi = ti;
            cmul(xr, xi, pr, pi, &tr, &ti); pr = 1.0 / 24 + tr; pi = ti;
            cmul(xr, xi, pr, pi, &tr, &ti); pr = 1.0 / 6 + tr; pi = ti;
            cmul(xr, xi, pr, pi, &tr, &ti); g1r = 1.0 / 2 + tr; g1i = ti;
        } else {
            const double sh = sin(xi / 2.0);
            const double mr = expm1(xr) * cos(xi) - 2.0 * sh * sh, mi = e * sin(xi); /* e^x - 1 */
            double x2r, x2i;
            complex_divide(mr, mi, xr, xi, &g0r, &g0i);
            cmul(xr, xi, xr, xi, &x2r, &x2i);
            complex_divide(mr - xr, mi - xi, x2r, x2i, &g1r, &g1i);
        }
        g0r *= hs; g0i *= hs; g1r *= hs; g1i *= hs;
        cf[0] = e * cos(xi);
        cf[1] = e * sin(xi);
        for (b = 0; b < nc; b++) {
            const double br = w->bm[2 * (k * nc + b)], bi = w->bm[2 * (k * nc + b) + 1];
            double *q = cf + 2 + 4 * b;
            cmul(g1r, g1i, br, bi, &q[2], &q[3]);
            cmul(g0r, g0i, br, bi, &tr, &ti);
            q[0] = tr - q[2];
            q[1] = ti - q[3];
            for (a = 0; a < nc; a++) {
                const double *c = w->cd + 2 * ((size_t)a * nm + k);
                s1[a * nc + b] += c[0] * q[2] - c[1] * q[3];
            }
        }
    }
    inst->h = hs;
}

/* Compression delta >= 0 [m] with delta + g c delta^1.5 = d0 (d0 > 0): Newton from above
 * (the library's _solve_one); -1 if it does not converge. */
static double wheel_newton(double d0, double g, double c, double guess) {
    const double gc = g * c, tol = 1e-14 * d0;
    double x = (0.0 < guess && guess < d0) ? guess : d0;
    int it;
    for (it = 0; it < 100; it++) {
        const double s = sqrt(x);
        double xn = x - (x + gc * x * s - d0) / (1.0 + 1.5 * gc * s);
        if (xn > d0) xn = d0;
        else if (xn <= 0.0) xn = 0.5 * x;
        if (fabs(xn - x) <= tol) return xn;
        x = xn;
    }
    return -1.0;
}

/* Two coupled contacts, delta_i = d_i - sum_j g_ij F_j, F = C delta^1.5 (delta > 0):
 * Gauss-Seidel sweeps of the scalar solve from the last compressions (the library's
 * solve_contact); 0, or -1 without convergence. */
static int wheel_contacts2(const double d[2], const double g[4], double c, double delta[2], double f[2]) {
    double gs[2], ff[2], dd[2], dmax = d[0] > d[1] ? d[0] : d[1];
    const double scale = 1e-13 * fmax(fabs(c) * pow(fmax(dmax, 0.0), 1.5), 1.0);
    int i, sweep;
    for (i = 0; i < 2; i++) {
        gs[i] = delta[i];
        ff[i] = gs[i] > 0.0 ? c * gs[i] * sqrt(gs[i]) : 0.0;
        dd[i] = d[i];
    }
    for (sweep = 0; sweep < 200; sweep++) {
        double change = 0.0;
        for (i = 0; i < 2; i++) {
            const int j = 1 - i;
            const double di = d[i] - (0.0 + g[2 * i + j] * ff[j]);
            double x, fi;
            if (di > 0.0) {
                x = wheel_newton(di, g[2 * i + i], c, (0.0 < gs[i] && gs[i] < di) ? gs[i] : di);
                if (x < 0.0) return -1;
                fi = c * x * sqrt(x);
                gs[i] = x;
            } else {
                x = di;
                fi = 0.0;
            }
            change = fmax(change, fabs(fi - ff[i]));
            ff[i] = fi;
            dd[i] = x;
        }
        if (change <= scale) {
            for (i = 0; i < 2; i++) {
                f[i] = ff[i];
                delta[i] = dd[i];
            }
            return 0;
        }
    }
    return -1;
}

static void wheel_outputs(const tc_model *m, const double *x, double *y) {
    const tc_wheel *w = m->wheel;
    const int nc = w->n_contacts, nm = w->n_modes;
    const double *e = x + 2 * nm;
    int i, k;
    for (i = 0; i < nc; i++) {
        const double *cd = w->cd + 2 * (size_t)i * nm, *cv = w->cv + 2 * (size_t)i * nm;
        double ur = 0.0, vr = 0.0;
        for (k = 0; k < nm; k++) {
            ur += cd[2 * k] * x[2 * k] - cd[2 * k + 1] * x[2 * k + 1];
            vr += cv[2 * k] * x[2 * k] - cv[2 * k + 1] * x[2 * k + 1];
        }
        y[TC_W_OUT_F * nc + i] = e[WX(TC_W_FORCE, i)];
        y[TC_W_OUT_FMAX * nc + i] = e[WX(TC_W_FMAX, i)];
        y[TC_W_OUT_FMIN * nc + i] = e[WX(TC_W_FMIN, i)];
        y[TC_W_OUT_ZW * nc + i] = e[WX(TC_W_ZW, i)];
        y[TC_W_OUT_VW * nc + i] = e[WX(TC_W_VW, i)];
        y[TC_W_OUT_UR * nc + i] = ur;
        y[TC_W_OUT_VR * nc + i] = vr;
    }
}

/* Static equilibrium under the static load on every wheel at t = 0: z = -bm W / lambda,
 * contact forces W, compressions (W / C_H)^(2/3), wheels at u_rail + delta - r(0), at rest. */
static void wheel_rest(const tc_model *m, double *x) {
    const tc_wheel *w = m->wheel;
    const int nc = w->n_contacts, nm = w->n_modes;
    double *e = x + 2 * nm;
    int i, k;
    for (k = 0; k < nm; k++) {
        double br = 0.0, bi = 0.0;
        for (i = 0; i < nc; i++) {
            br += w->bm[2 * (k * nc + i)] * w->static_load;
            bi += w->bm[2 * (k * nc + i) + 1] * w->static_load;
        }
        complex_divide(-br, -bi, w->lam[2 * k], w->lam[2 * k + 1], &x[2 * k], &x[2 * k + 1]);
    }
    e[0] = 0.0;
    for (i = 0; i < nc; i++) {
        const double *cd = w->cd + 2 * (size_t)i * nm;
        double ur = 0.0;
        for (k = 0; k < nm; k++) ur += cd[2 * k] * x[2 * k] - cd[2 * k + 1] * x[2 * k + 1];
        e[WX(TC_W_FORCE, i)] = w->static_load;
        e[WX(TC_W_DELTA, i)] = w->static_compression;
        e[WX(TC_W_R, i)] = wheel_table(w, i, 0.0);
        e[WX(TC_W_ZW, i)] = ur + w->static_compression - e[WX(TC_W_R, i)];
        e[WX(TC_W_VW, i)] = 0.0;
        e[WX(TC_W_IRR, i)] = 0.0;
        e[WX(TC_W_FMAX, i)] = w->static_load;
        e[WX(TC_W_FMIN, i)] = w->static_load;
    }
}

/* One internal step of a single wheel (the library's _fast_single). */
static int wheel_substep1(const tc_wheel *w, const double *cf, double *z, double s1, double hs, double uw, double r,
                          double *f, double *delta, double *x0, double *x1) {
    const int nm = w->n_modes;
    const double c = w->hertz_constant, m = w->wheel_mass;
    /* the free wheel mass over hs (exact): contact force F up, vehicle force W down */
    const double a0 = -(hs * hs / (3.0 * m)), a1 = -(hs / (2.0 * m));
    const double b0 = -(hs * hs / (6.0 * m)), b1 = -(hs / (2.0 * m));
    const double g = s1 - b0;
    double ur = 0.0, xf0, xf1, d0, fv = *f;
    const double *q = cf;
    int k;
    for (k = 0; k < nm; k++, q += 6) {
        const double zr = z[2 * k], zi = z[2 * k + 1];
        double nr = q[0] * zr - q[1] * zi, ni = q[0] * zi + q[1] * zr;
        if (fv != 0.0) {
            nr += q[2] * fv;
            ni += q[3] * fv;
        }
        z[2 * k] = nr;
        z[2 * k + 1] = ni;
        ur += w->cd[2 * k] * nr - w->cd[2 * k + 1] * ni;
    }
    xf0 = a0 * fv + hs * hs / (2.0 * m) * uw + *x0 + hs * *x1;
    xf1 = a1 * fv + hs / m * uw + *x1;
    d0 = xf0 - ur + r;
    if (d0 > 0.0) {
        if (!(g > 0.0)) return -1;
        *delta = wheel_newton(d0, g, c, *delta);
        if (*delta < 0.0) return -1;
        fv = c * *delta * sqrt(*delta);
        q = cf;
        for (k = 0; k < nm; k++, q += 6) {
            z[2 * k] += q[4] * fv;
            z[2 * k + 1] += q[5] * fv;
        }
    } else {
        fv = 0.0;
        *delta = d0;
    }
    *x0 = xf0 + b0 * fv;
    *x1 = xf1 + b1 * fv;
    *f = fv;
    return 0;
}

/* One internal step of a wheelset (the library's _fast_steps for two contacts): vehicle
 * state x = (z_l, z_r, v_l, v_r), free rigid wheelset with inverse mass matrix minv. */
static int wheel_substep2(const tc_wheel *w, const double *cf, double *z, const double *s1, double hs,
                          const double uw[2], const double r[2], double f[2], double delta[2], double x[4]) {
    const int nm = w->n_modes;
    const size_t stride = wheel_stride(w);
    const double *mi = w->minv;
    double P[4][4], gd[4][2], g1[4][2], c0[4], xf[4], ur[2] = {0.0, 0.0}, d0[2], gw[4], fn[2];
    const double *q;
    int i, k;
    /* P = [[I, hs I], [0, I]]; contact columns of G0 - G1 and G1, the vehicle force's of G0 */
    for (i = 0; i < 4; i++)
        for (k = 0; k < 4; k++) P[i][k] = (i == k) ? 1.0 : (k == i + 2 ? hs : 0.0);
    for (i = 0; i < 2; i++)
        for (k = 0; k < 2; k++) {
            const double v = mi[2 * i + k];
            gd[i][k] = -(hs * hs / 3.0) * v;
            gd[2 + i][k] = -(hs / 2.0) * v;
            g1[i][k] = -(hs * hs / 6.0) * v;
            g1[2 + i][k] = -(hs / 2.0) * v;
        }
    for (i = 0; i < 2; i++) {
        c0[i] = 0.0 + (hs * hs / 2.0) * mi[2 * i] * uw[0] + (hs * hs / 2.0) * mi[2 * i + 1] * uw[1];
        c0[2 + i] = 0.0 + hs * mi[2 * i] * uw[0] + hs * mi[2 * i + 1] * uw[1];
    }
    for (i = 0; i < 2; i++)
        for (k = 0; k < 2; k++) gw[2 * i + k] = s1[2 * i + k] - g1[i][k];
    q = cf;
    for (k = 0; k < nm; k++, q += stride) {
        const double zr = z[2 * k], zi = z[2 * k + 1];
        const double *cl = w->cd + 2 * (size_t)k, *cr = w->cd + 2 * ((size_t)nm + k);
        double nr = q[0] * zr - q[1] * zi, ni = q[0] * zi + q[1] * zr;
        if (f[0] != 0.0) {
            nr += q[2] * f[0];
            ni += q[3] * f[0];
        }
        if (f[1] != 0.0) {
            nr += q[6] * f[1];
            ni += q[7] * f[1];
        }
        z[2 * k] = nr;
        z[2 * k + 1] = ni;
        ur[0] += cl[0] * nr - cl[1] * ni;
        ur[1] += cr[0] * nr - cr[1] * ni;
    }
    for (i = 0; i < 4; i++) {
        double acc = 0.0, acf = 0.0;
        for (k = 0; k < 4; k++) acc += P[i][k] * x[k];
        for (k = 0; k < 2; k++) acf += gd[i][k] * f[k];
        xf[i] = acc + acf + c0[i];
    }
    for (i = 0; i < 2; i++) d0[i] = xf[i] - ur[i] + r[i];
    if (!(gw[0] > 0.0 && gw[3] > 0.0)) return -1;
    fn[0] = fn[1] = 0.0;
    if (wheel_contacts2(d0, gw, w->hertz_constant, delta, fn) != 0) return -1;
    q = cf;
    for (k = 0; k < nm; k++, q += stride) {
        if (fn[0] != 0.0) {
            z[2 * k] += q[4] * fn[0];
            z[2 * k + 1] += q[5] * fn[0];
        }
        if (fn[1] != 0.0) {
            z[2 * k] += q[8] * fn[1];
            z[2 * k + 1] += q[9] * fn[1];
        }
    }
    for (i = 0; i < 4; i++) x[i] = xf[i] + (0.0 + g1[i][0] * fn[0] + g1[i][1] * fn[1]);
    f[0] = fn[0];
    f[1] = fn[1];
    return 0;
}

/* One communication step h into x_next, y_next: n = ceil(h / max_step) equal internal
 * steps hs = h / n; the vehicle forces held, the extra irregularities ramped from the
 * last step's values to the inputs.  Returns TC_OK, or TC_DISCARD with a message in *why. */
static int wheel_step(tc_instance *inst, double h, const char **why) {
    const tc_model *m = inst->model;
    const tc_wheel *w = m->wheel;
    const int nm = w->n_modes, nc = w->n_contacts;
    double *z = inst->x_next, *e = inst->x_next + 2 * nm;
    double nd, hs, t0, ri0[2], ri1[2], uw[2], f[2], delta[2], xv[4], fmax[2], fmin[2], r[2], check = 0.0;
    const double *s1;
    long n, j;
    int i, k;
    nd = ceil(h / w->max_step * (1.0 - 1e-12));
    if (nd < 1.0) nd = 1.0;
    if (!(nd <= w->max_substeps)) {
        *why = "needs more internal steps than this FMU takes in one step (1e7)";
        return TC_DISCARD;
    }
    n = (long)nd;
    hs = h / (double)n;
    if (hs != inst->h) wheel_coefficients(inst, hs);
    s1 = inst->coef + (size_t)nm * wheel_stride(w);
    memcpy(inst->x_next, inst->x, (size_t)m->n_states * sizeof(double));
    t0 = e[0];
    for (i = 0; i < nc; i++) {
        uw[i] = inst->u[i];
        ri0[i] = e[WX(TC_W_IRR, i)];
        ri1[i] = inst->u[nc + i];
        f[i] = e[WX(TC_W_FORCE, i)];
        delta[i] = e[WX(TC_W_DELTA, i)];
        xv[i] = e[WX(TC_W_ZW, i)];
        xv[nc + i] = e[WX(TC_W_VW, i)];
        fmax[i] = -HUGE_VAL;
        fmin[i] = HUGE_VAL;
    }
    for (j = 0; j < n; j++) {
        const double t_end = t0 + hs * (double)(j + 1);
        const double frac = (double)(j + 1) / (double)n;
        int status;
        for (i = 0; i < nc; i++) r[i] = wheel_table(w, i, w->speed * t_end) + ri0[i] + (ri1[i] - ri0[i]) * frac;
        if (nc == 1)
            status = wheel_substep1(w, inst->coef, z, s1[0], hs, uw[0], r[0], &f[0], &delta[0], &xv[0], &xv[1]);
        else
            status = wheel_substep2(w, inst->coef, z, s1, hs, uw, r, f, delta, xv);
        if (status != 0) {
            *why = "has a contact iteration that did not converge or a step compliance that is not positive";
            return TC_DISCARD;
        }
        for (i = 0; i < nc; i++) {
            if (f[i] > fmax[i]) fmax[i] = f[i];
            if (f[i] < fmin[i]) fmin[i] = f[i];
        }
    }
    for (k = 0; k < 2 * nm; k++) check += z[k];
    e[0] = t0 + hs * (double)n;
    for (i = 0; i < nc; i++) {
        e[WX(TC_W_FORCE, i)] = f[i];
        e[WX(TC_W_DELTA, i)] = delta[i];
        e[WX(TC_W_R, i)] = r[i];
        e[WX(TC_W_ZW, i)] = xv[i];
        e[WX(TC_W_VW, i)] = xv[nc + i];
        e[WX(TC_W_IRR, i)] = ri1[i];
        e[WX(TC_W_FMAX, i)] = fmax[i];
        e[WX(TC_W_FMIN, i)] = fmin[i];
    }
    wheel_outputs(m, inst->x_next, inst->y_next);
    check *= 0.0;
    for (k = 0; k < TC_W_N_OUTPUTS * nc; k++) check += inst->y_next[k];
    for (k = 0; k < TC_W_EXTRA(nc); k++) check += 0.0 * e[k];
    if (!isfinite(check)) {
        *why = "gives non-finite outputs";
        return TC_DISCARD;
    }
    return TC_OK;
}

/* ------------------------------------------------------------------ life cycle */

static void rest(tc_instance *inst) {
    const tc_model *m = inst->model;
    int k;
    inst->time = 0.0;
    for (k = 0; k < m->n_states; k++) inst->x[k] = 0.0;
    for (k = 0; k < m->n_outputs; k++) inst->y[k] = 0.0;
    for (k = 0; k < m->n_variables; k++) {
        const tc_variable *v = &m->variables[k];
        if (v->kind == TC_INPUT) inst->u[v->index] = v->real_value;
    }
    if (m->wheel != NULL) {
        wheel_rest(m, inst->x);
        wheel_outputs(m, inst->x, inst->y);
    }
}

tc_instance *tc_instantiate(const tc_model *model, const char *instance_name, const char *token, tc_logger logger,
                            tc_function host_logger, void *host_env, int logging_on, int log_when_off, tc_alloc_fn alloc,
                            tc_free_fn dealloc, const char *function) {
    tc_instance tmp, *inst;
    size_t n_doubles, name_length;
    memset(&tmp, 0, sizeof tmp);
    tmp.magic = TC_MAGIC;
    tmp.model = model;
    tmp.name = (char *)(instance_name != NULL ? instance_name : "");
    tmp.logger = logger;
    tmp.host_logger = host_logger;
    tmp.host_env = host_env;
    tmp.logging_on = logging_on ? 1 : 0;
    tmp.log_when_off = log_when_off ? 1 : 0;
    tmp.log_categories = TC_LOG_ERROR | TC_LOG_DISCARD | TC_LOG_WARNING | TC_LOG_INFO;
    if (alloc == NULL || dealloc == NULL) {
        alloc = calloc;
        dealloc = free;
    }
    if (instance_name == NULL || instance_name[0] == '\0') {
        tc_log(&tmp, TC_ERROR, "%s: the instance name must be a non-empty string; not instantiated", function);
        return NULL;
    }
    if (token == NULL || strcmp(token, model->token) != 0) {
        tc_log(&tmp, TC_ERROR, "%s: instantiation token %s does not match this FMU's %s (%s); not instantiated",
               function, token ? token : "(null)", model->token, model->model_identifier);
        return NULL;
    }
    inst = (tc_instance *)alloc(1, sizeof(tc_instance));
    name_length = strlen(instance_name) + 1;
    n_doubles = (size_t)model->n_inputs + 2 * (size_t)model->n_outputs + 2 * (size_t)model->n_states + coef_size(model);
    if (inst == NULL) {
        tc_log(&tmp, TC_ERROR, "%s: out of memory; not instantiated", function);
        return NULL;
    }
    *inst = tmp;
    inst->alloc = alloc;
    inst->dealloc = dealloc;
    inst->name = (char *)alloc(name_length, 1);
    inst->u = (double *)alloc(n_doubles, sizeof(double));
    if (inst->name == NULL || inst->u == NULL) {
        tc_log(&tmp, TC_ERROR, "%s: out of memory; not instantiated", function);
        if (inst->name != NULL) dealloc(inst->name);
        if (inst->u != NULL) dealloc(inst->u);
        inst->magic = 0;
        dealloc(inst);
        return NULL;
    }
    memcpy(inst->name, instance_name, name_length);
    inst->y = inst->u + model->n_inputs;
    inst->y_next = inst->y + model->n_outputs;
    inst->x = inst->y_next + model->n_outputs;
    inst->x_next = inst->x + model->n_states;
    inst->coef = inst->x_next + model->n_states;
    inst->h = 0.0;
    inst->states = NULL;
    inst->phase = TC_INSTANTIATED;
    rest(inst);
    tc_log(inst, TC_OK, "%s: %s instantiated: %d states (%d oscillating mode pairs, %d real modes), %d input(s), "
           "%d output(s)", function, model->model_identifier, model->n_states, model->n_pairs, model->n_real,
           model->n_inputs, model->n_outputs);
    return inst;
}

void tc_free_instance(tc_instance *inst) {
    tc_free_fn dealloc = inst->dealloc;
    tc_state *s = inst->states;
    while (s != NULL) {
        tc_state *next = s->next;
        dealloc(s->data);
        dealloc(s);
        s = next;
    }
    dealloc(inst->u);
    dealloc(inst->name);
    inst->magic = 0;
    dealloc(inst);
}

int tc_enter_initialization(tc_instance *inst, double start_time, const char *function) {
    if (tc_check_phase(inst, TC_IN(TC_INSTANTIATED), function) != TC_OK) return TC_ERROR;
    if (!isfinite(start_time)) {
        tc_log(inst, TC_ERROR, "%s: start time %g s is not finite; call refused", function, start_time);
        return TC_ERROR;
    }
    inst->time = start_time;
    inst->phase = TC_INITIALIZATION;
    return TC_OK;
}

int tc_exit_initialization(tc_instance *inst, const char *function) {
    if (tc_check_phase(inst, TC_IN(TC_INITIALIZATION), function) != TC_OK) return TC_ERROR;
    if (inst->model->wheel != NULL) wheel_outputs(inst->model, inst->x, inst->y);
    else compute_outputs(inst->model, inst->x, inst->y);
    inst->phase = TC_STEPPING;
    return TC_OK;
}

int tc_terminate(tc_instance *inst, const char *function) {
    if (tc_check_phase(inst, TC_IN(TC_STEPPING), function) != TC_OK) return TC_ERROR;
    inst->phase = TC_TERMINATED;
    return TC_OK;
}

int tc_reset(tc_instance *inst, const char *function) {
    (void)function;
    rest(inst);
    inst->phase = TC_INSTANTIATED;
    return TC_OK;
}

static const char *input_name(const tc_model *m, int index) {
    int k;
    for (k = 0; k < m->n_variables; k++)
        if (m->variables[k].kind == TC_INPUT && m->variables[k].index == index) return m->variables[k].name;
    return "input";
}

int tc_do_step(tc_instance *inst, double t, double h, const char *function) {
    const tc_model *m = inst->model;
    double *swap;
    int j;
    if (tc_check_phase(inst, TC_IN(TC_STEPPING), function) != TC_OK) return TC_ERROR;
    if (!(h > 0.0) || !isfinite(h)) {
        tc_log(inst, TC_DISCARD, "%s: communication step size %.17g s at t=%.17g s is not positive and finite; "
               "step refused, state unchanged", function, h, t);
        return TC_DISCARD;
    }
    if (!isfinite(t)) {
        tc_log(inst, TC_DISCARD, "%s: communication point t=%g s is not finite; step refused, state unchanged",
               function, t);
        return TC_DISCARD;
    }
    if (m->wheel != NULL) {
        const char *why = NULL;
        const int nc = m->wheel->n_contacts;
        for (j = 0; j < 2 * nc; j++) {
            const double u = inst->u[j];
            const double limit = j < nc ? m->wheel->force_limit : m->wheel->irregularity_limit;
            const char *unit = j < nc ? "N" : "m";
            if (!isfinite(u)) {
                tc_log(inst, TC_DISCARD, "%s: %s=%g %s at t=%.17g s is not finite; step refused, state unchanged",
                       function, input_name(m, j), u, unit, t);
                return TC_DISCARD;
            }
            if (fabs(u) > limit) {
                tc_log(inst, TC_DISCARD, "%s: %s=%.17g %s at t=%.17g s exceeds the physical bound |%s| <= %g %s of "
                       "this FMU; step refused, state unchanged", function, input_name(m, j), u, unit, t,
                       input_name(m, j), limit, unit);
                return TC_DISCARD;
            }
        }
        if (wheel_step(inst, h, &why) != TC_OK) {
            tc_log(inst, TC_DISCARD, "%s: the step from t=%.17g s by h=%.17g s %s; step refused, state unchanged",
                   function, t, h, why);
            return TC_DISCARD;
        }
    } else {
        for (j = 0; j < m->n_inputs; j++) {
            const double u = inst->u[j];
            if (!isfinite(u)) {
                tc_log(inst, TC_DISCARD, "%s: %s=%g %s at t=%.17g s is not finite; step refused, state unchanged",
                       function, input_name(m, j), u, m->input_unit, t);
                return TC_DISCARD;
            }
            if (fabs(u) > m->input_limit) {
                tc_log(inst, TC_DISCARD, "%s: %s=%.17g %s at t=%.17g s exceeds the physical bound |%s| <= %g %s of this "
                       "FMU; step refused, state unchanged", function, input_name(m, j), u, m->input_unit, t,
                       input_name(m, j), m->input_limit, m->input_unit);
                return TC_DISCARD;
            }
        }
        if (h != inst->h) compute_coefficients(inst, h);
        if (!isfinite(step_into(inst))) {
            tc_log(inst, TC_DISCARD, "%s: the step from t=%.17g s by h=%.17g s gives non-finite outputs; step refused, "
                   "state unchanged", function, t, h);
            return TC_DISCARD;
        }
    }
    swap = inst->x;
    inst->x = inst->x_next;
    inst->x_next = swap;
    swap = inst->y;
    inst->y = inst->y_next;
    inst->y_next = swap;
    inst->time = t + h;
    return TC_OK;
}

/* ------------------------------------------------------------------ variables */

int tc_check_references(tc_instance *inst, const uint32_t vr[], size_t nvr, const void *values, int type,
                        const char *function) {
    const tc_model *m = inst->model;
    size_t k;
    if (nvr == 0) return TC_OK;
    if (vr == NULL || values == NULL) {
        tc_log(inst, TC_ERROR, "%s: %lu value references but a NULL %s array; call refused", function,
               (unsigned long)nvr, vr == NULL ? "value reference" : "value");
        return TC_ERROR;
    }
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= (uint32_t)m->n_variables) {
            tc_log(inst, TC_ERROR, "%s: unknown value reference %lu (this FMU has 0..%d); call refused", function,
                   (unsigned long)vr[k], m->n_variables - 1);
            return TC_ERROR;
        }
        if (m->variables[vr[k]].type != type) {
            tc_log(inst, TC_ERROR, "%s: value reference %lu (%s) is a %s variable, not %s; call refused", function,
                   (unsigned long)vr[k], m->variables[vr[k]].name, TYPE_NAMES[m->variables[vr[k]].type],
                   TYPE_NAMES[type]);
            return TC_ERROR;
        }
    }
    return TC_OK;
}

int tc_set_value(tc_instance *inst, uint32_t vr, int type, double r, long i, const char *s, int apply,
                 const char *function) {
    const tc_variable *v = &inst->model->variables[vr];
    int same;
    (void)type;
    switch (v->kind) {
    case TC_INPUT:
        if (apply) inst->u[v->index] = r; /* any value: a non-finite one is refused by the step */
        return TC_OK;
    case TC_PARAMETER:
        switch (v->type) {
        case TC_REAL: same = r == v->real_value; break;
        case TC_INTEGER: same = i == v->int_value; break;
        case TC_BOOLEAN: same = (i != 0) == (v->int_value != 0); break;
        default: same = s != NULL && strcmp(s, v->string_value) == 0; break;
        }
        if (same) return TC_OK;
        if (v->type == TC_REAL)
            tc_log(inst, TC_ERROR, "%s: %s is fixed at export (%.17g); refused to set it to %.17g: export the "
                   "FMU again for another value", function, v->name, v->real_value, r);
        else if (v->type == TC_STRING)
            tc_log(inst, TC_ERROR, "%s: %s is fixed at export ('%s'); refused to set it to '%s': export the FMU "
                   "again for another value", function, v->name, v->string_value, s ? s : "(null)");
        else
            tc_log(inst, TC_ERROR, "%s: %s is fixed at export (%ld); refused to set it to %ld: export the FMU again "
                   "for another value", function, v->name, v->int_value, i);
        return TC_ERROR;
    default:
        tc_log(inst, TC_ERROR, "%s: %s is %s and cannot be set; call refused", function, v->name,
               v->kind == TC_OUTPUT ? "an output" : v->kind == TC_TIME ? "the independent variable"
                                                                         : "a calculated parameter");
        return TC_ERROR;
    }
}

int tc_get_value(tc_instance *inst, uint32_t vr, int type, double *r, long *i, const char **s,
                 const char *function) {
    const tc_variable *v = &inst->model->variables[vr];
    (void)type;
    (void)function;
    switch (v->kind) {
    case TC_INPUT: *r = inst->u[v->index]; break;
    case TC_OUTPUT: *r = inst->y[v->index]; break;
    case TC_TIME: *r = inst->time; break;
    default:
        if (v->type == TC_REAL) *r = v->real_value;
        else if (v->type == TC_STRING) *s = v->string_value;
        else *i = v->int_value;
        break;
    }
    return TC_OK;
}

/* ------------------------------------------------------------------ FMU states */

static size_t state_values(const tc_model *m) {
    return 1 + (size_t)m->n_inputs + (size_t)m->n_outputs + (size_t)m->n_states;
}

static tc_state *find_state(const tc_instance *inst, const void *state) {
    tc_state *s;
    for (s = inst->states; s != NULL; s = s->next)
        if ((const void *)s == state) return s;
    return NULL;
}

static void save(const tc_instance *inst, double *d) {
    const tc_model *m = inst->model;
    d[0] = inst->time;
    memcpy(d + 1, inst->u, (size_t)m->n_inputs * sizeof(double));
    memcpy(d + 1 + m->n_inputs, inst->y, (size_t)m->n_outputs * sizeof(double));
    memcpy(d + 1 + m->n_inputs + m->n_outputs, inst->x, (size_t)m->n_states * sizeof(double));
}

int tc_get_state(tc_instance *inst, void **state, const char *function) {
    tc_state *s;
    if (state == NULL) {
        tc_log(inst, TC_ERROR, "%s: NULL pointer for the FMU state; call refused", function);
        return TC_ERROR;
    }
    if (*state != NULL) {
        s = find_state(inst, *state);
        if (s == NULL) {
            tc_log(inst, TC_ERROR, "%s: *FMUstate is not NULL and not an FMU state of this instance; call refused",
                   function);
            return TC_ERROR;
        }
    } else {
        s = (tc_state *)inst->alloc(1, sizeof(tc_state));
        if (s == NULL) {
            tc_log(inst, TC_ERROR, "%s: out of memory for an FMU state", function);
            return TC_ERROR;
        }
        s->data = (double *)inst->alloc(state_values(inst->model), sizeof(double));
        if (s->data == NULL) {
            inst->dealloc(s);
            tc_log(inst, TC_ERROR, "%s: out of memory for an FMU state", function);
            return TC_ERROR;
        }
        s->next = inst->states;
        inst->states = s;
    }
    save(inst, s->data);
    *state = s;
    return TC_OK;
}

int tc_set_state(tc_instance *inst, const void *state, const char *function) {
    const tc_model *m = inst->model;
    const tc_state *s = find_state(inst, state);
    const double *d;
    if (s == NULL) {
        tc_log(inst, TC_ERROR, "%s: %s; state unchanged", function,
               state == NULL ? "NULL FMU state" : "not an FMU state of this instance");
        return TC_ERROR;
    }
    d = s->data;
    inst->time = d[0];
    memcpy(inst->u, d + 1, (size_t)m->n_inputs * sizeof(double));
    memcpy(inst->y, d + 1 + m->n_inputs, (size_t)m->n_outputs * sizeof(double));
    memcpy(inst->x, d + 1 + m->n_inputs + m->n_outputs, (size_t)m->n_states * sizeof(double));
    return TC_OK;
}

int tc_free_state(tc_instance *inst, void **state, const char *function) {
    tc_state **link;
    if (state == NULL) {
        tc_log(inst, TC_ERROR, "%s: NULL pointer for the FMU state; call refused", function);
        return TC_ERROR;
    }
    if (*state == NULL) return TC_OK;
    for (link = &inst->states; *link != NULL; link = &(*link)->next) {
        if ((void *)*link == *state) {
            tc_state *s = *link;
            *link = s->next;
            inst->dealloc(s->data);
            inst->dealloc(s);
            *state = NULL;
            return TC_OK;
        }
    }
    tc_log(inst, TC_ERROR, "%s: not an FMU state of this instance; call refused", function);
    return TC_ERROR;
}

/* Serialised FMU state: a 40-byte header (magic "trackcst", byte-order mark, format
 * version, model fingerprint, n_states, n_inputs, n_outputs, 0), the doubles time, u,
 * y, x, and an FNV-1a 64-bit checksum of everything before it. */
#define TC_STATE_HEADER 40
#define TC_STATE_VERSION 1u
static const char STATE_MAGIC[8] = {'t', 'r', 'a', 'c', 'k', 'c', 's', 't'};

size_t tc_serialized_size(const tc_instance *inst) {
    return TC_STATE_HEADER + 8 * state_values(inst->model) + 8;
}

static uint64_t fnv1a(const unsigned char *p, size_t n) {
    uint64_t hash = 14695981039346656037ull;
    size_t k;
    for (k = 0; k < n; k++) {
        hash ^= p[k];
        hash *= 1099511628211ull;
    }
    return hash;
}

static void put32(unsigned char *p, uint32_t v) { memcpy(p, &v, 4); }
static uint32_t get32(const unsigned char *p) { uint32_t v; memcpy(&v, p, 4); return v; }
static void put64(unsigned char *p, uint64_t v) { memcpy(p, &v, 8); }
static uint64_t get64(const unsigned char *p) { uint64_t v; memcpy(&v, p, 8); return v; }

int tc_serialized_state_size(tc_instance *inst, const void *state, size_t *size, const char *function) {
    if (find_state(inst, state) == NULL || size == NULL) {
        tc_log(inst, TC_ERROR, "%s: %s; call refused", function,
               size == NULL ? "NULL size pointer" : "not an FMU state of this instance");
        return TC_ERROR;
    }
    *size = tc_serialized_size(inst);
    return TC_OK;
}

int tc_serialize_state(tc_instance *inst, const void *state, unsigned char *buffer, size_t size,
                       const char *function) {
    const tc_model *m = inst->model;
    const tc_state *s = find_state(inst, state);
    const size_t need = tc_serialized_size(inst);
    if (s == NULL || buffer == NULL) {
        tc_log(inst, TC_ERROR, "%s: %s; call refused", function,
               buffer == NULL ? "NULL buffer" : "not an FMU state of this instance");
        return TC_ERROR;
    }
    if (size != need) {
        tc_log(inst, TC_ERROR, "%s: buffer of %lu bytes; a serialized FMU state of this FMU has %lu; call refused",
               function, (unsigned long)size, (unsigned long)need);
        return TC_ERROR;
    }
    memcpy(buffer, STATE_MAGIC, 8);
    put32(buffer + 8, 0x01020304u);
    put32(buffer + 12, TC_STATE_VERSION);
    put64(buffer + 16, m->fingerprint);
    put32(buffer + 24, (uint32_t)m->n_states);
    put32(buffer + 28, (uint32_t)m->n_inputs);
    put32(buffer + 32, (uint32_t)m->n_outputs);
    put32(buffer + 36, 0u);
    memcpy(buffer + TC_STATE_HEADER, s->data, 8 * state_values(m));
    put64(buffer + need - 8, fnv1a(buffer, need - 8));
    return TC_OK;
}

int tc_deserialize_state(tc_instance *inst, const unsigned char *buffer, size_t size, void **state,
                         const char *function) {
    const tc_model *m = inst->model;
    const size_t need = tc_serialized_size(inst), nv = state_values(m);
    const char *problem = NULL;
    tc_state *s;
    size_t k;
    if (state == NULL || buffer == NULL) {
        tc_log(inst, TC_ERROR, "%s: NULL %s; call refused", function, state == NULL ? "FMU state pointer" : "buffer");
        return TC_ERROR;
    }
    if (size != need) {
        tc_log(inst, TC_ERROR, "%s: %lu bytes is not a serialized FMU state of this FMU (%lu bytes); call refused",
               function, (unsigned long)size, (unsigned long)need);
        return TC_ERROR;
    }
    if (memcmp(buffer, STATE_MAGIC, 8) != 0) problem = "not a trackcore FMU state (wrong magic)";
    else if (get32(buffer + 8) != 0x01020304u) problem = "written on a machine of another byte order";
    else if (get32(buffer + 12) != TC_STATE_VERSION) problem = "unknown state format version";
    else if (get64(buffer + 16) != m->fingerprint) problem = "a state of another model";
    else if (get32(buffer + 24) != (uint32_t)m->n_states || get32(buffer + 28) != (uint32_t)m->n_inputs ||
             get32(buffer + 32) != (uint32_t)m->n_outputs || get32(buffer + 36) != 0u)
        problem = "sizes differ from this model's";
    else if (get64(buffer + need - 8) != fnv1a(buffer, need - 8)) problem = "checksum mismatch (corrupted)";
    else {
        for (k = 0; k < nv; k++) {
            double d;
            memcpy(&d, buffer + TC_STATE_HEADER + 8 * k, 8);
            /* inputs may hold a refused non-finite value; time, outputs and states may not */
            if (!isfinite(d) && !(k >= 1 && k < 1 + (size_t)m->n_inputs)) {
                problem = "non-finite time, output or state value";
                break;
            }
        }
    }
    if (problem != NULL) {
        tc_log(inst, TC_ERROR, "%s: serialized FMU state refused: %s; nothing changed", function, problem);
        return TC_ERROR;
    }
    s = find_state(inst, *state); /* reuse a state of this instance, else allocate one */
    if (s == NULL) {
        s = (tc_state *)inst->alloc(1, sizeof(tc_state));
        if (s == NULL) {
            tc_log(inst, TC_ERROR, "%s: out of memory for an FMU state", function);
            return TC_ERROR;
        }
        s->data = (double *)inst->alloc(nv, sizeof(double));
        if (s->data == NULL) {
            inst->dealloc(s);
            tc_log(inst, TC_ERROR, "%s: out of memory for an FMU state", function);
            return TC_ERROR;
        }
        s->next = inst->states;
        inst->states = s;
    }
    memcpy(s->data, buffer + TC_STATE_HEADER, 8 * nv);
    *state = s;
    return TC_OK;
}

int tc_unsupported(void *instance, const char *function, const char *reason) {
    if (tc_valid(instance)) tc_log((tc_instance *)instance, TC_ERROR, "%s: %s", function, reason);
    return TC_ERROR;
}
