#if ${PU}_STRAIGHT
/* -- the regular case of the stacked law in straight lines: |mu| at or above the
 *    threshold, every torque within its bound (the law below takes every other case and
 *    gives the same result here): k_regular_law_n, translated from the numba kernel's
 *    source (passivearm.kernels.law.regular_law_n), on the closed-form solve. The rows are
 *    solved before their scaling, which does not change the solution, so the square root
 *    is off the torque's path:
 *        det, x = adj(A) h / det(A)   (A: the passive rows of M, then J_y; h: -b_p, ydd - ay)
 *        mu = det(A) / (prod of the rows' norms)   (= det of the scaled rows; the norms
 *             one square root of the product of their squares, the floors JSCALE apart)
 *    ${P}_solve is generated from the symbolic model (the adjugate; the same source as the
 *    numba kernels' closed-form solve); closed_solve is the kernel's solve_inplace_n bound
 *    to it (A column-major, x the right-hand side in, the solution out). ------------- */
$SOLVE
static pa_real closed_solve(const pa_real *A, pa_real *x)
{
    pa_real h[N], det;
    int i;
    for (i = 0; i < N; ++i)
        h[i] = x[i];
    ${P}_solve(A, h, &det, x);
    return det;
}

$REGULAR
#endif

/* -- the stacked law and the policy: k_coupling_law_kernel_n (the numba kernel's source),
 *    after the straight-line regular case; locked NULL means every brake released, and a
 *    stop under policy "raise" hands out no torque ------------------------------------- */
static int law(const pa_real *M, const pa_real *b, const pa_real *Jy, const pa_real *ay,
               const pa_real *ydd, const unsigned char *locked, pa_real *tau, pa_real *qdd,
               pa_real *mu_out)
{
    static const unsigned char RELEASED[N] = {0};
    pa_real A[N][N], A2[N][N], rhs[N];
    int i, status;
#if ${PU}_STRAIGHT
    pa_real Ac[N * N];
    int ok;
    k_regular_law_n(M, b, Jy, ay, ydd, ACTIVE, PASSIVE, locked ? locked : RELEASED, JSCALE,
                    POLICY, THRESHOLD, TMAX, tau, qdd, Ac, mu_out, &ok);
    if (ok)
        return ${PU}_OK;
#endif
    k_coupling_law_kernel_n(M, b, Jy, ay, ydd, ACTIVE, PASSIVE, locked ? locked : RELEASED,
                            JSCALE, POLICY, THRESHOLD, DAMPING, TMAX, tau, qdd, A, A2, rhs,
                            mu_out, &status);
    if (status == ${PU}_TORQUE)
        for (i = 0; i < R; ++i)
            tau[i] = 0;
    return status;
}
