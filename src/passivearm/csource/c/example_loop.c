/* example_loop.c: a 1 kHz control loop around the exported controller.
 *
 *   cc -std=c99 -O2 -o example_loop example_loop.c $P.c -lm && ./example_loop
 *
 * As shipped it closes the loop on a simulated arm (the controller's own model, integrated
 * with 10 semi-implicit Euler substeps per period) so that it runs anywhere and prints the
 * controlled coordinates. On hardware, replace read_state() and apply_torque() with the
 * encoder and motor driver calls, and wait for the next 1 ms tick where marked.
 */
#include <stdio.h>
#include <math.h>
#include "$P.h"

#define N ${PU}_N
#define R ${PU}_R

static const int ACTIVE_J[R] = {$ACTIVE};
static double sim_q[N] = {$Q0};
static double sim_qd[N];

static void read_state(${P}_real q[N], ${P}_real qd[N])
{
    int i;
    for (i = 0; i < N; ++i) {
        q[i] = (${P}_real)sim_q[i];
        qd[i] = (${P}_real)sim_qd[i];
    }
}

/* the simulated plant: M qdd = S_a^T tau - b, solved by Gaussian elimination */
static void apply_torque(const ${P}_real tau[R], double period)
{
    int s, i, j, k;
    for (s = 0; s < 10; ++s) {
        ${P}_real q[N], qd[N], M[N * N], b[N], y[R];
        double A[N][N + 1], h = period / 10;
        for (i = 0; i < N; ++i) {
            q[i] = (${P}_real)sim_q[i];
            qd[i] = (${P}_real)sim_qd[i];
        }
        ${P}_model(q, qd, M, b, y);
        for (i = 0; i < N; ++i) {
            for (j = 0; j < N; ++j)
                A[i][j] = M[i * N + j];
            A[i][N] = -b[i];
        }
        for (i = 0; i < R; ++i)
            A[ACTIVE_J[i]][N] += tau[i];
        for (k = 0; k < N; ++k)
            for (i = k + 1; i < N; ++i) {
                double f = A[i][k] / A[k][k];
                for (j = k; j <= N; ++j)
                    A[i][j] -= f * A[k][j];
            }
        for (k = N - 1; k >= 0; --k) {
            double v = A[k][N];
            for (j = k + 1; j < N; ++j)
                v -= A[k][j] * A[j][N];
            A[k][N] = v / A[k][k];
        }
        for (i = 0; i < N; ++i) {
            sim_qd[i] += h * A[i][N];
            sim_q[i] += h * sim_qd[i];
        }
    }
}

int main(void)
{
    const double period = 0.001; /* 1 kHz */
    ${P}_memory mem;
    ${P}_real q[N], qd[N], tau[R], mu, M[N * N], b[N], y[R];$LOOPREF_DECL
    int k, i, status;
    ${P}_reset(&mem);$LOOPREF_SETUP
    for (k = 0; k <= 3000; ++k) {
        double t = k * period;
        /* on hardware: wait here for the next 1 ms tick */
        read_state(q, qd);
        status = ${P}_step(t, q, qd, NULL, $LOOPREF, &mem, tau, &mu);
        if (status != ${PU}_OK) {
            printf("t = %.3f s: status %d (mu = %g): stopping, torque zero\n", t, status,
                   (double)mu);
            return 1;
        }
        apply_torque(tau, period);
        if (k % 500 == 0) {
            ${P}_model(q, qd, M, b, y);
            printf("t = %.3f s  y =", t);
            for (i = 0; i < R; ++i)
                printf(" %.6f", (double)y[i]);
            printf("  tau =");
            for (i = 0; i < R; ++i)
                printf(" %.4f", (double)tau[i]);
            printf("  mu = %.4f\n", (double)mu);
        }
    }
    return 0;
}
