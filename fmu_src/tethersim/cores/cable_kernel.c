/* Optional compiled kernel of the cable core's shooting integrator (tethersim/cores/cable.py).
 *
 * A C99 port of cable.py's _integrate() (the step nodes recorded when asked), with the load function
 * (the water velocity V + s G relative to the cable, taken at each stage's s when G != 0),
 * the step rule, _constant_load_position() and the TENSION_FLOOR guards, written operation for
 * operation in the order of the Python code, so that its results are BITWISE equal to the
 * pure-Python path (which stays the reference and the fallback; tests/test_cable_kernel.py
 * compares the two with ==). Rules that keep it so:
 *   - compile with -O3 -ffp-contract=off -fno-fast-math (no FMA contraction, no reassociation) on a
 *     platform with IEEE double arithmetic without excess precision (x86-64 SSE2, aarch64);
 *   - sqrt, log1p, asinh, fabs from the libm the Python process uses, exactly where cable.py calls
 *     math.sqrt, math.log1p, math.asinh and abs;
 *   - a + b + c is (a + b) + c in both languages; Python's max(a, 0.0) is (0.0 > a ? 0.0 : a).
 * The same holds for the forward sensitivities (tethersim_cable_tangent: cable.py _tangent_python), whose
 * dual numbers need GCC's or Clang's vector extension (typedef ... vector_size), and for the Broyden
 * iterations of a shooting solve (tethersim_cable_broyden: cable.py CableSolver._newton with an inverse
 * Jacobian, _evaluate, _line_search, _broyden, _final_correction and the small-vector helpers).
 * Any change to those functions in cable.py must be mirrored here and KERNEL_ABI bumped in both files
 * (cable.py refuses a kernel of another ABI).
 *
 * Built by tethersim/fmus/kernelbuild.py (build_fmu.py / `tethersim build`) into
 * fmu_src/tethersim/cores/tethersim_cable_kernel.so and into the UmbilicalCable FMU's resources/.
 */
#ifndef TANGENT_PASS   /* the kernel; the #else branch at the end is its tangent section */
#include <math.h>

#define KERNEL_ABI 14
/* cable.py TENSION_FLOOR [N]: keeps divisions finite when |T| is exactly zero */
#define TENSION_FLOOR 1.0e-300
/* cable.py VELOCITY_CHANGE_PER_STEP and VELOCITY_STEP_FLOOR: the step rule with relative drag */
#define VELOCITY_CHANGE_PER_STEP 0.1
#define VELOCITY_STEP_FLOOR 1.0e-3
#define GRADED_STEP_FRACTION (1.0 / 48.0)
/* cable.py ALIGNED_TURN_FACTOR, ALIGNED_FLOOR and KINK_MIN_FRACTION: the step rule near the water's direction and
 * the step taken again to where V.t passes through zero */
#define ALIGNED_TURN_FACTOR 2.5
#define ALIGNED_FLOOR 1.0e-3
#define KINK_MIN_FRACTION 1.0e-6
/* cable.py TENSION_TURN_FACTOR: the tension's change per step */
#define TENSION_TURN_FACTOR 1.25
/* cable.py SENSITIVITY_TURN_FACTOR: the drag's sensitivity per unit tension times the step */
#define SENSITIVITY_TURN_FACTOR 5.0
#define TENSION_STEP_FLOOR 1.0e-4
/* cable.py B6_*: Butcher's seven-stage scheme of order 6 (the same doubles: each a quotient of two exact integers) */
#define B6_C13 (1.0 / 3.0)
#define B6_C23 (2.0 / 3.0)
#define B6_A21 (1.0 / 3.0)
#define B6_A32 (2.0 / 3.0)
#define B6_A41 (1.0 / 12.0)
#define B6_A42 (1.0 / 3.0)
#define B6_A43 (-1.0 / 12.0)
#define B6_A51 (-1.0 / 16.0)
#define B6_A52 (9.0 / 8.0)
#define B6_A53 (-3.0 / 16.0)
#define B6_A54 (-3.0 / 8.0)
#define B6_A62 (9.0 / 8.0)
#define B6_A63 (-3.0 / 8.0)
#define B6_A64 (-3.0 / 4.0)
#define B6_A65 (1.0 / 2.0)
#define B6_A71 (9.0 / 44.0)
#define B6_A72 (-9.0 / 11.0)
#define B6_A73 (63.0 / 44.0)
#define B6_A74 (18.0 / 11.0)
#define B6_A76 (-16.0 / 11.0)
#define B6_B1 (11.0 / 120.0)
#define B6_B3 (27.0 / 40.0)
#define B6_B5 (-4.0 / 15.0)

/* Layout of the problem array (cable.py _kernel_problem): */
/* V: water velocity relative to the cable at s = 0 [m/s]; G: its gradient along s [1/s]; LS: the length [m]
 * the step rules of the graded velocity scale with (the whole cable's, also for a segment of it) */
enum { P_L, P_W, P_CN, P_CT, P_IEA, P_VX, P_VY, P_VZ, P_H_MAX, P_TURN, P_LOAD_CHANGE, P_GX, P_GY, P_GZ, P_LS, P_COUNT };

typedef struct {
    double w, cn, ct, Vx, Vy, Vz;
} Load;

/* f(t) [N/m] and |T| [N] for the tension T (cable.py _integrate.load) */
static void load(const Load *p, double Tx, double Ty, double Tz,
                 double *fx, double *fy, double *fz, double *n_out)
{
    double n = sqrt(Tx * Tx + Ty * Ty + Tz * Tz);
    double m = n > TENSION_FLOOR ? 1.0 / n : 0.0;
    double tx = Tx * m, ty = Ty * m, tz = Tz * m;
    double vt = p->Vx * tx + p->Vy * ty + p->Vz * tz;
    double nx = p->Vx - vt * tx, ny = p->Vy - vt * ty, nz = p->Vz - vt * tz;
    double an = p->cn * sqrt(nx * nx + ny * ny + nz * nz);
    double at = p->ct * fabs(vt) * vt;
    *fx = an * nx + at * tx;
    *fy = an * ny + at * ty;
    *fz = p->w + an * nz + at * tz;
    *n_out = n;
}

/* cable.py _constant_load_position: exact displacement over h under the constant load F */
static void constant_load_position(double Tx, double Ty, double Tz, double Fx, double Fy, double Fz,
                                   double h, double iEA, double *dx, double *dy, double *dz)
{
    double fn = sqrt(Fx * Fx + Fy * Fy + Fz * Fz);
    double ex, ey, ez;
    if (fn < TENSION_FLOOR) {
        ex = 0.0;
        ey = 0.0;
        ez = 1.0;
        fn = TENSION_FLOOR;
    } else {
        ex = Fx / fn;
        ey = Fy / fn;
        ez = Fz / fn;
    }
    double u0 = Tx * ex + Ty * ey + Tz * ez;
    double Px = Tx - u0 * ex, Py = Ty - u0 * ey, Pz = Tz - u0 * ez;
    double p2 = Px * Px + Py * Py + Pz * Pz;
    double u1 = u0 - fn * h;
    double n0 = sqrt(p2 + u0 * u0);
    double n1 = sqrt(p2 + u1 * u1);
    double q = n0 + n1 > 0.0 ? (u0 + u1) / (n0 + n1) : 0.0;
    double a;
    if (p2 == 0.0) {
        a = 0.0;
    } else if (u0 >= 0.0 && u1 >= 0.0) {
        a = log1p(fn * h * (1.0 + q) / (u1 + n1)) / fn;
    } else if (u0 <= 0.0 && u1 <= 0.0) {
        a = log1p(fn * h * (1.0 - q) / (n0 - u0)) / fn;
    } else {
        double p = sqrt(p2);
        a = (asinh(u0 / p) - asinh(u1 / p)) / fn;
    }
    double b = h * q;
    double e = h * iEA;
    double hh = 0.5 * h;
    *dx = Px * a + ex * b + e * (Tx - Fx * hh);
    *dy = Py * a + ey * b + e * (Ty - Fy * hh);
    *dz = Pz * a + ez * b + e * (Tz - Fz * hh);
}

/* 1/|T| guarded as in cable.py: (1.0 / n if n > TENSION_FLOOR else 0.0) */
static double inverse_tension(double n)
{
    return n > TENSION_FLOOR ? 1.0 / n : 0.0;
}

/* One recorded node: (s, T x y z, r x y z), the layout of cable.py's record tuples */
static void record_node(double *node, double s, double Tx, double Ty, double Tz, double rx, double ry, double rz)
{
    node[0] = s;
    node[1] = Tx;
    node[2] = Ty;
    node[3] = Tz;
    node[4] = rx;
    node[5] = ry;
    node[6] = rz;
}

/* One step of Butcher's scheme from (s, T) with k1 = f there (cable.py _integrate_python's advance()): T_b, k_b =
 * f(T_b), |T_b|, the position increment d, and the water velocity at the step's end (pe) */
typedef struct {
    double Tx, Ty, Tz, kx, ky, kz, n, dx, dy, dz;
} Step;

static void advance(const double *prob, int graded, double Tx, double Ty, double Tz, double k1x, double k1y,
                    double k1z, double s, double h, Step *o, Load *pe)
{
    const double cn = prob[P_CN], ct = prob[P_CT], iEA = prob[P_IEA];
    Load p1 = {prob[P_W], cn, ct, prob[P_VX], prob[P_VY], prob[P_VZ]};
    Load p2 = p1, pm = p1;
    *pe = p1;
    if (graded) {
        const double V0x = prob[P_VX], V0y = prob[P_VY], V0z = prob[P_VZ];
        const double Gx = prob[P_GX], Gy = prob[P_GY], Gz = prob[P_GZ];
        double s1 = s + h * B6_C13, s2 = s + h * B6_C23, sm = s + 0.5 * h, se = s + h;
        p1.Vx = V0x + s1 * Gx;
        p1.Vy = V0y + s1 * Gy;
        p1.Vz = V0z + s1 * Gz;
        p2.Vx = V0x + s2 * Gx;
        p2.Vy = V0y + s2 * Gy;
        p2.Vz = V0z + s2 * Gz;
        pm.Vx = V0x + sm * Gx;
        pm.Vy = V0y + sm * Gy;
        pm.Vz = V0z + sm * Gz;
        pe->Vx = V0x + se * Gx;
        pe->Vy = V0y + se * Gy;
        pe->Vz = V0z + se * Gz;
    }
    double k2x, k2y, k2z, n2, k3x, k3y, k3z, n3, k4x, k4y, k4z, n4, k5x, k5y, k5z, n5, k6x, k6y, k6z, n6;
    double k7x, k7y, k7z, n7;
    double Y2x = Tx - h * (B6_A21 * k1x), Y2y = Ty - h * (B6_A21 * k1y), Y2z = Tz - h * (B6_A21 * k1z);
    load(&p1, Y2x, Y2y, Y2z, &k2x, &k2y, &k2z, &n2);
    double Y3x = Tx - h * (B6_A32 * k2x), Y3y = Ty - h * (B6_A32 * k2y), Y3z = Tz - h * (B6_A32 * k2z);
    load(&p2, Y3x, Y3y, Y3z, &k3x, &k3y, &k3z, &n3);
    double Y4x = Tx - h * ((B6_A41 * k1x + B6_A42 * k2x) + B6_A43 * k3x);
    double Y4y = Ty - h * ((B6_A41 * k1y + B6_A42 * k2y) + B6_A43 * k3y);
    double Y4z = Tz - h * ((B6_A41 * k1z + B6_A42 * k2z) + B6_A43 * k3z);
    load(&p1, Y4x, Y4y, Y4z, &k4x, &k4y, &k4z, &n4);
    double Y5x = Tx - h * (((B6_A51 * k1x + B6_A52 * k2x) + B6_A53 * k3x) + B6_A54 * k4x);
    double Y5y = Ty - h * (((B6_A51 * k1y + B6_A52 * k2y) + B6_A53 * k3y) + B6_A54 * k4y);
    double Y5z = Tz - h * (((B6_A51 * k1z + B6_A52 * k2z) + B6_A53 * k3z) + B6_A54 * k4z);
    load(&pm, Y5x, Y5y, Y5z, &k5x, &k5y, &k5z, &n5);
    double Y6x = Tx - h * (((B6_A62 * k2x + B6_A63 * k3x) + B6_A64 * k4x) + B6_A65 * k5x);
    double Y6y = Ty - h * (((B6_A62 * k2y + B6_A63 * k3y) + B6_A64 * k4y) + B6_A65 * k5y);
    double Y6z = Tz - h * (((B6_A62 * k2z + B6_A63 * k3z) + B6_A64 * k4z) + B6_A65 * k5z);
    load(&pm, Y6x, Y6y, Y6z, &k6x, &k6y, &k6z, &n6);
    double Y7x = Tx - h * ((((B6_A71 * k1x + B6_A72 * k2x) + B6_A73 * k3x) + B6_A74 * k4x) + B6_A76 * k6x);
    double Y7y = Ty - h * ((((B6_A71 * k1y + B6_A72 * k2y) + B6_A73 * k3y) + B6_A74 * k4y) + B6_A76 * k6y);
    double Y7z = Tz - h * ((((B6_A71 * k1z + B6_A72 * k2z) + B6_A73 * k3z) + B6_A74 * k4z) + B6_A76 * k6z);
    load(pe, Y7x, Y7y, Y7z, &k7x, &k7y, &k7z, &n7);
    double Fx = (B6_B1 * (k1x + k7x) + B6_B3 * (k3x + k4x)) + B6_B5 * (k5x + k6x);
    double Fy = (B6_B1 * (k1y + k7y) + B6_B3 * (k3y + k4y)) + B6_B5 * (k5y + k6y);
    double Fz = (B6_B1 * (k1z + k7z) + B6_B3 * (k3z + k4z)) + B6_B5 * (k5z + k6z);
    double Tbx = Tx - h * Fx, Tby = Ty - h * Fy, Tbz = Tz - h * Fz;
    load(pe, Tbx, Tby, Tbz, &o->kx, &o->ky, &o->kz, &o->n);
    double dx, dy, dz;
    constant_load_position(Tx, Ty, Tz, Fx, Fy, Fz, h, iEA, &dx, &dy, &dz);
    /* the stages' quadrature minus the straight tension path (cable.py) */
    double h1 = h * B6_C13, h2 = h * B6_C23, hm = 0.5 * h;
    double S1x = Tx - h1 * Fx, S1y = Ty - h1 * Fy, S1z = Tz - h1 * Fz;
    double S2x = Tx - h2 * Fx, S2y = Ty - h2 * Fy, S2z = Tz - h2 * Fz;
    double Mx = Tx - hm * Fx, My = Ty - hm * Fy, Mz = Tz - hm * Fz;
    double g1 = inverse_tension(sqrt(S1x * S1x + S1y * S1y + S1z * S1z)) + iEA;
    double g2 = inverse_tension(sqrt(S2x * S2x + S2y * S2y + S2z * S2z)) + iEA;
    double gm = 2.0 * (inverse_tension(sqrt(Mx * Mx + My * My + Mz * Mz)) + iEA);
    double c3 = inverse_tension(n3) + iEA, c4 = inverse_tension(n4) + iEA, c5 = inverse_tension(n5) + iEA;
    double c6 = inverse_tension(n6) + iEA, c7 = inverse_tension(n7) + iEA, cb = inverse_tension(o->n) + iEA;
    dx += h * (((B6_B3 * (c3 * Y3x - g2 * S2x) + B6_B3 * (c4 * Y4x - g1 * S1x))
                + B6_B5 * ((c5 * Y5x + c6 * Y6x) - gm * Mx)) + B6_B1 * (c7 * Y7x - cb * Tbx));
    dy += h * (((B6_B3 * (c3 * Y3y - g2 * S2y) + B6_B3 * (c4 * Y4y - g1 * S1y))
                + B6_B5 * ((c5 * Y5y + c6 * Y6y) - gm * My)) + B6_B1 * (c7 * Y7y - cb * Tby));
    dz += h * (((B6_B3 * (c3 * Y3z - g2 * S2z) + B6_B3 * (c4 * Y4z - g1 * S1z))
                + B6_B5 * ((c5 * Y5z + c6 * Y6z) - gm * Mz)) + B6_B1 * (c7 * Y7z - cb * Tbz));
    o->Tx = Tbx;
    o->Ty = Tby;
    o->Tz = Tbz;
    o->dx = dx;
    o->dy = dy;
    o->dz = dz;
}

__attribute__((visibility("default"))) int tethersim_cable_kernel_abi(void)
{
    return KERNEL_ABI;
}

/* Integrate from s = 0 with T(0) = (T0x, T0y, T0z) [N] to s = L (cable.py _integrate).
 * prob: P_COUNT doubles (layout above). out: 7 doubles, T(L) x y z [N], r(L) - r(0) x y z [m], and
 * the s [m] reached. record: NULL, or room for 7 (max_steps + 1) doubles that receive
 * (s, Tx, Ty, Tz, rx, ry, rz) at the start of every step and at s = L (cable.py's record list).
 * Returns the number of steps, or -1 when max_steps steps did not reach L (then out[6] is the s
 * reached after max_steps steps and out[0..5] and record are unspecified). */
__attribute__((visibility("default"))) long long tethersim_cable_integrate(
    const double *prob, long long max_steps, double T0x, double T0y, double T0z, double *out, double *record)
{
    const double L = prob[P_L], cn = prob[P_CN], ct = prob[P_CT];
    const double V0x = prob[P_VX], V0y = prob[P_VY], V0z = prob[P_VZ];
    const double Gx = prob[P_GX], Gy = prob[P_GY], Gz = prob[P_GZ];
    const double g2 = Gx * Gx + Gy * Gy + Gz * Gz;
    const int graded = g2 > 0.0; /* a gradient whose square underflows counts as none (cable.py) */
    const int tangential = ct > 0.0;
    double g_norm = 0.0, inv_g = 0.0, s_min = 0.0, h_floor = 0.0, h_graded = 0.0;
    if (graded) {
        g_norm = sqrt(g2);
        inv_g = 1.0 / g_norm;
        s_min = -(V0x * Gx + V0y * Gy + V0z * Gz) / g2;
        h_floor = VELOCITY_STEP_FLOOR * prob[P_LS];
        h_graded = GRADED_STEP_FRACTION * prob[P_LS];
    }
    /* the water velocity at the step's start (ps) and at the end of the step taken (pe) */
    Load ps = {prob[P_W], cn, ct, V0x, V0y, V0z};
    Load pe = ps;
    const double inv_hmax = 1.0 / prob[P_H_MAX], inv_turn = 1.0 / prob[P_TURN];
    double speed = sqrt(V0x * V0x + V0y * V0y + V0z * V0z);
    double aligned_floor = speed;   /* the fastest water along the cable (cable.py) */
    if (graded) {
        double VLx = V0x + L * Gx, VLy = V0y + L * Gy, VLz = V0z + L * Gz;
        double speed_far = sqrt(VLx * VLx + VLy * VLy + VLz * VLz);
        if (speed_far > aligned_floor)
            aligned_floor = speed_far;
    }
    aligned_floor = ALIGNED_FLOOR * aligned_floor;
    const double inv_tension_floor = 1.0 / (TENSION_STEP_FLOOR * prob[P_LS]);
    const double inv_eps = 1.0 / prob[P_LOAD_CHANGE];
    const double inv_sensitivity = inv_turn / SENSITIVITY_TURN_FACTOR;

    double Tx = T0x, Ty = T0y, Tz = T0z;
    double k1x, k1y, k1z, n;
    load(&ps, Tx, Ty, Tz, &k1x, &k1y, &k1z, &n);
    double s = 0.0, rx = 0.0, ry = 0.0, rz = 0.0;
    long long steps = 0;
    for (;;) {
        if (record)
            record_node(record + 7 * steps, s, Tx, Ty, Tz, rx, ry, rz);
        ps = pe;
        if (graded)
            speed = sqrt(ps.Vx * ps.Vx + ps.Vy * ps.Vy + ps.Vz * ps.Vz);
        const double Vx = ps.Vx, Vy = ps.Vy, Vz = ps.Vz;
        /* step length from the tangent's turning rate and the drag's sensitivity (cable.py) */
        double m = inverse_tension(n);
        double ft = (k1x * Tx + k1y * Ty + k1z * Tz) * m * m;
        double px = k1x - ft * Tx, py = k1y - ft * Ty, pz = k1z - ft * Tz;
        double kappa = sqrt(px * px + py * py + pz * pz) * m;
        double vt = (Vx * Tx + Vy * Ty + Vz * Tz) * m;
        double vn2 = speed * speed - vt * vt;
        double vn = sqrt(0.0 > vn2 ? 0.0 : vn2); /* Python max(vn2, 0.0) */
        double dfdt = speed * (2.0 * cn * vn + 3.0 * ct * fabs(vt));
        double inv_h = inv_hmax + kappa * inv_turn + sqrt(dfdt * inv_eps * kappa * m);
        double sensitivity = dfdt * m * inv_sensitivity;
        if (sensitivity > inv_tension_floor)
            sensitivity = inv_tension_floor;
        inv_h = inv_h + sensitivity;
        double tension = sqrt(k1x * k1x + k1y * k1y + k1z * k1z) * m * inv_turn / TENSION_TURN_FACTOR;
        if (tension > inv_tension_floor)
            tension = inv_tension_floor;
        inv_h = inv_h + tension;
        if (speed > 0.0) {   /* near the water velocity's direction (cable.py ALIGNED_TURN_FACTOR) */
            double aligned = aligned_floor;
            if (vn > aligned)
                aligned = vn;
            inv_h = inv_h + (kappa * speed + g_norm) * inv_turn / (ALIGNED_TURN_FACTOR * aligned);
        }
        double h = 1.0 / inv_h;
        if (graded) {
            double hv = VELOCITY_CHANGE_PER_STEP * speed * inv_g;
            if (hv < h_floor)
                hv = h_floor;
            if (h_graded < hv)
                hv = h_graded;
            if (hv < h)
                h = hv;
            if (s < s_min && s_min < s + h)
                h = s_min - s;
        }
        double rem = L - s;
        int last = h >= rem;
        if (last)
            h = rem;
        Step o;
        advance(prob, graded, Tx, Ty, Tz, k1x, k1y, k1z, s, h, &o, &pe);
        if (tangential) {   /* V.t through zero within the step: taken again to the secant estimate (cable.py) */
            double mb = inverse_tension(o.n);
            double vb = (pe.Vx * o.Tx + pe.Vy * o.Ty + pe.Vz * o.Tz) * mb;
            if (vt * vb < 0.0) {
                double fraction = vt / (vt - vb);
                if (fraction > KINK_MIN_FRACTION) {
                    h = h * fraction;
                    last = 0;
                    advance(prob, graded, Tx, Ty, Tz, k1x, k1y, k1z, s, h, &o, &pe);
                }
            }
        }
        Tx = o.Tx;
        Ty = o.Ty;
        Tz = o.Tz;
        k1x = o.kx;
        k1y = o.ky;
        k1z = o.kz;
        n = o.n;
        rx += o.dx;
        ry += o.dy;
        rz += o.dz;
        s += h;
        steps += 1;
        if (last)
            break;
        if (steps >= max_steps) {
            out[6] = s;
            return -1;
        }
    }
    if (record)
        record_node(record + 7 * steps, L, Tx, Ty, Tz, rx, ry, rz);
    out[0] = Tx;
    out[1] = Ty;
    out[2] = Tz;
    out[3] = rx;
    out[4] = ry;
    out[5] = rz;
    out[6] = s;
    return steps;
}

/* The shape at n_points arc lengths s_points (increasing, s_points[n_points - 1] = L) from the step nodes
 * of an integration (cable.py CableSolution._profile, operation for operation): each point is reached by
 * one integration of length ds = s - s0 (h_max = ds, the water velocity V + s0 G) from the last node s0
 * before it; the last point is the last node. nodes: 7 doubles per node as recorded by
 * tethersim_cable_integrate. out: 6 doubles per point, T x y z [N] and r x y z [m] (relative to the
 * start). Returns 0, or -1 if a piece exceeded max_steps. */
__attribute__((visibility("default"))) long long tethersim_cable_profile(
    const double *prob, long long max_steps, const double *nodes, long long n_nodes, const double *s_points,
    long long n_points, double *out)
{
    double piece_prob[P_COUNT], piece[7];
    for (int k = 0; k < P_COUNT; k++)
        piece_prob[k] = prob[k];
    long long j = 0;
    for (long long i = 0; i < n_points; i++) {
        const double s = s_points[i];
        while (j + 1 < n_nodes - 1 && nodes[7 * (j + 1)] <= s)
            j += 1;
        const double *node = nodes + 7 * j;
        const double s0 = node[0];
        double Tx = node[1], Ty = node[2], Tz = node[3], rx = node[4], ry = node[5], rz = node[6];
        const double ds = s - s0;
        if (i == n_points - 1) {
            const double *last = nodes + 7 * (n_nodes - 1);
            Tx = last[1];
            Ty = last[2];
            Tz = last[3];
            rx = last[4];
            ry = last[5];
            rz = last[6];
        } else if (ds > 0.0) {
            piece_prob[P_L] = ds;
            piece_prob[P_H_MAX] = ds;
            piece_prob[P_VX] = prob[P_VX] + s0 * prob[P_GX];
            piece_prob[P_VY] = prob[P_VY] + s0 * prob[P_GY];
            piece_prob[P_VZ] = prob[P_VZ] + s0 * prob[P_GZ];
            if (tethersim_cable_integrate(piece_prob, max_steps, Tx, Ty, Tz, piece, 0) < 0)
                return -1;
            Tx = piece[0];
            Ty = piece[1];
            Tz = piece[2];
            rx = rx + piece[3];
            ry = ry + piece[4];
            rz = rz + piece[5];
        }
        double *o = out + 6 * i;
        o[0] = Tx;
        o[1] = Ty;
        o[2] = Tz;
        o[3] = rx;
        o[4] = ry;
        o[5] = rz;
    }
    return 0;
}

/* ---------------------------------------------------------------------------------------------
 * Forward sensitivities of the shooting map (cable.py _tangent_python, operation for operation).
 * A dual number carries a value, computed exactly as tethersim_cable_integrate computes it, and nt
 * tangents, each by the chain rule in the order cable.py writes it (cable.py's _d* helpers; the comment
 * above _dual says why branches go by the value and where a square root's tangent is 0). */
#define TANGENTS_MAX 8

/* The tangent section is written once, at the end of this file (after #else), and compiled three times: this
 * file includes itself with TANGENT_PASS = 4, 6 and 8 lanes. GCC lowers a vector operation of 8 lanes to twice
 * the packed instructions of one of 4, so a pass costs about its lanes, plus the value part once: up to 4 seeds
 * (the stiffness alone, multiple shooting's sweeps) take a pass of 4; 5 or 6 (the stiffness and damping with
 * relative drag, the main job's every step) one of 6, a vector of 4 lanes and one of 2 (there are no vectors
 * of 6: 3 packed instructions per operation on SSE2 instead of the 4 of a pass of 8, whose last 2 lanes were
 * zeros); 7 or 8 one of 8. All give the same bits per seed: each lane's arithmetic is its own, and the value
 * part is the same operations. */
#define TANGENT_PASS 4
#define TANGENT_SUFFIX 4
#include "cable_kernel.c"
#undef TANGENT_PASS
#undef TANGENT_SUFFIX
#define TANGENT_PASS 6
#define TANGENT_SUFFIX 6
#include "cable_kernel.c"
#undef TANGENT_PASS
#undef TANGENT_SUFFIX
#define TANGENT_PASS 8
#define TANGENT_SUFFIX 8
#include "cable_kernel.c"
#undef TANGENT_PASS
#undef TANGENT_SUFFIX

/* On x86-64 the passes of 4 and 6 lanes are compiled a second time for AVX2 (a vector of 4 lanes in one register
 * instead of two), chosen at run time where the processor has it: measured on the 6 lanes of the main job's
 * stiffness and damping, 101 -> 63 us per tangent integration of the default cable (the pass of 8 gained nothing
 * and is compiled once). The whole section is compiled for AVX2 (the pragmas), not only the pass: with the
 * attribute on the pass alone, its always-inlined helpers kept the baseline's code, 71 us. The lanes' IEEE
 * operations are the same (no FMA: AVX2 does not enable it, and -ffp-contract=off forbids contraction anyway), so
 * the bits are the same; tests/test_cable_kernel.py compares both variants with the Python reference
 * (tethersim_cable_tangent_isa chooses one). */
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define TANGENT_HAS_AVX2 1
#if defined(__clang__)
#pragma clang attribute push(__attribute__((target("avx2"))), apply_to = function)
#else
#pragma GCC push_options
#pragma GCC target("avx2")
#endif
#define TANGENT_PASS 4
#define TANGENT_SUFFIX 4_avx2
#include "cable_kernel.c"
#undef TANGENT_PASS
#undef TANGENT_SUFFIX
#define TANGENT_PASS 6
#define TANGENT_SUFFIX 6_avx2
#include "cable_kernel.c"
#undef TANGENT_PASS
#undef TANGENT_SUFFIX
#if defined(__clang__)
#pragma clang attribute pop
#else
#pragma GCC pop_options
#endif
#else
#define TANGENT_HAS_AVX2 0
#endif

/* the tangent passes in use: -1 not chosen yet, 0 the baseline instructions, 1 AVX2 */
static int tangent_isa = -1;

/* Choose the tangent passes' instructions: request 0 the baseline, 1 AVX2 where the processor has it (else the
 * baseline), -1 keep the choice (made on first use: AVX2 where available). Returns the one in use (0 or 1). */
__attribute__((visibility("default"))) int tethersim_cable_tangent_isa(int request)
{
    int available = 0;
#if TANGENT_HAS_AVX2
    __builtin_cpu_init();
    available = __builtin_cpu_supports("avx2") ? 1 : 0;
#endif
    if (request == 0 || request == 1)
        tangent_isa = request && available;
    else if (tangent_isa < 0)
        tangent_isa = available;
    return tangent_isa;
}

/* tethersim_cable_integrate with forward sensitivities (cable.py _tangent_python). seeds: nt <= TANGENTS_MAX
 * directions of 9 doubles (dT(0) x y z, dV x y z, dG x y z). out: T(L) x y z, r(L) x y z, then the 6 x nt
 * derivatives (row by row: the row of T(L) x, ..., r(L) z, each nt doubles), then the s reached. Returns
 * the steps, -1 like tethersim_cable_integrate, or -2 for nt outside 1 ... TANGENTS_MAX. */
__attribute__((visibility("default"))) long long tethersim_cable_tangent(
    const double *prob, long long max_steps, double T0x, double T0y, double T0z, long long n_tangents,
    const double *seeds, double *out)
{
    if (n_tangents < 1 || n_tangents > TANGENTS_MAX)
        return -2;
    if (tangent_isa < 0)
        tethersim_cable_tangent_isa(-1);
#if TANGENT_HAS_AVX2
    if (tangent_isa == 1) {
        if (n_tangents <= 4)
            return tangent_pass_4_avx2(prob, max_steps, T0x, T0y, T0z, n_tangents, seeds, out);
        if (n_tangents <= 6)
            return tangent_pass_6_avx2(prob, max_steps, T0x, T0y, T0z, n_tangents, seeds, out);
    }
#endif
    if (n_tangents <= 4)
        return tangent_pass_4(prob, max_steps, T0x, T0y, T0z, n_tangents, seeds, out);
    if (n_tangents <= 6)
        return tangent_pass_6(prob, max_steps, T0x, T0y, T0z, n_tangents, seeds, out);
    return tangent_pass_8(prob, max_steps, T0x, T0y, T0z, n_tangents, seeds, out);
}

/* ---------------------------------------------------------------------------------------------
 * The Broyden iterations of a shooting solve (cable.py CableSolver._newton while it has an inverse
 * Jacobian, with _evaluate, _line_search with full = False, _broyden and _final_correction), operation for
 * operation, so that a warm solve makes one call instead of a Python loop around each integration. It
 * stops where the Python loop would take a fresh finite-difference Jacobian (that path, and its 3x3
 * inversion by numpy, stays in Python) and hands its state back. */
enum {
    NEWTON_CONVERGED = 0,   /* state holds the result (T0, TL, R, Jinv, iterations) */
    NEWTON_FRESH = 1,       /* a fresh Jacobian is needed: state holds T0, TL, R, |R| and the next iteration */
    NEWTON_APPROACH = 2,    /* the miss is above position_tolerance after approach_iterations (T0, |R|) */
    NEWTON_MAX_ITERATIONS = 3, /* max_iterations without convergence (T0, |R|) */
    NEWTON_BUDGET = 4,      /* the integration budget is used up */
    NEWTON_STEP_LIMIT = 5   /* an integration exceeded max_steps (its T0 and the s reached) */
};

/* the state array: T0 (0-2), TL (3-5), R (6-8), |R| (9), Jinv by rows (10-18), iteration (19), s (20), and 1 where
 * T0 (converged, or handed back for a fresh Jacobian) was integrated by a tangent integration, whose derivatives are
 * then in tangent_out (21) */
enum { S_T0 = 0, S_TL = 3, S_R = 6, S_RNORM = 9, S_JINV = 10, S_IT = 19, S_S = 20, S_TANGENT = 21, S_COUNT = 22 };
/* the settings array: position_tolerance, force_tolerance, L, ROUNDOFF_MISS_FRACTION, LINE_SEARCH_ARMIJO,
 * BROYDEN_MIN_REDUCTION, FINAL_TRIAL_FACTOR (cable.py passes its own values) */
enum { C_PTOL, C_FTOL, C_L, C_ROUNDOFF, C_ARMIJO, C_BROYDEN_MIN, C_FINAL_TRIAL, C_COUNT };

static double dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static double norm3(const double *a)
{
    return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}

/* _evaluate: T(L) and the miss r(L) - D from T(0); counts against the budget first. Returns 0, NEWTON_BUDGET or
 * NEWTON_STEP_LIMIT (then *s is the s reached). */
static int evaluate(const double *prob, long long max_steps, const double *D, const double *T0, long long *budget,
                    int budgeted, double *TL, double *R, double *s)
{
    if (budgeted) {
        *budget -= 1;
        if (*budget < 0)
            return NEWTON_BUDGET;
    }
    double out[7];
    if (tethersim_cable_integrate(prob, max_steps, T0[0], T0[1], T0[2], out, 0) < 0) {
        *s = out[6];
        return NEWTON_STEP_LIMIT;
    }
    for (int i = 0; i < 3; i++) {
        TL[i] = out[i];
        R[i] = out[3 + i] - D[i];
    }
    return 0;
}

/* evaluate as a tangent integration along n_tangents seeds (tethersim_cable_tangent: T(L) and r(L) are the plain
 * integration's bits), its 6 x n_tangents derivatives into out + 6 (out: 7 + 6 n_tangents doubles); counts against
 * the budget as one integration, as evaluate does */
static int evaluate_tangent(const double *prob, long long max_steps, const double *D, const double *T0,
                            long long *budget, int budgeted, long long n_tangents, const double *seeds, double *out,
                            double *TL, double *R, double *s)
{
    if (budgeted) {
        *budget -= 1;
        if (*budget < 0)
            return NEWTON_BUDGET;
    }
    if (tethersim_cable_tangent(prob, max_steps, T0[0], T0[1], T0[2], n_tangents, seeds, out) < 0) {
        *s = out[6 + 6 * n_tangents];
        return NEWTON_STEP_LIMIT;
    }
    for (int i = 0; i < 3; i++) {
        TL[i] = out[i];
        R[i] = out[3 + i] - D[i];
    }
    return 0;
}

/* _broyden: the updated inverse in J (returns 1), or 0 (J unchanged) when the update is not finite */
static int broyden(double *J, const double *dx, const double *dR)
{
    double u[3], row[3], w[3], updated[9];
    for (int i = 0; i < 3; i++)
        u[i] = dot3(J + 3 * i, dR);
    double denom = dot3(dx, u);
    if (denom == 0.0 || !isfinite(denom))
        return 0;
    for (int j = 0; j < 3; j++)   /* _vecmat: ((dx0 J0) + dx1 J1) + dx2 J2 */
        row[j] = (dx[0] * J[j] + dx[1] * J[3 + j]) + dx[2] * J[6 + j];
    for (int i = 0; i < 3; i++)
        w[i] = dx[i] - u[i];
    double total = 0.0;
    for (int i = 0; i < 3; i++) {
        double k = w[i] / denom;
        for (int j = 0; j < 3; j++)
            updated[3 * i + j] = J[3 * i + j] + k * row[j];
        total += (updated[3 * i] + updated[3 * i + 1]) + updated[3 * i + 2];   /* _all_finite */
    }
    if (!isfinite(total))
        return 0;
    for (int k = 0; k < 9; k++)
        J[k] = updated[k];
    return 1;
}

__attribute__((visibility("default"))) long long tethersim_cable_broyden(
    const double *prob, long long max_steps, const double *D, const double *settings, long long max_iterations,
    long long approach_iterations, long long *budget, long long budgeted, double *state, long long n_tangents,
    const double *seeds, double *tangent_out)
{
    double *T0 = state + S_T0, *TL = state + S_TL, *R = state + S_R, *J = state + S_JINV;
    const double ptol = settings[C_PTOL], ftol = settings[C_FTOL], L = settings[C_L];
    /* with seeds: tangent_out holds the derivatives at T0 where have_rows (its integration was the tangent one), a
     * tangent integration at another point goes to trial_out first */
    double trial_out[7 + 6 * TANGENTS_MAX];
    int have_rows = 0;
    state[S_TANGENT] = 0.0;
    if (n_tangents < 0 || n_tangents > TANGENTS_MAX)
        n_tangents = 0;
    int status = evaluate(prob, max_steps, D, T0, budget, (int)budgeted, TL, R, state + S_S);
    if (status)
        return status;
    double rnorm = norm3(R);
    state[S_RNORM] = rnorm;
    for (long long it = 1; it <= max_iterations; it++) {
        state[S_IT] = (double)it;
        if (approach_iterations >= 0 && it > approach_iterations && rnorm > ptol)
            return NEWTON_APPROACH;
        double step[3];
        for (int i = 0; i < 3; i++)
            step[i] = -1.0 * dot3(J + 3 * i, R);   /* _scale(-1.0, _matvec(Jinv, R)) */
        double step_norm = norm3(step);
        int final_trial = 0;
        if (rnorm <= ptol) {
            double floor = settings[C_ROUNDOFF] * L * sqrt((dot3(J, J) + dot3(J + 3, J + 3)) + dot3(J + 6, J + 6));
            double threshold = ftol * norm3(T0) + floor;
            if (step_norm <= threshold) {   /* _final_correction */
                if (step_norm > floor) {
                    double T0c[3], TLc[3], Rc[3];
                    for (int i = 0; i < 3; i++)
                        T0c[i] = T0[i] + step[i];
                    /* the verifying integration: with seeds (a caller that will read the linearisation at the
                     * result) a tangent pass, which gives the same T(L) and r(L) and the derivatives besides */
                    if (n_tangents > 0)
                        status = evaluate_tangent(prob, max_steps, D, T0c, budget, (int)budgeted, n_tangents, seeds,
                                                  trial_out, TLc, Rc, state + S_S);
                    else
                        status = evaluate(prob, max_steps, D, T0c, budget, (int)budgeted, TLc, Rc, state + S_S);
                    if (status) {
                        for (int i = 0; i < 3; i++)
                            T0[i] = T0c[i];
                        return status;
                    }
                    if (norm3(Rc) <= rnorm) {
                        for (int i = 0; i < 3; i++) {
                            T0[i] = T0c[i];
                            TL[i] = TLc[i];
                            R[i] = Rc[i];
                        }
                        state[S_RNORM] = norm3(Rc);
                        if (n_tangents > 0) {
                            for (int i = 0; i < 7 + 6 * n_tangents; i++)
                                tangent_out[i] = trial_out[i];
                            state[S_TANGENT] = 1.0;
                        }
                        return NEWTON_CONVERGED;
                    }
                }
                state[S_IT] = (double)(it - 1);
                state[S_TANGENT] = have_rows ? 1.0 : 0.0;
                return NEWTON_CONVERGED;
            }
            final_trial = n_tangents > 0 && step_norm <= settings[C_FINAL_TRIAL] * threshold;
        }
        /* _line_search with a Broyden inverse (full = False): two tries */
        double alpha = 1.0, T0n[3], TLn[3], Rn[3], rn = 0.0;
        int found = 0, trial_rows = 0;
        for (int k = 0; k < 2; k++) {
            for (int i = 0; i < 3; i++)
                T0n[i] = T0[i] + alpha * step[i];
            trial_rows = final_trial && k == 0;   /* the full step near convergence: likely the solution */
            if (trial_rows)
                status = evaluate_tangent(prob, max_steps, D, T0n, budget, (int)budgeted, n_tangents, seeds,
                                          trial_out, TLn, Rn, state + S_S);
            else
                status = evaluate(prob, max_steps, D, T0n, budget, (int)budgeted, TLn, Rn, state + S_S);
            if (status) {
                for (int i = 0; i < 3; i++)
                    T0[i] = T0n[i];
                return status;
            }
            rn = norm3(Rn);
            if (rn <= (1.0 - settings[C_ARMIJO] * alpha) * rnorm || rn == 0.0) {
                found = 1;
                break;
            }
            alpha *= 0.5;
        }
        if (!found) {   /* no decrease: a fresh Jacobian at the next iteration, the state unchanged */
            state[S_IT] = (double)(it + 1);
            state[S_TANGENT] = have_rows ? 1.0 : 0.0;
            return NEWTON_FRESH;
        }
        double dx[3], dR[3];
        for (int i = 0; i < 3; i++) {
            dx[i] = alpha * step[i];
            dR[i] = Rn[i] - R[i];
        }
        int kept = broyden(J, dx, dR) && !(rn > settings[C_BROYDEN_MIN] * rnorm);
        for (int i = 0; i < 3; i++) {
            T0[i] = T0n[i];
            TL[i] = TLn[i];
            R[i] = Rn[i];
        }
        if (trial_rows)
            for (int i = 0; i < 7 + 6 * n_tangents; i++)
                tangent_out[i] = trial_out[i];
        have_rows = trial_rows;
        rnorm = rn;
        state[S_RNORM] = rnorm;
        if (!kept) {   /* the update was not finite, or progress was slow: a fresh Jacobian next */
            state[S_IT] = (double)(it + 1);
            state[S_TANGENT] = have_rows ? 1.0 : 0.0;
            return NEWTON_FRESH;
        }
    }
    state[S_IT] = (double)(max_iterations + 1);
    return NEWTON_MAX_ITERATIONS;
}

#else   /* TANGENT_PASS: the tangent section */

/* ---------------------------------------------------------------------------------------------
 * The tangent section (see "Forward sensitivities" above), once per TANGENT_PASS lanes and instruction set: every
 * name it defines gets the suffix _<TANGENT_SUFFIX> (4, 6, 8, 4_avx2, 6_avx2) through these macros, so the passes
 * are separate sets of functions (the AVX2 ones, helpers included, compiled for AVX2 by the pragmas around their
 * inclusion). */
#define TANGENT_PASTE(name, suffix) name##_##suffix
#define TANGENT_NAME(name, suffix) TANGENT_PASTE(name, suffix)
#define Tangents TANGENT_NAME(Tangents, TANGENT_SUFFIX)
#define Dual TANGENT_NAME(Dual, TANGENT_SUFFIX)
#define splat TANGENT_NAME(splat, TANGENT_SUFFIX)
#define tzero TANGENT_NAME(tzero, TANGENT_SUFFIX)
#define tadd TANGENT_NAME(tadd, TANGENT_SUFFIX)
#define tsub TANGENT_NAME(tsub, TANGENT_SUFFIX)
#define tmul TANGENT_NAME(tmul, TANGENT_SUFFIX)
#define tdiv TANGENT_NAME(tdiv, TANGENT_SUFFIX)
#define tneg TANGENT_NAME(tneg, TANGENT_SUFFIX)
#define tlane TANGENT_NAME(tlane, TANGENT_SUFFIX)
#define tset TANGENT_NAME(tset, TANGENT_SUFFIX)
#define dconst TANGENT_NAME(dconst, TANGENT_SUFFIX)
#define dadd TANGENT_NAME(dadd, TANGENT_SUFFIX)
#define dsub TANGENT_NAME(dsub, TANGENT_SUFFIX)
#define dmul TANGENT_NAME(dmul, TANGENT_SUFFIX)
#define dscale TANGENT_NAME(dscale, TANGENT_SUFFIX)
#define dshift TANGENT_NAME(dshift, TANGENT_SUFFIX)
#define drsub TANGENT_NAME(drsub, TANGENT_SUFFIX)
#define ddivc TANGENT_NAME(ddivc, TANGENT_SUFFIX)
#define ddiv TANGENT_NAME(ddiv, TANGENT_SUFFIX)
#define dinverse TANGENT_NAME(dinverse, TANGENT_SUFFIX)
#define dsqrt TANGENT_NAME(dsqrt, TANGENT_SUFFIX)
#define dlog1p TANGENT_NAME(dlog1p, TANGENT_SUFFIX)
#define dasinh TANGENT_NAME(dasinh, TANGENT_SUFFIX)
#define dabs TANGENT_NAME(dabs, TANGENT_SUFFIX)
#define ddot TANGENT_NAME(ddot, TANGENT_SUFFIX)
#define dload TANGENT_NAME(dload, TANGENT_SUFFIX)
#define dconstant_load_position TANGENT_NAME(dconstant_load_position, TANGENT_SUFFIX)
#define dvelocity TANGENT_NAME(dvelocity, TANGENT_SUFFIX)
#define dcombine TANGENT_NAME(dcombine, TANGENT_SUFFIX)
#define dadvance TANGENT_NAME(dadvance, TANGENT_SUFFIX)
#define tangent_pass TANGENT_NAME(tangent_pass, TANGENT_SUFFIX)

/* the tangents as one GCC/Clang vector: each element's arithmetic is the IEEE operation on that element
 * (no contraction under -ffp-contract=off), so the bits are those of an element-by-element loop; the
 * vector only lets the compiler use packed instructions */
#define TANGENT_LANES TANGENT_PASS
#if TANGENT_LANES == 6
/* 6 lanes: a vector of 4 and one of 2, each operation on both */
typedef double TangentsLow __attribute__((vector_size(4 * sizeof(double))));
typedef double TangentsHigh __attribute__((vector_size(2 * sizeof(double))));
typedef struct {
    TangentsLow lo;
    TangentsHigh hi;
} Tangents;
#define TANGENTS_APPLY(a, b, op) ((Tangents){(a).lo op (b).lo, (a).hi op (b).hi})
#else
typedef double Tangents __attribute__((vector_size(TANGENT_LANES * sizeof(double))));
#define TANGENTS_APPLY(a, b, op) ((a) op (b))
#endif
typedef struct {
    double v;
    Tangents d;
} Dual;

/* The lane operations: the IEEE operation on each lane. */
static inline __attribute__((always_inline)) Tangents tadd(Tangents a, Tangents b)
{
    return TANGENTS_APPLY(a, b, +);
}

static inline __attribute__((always_inline)) Tangents tsub(Tangents a, Tangents b)
{
    return TANGENTS_APPLY(a, b, -);
}

static inline __attribute__((always_inline)) Tangents tmul(Tangents a, Tangents b)
{
    return TANGENTS_APPLY(a, b, *);
}

static inline __attribute__((always_inline)) Tangents tdiv(Tangents a, Tangents b)
{
    return TANGENTS_APPLY(a, b, /);
}

/* a scalar in every lane. Written out, a scalar-vector operation (c * a.d) made GCC 12 at -O2 broadcast the
 * scalar through the stack (a scalar store, then a vector load: a store-forwarding stall per operation);
 * through this the broadcast stays in registers and the tangent integration took half the time. The
 * arithmetic, and so the bits, are the same: s - 0 is s for every double, -0 included. */
static inline __attribute__((always_inline)) Tangents splat(double s)
{
#if TANGENT_LANES == 6
    return (Tangents){s - (TangentsLow){0.0}, s - (TangentsHigh){0.0}};
#else
    return s - (Tangents){0.0};
#endif
}

static inline __attribute__((always_inline)) Tangents tzero(void)
{
#if TANGENT_LANES == 6
    return (Tangents){(TangentsLow){0.0}, (TangentsHigh){0.0}};
#else
    return (Tangents){0.0};
#endif
}

static inline __attribute__((always_inline)) Tangents tneg(Tangents a)
{
#if TANGENT_LANES == 6
    return (Tangents){-a.lo, -a.hi};
#else
    return -a;
#endif
}

/* lane k of t, and setting it */
static inline __attribute__((always_inline)) double tlane(Tangents t, int k)
{
#if TANGENT_LANES == 6
    return k < 4 ? t.lo[k] : t.hi[k - 4];
#else
    return t[k];
#endif
}

static inline __attribute__((always_inline)) void tset(Tangents *t, int k, double value)
{
#if TANGENT_LANES == 6
    if (k < 4)
        t->lo[k] = value;
    else
        t->hi[k - 4] = value;
#else
    (*t)[k] = value;
#endif
}

static inline __attribute__((always_inline)) Dual dconst(double v)
{
    Dual r;
    r.v = v;
    r.d = tzero();
    return r;
}

static inline __attribute__((always_inline)) Dual dadd(Dual a, Dual b)
{
    Dual r;
    r.v = a.v + b.v;
    r.d = tadd(a.d, b.d);
    return r;
}

static inline __attribute__((always_inline)) Dual dsub(Dual a, Dual b)
{
    Dual r;
    r.v = a.v - b.v;
    r.d = tsub(a.d, b.d);
    return r;
}

static inline __attribute__((always_inline)) Dual dmul(Dual a, Dual b)
{
    Dual r;
    r.v = a.v * b.v;
    r.d = tadd(tmul(a.d, splat(b.v)), tmul(splat(a.v), b.d));
    return r;
}

/* c a, c + a, c - a, a / c for a constant c */
static inline __attribute__((always_inline)) Dual dscale(double c, Dual a)
{
    Dual r;
    r.v = c * a.v;
    r.d = tmul(splat(c), a.d);
    return r;
}

static inline __attribute__((always_inline)) Dual dshift(double c, Dual a)
{
    Dual r;
    r.v = c + a.v;
    r.d = a.d;
    return r;
}

static inline __attribute__((always_inline)) Dual drsub(double c, Dual a)
{
    Dual r;
    r.v = c - a.v;
    r.d = tneg(a.d);
    return r;
}

static inline __attribute__((always_inline)) Dual ddivc(Dual a, double c)
{
    Dual r;
    r.v = a.v / c;
    r.d = tdiv(a.d, splat(c));
    return r;
}

static inline __attribute__((always_inline)) Dual ddiv(Dual a, Dual b)
{
    Dual r;
    r.v = a.v / b.v;
    r.d = tdiv(tsub(a.d, tmul(splat(r.v), b.d)), splat(b.v));
    return r;
}

/* 1 / a if a > TENSION_FLOOR else 0 */
static inline __attribute__((always_inline)) Dual dinverse(Dual a)
{
    if (!(a.v > TENSION_FLOOR))
        return dconst(0.0);
    Dual r;
    r.v = 1.0 / a.v;
    r.d = tdiv(tneg(tmul(splat(r.v), a.d)), splat(a.v));
    return r;
}

static inline __attribute__((always_inline)) Dual dsqrt(Dual a)
{
    Dual r;
    r.v = sqrt(a.v);
    double c = r.v > 0.0 ? 0.5 / r.v : 0.0;
    r.d = tmul(a.d, splat(c));
    return r;
}

static inline __attribute__((always_inline)) Dual dlog1p(Dual a)
{
    Dual r;
    double c = 1.0 / (1.0 + a.v);
    r.v = log1p(a.v);
    r.d = tmul(a.d, splat(c));
    return r;
}

static inline __attribute__((always_inline)) Dual dasinh(Dual a)
{
    Dual r;
    double c = 1.0 / sqrt(1.0 + a.v * a.v);
    r.v = asinh(a.v);
    r.d = tmul(a.d, splat(c));
    return r;
}

static inline __attribute__((always_inline)) Dual dabs(Dual a)
{
    Dual r;
    r.v = fabs(a.v);
    r.d = a.v > 0.0 ? a.d : (a.v < 0.0 ? tneg(a.d) : tzero());
    return r;
}

static inline __attribute__((always_inline)) Dual ddot(const Dual *a, const Dual *b)
{
    return dadd(dadd(dmul(a[0], b[0]), dmul(a[1], b[1])), dmul(a[2], b[2]));
}

/* f (3 duals) and |T| of load() as duals; V: the water velocity there (3 duals) */
static inline __attribute__((always_inline)) Dual dload(const Dual *T, const Dual *V, double w, double cn, double ct,
                                                      Dual *f)
{
    Dual n = dsqrt(ddot(T, T));
    Dual m = dinverse(n);
    Dual t[3], nv[3];
    for (int i = 0; i < 3; i++)
        t[i] = dmul(T[i], m);
    Dual vt = ddot(V, t);
    for (int i = 0; i < 3; i++)
        nv[i] = dsub(V[i], dmul(vt, t[i]));
    Dual an = dscale(cn, dsqrt(ddot(nv, nv)));
    Dual at = dmul(dscale(ct, dabs(vt)), vt);
    f[0] = dadd(dmul(an, nv[0]), dmul(at, t[0]));
    f[1] = dadd(dmul(an, nv[1]), dmul(at, t[1]));
    f[2] = dadd(dshift(w, dmul(an, nv[2])), dmul(at, t[2]));
    return n;
}

/* constant_load_position as duals: the displacement d (3 duals) over h under the constant load F */
static inline __attribute__((always_inline)) void dconstant_load_position(const Dual *T, const Dual *F, Dual h,
                                                                         double iEA, Dual *d)
{
    Dual fn = dsqrt(ddot(F, F));
    Dual e[3], P[3];
    if (fn.v < TENSION_FLOOR) {
        e[0] = dconst(0.0);
        e[1] = dconst(0.0);
        e[2] = dconst(1.0);
        fn = dconst(TENSION_FLOOR);
    } else {
        for (int i = 0; i < 3; i++)
            e[i] = ddiv(F[i], fn);
    }
    Dual u0 = ddot(T, e);
    for (int i = 0; i < 3; i++)
        P[i] = dsub(T[i], dmul(u0, e[i]));
    Dual p2 = ddot(P, P);
    Dual u1 = dsub(u0, dmul(fn, h));
    Dual n0 = dsqrt(dadd(p2, dmul(u0, u0)));
    Dual n1 = dsqrt(dadd(p2, dmul(u1, u1)));
    Dual q = n0.v + n1.v > 0.0 ? ddiv(dadd(u0, u1), dadd(n0, n1)) : dconst(0.0);
    Dual a;
    if (p2.v == 0.0) {
        a = dconst(0.0);
    } else if (u0.v >= 0.0 && u1.v >= 0.0) {
        a = ddiv(dlog1p(ddiv(dmul(dmul(fn, h), dshift(1.0, q)), dadd(u1, n1))), fn);
    } else if (u0.v <= 0.0 && u1.v <= 0.0) {
        a = ddiv(dlog1p(ddiv(dmul(dmul(fn, h), drsub(1.0, q)), dsub(n0, u0))), fn);
    } else {
        Dual p = dsqrt(p2);
        a = ddiv(dsub(dasinh(ddiv(u0, p)), dasinh(ddiv(u1, p))), fn);
    }
    Dual b = dmul(h, q);
    Dual el = dscale(iEA, h);
    Dual hh = dscale(0.5, h);
    for (int i = 0; i < 3; i++)
        d[i] = dadd(dadd(dmul(P[i], a), dmul(e[i], b)), dmul(el, dsub(T[i], dmul(F[i], hh))));
}

/* the water velocity V0 + s G at s (cable.py _dvelocity): ungraded, its value is V0 itself */
static inline __attribute__((always_inline)) void dvelocity(const Dual *V0, const Dual *G, Dual s, int graded, Dual *V)
{
    for (int i = 0; i < 3; i++) {
        V[i] = dadd(V0[i], dmul(s, G[i]));
        if (!graded)
            V[i].v = V0[i].v;
    }
}

/* the sum of a_j k_j over the listed stages, in the order listed (cable.py _tangent_python's combine()) */
static inline __attribute__((always_inline)) void dcombine(Dual (*k)[3], int count, const int *stage,
                                                         const double *a, Dual *acc)
{
    for (int c = 0; c < 3; c++) {
        acc[c] = dscale(a[0], k[stage[0]][c]);
        for (int j = 1; j < count; j++)
            acc[c] = dadd(acc[c], dscale(a[j], k[stage[j]][c]));
    }
}

/* advance() of tethersim_cable_integrate as duals (cable.py _tangent_python's advance()): Tb, kb, |Tb|, the
 * position increment d and the water velocity at the step's end Ve */
static inline __attribute__((always_inline)) void dadvance(const Dual *V0, const Dual *G, int graded, double w,
                                                         double cn, double ct, double iEA, const Dual *T,
                                                         const Dual *k1, Dual s, Dual h, Dual *Tb, Dual *kb,
                                                         Dual *nb, Dual *d, Dual *Ve)
{
    static const int st2[] = {1}, st3[] = {2}, st4[] = {1, 2, 3}, st5[] = {1, 2, 3, 4}, st6[] = {2, 3, 4, 5};
    static const int st7[] = {1, 2, 3, 4, 6};
    static const double a2[] = {B6_A21}, a3[] = {B6_A32}, a4[] = {B6_A41, B6_A42, B6_A43};
    static const double a5[] = {B6_A51, B6_A52, B6_A53, B6_A54}, a6[] = {B6_A62, B6_A63, B6_A64, B6_A65};
    static const double a7[] = {B6_A71, B6_A72, B6_A73, B6_A74, B6_A76};
    const int *stages[8] = {0, 0, st2, st3, st4, st5, st6, st7};
    const double *coefficients[8] = {0, 0, a2, a3, a4, a5, a6, a7};
    const int counts[8] = {0, 0, 1, 1, 3, 4, 4, 5};
    Dual V1[3], V2[3], Vm[3];
    dvelocity(V0, G, dadd(s, dscale(B6_C13, h)), graded, V1);
    dvelocity(V0, G, dadd(s, dscale(B6_C23, h)), graded, V2);
    dvelocity(V0, G, dadd(s, dscale(0.5, h)), graded, Vm);
    dvelocity(V0, G, dadd(s, h), graded, Ve);
    const Dual *Vstage[8] = {0, 0, V1, V2, V1, Vm, Vm, Ve};
    Dual k[8][3], Y[8][3], n[8], a[3];
    for (int c = 0; c < 3; c++)
        k[1][c] = k1[c];
    for (int i = 2; i <= 7; i++) {
        dcombine(k, counts[i], stages[i], coefficients[i], a);
        for (int c = 0; c < 3; c++)
            Y[i][c] = dsub(T[c], dmul(h, a[c]));
        n[i] = dload(Y[i], Vstage[i], w, cn, ct, k[i]);
    }
    Dual F[3], S1[3], S2[3], M[3];
    for (int c = 0; c < 3; c++)
        F[c] = dadd(dadd(dscale(B6_B1, dadd(k[1][c], k[7][c])), dscale(B6_B3, dadd(k[3][c], k[4][c]))),
                    dscale(B6_B5, dadd(k[5][c], k[6][c])));
    for (int c = 0; c < 3; c++)
        Tb[c] = dsub(T[c], dmul(h, F[c]));
    *nb = dload(Tb, Ve, w, cn, ct, kb);
    dconstant_load_position(T, F, h, iEA, d);
    Dual h1 = dscale(B6_C13, h), h2 = dscale(B6_C23, h), hm = dscale(0.5, h);
    for (int c = 0; c < 3; c++) {
        S1[c] = dsub(T[c], dmul(h1, F[c]));
        S2[c] = dsub(T[c], dmul(h2, F[c]));
        M[c] = dsub(T[c], dmul(hm, F[c]));
    }
    Dual g1 = dshift(iEA, dinverse(dsqrt(ddot(S1, S1))));
    Dual g2 = dshift(iEA, dinverse(dsqrt(ddot(S2, S2))));
    Dual gm = dscale(2.0, dshift(iEA, dinverse(dsqrt(ddot(M, M)))));
    Dual c3 = dshift(iEA, dinverse(n[3])), c4 = dshift(iEA, dinverse(n[4])), c5 = dshift(iEA, dinverse(n[5]));
    Dual c6 = dshift(iEA, dinverse(n[6])), c7 = dshift(iEA, dinverse(n[7])), cb = dshift(iEA, dinverse(*nb));
    for (int c = 0; c < 3; c++) {
        Dual q3 = dscale(B6_B3, dsub(dmul(c3, Y[3][c]), dmul(g2, S2[c])));
        Dual q4 = dscale(B6_B3, dsub(dmul(c4, Y[4][c]), dmul(g1, S1[c])));
        Dual q5 = dscale(B6_B5, dsub(dadd(dmul(c5, Y[5][c]), dmul(c6, Y[6][c])), dmul(gm, M[c])));
        Dual q7 = dscale(B6_B1, dsub(dmul(c7, Y[7][c]), dmul(cb, Tb[c])));
        d[c] = dadd(d[c], dmul(h, dadd(dadd(dadd(q3, q4), q5), q7)));
    }
}

/* tethersim_cable_tangent's pass of TANGENT_LANES lanes, for 1 <= n_tangents <= TANGENT_LANES */
static long long tangent_pass(const double *prob, long long max_steps, double T0x, double T0y, double T0z,
                              long long n_tangents, const double *seeds, double *out)
{
    const int nt = (int)n_tangents;
    const double L = prob[P_L], w = prob[P_W], cn = prob[P_CN], ct = prob[P_CT], iEA = prob[P_IEA];
    const double T0[3] = {T0x, T0y, T0z};
    Dual T[3], V0[3], G[3];
    for (int i = 0; i < 3; i++) {
        T[i].v = T0[i];
        V0[i].v = prob[P_VX + i];
        G[i].v = prob[P_GX + i];
        for (int k = 0; k < TANGENT_LANES; k++) {   /* all lanes are carried, those beyond nt as 0 */
            tset(&T[i].d, k, k < nt ? seeds[9 * k + i] : 0.0);
            tset(&V0[i].d, k, k < nt ? seeds[9 * k + 3 + i] : 0.0);
            tset(&G[i].d, k, k < nt ? seeds[9 * k + 6 + i] : 0.0);
        }
    }
    const Dual g2 = ddot(G, G);
    const int graded = g2.v > 0.0;
    const int tangential = ct > 0.0;
    const Dual zero = dconst(0.0);
    Dual g_norm = zero, inv_g = zero, s_min = zero, h_floor = zero, h_graded = zero;
    if (graded) {
        g_norm = dsqrt(g2);
        inv_g = ddiv(dconst(1.0), g_norm);
        s_min = dscale(-1.0, ddiv(ddot(V0, G), g2));
        h_floor = dconst(VELOCITY_STEP_FLOOR * prob[P_LS]);
        h_graded = dconst(GRADED_STEP_FRACTION * prob[P_LS]);
    }
    const double inv_hmax = 1.0 / prob[P_H_MAX], inv_turn = 1.0 / prob[P_TURN];
    Dual speed = dsqrt(ddot(V0, V0));
    Dual aligned_floor = speed;
    if (graded) {
        Dual VL[3];
        for (int i = 0; i < 3; i++)
            VL[i] = dadd(V0[i], dscale(L, G[i]));
        Dual speed_far = dsqrt(ddot(VL, VL));
        if (speed_far.v > aligned_floor.v)
            aligned_floor = speed_far;
    }
    aligned_floor = dscale(ALIGNED_FLOOR, aligned_floor);
    const double inv_tension_floor = 1.0 / (TENSION_STEP_FLOOR * prob[P_LS]);
    const double inv_eps = 1.0 / prob[P_LOAD_CHANGE];
    const double inv_sensitivity = inv_turn / SENSITIVITY_TURN_FACTOR;
    Dual s = zero, r[3] = {zero, zero, zero};
    Dual Vs[3], Ve[3], k1[3], n;
    for (int i = 0; i < 3; i++)
        Vs[i] = Ve[i] = V0[i];
    n = dload(T, V0, w, cn, ct, k1);
    long long steps = 0;
    for (;;) {
        if (graded) {
            for (int i = 0; i < 3; i++)
                Vs[i] = Ve[i];
            speed = dsqrt(ddot(Vs, Vs));
        }
        Dual m = dinverse(n);
        Dual ft = dmul(dmul(ddot(k1, T), m), m);
        Dual p[3];
        for (int i = 0; i < 3; i++)
            p[i] = dsub(k1[i], dmul(ft, T[i]));
        Dual kappa = dmul(dsqrt(ddot(p, p)), m);
        Dual vt = dmul(ddot(Vs, T), m);
        Dual vn2 = dsub(dmul(speed, speed), dmul(vt, vt));
        Dual vn = dsqrt(0.0 > vn2.v ? zero : vn2);
        Dual dfdt = dmul(speed, dadd(dscale(2.0 * cn, vn), dscale(3.0 * ct, dabs(vt))));
        Dual inv_h = dadd(dshift(inv_hmax, dscale(inv_turn, kappa)),
                          dsqrt(dmul(dmul(dscale(inv_eps, dfdt), kappa), m)));
        Dual sensitivity = dscale(inv_sensitivity, dmul(dfdt, m));
        if (sensitivity.v > inv_tension_floor)
            sensitivity = dconst(inv_tension_floor);
        inv_h = dadd(inv_h, sensitivity);
        Dual tension = ddivc(dscale(inv_turn, dmul(dsqrt(ddot(k1, k1)), m)), TENSION_TURN_FACTOR);
        if (tension.v > inv_tension_floor)
            tension = dconst(inv_tension_floor);
        inv_h = dadd(inv_h, tension);
        if (speed.v > 0.0) {
            Dual aligned = aligned_floor;
            if (vn.v > aligned.v)
                aligned = vn;
            inv_h = dadd(inv_h, ddiv(dscale(inv_turn, dadd(dmul(kappa, speed), g_norm)),
                                     dscale(ALIGNED_TURN_FACTOR, aligned)));
        }
        Dual h = ddiv(dconst(1.0), inv_h);
        if (graded) {
            Dual hv = dmul(dscale(VELOCITY_CHANGE_PER_STEP, speed), inv_g);
            if (hv.v < h_floor.v)
                hv = h_floor;
            if (h_graded.v < hv.v)
                hv = h_graded;
            if (hv.v < h.v)
                h = hv;
            if (s.v < s_min.v && s_min.v < s.v + h.v)
                h = dsub(s_min, s);
        }
        Dual rem = drsub(L, s);
        int last = h.v >= rem.v;
        if (last)
            h = rem;
        Dual Tb[3], kb[3], nb, d[3];
        dadvance(V0, G, graded, w, cn, ct, iEA, T, k1, s, h, Tb, kb, &nb, d, Ve);
        if (tangential) {
            Dual vb = dmul(ddot(Ve, Tb), dinverse(nb));
            if (vt.v * vb.v < 0.0) {
                Dual fraction = ddiv(vt, dsub(vt, vb));
                if (fraction.v > KINK_MIN_FRACTION) {
                    h = dmul(h, fraction);
                    last = 0;
                    dadvance(V0, G, graded, w, cn, ct, iEA, T, k1, s, h, Tb, kb, &nb, d, Ve);
                }
            }
        }
        for (int i = 0; i < 3; i++) {
            r[i] = dadd(r[i], d[i]);
            T[i] = Tb[i];
            k1[i] = kb[i];
        }
        n = nb;
        s = dadd(s, h);
        steps += 1;
        if (last)
            break;
        if (steps >= max_steps) {
            out[6 + 6 * nt] = s.v;
            return -1;
        }
    }
    const Dual *outputs[6] = {&T[0], &T[1], &T[2], &r[0], &r[1], &r[2]};
    for (int i = 0; i < 6; i++) {
        out[i] = outputs[i]->v;
        for (int k = 0; k < nt; k++)
            out[6 + nt * i + k] = tlane(outputs[i]->d, k);
    }
    out[6 + 6 * nt] = s.v;
    return steps;
}

#undef Tangents
#undef Dual
#undef splat
#undef tzero
#undef tadd
#undef tsub
#undef tmul
#undef tdiv
#undef tneg
#undef tlane
#undef tset
#undef TANGENTS_APPLY
#undef dconst
#undef dadd
#undef dsub
#undef dmul
#undef dscale
#undef dshift
#undef drsub
#undef ddivc
#undef ddiv
#undef dinverse
#undef dsqrt
#undef dlog1p
#undef dasinh
#undef dabs
#undef ddot
#undef dload
#undef dconstant_load_position
#undef dvelocity
#undef dcombine
#undef dadvance
#undef tangent_pass
#undef TANGENT_LANES
#undef TANGENT_NAME
#undef TANGENT_PASTE
#endif
