/* Per-step cost of the standalone beam in a C host against the bare modal update without FMI.
 *
 *   bench_cstep STEPS REPEAT
 *
 * Compiled with an extracted standalone SmartBeam FMU's sources on the include path: it includes
 * the FMU's own translation units (fmi2.c, core.c, beam.c, oscillator.c, model_data.c: one unity build, so both
 * loops run the same generated constants), calls the FMU through
 * function pointers as a host that dlopen'ed it would (set actuator_voltage, fmi2DoStep, get the
 * three outputs), and times the same step as a bare loop over the modes with the step
 * coefficients precomputed. Prints the median ns per step of each (REPEAT runs). */
#include "fmi2.c"
#include "core.c"
#include "beam.c"
#include "oscillator.c"
#include "model_data.c"

#include <time.h>

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static void log_none(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e; (void)n; (void)s; (void)c; (void)m;
}

int main(int argc, char **argv) {
    long steps = argc > 1 ? atol(argv[1]) : 100000, k;
    int repeat = argc > 2 ? atoi(argv[2]) : 5, r, i;
    double h = 1e-3, fmi[64], bare[64], sink = 0.0;
    fmi2CallbackFunctions cb = {log_none, calloc, free, NULL, NULL};
    fmi2DoStepTYPE *volatile do_step = fmi2DoStep;
    fmi2SetRealTYPE *volatile set_real = fmi2SetReal;
    fmi2GetRealTYPE *volatile get_real = fmi2GetReal;
    const fmi2ValueReference in_vr = VR_actuator_voltage;
    const fmi2ValueReference out_vr[3] = {VR_sensor_voltage, VR_tip_displacement, VR_tip_velocity};
    static double p11[NM], g[NM], dg[NM], G[NM], s[2][2 * NM];
    if (repeat > 64) repeat = 64;
    for (r = 0; r < repeat; r++) {
        fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, MODEL_GUID, "", &cb, fmi2False, fmi2False);
        double y[3] = {0, 0, 0}, t0, u = 0.0;
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        t0 = now();
        for (k = 0; k < steps; k++) {
            u = -1e3 * y[0];
            if (u > 100.0) u = 100.0;
            if (u < -100.0) u = -100.0;
            set_real(c, &in_vr, 1, &u);
            do_step(c, k * h, h, fmi2True);
            get_real(c, out_vr, 3, y);
        }
        fmi[r] = (now() - t0) / steps * 1e9;
        sink += y[1];
        fmi2FreeInstance(c);
    }
    for (i = 0; i < NM; i++) {
        double c = VARS[VR_rayleigh_alpha].start + VARS[VR_rayleigh_beta].start * W2[i];
        sb_osc_zoh(W2[i], c, h, &g[i], &dg[i], &G[i], &p11[i]);
    }
    for (r = 0; r < repeat; r++) {
        double y0 = 0.0, t0, u = 0.0;
        int cur = 0;
        for (i = 0; i < NM; i++) {
            s[0][i] = VARS[VR_initial_tip_displacement].start * ETA0[i];
            s[0][NM + i] = 0.0;
        }
        t0 = now();
        for (k = 0; k < steps; k++) {
            double vs = 0.0, wt = 0.0, wv = 0.0;
            const double *a = s[cur];
            double *b = s[1 - cur];
            u = -1e3 * y0;
            if (u > 100.0) u = 100.0;
            if (u < -100.0) u = -100.0;
            for (i = 0; i < NM; i++) {
                double e = a[i], ed = a[NM + i], f = B_ACT[i] * u, e1 = p11[i] * e + g[i] * ed + G[i] * f;
                double ed1 = -W2[i] * g[i] * e + dg[i] * ed + g[i] * f;
                b[i] = e1;
                b[NM + i] = ed1;
                vs += C_SENSOR[i] * ed1;
                wt += C_TIP[i] * e1;
                wv += C_TIP[i] * ed1;
            }
            cur = 1 - cur;
            y0 = vs;
            sink += 1e-300 * (wt + wv);
        }
        bare[r] = (now() - t0) / steps * 1e9;
    }
    qsort(fmi, (size_t)repeat, sizeof(double), cmp);
    qsort(bare, (size_t)repeat, sizeof(double), cmp);
    printf("modes %d\nfmi_ns_per_step %.1f\nbare_ns_per_step %.1f\nsink %g\n", NM, fmi[repeat / 2], bare[repeat / 2],
           sink);
    return 0;
}
