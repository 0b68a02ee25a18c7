/* -- pivoted elimination (passivearm.control.law.eliminate_n): returns det(A), solves
 *    A z = x in place when x is not NULL ------------------------------------------------ */
static pa_real eliminate(pa_real A[N][N], pa_real *x)
{
    pa_real det = 1, inv[N];
    int i, j, k, p;
    for (k = 0; k < N; ++k) {
        pa_real big = PA_FABS(A[k][k]), piv;
        p = k;
        for (i = k + 1; i < N; ++i) {
            if (PA_FABS(A[i][k]) > big) {
                big = PA_FABS(A[i][k]);
                p = i;
            }
        }
        if (big == 0)
            return 0;
        if (p != k) {
            det = -det;
            for (j = 0; j < N; ++j) {
                pa_real tmp = A[k][j];
                A[k][j] = A[p][j];
                A[p][j] = tmp;
            }
            if (x) {
                pa_real tmp = x[k];
                x[k] = x[p];
                x[p] = tmp;
            }
        }
        piv = A[k][k];
        det *= piv;
        inv[k] = 1 / piv;
        for (i = k + 1; i < N; ++i) {
            pa_real f = A[i][k] * inv[k];
            if (f != 0) {
                for (j = k + 1; j < N; ++j)
                    A[i][j] -= f * A[k][j];
                if (x)
                    x[i] -= f * x[k];
            }
        }
    }
    if (x) {
        for (k = N - 1; k >= 0; --k) {
            pa_real s = x[k];
            for (j = k + 1; j < N; ++j)
                s -= A[k][j] * x[j];
            x[k] = s * inv[k];
        }
    }
    return det;
}

/* -- the row-scaled stacked matrix (passivearm.kernels.law.build_stacked_n) ----------- */
static void build_stacked(const pa_real *M, const pa_real *b, const pa_real *Jy,
                          const pa_real *ay, const pa_real *ydd, const unsigned char *locked,
                          pa_real A[N][N], pa_real *rhs)
{
    int r, j;
    for (r = 0; r < NP; ++r) {
        int pj = PASSIVE[r];
        if (locked && locked[pj]) {
            for (j = 0; j < N; ++j)
                A[r][j] = 0;
            A[r][pj] = 1;
            rhs[r] = 0;
        } else {
            pa_real nrm = 0;
            for (j = 0; j < N; ++j)
                nrm += M[pj * N + j] * M[pj * N + j];
            nrm = 1 / PA_SQRT(nrm);
            for (j = 0; j < N; ++j)
                A[r][j] = M[pj * N + j] * nrm;
            rhs[r] = -b[pj] * nrm;
        }
    }
    for (r = 0; r < R; ++r) {
        pa_real nrm = 0;
        for (j = 0; j < N; ++j)
            nrm += Jy[r * N + j] * Jy[r * N + j];
        nrm = PA_SQRT(nrm);
        if (nrm < JSCALE[r])
            nrm = JSCALE[r];
        nrm = nrm == 0 ? 1 : 1 / nrm;
        for (j = 0; j < N; ++j)
            A[NP + r][j] = Jy[r * N + j] * nrm;
        rhs[NP + r] = (ydd[r] - ay[r]) * nrm;
    }
}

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
#if ${PU}_STRAIGHT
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

/* -- qdd = (A^T A + lam2 I)^-1 A^T rhs (passivearm.kernels.law.damped_solve_n) --------- */
static void damped_solve(pa_real A[N][N], const pa_real *rhs, pa_real lam2, pa_real A2[N][N],
                         pa_real *qdd)
{
    int i, j, k;
    for (i = 0; i < N; ++i) {
        pa_real s = 0;
        for (k = 0; k < N; ++k)
            s += A[k][i] * rhs[k];
        qdd[i] = s;
        for (j = 0; j < N; ++j) {
            pa_real s2 = 0;
            for (k = 0; k < N; ++k)
                s2 += A[k][i] * A[k][j];
            A2[i][j] = s2;
        }
        A2[i][i] += lam2;
    }
    eliminate(A2, qdd);
}

/* -- the stacked law and the policy (passivearm.kernels.law.coupling_law_kernel_n) ----- */
static int law(const pa_real *M, const pa_real *b, const pa_real *Jy, const pa_real *ay,
               const pa_real *ydd, const unsigned char *locked, pa_real *tau, pa_real *qdd,
               pa_real *mu_out)
{
    pa_real A[N][N], A2[N][N], rhs[N], mu, lam2 = 0;
    int i, j, it, status = ${PU}_OK;
#if ${PU}_STRAIGHT
    if (regular(M, b, Jy, ay, ydd, locked, tau, qdd, mu_out))
        return status;
#endif
    build_stacked(M, b, Jy, ay, ydd, locked, A, rhs);
    for (i = 0; i < N; ++i) {
        qdd[i] = rhs[i];
        for (j = 0; j < N; ++j)
            A2[i][j] = A[i][j];
    }
    mu = eliminate(A2, qdd);
    if (PA_FABS(mu) < THRESHOLD || mu == 0) {
        if (POLICY == 0) {
            status = ${PU}_SINGULAR;
        } else {
            /* damped least squares on the scaled rows, fading in with |mu| */
            pa_real ratio = THRESHOLD > 0 ? mu / THRESHOLD : 0;
            lam2 = DAMPING * DAMPING * (1 - ratio * ratio);
            if (lam2 <= PA_K($TINY))
                lam2 = PA_K($TINY);
            damped_solve(A, rhs, lam2, A2, qdd);
        }
    }
    *mu_out = mu;
    if (status == ${PU}_SINGULAR) {
        for (i = 0; i < N; ++i)
            qdd[i] = 0;
        for (i = 0; i < R; ++i)
            tau[i] = 0;
        return status;
    }
    if (k_active_torques_n(M, b, ACTIVE, TMAX, qdd, tau)) {
        if (POLICY == 0) {
            for (i = 0; i < R; ++i)
                tau[i] = 0;
            return ${PU}_TORQUE;
        }
        /* damp more until the torque is within the bound, then clip to it */
        if (lam2 < DAMPING * DAMPING)
            lam2 = DAMPING * DAMPING;
        if (lam2 < PA_K(1e-8))
            lam2 = PA_K(1e-8);
        for (it = 0; it < 40; ++it) {
            damped_solve(A, rhs, lam2, A2, qdd);
            if (!k_active_torques_n(M, b, ACTIVE, TMAX, qdd, tau))
                break;
            lam2 *= 10;
        }
        for (i = 0; i < R; ++i) {
            pa_real s = tau[i];
            if (!(s == s))
                s = 0;
            tau[i] = k_clip_value(s, k_torque_bound_n(M, TMAX, i));
        }
    }
    saturate(tau);
    return status;
}

