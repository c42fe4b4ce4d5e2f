"""Benchmark of the vehicle core: cost of one 0.05 s communication step and a step-size study.

    python benchmarks/bench_vehicle.py            # full run (~1 min)
    python benchmarks/bench_vehicle.py --quick    # fewer timed steps
    TETHERSIM_VEHICLE_KERNEL=0 python benchmarks/bench_vehicle.py --quick    # the pure-Python step

Prints
  1. the median wall time of one 0.05 s Vehicle.step (RK4, default sub-step) over many steps of a manoeuvre with
     every term active, and the same for finer sub-steps;
  2. the cost of one right-hand-side evaluation: the fused pure-Python floats used by the core against the same
     model written with small numpy operations (book-form matrices, M^-1 precomputed), to show why the core is
     written the way it is;
  3. a step-size study: error after 60 s against scipy's DOP853 (rtol = atol = 1e-12) per sub-step, for a
     moderate and an aggressive manoeuvre;
  4. how far two common misreadings of the relative equations move the moderate manoeuvre after 60 s
     (design.md: "the form matters").
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

try:
    from tethersim.cores import vehicle as V
except ImportError:  # run from a source checkout without installing
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fmu_src"))
    from tethersim.cores import vehicle as V

H = 0.05  # communication step [s]
PARAMS = dataclasses.replace(V.VehicleParams(), xg=0.005, yg=-0.003, zg=0.02, Ixz=-0.01)
ETA0 = np.array([0.0, 0.0, 20.0, 0.05, -0.05, 0.3])
NU0 = np.array([0.2, 0.05, -0.05, 0.02, 0.03, 0.1])
MANOEUVRES = {
    # name: (tau [N, N m] body, cable force [N] NED, current [m/s] NED)
    "moderate (u ~ 0.4 m/s)": ([15.0, -6.0, 8.0, 0.3, -0.4, 0.6], [-8.0, 4.0, 5.0], [0.25, -0.15, 0.05]),
    "aggressive (u ~ 0.9 m/s, r ~ 1.5 rad/s)": ([80.0, 30.0, 40.0, 1.0, -1.0, 3.0], [-20.0, 10.0, 15.0],
                                                 [0.5, -0.3, 0.1]),
}


def time_steps(sub_step: float, n_steps: int, tau, f_n, v_c) -> float:
    """Median wall time [s] of one Vehicle.step over H."""
    veh = V.Vehicle(PARAMS, ETA0, NU0, sub_step=sub_step)
    times = []
    clock = time.perf_counter
    for k in range(n_steps):
        t0 = clock()
        veh.step(k * H, H, tau, f_n, v_c)
        times.append(clock() - t0)
    return statistics.median(times)


def numpy_rhs_factory(params):
    """The same right-hand side with small numpy operations (for the cost comparison only)."""
    m_inv = np.linalg.inv(V.mass_matrix(params))
    r_t = params.r_t

    def rhs(x, tau, f_n, v_c):
        eta, nu = x[:6], x[6:]
        r = V.rotation_matrix(*eta[3:])
        nu_c = np.r_[r.T @ v_c, 0.0, 0.0, 0.0]
        nu_r = nu - nu_c
        c = V.coriolis_rigid_body(nu_r, params) + V.coriolis_added_mass(nu_r, params)
        f = (tau + V.cable_wrench(eta, f_n, r_t) - c @ nu_r - V.damping_matrix(nu_r, params) @ nu_r
             - V.restoring_forces(eta, params))
        nu_dot = m_inv @ f - np.r_[np.cross(nu[3:], nu_c[:3]), 0.0, 0.0, 0.0]
        return np.r_[V.J(eta) @ nu, nu_dot]

    return rhs


def numpy_vector_rhs_factory(params):
    """The same right-hand side with numpy 3-vector operations (no 6x6 matrices built per call)."""
    m_inv = np.linalg.inv(V.mass_matrix(params))
    m = params.mass
    r_g, r_t = params.r_g, params.r_t
    i_b = V.rigid_body_mass_matrix(params)[3:, 3:]
    a1, a2 = np.array([params.added_mass_u, params.added_mass_v, params.added_mass_w]), np.array(
        [params.added_mass_p, params.added_mass_q, params.added_mass_r])
    d_l = np.array([getattr(params, "damping_linear_" + d) for d in "uvwpqr"])
    d_q = np.array([getattr(params, "damping_quadratic_" + d) for d in "uvwpqr"])
    w_b = params.weight - params.buoyancy
    g_vec = params.weight * r_g - params.buoyancy * params.r_b

    def rhs(x, tau, f_n, v_c):
        phi, theta = x[3], x[4]
        r = V.rotation_matrix(phi, theta, x[5])
        v, w = x[6:9], x[9:12]
        v_cb = r.T @ v_c
        v_r = v - v_cb
        f_rb = m * np.cross(w, v_r + np.cross(w, r_g))
        m_rb = m * np.cross(r_g, np.cross(w, v_r)) + np.cross(w, i_b @ w)
        p1, p2 = a1 * v_r, a2 * w
        k = r[2]
        f_b = r.T @ f_n
        rhs_f = tau[:3] + f_b - f_rb - np.cross(w, p1) - (d_l[:3] + d_q[:3] * np.abs(v_r)) * v_r + w_b * k
        rhs_m = (tau[3:] + np.cross(r_t, f_b) - m_rb - np.cross(v_r, p1) - np.cross(w, p2)
                 - (d_l[3:] + d_q[3:] * np.abs(w)) * w + np.cross(g_vec, k))
        nu_dot = m_inv @ np.concatenate([rhs_f, rhs_m])
        nu_dot[:3] -= np.cross(w, v_cb)
        t = V.euler_rate_matrix(phi, theta)
        return np.concatenate([r @ v, t @ w, nu_dot])

    return rhs


def misreading_rhs_factory(params, reading):
    """Right-hand sides of two common misreadings (for item 4 only; never used by the core), both integrating
    M nu_dot = tau - ... without the -omega x nu_c1 term:
    'nu_r_dot_as_nu_dot': all of C(nu_r) nu_r kept, i.e. nu_r_dot simply taken as nu_dot;
    'added_mass_on_nu_dot': C_RB(nu) nu instead of C_RB(nu_r) nu_r. By the rigid-body property the rigid-body
    part is then exact, and what remains wrong is M_A acting on the absolute acceleration nu_dot."""
    m_inv = np.linalg.inv(V.mass_matrix(params))

    def rhs(t, x, tau, f_n, v_c):
        eta, nu = x[:6], x[6:]
        nu_r = nu - np.r_[V.rotation_matrix(*eta[3:]).T @ v_c, 0.0, 0.0, 0.0]
        c_rb = V.coriolis_rigid_body(nu, params) @ nu if reading == "added_mass_on_nu_dot" else (
            V.coriolis_rigid_body(nu_r, params) @ nu_r)
        f = (tau + V.cable_wrench(eta, f_n, params.r_t) - c_rb - V.coriolis_added_mass(nu_r, params) @ nu_r
             - V.damping_matrix(nu_r, params) @ nu_r - V.restoring_forces(eta, params))
        return np.r_[V.J(eta) @ nu, m_inv @ f]

    return rhs


def time_call(fn, n: int) -> float:
    clock = time.perf_counter
    best = []
    for _ in range(5):
        t0 = clock()
        for _ in range(n):
            fn()
        best.append((clock() - t0) / n)
    return statistics.median(best)


def study(tau, f_n, v_c, t_end=60.0, sub_steps=(0.05, 0.025, 0.0125, 0.01)):
    ref = solve_ivp(lambda t, x: V.state_derivative(t, x, tau, f_n, v_c, PARAMS), (0.0, t_end), np.r_[ETA0, NU0],
                    method="DOP853", rtol=1e-12, atol=1e-12)
    x_ref = ref.y[:, -1]
    rows = []
    for h in sub_steps:
        veh = V.Vehicle(PARAMS, ETA0, NU0, sub_step=h)
        for k in range(round(t_end / H)):
            veh.step(k * H, H, tau, f_n, v_c)
        e = veh.x - x_ref
        rows.append((h, np.abs(e[:3]).max(), np.abs(e[3:6]).max(), np.abs(e[6:]).max()))
    return x_ref, rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer timed steps")
    args = parser.parse_args(argv)
    n_steps = 2000 if args.quick else 20000
    tau, f_n, v_c = MANOEUVRES["moderate (u ~ 0.4 m/s)"]

    print(f"vehicle core benchmark (python {sys.version.split()[0]}, numpy {np.__version__}, "
          f"{os.cpu_count()} cpu)")
    print(f"\n1. one {H} s Vehicle.step, median over {n_steps} steps (target <= 0.1 ms); the C kernel: "
          f"{V.KERNEL_STATUS} (TETHERSIM_VEHICLE_KERNEL=0 measures the pure-Python path)")
    for sub in (V.DEFAULT_SUB_STEP, 0.025, 0.0125, 0.01):
        tag = "  <- default" if sub == V.DEFAULT_SUB_STEP else ""
        n_sub = len(V.sub_step_sizes(H, sub))
        print(f"   sub_step {sub:<7g} ({n_sub} RK4 sub-steps): {time_steps(sub, n_steps, tau, f_n, v_c) * 1e3:.4f} ms"
              f"{tag}")

    print("\n2. one right-hand-side evaluation")
    md = V._model(PARAMS)
    x_list = list(np.r_[ETA0, NU0])
    x_arr = np.r_[ETA0, NU0]
    tau_a, f_a, v_a = np.array(tau), np.array(f_n), np.array(v_c)
    rhs_np = numpy_rhs_factory(PARAMS)
    rhs_vec = numpy_vector_rhs_factory(PARAMS)
    fused = np.array(V._xdot(md, x_list, tau, f_n, v_c))
    for other in (rhs_np(x_arr, tau_a, f_a, v_a), rhs_vec(x_arr, tau_a, f_a, v_a)):  # same model, same numbers
        assert np.allclose(other, fused, rtol=1e-12, atol=1e-12), (other, fused)
    n = 5000 if args.quick else 20000
    t_fused = time_call(lambda: V._xdot(md, x_list, tau, f_n, v_c), n)
    t_public = time_call(lambda: V.state_derivative(0.0, x_arr, tau_a, f_a, v_a, PARAMS), n)
    t_numpy = time_call(lambda: rhs_np(x_arr, tau_a, f_a, v_a), n // 10)
    t_vec = time_call(lambda: rhs_vec(x_arr, tau_a, f_a, v_a), n // 10)
    print(f"   fused python floats (integrated):      {t_fused * 1e6:8.2f} us")
    print(f"   state_derivative (numpy in/out):       {t_public * 1e6:8.2f} us")
    print(f"   numpy 3-vector ops (np.cross, @):      {t_vec * 1e6:8.2f} us")
    print(f"   numpy book-form 6x6 matrices:          {t_numpy * 1e6:8.2f} us")

    print("\n3. step-size study: |RK4 - DOP853(rtol=atol=1e-12)| after 60 s, communication step 0.05 s")
    for name, (tau_m, f_m, v_m) in MANOEUVRES.items():
        x_ref, rows = study(tau_m, f_m, v_m)
        print(f"   {name}: travelled {np.linalg.norm(x_ref[:3] - ETA0[:3]):.1f} m")
        print("     sub_step   position [m]   angles [rad]   velocities [m/s, rad/s]")
        for h, ep, ea, ev in rows:
            print(f"     {h:<9g}  {ep:12.3e}   {ea:12.3e}   {ev:12.3e}")

    print("\n4. position difference after 60 s of the moderate manoeuvre, misreading - this model (DOP853)")
    tau_m, f_m, v_m = (np.array(a) for a in MANOEUVRES["moderate (u ~ 0.4 m/s)"])
    x0 = np.r_[ETA0, NU0]
    right = solve_ivp(lambda t, x: V.state_derivative(t, x, tau_m, f_m, v_m, PARAMS), (0.0, 60.0), x0,
                      method="DOP853", rtol=1e-10, atol=1e-10).y[:3, -1]
    for reading in ("nu_r_dot_as_nu_dot", "added_mass_on_nu_dot"):
        rhs = misreading_rhs_factory(PARAMS, reading)
        wrong = solve_ivp(rhs, (0.0, 60.0), x0, args=(tau_m, f_m, v_m), method="DOP853", rtol=1e-10,
                          atol=1e-10).y[:3, -1]
        print(f"   {reading:<21s}: {np.linalg.norm(wrong - right):.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
