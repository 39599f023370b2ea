/* Native baseline for the kernel benchmarks (issue 14): a plain Dormand-Prince 5(4)
 * integrator of the same 12 equations (MODEL.md sections 2-5), written in C and built at
 * benchmark time with the system compiler (benchmarks/bench_native.py), called through
 * ctypes so that no process start is timed.
 *
 * What it does, and what it leaves out, on purpose:
 *   - the equations of motion of the 6-DOF model with the contact switch evaluated at
 *     every right-hand-side call (no switch location), the mesh table read with linear or
 *     previous-sample interpolation (no breakpoints: steps across a jump of the table are
 *     rejected by the error estimate);
 *   - Hairer's DOPRI5 step control (safety 0.9, factor limits 0.2 and 10, PI term
 *     beta = 0.04, no growth right after a rejection), RMS error norm over the 12 states,
 *     initial step by HINIT, maximum step hmax;
 *   - outputs at ppc points per mesh cycle from Shampine's 4th-order dense output, with
 *     the max / min mesh force over the recording window (a result to compare with the
 *     kernel's, and work of the kind the kernel does at every output point).
 * Sources: Dormand & Prince, J. Comput. Appl. Math. 6 (1980) 19-26 (tableau); Shampine,
 * Math. Comp. 46 (1986) 135-150 (dense output); Hairer, Norsett & Wanner, Solving ODE I,
 * 2nd ed., Springer 1993, section II.4 and the DOPRI5 code (step control, HINIT).
 * No fmax/fmin: on some Intel hosts -march=native makes glibc's fmax slow through
 * AVX-SSE transitions, so every max and min is a ternary.
 *
 * Parameter vector c[] (SI units), the order of bench_scipy.PARAM_ORDER:
 *   ID I1 I2 IL m1 m2 R1 R2 kt1 kt2 ct1 ct2 k1 k2 c1 c2 TD TL W0 b cm_coef cm_const fm
 */
#include <math.h>

enum { ID, I1, I2, IL, M1, M2, R1, R2, KT1, KT2, CT1, CT2, K1, K2, CB1, CB2, TD, TL, W0, BL,
       CMK, CM0, FM, NPAR };

#define MAXF(a, b) ((a) > (b) ? (a) : (b))
#define MINF(a, b) ((a) < (b) ? (a) : (b))

typedef struct {
    double c[NPAR];
    double ji[4], jm[2]; /* reciprocal inertias and masses */
    const double *km, *xs;
    int n, linear;
    double period;
} model_t;

static double mesh_force(const model_t *m, double t, const double *y)
{
    const double *c = m->c;
    double u = c[FM] * t / m->period;
    u = (u - floor(u)) * m->n;
    int i = (int)u;
    if (i >= m->n) i -= m->n;
    double k, x;
    if (m->linear) {
        int j = i + 1 == m->n ? 0 : i + 1;
        double f = u - i;
        k = m->km[i] + f * (m->km[j] - m->km[i]);
        x = m->xs[i] + f * (m->xs[j] - m->xs[i]);
    } else {
        k = m->km[i];
        x = m->xs[i];
    }
    double cm = c[CM0] >= 0.0 ? c[CM0] : c[CMK] * sqrt(k);
    double delta = c[R1] * y[2] - c[R2] * y[4] + y[10] - y[8];
    double ddelta = c[R1] * y[3] - c[R2] * y[5] + y[11] - y[9];
    double wd = c[W0] + k * (delta - x) + cm * ddelta;
    if (wd >= 0.0) return wd;
    double wb = wd + k * c[BL];
    return wb < 0.0 ? wb : 0.0;
}

static double rhs(const model_t *m, double t, const double *y, double *dy)
{
    const double *c = m->c;
    double w = mesh_force(m, t, y);
    double tq1 = c[KT1] * (y[0] - y[2]) + c[CT1] * (y[1] - y[3]);
    double tq2 = c[KT2] * (y[4] - y[6]) + c[CT2] * (y[5] - y[7]);
    dy[0] = y[1];
    dy[1] = (c[TD] - tq1) * m->ji[0];
    dy[2] = y[3];
    dy[3] = (tq1 - w * c[R1]) * m->ji[1];
    dy[4] = y[5];
    dy[5] = (w * c[R2] - tq2) * m->ji[2];
    dy[6] = y[7];
    dy[7] = (tq2 - c[TL]) * m->ji[3];
    dy[8] = y[9];
    dy[9] = (w - c[CB1] * y[9] - c[K1] * y[8]) * m->jm[0];
    dy[10] = y[11];
    dy[11] = (-w - c[CB2] * y[11] - c[K2] * y[10]) * m->jm[1];
    return w;
}

/* Dormand-Prince RK5(4)7M */
static const double C2 = 1.0 / 5, C3 = 3.0 / 10, C4 = 4.0 / 5, C5 = 8.0 / 9;
static const double A21 = 1.0 / 5;
static const double A31 = 3.0 / 40, A32 = 9.0 / 40;
static const double A41 = 44.0 / 45, A42 = -56.0 / 15, A43 = 32.0 / 9;
static const double A51 = 19372.0 / 6561, A52 = -25360.0 / 2187, A53 = 64448.0 / 6561,
                    A54 = -212.0 / 729;
static const double A61 = 9017.0 / 3168, A62 = -355.0 / 33, A63 = 46732.0 / 5247,
                    A64 = 49.0 / 176, A65 = -5103.0 / 18656;
static const double A71 = 35.0 / 384, A73 = 500.0 / 1113, A74 = 125.0 / 192,
                    A75 = -2187.0 / 6784, A76 = 11.0 / 84;
static const double E1 = 71.0 / 57600, E3 = -71.0 / 16695, E4 = 71.0 / 1920,
                    E5 = -17253.0 / 339200, E6 = 22.0 / 525, E7 = -1.0 / 40;
/* dense output: b_s(theta) = sum_q P[s][q] theta^(q+1) */
static const double P[7][4] = {
    {1.0, -8048581381.0 / 2820520608, 8663915743.0 / 2820520608, -12715105075.0 / 11282082432},
    {0.0, 0.0, 0.0, 0.0},
    {0.0, 131558114200.0 / 32700410799, -68118460800.0 / 10900136933, 87487479700.0 / 32700410799},
    {0.0, -1754552775.0 / 470086768, 14199869525.0 / 1410260304, -10690763975.0 / 1880347072},
    {0.0, 127303824393.0 / 49829197408, -318862633887.0 / 49829197408, 701980252875.0 / 199316789632},
    {0.0, -282668133.0 / 205662961, 2019193451.0 / 616988883, -1453857185.0 / 822651844},
    {0.0, 40617522.0 / 29380423, -110615467.0 / 29380423, 69997945.0 / 29380423},
};

#define N 12

static void dense(double theta, double h, const double *y, double K[7][N], double *out)
{
    double b[7];
    for (int s = 0; s < 7; s++) {
        double tp = theta, acc = 0.0;
        for (int q = 0; q < 4; q++) {
            acc += P[s][q] * tp;
            tp *= theta;
        }
        b[s] = h * acc;
    }
    for (int i = 0; i < N; i++)
        out[i] = y[i] + (b[0] * K[0][i] + b[1] * K[1][i] + b[2] * K[2][i] + b[3] * K[3][i]
                         + b[4] * K[4][i] + b[5] * K[5][i] + b[6] * K[6][i]);
}

/* Integrate t in [0, t_end], t_end = (n_settle + n_record) mesh cycles; outputs at
 * j / (ppc fm), j = 0 .. (n_settle + n_record) ppc - 1, the recording window from
 * j = n_settle ppc. out[]: 0 rhs evaluations, 1 accepted steps, 2 rejected steps,
 * 3 max and 4 min mesh force over the window, 5 output points recorded, 6 t at the end,
 * 7..18 the state at the end. Returns 0 (done), 1 (step budget spent), 2 (step size
 * underflow) or 3 (non-finite state). */
int dp_run(const double *c, const double *km, const double *xs, int n, double period,
           int linear, const double *y0, int n_settle, int n_record, int ppc, double rtol,
           double atol, double hmax, long max_steps, double *out)
{
    model_t m;
    for (int i = 0; i < NPAR; i++) m.c[i] = c[i];
    m.ji[0] = 1.0 / c[ID]; m.ji[1] = 1.0 / c[I1]; m.ji[2] = 1.0 / c[I2]; m.ji[3] = 1.0 / c[IL];
    m.jm[0] = 1.0 / c[M1]; m.jm[1] = 1.0 / c[M2];
    m.km = km; m.xs = xs; m.n = n; m.linear = linear; m.period = period;

    const double safe = 0.9, facmin = 0.2, facmax = 10.0, beta = 0.04;
    const double expo1 = 0.2 - 0.75 * beta;
    double K[7][N], y[N], ynew[N], ytmp[N];
    double fm = c[FM];
    double spacing = 1.0 / (ppc * fm);
    long n_out = (long)(n_settle + n_record) * ppc;
    long n_rec0 = (long)n_settle * ppc;
    double t_end = n_out * spacing;
    double hmin = 1e-12 / fm;
    long nfev = 0, steps = 0, rejected = 0, n_rec = 0;
    double wmax = -INFINITY, wmin = INFINITY;
    int status = 0;

    for (int i = 0; i < N; i++) y[i] = y0[i];
    double t = 0.0;
    double w = rhs(&m, t, y, K[0]);
    nfev++;
    long j = 0;
    if (n_rec0 == 0) { wmax = wmin = w; n_rec = 1; }
    j = 1;

    /* HINIT */
    double dnf = 0.0, dny = 0.0;
    for (int i = 0; i < N; i++) {
        double sk = atol + rtol * fabs(y[i]);
        dnf += (K[0][i] / sk) * (K[0][i] / sk);
        dny += (y[i] / sk) * (y[i] / sk);
    }
    dnf /= N; dny /= N;
    double h = (dnf <= 1e-10 || dny <= 1e-10) ? 1e-6 : 0.01 * sqrt(dny / dnf);
    h = MINF(h, hmax);
    for (int i = 0; i < N; i++) ytmp[i] = y[i] + h * K[0][i];
    rhs(&m, t + h, ytmp, K[1]);
    nfev++;
    double der2 = 0.0;
    for (int i = 0; i < N; i++) {
        double sk = atol + rtol * fabs(y[i]);
        double d = (K[1][i] - K[0][i]) / sk;
        der2 += d * d;
    }
    der2 = sqrt(der2 / N) / h;
    double der12 = MAXF(fabs(der2), sqrt(dnf));
    double h1 = der12 <= 1e-15 ? MAXF(1e-6, h * 1e-3) : pow(0.01 / der12, 0.2);
    h = MINF(MINF(100.0 * h, h1), hmax);

    double errold = 1e-4;
    int last_rejected = 0;
    while (t < t_end) {
        if (steps + rejected >= max_steps) { status = 1; break; }
        double hs = MINF(h, hmax);
        int hit_end = 0;
        if (t + hs >= t_end - 1e-9 * hs) { hs = t_end - t; hit_end = 1; }
        if (hs < hmin && !hit_end) { status = 2; break; }
        for (int i = 0; i < N; i++) ytmp[i] = y[i] + hs * A21 * K[0][i];
        rhs(&m, t + C2 * hs, ytmp, K[1]);
        for (int i = 0; i < N; i++) ytmp[i] = y[i] + hs * (A31 * K[0][i] + A32 * K[1][i]);
        rhs(&m, t + C3 * hs, ytmp, K[2]);
        for (int i = 0; i < N; i++)
            ytmp[i] = y[i] + hs * (A41 * K[0][i] + A42 * K[1][i] + A43 * K[2][i]);
        rhs(&m, t + C4 * hs, ytmp, K[3]);
        for (int i = 0; i < N; i++)
            ytmp[i] = y[i] + hs * (A51 * K[0][i] + A52 * K[1][i] + A53 * K[2][i] + A54 * K[3][i]);
        rhs(&m, t + C5 * hs, ytmp, K[4]);
        for (int i = 0; i < N; i++)
            ytmp[i] = y[i] + hs * (A61 * K[0][i] + A62 * K[1][i] + A63 * K[2][i]
                                   + A64 * K[3][i] + A65 * K[4][i]);
        rhs(&m, t + hs, ytmp, K[5]);
        for (int i = 0; i < N; i++)
            ynew[i] = y[i] + hs * (A71 * K[0][i] + A73 * K[2][i] + A74 * K[3][i]
                                   + A75 * K[4][i] + A76 * K[5][i]);
        rhs(&m, t + hs, ynew, K[6]);
        nfev += 6;
        double acc = 0.0;
        for (int i = 0; i < N; i++) {
            double e = hs * (E1 * K[0][i] + E3 * K[2][i] + E4 * K[3][i] + E5 * K[4][i]
                             + E6 * K[5][i] + E7 * K[6][i]);
            double a = fabs(y[i]), b = fabs(ynew[i]);
            double sk = atol + rtol * (a > b ? a : b);
            acc += (e / sk) * (e / sk);
        }
        double err = sqrt(acc / N);
        if (!isfinite(err)) {
            if (hs <= hmin) { status = 3; break; }
            h = 0.2 * hs; rejected++; last_rejected = 1;
            continue;
        }
        if (err > 1.0) {
            double f = pow(err, expo1) / safe;
            h = hs / MINF(1.0 / facmin, f);
            rejected++; last_rejected = 1;
            continue;
        }
        double t_new = hit_end ? t_end : t + hs;
        /* outputs inside the step (and at its end) from the dense output */
        double tol_out = 1e-9 * spacing;
        while (j < n_out && j * spacing <= t_new + tol_out) {
            double tj = j * spacing;
            if (j >= n_rec0) {
                dense((tj - t) / hs, hs, y, K, ytmp);
                double wj = mesh_force(&m, tj, ytmp);
                wmax = wj > wmax ? wj : wmax;
                wmin = wj < wmin ? wj : wmin;
                n_rec++;
            }
            j++;
        }
        for (int i = 0; i < N; i++) {
            y[i] = ynew[i];
            K[0][i] = K[6][i];
        }
        t = t_new;
        steps++;
        double fac = pow(err, expo1) / pow(errold, beta);
        fac = MAXF(1.0 / facmax, MINF(1.0 / facmin, fac / safe));
        double hn = hs / fac;
        if (last_rejected) hn = MINF(hn, hs);
        h = MINF(hn, hmax);
        errold = MAXF(err, 1e-4);
        last_rejected = 0;
    }
    for (int i = 0; i < N; i++)
        if (!isfinite(y[i])) status = 3;
    out[0] = (double)nfev; out[1] = (double)steps; out[2] = (double)rejected;
    out[3] = wmax; out[4] = wmin; out[5] = (double)n_rec; out[6] = t;
    for (int i = 0; i < N; i++) out[7 + i] = y[i];
    return status;
}
