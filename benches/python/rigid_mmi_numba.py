#!/usr/bin/env python3
"""The Python/numba reference of `closed_loop_rigid_10s` (benches/closed_loop.rs): one 10 s
closed-loop run of paper.toml, MMI controller (three pre-filter stages, output filter, tip law,
base and actuator discrete sliding modes), harmonic reference, rigid plant stepped by RK4,
every sample recorded (24 numbers per sample, about what the Rust `Sample` holds).

The same expressions in the same order as src/controller/mmi.rs and src/plant/rigid.rs (the
plant's accelerations in rigid.rs's factored form, their constants divided by the masses once,
since 2026-12-24; the controller's constant divisors as multipliers by their reciprocals, since
2026-12-25), so the last command agrees with `mmi simulate --plant rigid` to round-off
(4.3e-11 relative; checked below against the Rust timeseries when given). numba compiles with
its defaults (no fastmath).

Usage: python3 benches/python/rigid_mmi_numba.py [SUBSTEPS] [REPEATS] [TIMESERIES_CSV]
  SUBSTEPS: RK4 steps per sample (paper.toml's rigid_substeps = 2; issue 17's comparison "for
  the same work" used 10 on both sides, `closed_loop_rigid_10s_10substeps` in Rust)
Prints the median wall time of one run over REPEATS (after one compile run)."""
import math
import sys
import time
import tomllib

import numpy as np
from numba import njit

ROOT = __file__.rsplit("/benches/", 1)[0]


def params():
    with open(f"{ROOT}/experiments/paper.toml", "rb") as f:
        e = tomllib.load(f)
    p, m = e["plant"], e["controller"]["mmi"]
    ei = p["youngs_modulus"] * (math.pi * p["diameter"] ** 4 / 64.0)
    k_e = 3.0 * ei / p["length"] ** 3
    m_e = p["tip_mass"] + p["effective_mass_coeff"] * p["beam_mass"]
    c_e = 2.0 * p["beam_damping"] * math.sqrt(k_e * m_e)
    m_b = p["cart_mass"] + (1.0 - p["effective_mass_coeff"]) * p["beam_mass"]
    # the accelerations' constants divided by the masses once (rigid.rs, `Coeffs`)
    coeffs = [1.0 / m_b, c_e / m_b, (p["c1"] + c_e) / m_b, p["c3"] / m_b, p["x_v"] * p["x_v"],
              p["c2"] / m_b, p["d3"] / m_b, 1.0 / m_e, -c_e / m_e]
    plant = np.array([k_e, m_e, c_e, m_b, p["k_e3"], p["k1"], p["k3"], p["c1"], p["c2"],
                      p["c3"], p["x_v"], p["d0"], p["d3"], p["act_zeta"], p["act_omega"],
                      p["u_max"], p["f_max"]] + coeffs)
    g = lambda d: [d["lam"], d["mu"]]  # linear G (gam = nu = 1, h = 0 in paper.toml)
    for k in ["prefilter", "output_filter", "tip_law", "force_filter"]:
        assert m[k]["gam"] == 1.0 and m[k]["nu"] == 1.0 and m[k].get("h", 0.0) == 0.0
    assert m["force_feedforward"] == "full" and p["k_e3"] == 0.0
    ctl = np.array(g(m["prefilter"]) + g(m["output_filter"]) + g(m["tip_law"])
                   + g(m["force_filter"]) + [m["base"]["slope"], m["base"]["proximity"],
                   m["actuator"]["slope"], m["actuator"]["proximity"], m["derivative_tau"],
                   m["second_derivative_tau"], m["feedforward_ramp"]])
    s = e["sim"]
    return (plant, ctl, m["prefilter_stages"], s["sample_period"],
            int(round(s["duration"] / s["sample_period"])),
            e["reference"]["amplitude"], e["reference"]["omega"])


@njit(cache=False)
def rhs(p, s, u, out):
    k_e, m_e, c_e, m_b, k_e3, k1, k3, c1, c2, c3, x_v, d0, d3, za, wa = p[:15]
    inv_m_b, c_y, g_0, g_3, x_v2, g_2, g_d, inv_m_e, c_ye = p[17:26]
    x, xd, y, yd, f, fd = s[0], s[1], s[2], s[3], s[4], s[5]
    # rigid.rs `mech`: the terms without x' first, then x' times its coefficients
    d = y - x
    spring = k_e * d + k_e3 * d * d * d
    rest = (f + 0.0 + d0 + spring - (k1 * x + k3 * x * x * x)) * inv_m_b + c_y * yd
    g = g_0 + g_3 * (x * x - x_v2)
    nonlinear = g_2 * xd * abs(xd) + g_d * xd * (xd * xd)
    out[0] = xd
    out[1] = (rest - g * xd) - nonlinear
    out[2] = yd
    out[3] = c_ye * (yd - xd) - spring * inv_m_e
    out[4] = fd
    out[5] = wa * wa * (u - f) - 2.0 * za * wa * fd


@njit(cache=False)
def lpd(state, tau, inv, z):
    # low-pass derivative (P6): state = [has_prev, prev, rate]; inv = 1 / (tau + t), as the
    # Rust code multiplies by it (src/controller/generalized.rs)
    if state[0] != 0.0:
        state[2] = (tau * state[2] + z - state[1]) * inv
    state[0] = 1.0
    state[1] = z
    return state[2]


@njit(cache=False)
def ab2(z, f, f_prev, t):
    return z + t * (1.5 * f - 0.5 * f_prev)


@njit(cache=False)
def imit_advance(st, a, t):
    # st = [z, zd, zd_prev, a_prev, started]
    if st[4] == 0.0:
        st[2] = st[1]
        st[3] = a
        st[4] = 1.0
        z_next = ab2(st[0], st[1], st[2], t)
    else:
        z_next = ab2(st[0], st[1], st[2], t)
    zd_next = ab2(st[1], a, st[3], t)
    st[2] = st[1]
    st[3] = a
    st[0] = z_next
    st[1] = zd_next


@njit(cache=False)
def run(p, c, n_stages, t_s, n, amp, om, substeps, rec):
    k_e, m_e, c_e, m_b = p[0], p[1], p[2], p[3]
    k1, k3, c1, c2, c3, x_v = p[5], p[6], p[7], p[8], p[9], p[10]
    za, wa, u_max, f_max = p[13], p[14], p[15], p[16]
    pf_l, pf_m, of_l, of_m, tl_l, tl_m, ff_l, ff_m = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]
    bx_l, bx_r, af_l, af_r, tau1, tau2, ramp_t = c[8], c[9], c[10], c[11], c[12], c[13], c[14]
    s = np.zeros(6)
    tmp = np.zeros(6)
    k1v, k2v, k3v, k4v = np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6)
    stages = np.zeros((n_stages, 5))
    out = np.zeros(5)
    force = np.zeros(5)
    xdr, xda, fdr, fda = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    prev = np.zeros(6)
    have_prev = False
    xdd = 0.0
    dt = t_s / substeps
    # the controller's constant divisors as multipliers, as src/controller/mmi.rs's Nominal
    inv_k_e0, inv_m_b0 = 1.0 / k_e, 1.0 / m_b
    inv_b, inv_u = m_b / (1.5 * t_s), 1.0 / (1.5 * t_s * (wa * wa))
    inv1, inv2 = 1.0 / (tau1 + t_s), 1.0 / (tau2 + t_s)
    for k in range(n):
        x, xd, y, yd, f, fd = s[0], s[1], s[2], s[3], s[4], s[5]
        tk = k * t_s
        # --- controller (src/controller/mmi.rs) ---
        if k == 0:
            for i in range(n_stages):
                stages[i, :] = 0.0
                stages[i, 0] = y
            out[:] = 0.0
            out[0] = y
            force[:] = 0.0
            force[0] = f
        if ramp_t > 0.0:
            r = min(tk / ramp_t, 1.0)
            ramp = r * r * (3.0 - 2.0 * r)
        else:
            ramp = 1.0
        v_ref = amp * math.sin(om * tk)
        yp = amp * math.sin(om * (tk + t_s))
        tm = tk - t_s
        ym = amp * math.sin(om * (0.0 if tm < 0.0 else tm))
        yd_ref = (yp - ym) / (2.0 * t_s)
        ydd_ref = (yp - 2.0 * v_ref + ym) / (t_s * t_s)
        rate_ff, acc_ff = ramp * yd_ref, ramp * ydd_ref
        v = v_ref
        for i in range(n_stages):
            e = stages[i, 0] - v
            ed = stages[i, 1] - rate_ff
            a = acc_ff - (pf_l * e + pf_m * ed)
            v = stages[i, 0]
            imit_advance(stages[i], a, t_s)
        y_f, y_f_rate = out[0], out[1]
        y_f_acc = acc_ff - (of_l * (y_f - v) + of_m * (y_f_rate - rate_ff))
        imit_advance(out, y_f_acc, t_s)
        a_star = y_f_acc - (tl_l * (y - y_f) + tl_m * (yd - y_f_rate))
        delta = (m_e * a_star - c_e * (xd - yd)) * inv_k_e0
        x_d = y + delta
        x_d_rate = lpd(xdr, tau1, inv1, x_d)
        x_d_acc = lpd(xda, tau2, inv2, x_d_rate)
        d = y - x
        dd = yd - xd
        found0 = k1 * x + k3 * x * x * x + c1 * xd + c2 * xd * abs(xd) + c3 * (x * x - x_v * x_v) * xd
        rest = (k_e * d + c_e * dd + 0.0 * d * d * d - found0) * inv_m_b0
        if not have_prev:
            prev[0], prev[1], prev[2], prev[3], prev[4], prev[5] = xd, rest + f * inv_m_b0, x_d_rate, x_d_acc, fd, 0.0
        s_x = (xd - x_d_rate) + bx_l * (x - x_d)
        x_next = ab2(x, xd, prev[0], t_s)
        x_d_next = ab2(x_d, x_d_rate, prev[2], t_s)
        x_d_rate_next = ab2(x_d_rate, x_d_acc, prev[3], t_s)
        aa = xd + t_s * (1.5 * rest - 0.5 * prev[1]) - x_d_rate_next + bx_l * (x_next - x_d_next)
        f_d = (bx_r * s_x - aa) * inv_b
        f_d_rate = lpd(fdr, tau1, inv1, f_d)
        f_d_acc = lpd(fda, tau2, inv2, f_d_rate)
        f_f, f_f_rate = force[0], force[1]
        f_f_acc = f_d_acc - (ff_l * (f_f - f_d) + ff_m * ((f_f_rate - f_d_rate) + 0.0 * (force[3] - f_d_acc)))
        imit_advance(force, f_f_acc, t_s)
        if abs(force[0]) > f_max:
            force[0] = min(max(force[0], -f_max), f_max)
            if force[1] * force[0] > 0.0:
                force[1] = 0.0
        s_f = (fd - f_f_rate) + af_l * (f - f_f)
        wa2 = wa * wa
        f_next = ab2(f, fd, prev[4], t_s)
        fdd_free = -wa2 * f - 2.0 * za * wa * fd
        a_f = fd + t_s * (1.5 * fdd_free - 0.5 * prev[5]) - force[1] + af_l * (f_next - force[0])
        u_raw = (af_r * s_f - a_f) * inv_u
        u = min(max(u_raw, -u_max), u_max)
        prev[0], prev[1], prev[2], prev[3], prev[4], prev[5] = xd, rest + f * inv_m_b0, x_d_rate, x_d_acc, fd, fdd_free + wa2 * u
        have_prev = True
        # --- record (the Rust Sample's 24 signals) ---
        rec[k, 0] = tk
        rec[k, 1] = v_ref
        rec[k, 2] = y_f
        rec[k, 3] = y_f_rate
        rec[k, 4] = x_d
        rec[k, 5] = x_d_rate
        rec[k, 6] = f_d
        rec[k, 7] = f_f
        rec[k, 8] = f_f_rate
        rec[k, 9] = y
        rec[k, 10] = yd
        rec[k, 11] = x
        rec[k, 12] = xd
        rec[k, 13] = f
        rec[k, 14] = fd
        rec[k, 15] = u
        rec[k, 16] = u_raw
        rec[k, 17] = y - x
        rec[k, 18] = y - x
        rec[k, 19] = math.nan
        rec[k, 20] = s_x
        rec[k, 21] = s_f
        rec[k, 22] = xdd
        rec[k, 23] = 0.0
        # --- plant (src/plant/rigid.rs): RK4 substeps, hard stop of the actuator ---
        us = min(max(u, -u_max), u_max)
        for _ in range(substeps):
            rhs(p, s, us, k1v)
            for i in range(6):
                tmp[i] = s[i] + 0.5 * dt * k1v[i]
            rhs(p, tmp, us, k2v)
            for i in range(6):
                tmp[i] = s[i] + 0.5 * dt * k2v[i]
            rhs(p, tmp, us, k3v)
            for i in range(6):
                tmp[i] = s[i] + dt * k3v[i]
            rhs(p, tmp, us, k4v)
            for i in range(6):
                s[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i])
            if abs(s[4]) > f_max:
                s[4] = min(max(s[4], -f_max), f_max)
                s[5] = 0.0
        rhs(p, s, us, k1v)
        xdd = k1v[1]
    return s[0], s[2]


def main():
    substeps = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 50
    plant, ctl, n_stages, t_s, n, amp, om = params()
    rec = np.zeros((n, 24))
    run(plant, ctl, n_stages, t_s, n, amp, om, substeps, rec)  # compile
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        x, y = run(plant, ctl, n_stages, t_s, n, amp, om, substeps, rec)
        times.append(time.perf_counter() - t0)
    times.sort()
    print(f"numba rigid closed loop, {n} samples, {substeps} RK4 substeps: median "
          f"{1e3 * times[len(times) // 2]:.2f} ms over {repeats} runs (min {1e3 * times[0]:.2f} ms)"
          f"; final x = {x:.15e}, y = {y:.15e}")
    if len(sys.argv) > 3:
        # the Rust run of the same loop: `mmi simulate experiments/paper.toml --plant rigid
        # --no-figures --out DIR` writes DIR/timeseries.csv
        import csv
        with open(sys.argv[3]) as f:
            rows = list(csv.DictReader(f))
        last = rows[-1]
        ux = float(last["u"])
        print(f"Rust u at the last sample {ux:.15e}, numba {rec[n - 1, 15]:.15e}, "
              f"relative difference {abs(ux - rec[n - 1, 15]) / max(abs(ux), 1e-300):.2e}")


if __name__ == "__main__":
    main()
