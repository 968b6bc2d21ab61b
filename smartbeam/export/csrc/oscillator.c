/* smartbeam standalone FMUs: the exact zero-order hold of one damped oscillator (beam.c, support.c).
 *
 *     x'' + c x' + w2 x = f,  f held over a step h,
 *
 * in the regimes of smartbeam.runtime.zoh (Taylor series for short steps, series near critical damping,
 * under-damped, over-damped), with the same arithmetic, so that both kinds of FMU give the same bits.
 */
#include <math.h>

#include "model.h"
#include "oscillator.h"

#define TAYLOR_TERMS 28

/* g(h), g'(h), G(h) = int_0^h g and Phi11 = 1 - w2 G of the oscillator eta'' + c eta' + w2 eta = f over
 * a step h: the impulse response, its derivative, the held-force response (smartbeam.runtime.zoh) */
void sb_osc_zoh(double w2, double c, double h, double *g, double *dg, double *G, double *p11) {
    double w = sqrt(w2), sigma = 0.5 * c;
    int over = sigma >= w;
    double mu = sqrt(fabs((sigma - w) * (sigma + w)));
    double rho = (over ? sigma + mu : w) * h;
    if (rho <= 1.0) { /* Taylor series in h: a_k = g_k h^k / k!, g_{k+2} = -c g_{k+1} - w2 g_k */
        double ch = c * h, wh2 = w2 * h * h, a_prev = 0.0, a = 1.0 * h, sg, sdg = 1.0, sG;
        int k;
        sg = a;
        sG = a * 0.5 * h;
        for (k = 0; k < TAYLOR_TERMS; k++) {
            double a_next = -(ch * a + wh2 * a_prev / (k + 1)) / (k + 2);
            sg += a_next;
            sdg += (k + 2) * a_next / h;
            sG += a_next * h / (k + 3);
            a_prev = a;
            a = a_next;
        }
        *g = sg;
        *dg = sdg;
        *G = sG;
        *p11 = 1.0 - w2 * sG;
        return;
    }
    if (mu * h <= 1.0 && !(over && mu >= 0.5 * sigma)) { /* near critical damping: series in q = +-mu^2 h^2 */
        double q = (over ? 1.0 : -1.0) * ((mu * h) * (mu * h));
        double C = 1.0, S = 1.0, tc = 1.0, ts = 1.0, E, P11;
        int k;
        for (k = 1; k < 18; k++) {
            tc = tc * q / (double)((2 * k - 1) * (2 * k));
            ts = ts * q / (double)((2 * k) * (2 * k + 1));
            C += tc;
            S += ts;
        }
        E = exp(-sigma * h);
        P11 = E * (C + sigma * S * h);
        *g = E * S * h;
        *dg = E * (C - sigma * S * h);
        *p11 = P11;
        *G = (1.0 - P11) / w2;
        return;
    }
    if (!over) { /* under-damped: e^{-sigma h} with cos and sin of omega_d h */
        double wd = sigma * sigma <= 0.5 * w2 ? sqrt(fabs(w2 - sigma * sigma)) : sqrt((w - sigma) * (w + sigma));
        double th = wd * h, E = exp(-sigma * h), sn = sin(th), cs = cos(th), sh = sin(0.5 * th);
        double chh = cos(0.5 * th), r = sigma / wd;
        *g = E * sn / wd;
        *dg = E * (cs - r * sn);
        *p11 = E * (cs + r * sn);
        *G = (-expm1(-sigma * h) + E * 2.0 * sh * (sh - r * chh)) / w2;
        return;
    }
    { /* over-damped: two real exponentials, the slow eigenvalue formed without cancellation */
        double l2 = -(sigma + mu), l1 = -w2 / (sigma + mu), d = 2.0 * mu;
        double e1 = exp(l1 * h), e2 = exp(l2 * h), gg = e1 * (-expm1(-d * h)) / d, P11 = -l2 * gg + e2;
        *g = gg;
        *dg = l1 * gg + e2;
        *p11 = P11;
        /* (a free mass, w2 = 0, has l1 = 0: its slow part integrates to h) */
        *G = P11 >= 0.5 ? ((l1 != 0.0 ? expm1(l1 * h) / l1 : h) - expm1(l2 * h) / l2) / d : (1.0 - P11) / w2;
    }
}
