
/* tanh without a library call: tanh|x| = -m / (2 + m), m = exp(-2|x|) - 1, with exp by
 * range reduction (Cody-Waite) and Taylor series; within a few ulp of libm's tanh. */
static pa_real ${P}_tanh(pa_real x)
{
    pa_real ax = PA_FABS(x), u, e, term, s, m;
    int i, k;
    if (!(ax < 20))
        return x > 0 ? 1 : (x < 0 ? -1 : x);
    u = -2 * ax;
    if (ax <= PA_K(0.25)) {
        m = 0;
        term = 1;
        for (i = 1; i <= 24; ++i) {
            term *= u / i;
            m += term;
        }
    } else {
        k = (int)(-u / PA_K(0.6931471805599453) + PA_K(0.5));
        u = (u + k * PA_K(0.693145751953125)) + k * PA_K(1.4286068203094173e-06);
        s = 1;
        term = 1;
        for (i = 1; i <= 22; ++i) {
            term *= u / i;
            s += term;
        }
        for (i = 0; i < k; ++i)
            s *= PA_K(0.5);
        m = s - 1;
    }
    e = -m / (2 + m);
    return x > 0 ? e : -e;
}
