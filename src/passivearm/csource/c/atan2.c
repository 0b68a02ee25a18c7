
/* atan2 without a library call: fdlibm's atan (argument reduction to |x| < 7/16 by one of
 * four breakpoints, odd polynomial of degree 23), then the quadrant; within a few ulp of
 * libm's atan2. */
static pa_real ${P}_atan(pa_real x)
{
    static const double hi[4] = {4.63647609000806093515e-01, 7.85398163397448278999e-01,
                                 9.82793723247329054082e-01, 1.57079632679489655800e+00};
    static const double lo[4] = {2.26987774529616870924e-17, 3.06161699786838301793e-17,
                                 1.39033110312309984516e-17, 6.12323399573676603587e-17};
    pa_real ax = PA_FABS(x), z, w, s1, s2;
    int id;
    if (ax < PA_K(0.4375)) {
        id = -1;
    } else if (ax < PA_K(1.1875)) {
        if (ax < PA_K(0.6875)) {
            id = 0;
            ax = (2 * ax - 1) / (2 + ax);
        } else {
            id = 1;
            ax = (ax - 1) / (ax + 1);
        }
    } else if (ax < PA_K(2.4375)) {
        id = 2;
        ax = (ax - PA_K(1.5)) / (1 + PA_K(1.5) * ax);
    } else {
        id = 3;
        ax = -1 / ax;
    }
    z = ax * ax;
    w = z * z;
    s1 = z * (PA_K(3.33333333333329318027e-01) + w * (PA_K(1.42857142725034663711e-01)
         + w * (PA_K(9.09088713343650656196e-02) + w * (PA_K(6.66107313738753120669e-02)
         + w * (PA_K(4.97687799461593236017e-02) + w * PA_K(1.62858201153657823623e-02))))));
    s2 = w * (PA_K(-1.99999999998764832476e-01) + w * (PA_K(-1.11111104054623557880e-01)
         + w * (PA_K(-7.69187620504482999495e-02) + w * (PA_K(-5.83357013379057348645e-02)
         + w * PA_K(-3.65315727442169155270e-02)))));
    if (id < 0)
        z = ax - ax * (s1 + s2);
    else
        z = (pa_real)hi[id] - ((ax * (s1 + s2) - (pa_real)lo[id]) - ax);
    return x < 0 ? -z : z;
}

static pa_real ${P}_atan2(pa_real y, pa_real x)
{
    pa_real z;
    if (x == 0)
        return y > 0 ? PA_K(1.57079632679489655800e+00)
                     : (y < 0 ? PA_K(-1.57079632679489655800e+00) : 0);
    z = ${P}_atan(PA_FABS(y / x));
    if (x < 0)
        z = PA_K(3.14159265358979311600e+00) - (z - PA_K(1.2246467991473531772e-16));
    return y < 0 ? -z : z;
}
