#if ${PU}_STRAIGHT
/* -- policy "saturate": the torques clipped to the motor limits (no-op otherwise) ------ */
static void saturate(pa_real *tau)
{
    int i;
    if (POLICY != 2)
        return;
    for (i = 0; i < R; ++i)
        tau[i] = k_clip_value(tau[i], TMAX[i]);
}

/* -- the regular case of the stacked law in straight lines: no brake locked, |mu| at or
 *    above the threshold, every torque within its bound (the law below takes every other
 *    case and gives the same result here). The rows are solved before their scaling,
 *    which does not change the solution, so the square roots are off the torque's path:
 *        det, x = adj(A) h / det(A)   (A: the passive rows of M, then J_y; h: -b_p, ydd - ay)
 *        mu = det(A) / (prod of the rows' norms)   (= det of the scaled rows; the norms
 *             one square root of the product of their squares, the floors JSCALE apart)
 *    ${P}_solve is generated from the symbolic model (the adjugate; the same source as the
 *    numba kernels' closed-form solve). Returns 1 with tau, qdd, mu set, else 0. ------- */
$SOLVE
static int regular(const pa_real *M, const pa_real *b, const pa_real *Jy, const pa_real *ay,
                   const pa_real *ydd, const unsigned char *locked, pa_real *tau, pa_real *qdd,
                   pa_real *mu_out)
{
    /* A column-major; the squared row norms multiply into s2 (one square root for all),
     * the rows held at their floor JSCALE into scale */
    pa_real A[N * N], h[N], x[N], det, s2 = 1, scale = 1, mu;
    int i, j;
    for (i = 0; i < NP; ++i) {
        int pj = PASSIVE[i];
        pa_real nrm = 0;
        if (locked && locked[pj])
            return 0;
        for (j = 0; j < N; ++j) {
            A[j * N + i] = M[pj * N + j];
            nrm += M[pj * N + j] * M[pj * N + j];
        }
        h[i] = -b[pj];
        s2 *= nrm;
    }
    for (i = 0; i < R; ++i) {
        pa_real nrm = 0;
        for (j = 0; j < N; ++j) {
            A[j * N + NP + i] = Jy[i * N + j];
            nrm += Jy[i * N + j] * Jy[i * N + j];
        }
        if (nrm < JSCALE[i] * JSCALE[i])  /* |J_y row| below its floor: the floor */
            scale *= JSCALE[i];
        else if (nrm > 0)
            s2 *= nrm;
        h[NP + i] = ydd[i] - ay[i];
    }
    /* outside (0, 1e30]: the general law below (which scales row by row) */
    if (!(s2 > 0 && s2 <= PA_K(1e30)))
        return 0;
    ${P}_solve(A, h, &det, x);
    mu = det / (scale * PA_SQRT(s2));
    if (!(PA_FABS(mu) >= THRESHOLD) || mu == 0
        || k_active_torques_n(M, b, ACTIVE, TMAX, x, tau))
        return 0;  /* below the threshold, or a torque beyond its bound or not finite */
    saturate(tau);
    for (i = 0; i < N; ++i)
        qdd[i] = x[i];
    *mu_out = mu;
    return 1;
}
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
    if (regular(M, b, Jy, ay, ydd, locked, tau, qdd, mu_out))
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

