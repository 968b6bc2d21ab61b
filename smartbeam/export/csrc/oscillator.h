/* smartbeam standalone FMUs: the exact zero-order hold of one damped oscillator (oscillator.c). */
#ifndef SMARTBEAM_OSCILLATOR_H
#define SMARTBEAM_OSCILLATOR_H

#define sb_osc_zoh SB_NAME(sb_osc_zoh)
/* g(h), g'(h), G(h) = int_0^h g and Phi11 = 1 - w2 G of x'' + c x' + w2 x = f over a step h: the impulse
 * response, its derivative, the held-force response (smartbeam.runtime.zoh) */
void sb_osc_zoh(double w2, double c, double h, double *g, double *dg, double *G, double *p11);

#endif
