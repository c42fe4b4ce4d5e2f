/* Optional compiled kernel of the vehicle core's RK4 step (tethersim/cores/vehicle.py).
 *
 * A C99 port of vehicle.py's _xdot() (the 6-DOF right-hand side, with the cable force held or
 * linearised at each stage's tether point, and the secant) and of the sub-steps of rk4_integrate(),
 * written operation for operation in the order of the Python code, so that its results are BITWISE
 * equal to the pure-Python path, which stays the reference and the fallback
 * (tests/test_vehicle_kernel.py compares the two with ==). Rules that keep it so, as for the cable
 * kernel: compile with -O3 -ffp-contract=off -fno-fast-math on a platform with IEEE double arithmetic
 * without excess precision; cos, sin and fabs from the libm the Python process uses, where vehicle.py
 * calls math.cos, math.sin and abs; a + b + c is (a + b) + c in both languages.
 * Any change to _xdot() or rk4_integrate() must be mirrored here and VEHICLE_KERNEL_ABI bumped in both
 * files (vehicle.py refuses a kernel of another ABI).
 *
 * Where a stage's pitch leaves [-PITCH_LIMIT, PITCH_LIMIT] (or is NaN) the kernel returns 1 and
 * vehicle.py runs the step again in Python, which raises the error it always raised.
 *
 * Built by tethersim/fmus/kernelbuild.py into fmu_src/tethersim/cores/tethersim_vehicle_kernel.so and
 * into the UnderwaterVehicle FMU's resources/.
 */
#include <math.h>

#define VEHICLE_KERNEL_ABI 2

/* Layout of the model array (vehicle.py _Model.kernel_model): */
enum {
    M_M, M_XG, M_YG, M_ZG,
    M_IB,                       /* 9: I_b about CO, row major */
    M_A = M_IB + 9,             /* 6: added mass u v w p q r */
    M_DL = M_A + 6,             /* 6: linear damping */
    M_DQ = M_DL + 6,            /* 6: quadratic damping */
    M_WMB = M_DQ + 6,           /* W - B */
    M_GX, M_GY, M_GZ,           /* W r_g - B r_b */
    M_RT,                       /* 3: tether point in {b} */
    M_MINV = M_RT + 3,          /* 36: M^-1, row major */
    M_PITCH_LIMIT = M_MINV + 36,
    M_COUNT
};

/* Layout of the input array: tau (6), fn (3, NED), vc (3, NED), then the linearisation:
 * has_lin, K (9), C (9), p_ref (3), v_ref (3), has_secant, Kd (9), u (3), has_curvature, Kdd (9). */
enum {
    I_TAU = 0, I_FN = 6, I_VC = 9,
    I_HAS_LIN = 12, I_K = 13, I_C = 22, I_PREF = 31, I_VREF = 34,
    I_HAS_SECANT = 37, I_KD = 38, I_U = 47,
    I_HAS_CURVATURE = 50, I_KDD = 51,
    I_COUNT = 60
};

__attribute__((visibility("default"))) int tethersim_vehicle_kernel_abi(void) { return VEHICLE_KERNEL_ABI; }

/* x_dot for state x (vehicle.py _xdot); returns 1 where theta is out of range (nothing written then). */
static int xdot(const double *md, const double *x, const double *in, double *out)
{
    const double phi = x[3], theta = x[4], psi = x[5];
    const double u = x[6], v = x[7], w = x[8], p = x[9], q = x[10], r = x[11];
    const double limit = md[M_PITCH_LIMIT];
    if (!(-limit <= theta && theta <= limit)) return 1;
    const double cphi = cos(phi), sphi = sin(phi);
    const double cth = cos(theta), sth = sin(theta);
    const double cpsi = cos(psi), spsi = sin(psi);
    const double r11 = cpsi * cth;
    const double r12 = -spsi * cphi + cpsi * sth * sphi;
    const double r13 = spsi * sphi + cpsi * cphi * sth;
    const double r21 = spsi * cth;
    const double r22 = cpsi * cphi + sphi * sth * spsi;
    const double r23 = -cpsi * sphi + sth * spsi * cphi;
    const double r31 = -sth;
    const double r32 = cth * sphi;
    const double r33 = cth * cphi;
    const double vcx = in[I_VC], vcy = in[I_VC + 1], vcz = in[I_VC + 2];
    const double ucb = r11 * vcx + r21 * vcy + r31 * vcz;
    const double vcb = r12 * vcx + r22 * vcy + r32 * vcz;
    const double wcb = r13 * vcx + r23 * vcy + r33 * vcz;
    const double ur = u - ucb;
    const double vr = v - vcb;
    const double wr = w - wcb;
    const double t1 = sphi * q + cphi * r;
    const double xd = r11 * u + r12 * v + r13 * w;
    const double yd = r21 * u + r22 * v + r23 * w;
    const double zd = r31 * u + r32 * v + r33 * w;
    const double phid = p + t1 * (sth / cth);
    const double thd = cphi * q - sphi * r;
    const double psid = t1 / cth;

    const double m = md[M_M], xg = md[M_XG], yg = md[M_YG], zg = md[M_ZG];
    const double s1 = ur + q * zg - r * yg;
    const double s2 = vr + r * xg - p * zg;
    const double s3 = wr + p * yg - q * xg;
    double f1 = m * (q * s3 - r * s2);
    double f2 = m * (r * s1 - p * s3);
    double f3 = m * (p * s2 - q * s1);
    const double o1 = q * wr - r * vr;
    const double o2 = r * ur - p * wr;
    const double o3 = p * vr - q * ur;
    const double *ib = md + M_IB;
    const double h1 = ib[0] * p + ib[1] * q + ib[2] * r;
    const double h2 = ib[3] * p + ib[4] * q + ib[5] * r;
    const double h3 = ib[6] * p + ib[7] * q + ib[8] * r;
    double k1 = m * (yg * o3 - zg * o2) + q * h3 - r * h2;
    double k2 = m * (zg * o1 - xg * o3) + r * h1 - p * h3;
    double k3 = m * (xg * o2 - yg * o1) + p * h2 - q * h1;
    const double *a = md + M_A;
    const double a1x = a[0] * ur, a1y = a[1] * vr, a1z = a[2] * wr;
    const double a2x = a[3] * p, a2y = a[4] * q, a2z = a[5] * r;
    f1 += q * a1z - r * a1y;
    f2 += r * a1x - p * a1z;
    f3 += p * a1y - q * a1x;
    k1 += vr * a1z - wr * a1y + q * a2z - r * a2y;
    k2 += wr * a1x - ur * a1z + r * a2x - p * a2z;
    k3 += ur * a1y - vr * a1x + p * a2y - q * a2x;
    const double *dl = md + M_DL, *dq = md + M_DQ;
    f1 += (dl[0] + dq[0] * fabs(ur)) * ur;
    f2 += (dl[1] + dq[1] * fabs(vr)) * vr;
    f3 += (dl[2] + dq[2] * fabs(wr)) * wr;
    k1 += (dl[3] + dq[3] * fabs(p)) * p;
    k2 += (dl[4] + dq[4] * fabs(q)) * q;
    k3 += (dl[5] + dq[5] * fabs(r)) * r;
    const double wmb = md[M_WMB], gx = md[M_GX], gy = md[M_GY], gz = md[M_GZ];
    f1 -= wmb * r31;
    f2 -= wmb * r32;
    f3 -= wmb * r33;
    k1 -= gy * r33 - gz * r32;
    k2 -= gz * r31 - gx * r33;
    k3 -= gx * r32 - gy * r31;
    double fx = in[I_FN], fy = in[I_FN + 1], fz = in[I_FN + 2];
    const double tx = md[M_RT], ty = md[M_RT + 1], tz = md[M_RT + 2];
    if (in[I_HAS_LIN] != 0.0) {
        const double bx = u + q * tz - r * ty, by = v + r * tx - p * tz, bz = w + p * ty - q * tx;
        const double *K = in + I_K, *C = in + I_C;
        const double dpx = x[0] + r11 * tx + r12 * ty + r13 * tz - in[I_PREF];
        const double dpy = x[1] + r21 * tx + r22 * ty + r23 * tz - in[I_PREF + 1];
        const double dpz = x[2] + r31 * tx + r32 * ty + r33 * tz - in[I_PREF + 2];
        const double dvx = r11 * bx + r12 * by + r13 * bz - in[I_VREF];
        const double dvy = r21 * bx + r22 * by + r23 * bz - in[I_VREF + 1];
        const double dvz = r31 * bx + r32 * by + r33 * bz - in[I_VREF + 2];
        fx += K[0] * dpx + K[1] * dpy + K[2] * dpz + C[0] * dvx + C[1] * dvy + C[2] * dvz;
        fy += K[3] * dpx + K[4] * dpy + K[5] * dpz + C[3] * dvx + C[4] * dvy + C[5] * dvz;
        fz += K[6] * dpx + K[7] * dpy + K[8] * dpz + C[6] * dvx + C[7] * dvy + C[8] * dvz;
        if (in[I_HAS_SECANT] != 0.0) {
            const double half = 0.5 * (in[I_U] * dpx + in[I_U + 1] * dpy + in[I_U + 2] * dpz);
            double Kd[9];
            int j;
            if (in[I_HAS_CURVATURE] != 0.0) {   /* K' at this stage's distance: K' + 1/3 (u . dp) K'' */
                const double third = (2.0 / 3.0) * half;
                for (j = 0; j < 9; j++) Kd[j] = in[I_KD + j] + third * in[I_KDD + j];
            } else {
                for (j = 0; j < 9; j++) Kd[j] = in[I_KD + j];
            }
            fx += half * (Kd[0] * dpx + Kd[1] * dpy + Kd[2] * dpz);
            fy += half * (Kd[3] * dpx + Kd[4] * dpy + Kd[5] * dpz);
            fz += half * (Kd[6] * dpx + Kd[7] * dpy + Kd[8] * dpz);
        }
    }
    const double fbx = r11 * fx + r21 * fy + r31 * fz;
    const double fby = r12 * fx + r22 * fy + r32 * fz;
    const double fbz = r13 * fx + r23 * fy + r33 * fz;
    const double *tau = in + I_TAU;
    const double b0 = tau[0] + fbx - f1;
    const double b1 = tau[1] + fby - f2;
    const double b2 = tau[2] + fbz - f3;
    const double b3 = tau[3] + ty * fbz - tz * fby - k1;
    const double b4 = tau[4] + tz * fbx - tx * fbz - k2;
    const double b5 = tau[5] + tx * fby - ty * fbx - k3;
    const double *mi = md + M_MINV;
    out[0] = xd; out[1] = yd; out[2] = zd; out[3] = phid; out[4] = thd; out[5] = psid;
    out[6] = mi[0] * b0 + mi[1] * b1 + mi[2] * b2 + mi[3] * b3 + mi[4] * b4 + mi[5] * b5 - (q * wcb - r * vcb);
    out[7] = mi[6] * b0 + mi[7] * b1 + mi[8] * b2 + mi[9] * b3 + mi[10] * b4 + mi[11] * b5 - (r * ucb - p * wcb);
    out[8] = mi[12] * b0 + mi[13] * b1 + mi[14] * b2 + mi[15] * b3 + mi[16] * b4 + mi[17] * b5 - (p * vcb - q * ucb);
    out[9] = mi[18] * b0 + mi[19] * b1 + mi[20] * b2 + mi[21] * b3 + mi[22] * b4 + mi[23] * b5;
    out[10] = mi[24] * b0 + mi[25] * b1 + mi[26] * b2 + mi[27] * b3 + mi[28] * b4 + mi[29] * b5;
    out[11] = mi[30] * b0 + mi[31] * b1 + mi[32] * b2 + mi[33] * b3 + mi[34] * b4 + mi[35] * b5;
    return 0;
}

/* rk4_integrate() over n sub-steps: n - 1 of sub_step and a last one of last (vehicle.py sub_step_sizes,
 * computed by the caller), x (12) advanced in place; 0, or 1 (x unchanged) where a stage's pitch is out of
 * range. */
__attribute__((visibility("default"))) int tethersim_vehicle_rk4(const double *md, const double *in, long long n, double sub_step, double last,
                                                    double *x)
{
    double y[12], k1[12], k2[12], k3[12], k4[12], s[12];
    int i;
    for (i = 0; i < 12; i++) y[i] = x[i];
    for (long long k = 0; k < n; k++) {
        const double dt = k < n - 1 ? sub_step : last;
        const double half = 0.5 * dt;
        if (xdot(md, y, in, k1)) return 1;
        for (i = 0; i < 12; i++) s[i] = y[i] + half * k1[i];
        if (xdot(md, s, in, k2)) return 1;
        for (i = 0; i < 12; i++) s[i] = y[i] + half * k2[i];
        if (xdot(md, s, in, k3)) return 1;
        for (i = 0; i < 12; i++) s[i] = y[i] + dt * k3[i];
        if (xdot(md, s, in, k4)) return 1;
        const double sixth = dt / 6.0;
        for (i = 0; i < 12; i++) y[i] = y[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    }
    for (i = 0; i < 12; i++) x[i] = y[i];
    return 0;
}
