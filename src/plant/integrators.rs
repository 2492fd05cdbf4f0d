//! Fixed-step integrators for the plants: classical RK4 on a fixed-size state, and the
//! two-step Adams-Bashforth method (P3) the controller uses, here as an ODE stepper so its
//! order can be measured on test problems.
use crate::controller::lanes::Lane;

/// One classical fourth-order Runge-Kutta step of `y' = f(t, y)`.
#[inline]
pub fn rk4_step<const N: usize>(
    f: &mut impl FnMut(f64, &[f64; N]) -> [f64; N],
    t: f64,
    y: &mut [f64; N],
    dt: f64,
) {
    let k1 = f(t, y);
    rk4_step_with_k1(f, t, y, dt, k1);
}

/// [`rk4_step`] with its first stage `k1 = f(t, y)` already known (a plant that evaluated
/// `f` at the state and input of the step's start reuses it): the same operations as
/// [`rk4_step`] from there, so the same bits when `k1` has them. Always inlined, so that a
/// caller compiled for wider registers (the rigid plant's AVX-512F copy of its substeps) has it
/// in that copy.
#[inline(always)]
pub fn rk4_step_with_k1<V: Lane, const N: usize>(
    f: &mut impl FnMut(f64, &[V; N]) -> [V; N],
    t: f64,
    y: &mut [V; N],
    dt: f64,
    k1: [V; N],
) {
    let s = V::splat;
    let mut tmp = [s(0.0); N];
    for i in 0..N {
        tmp[i] = y[i] + s(0.5 * dt) * k1[i];
    }
    let k2 = f(t + 0.5 * dt, &tmp);
    for i in 0..N {
        tmp[i] = y[i] + s(0.5 * dt) * k2[i];
    }
    let k3 = f(t + 0.5 * dt, &tmp);
    for i in 0..N {
        tmp[i] = y[i] + s(dt) * k3[i];
    }
    let k4 = f(t + dt, &tmp);
    for i in 0..N {
        y[i] = y[i] + s(dt / 6.0) * (k1[i] + s(2.0) * k2[i] + s(2.0) * k3[i] + k4[i]);
    }
}

/// Integrate `y' = f(t, y)` from `t0` over `n` steps of `dt` with two-step Adams-Bashforth,
/// started with one RK4 step. Returns the final state.
pub fn ab2_integrate<const N: usize>(
    f: &mut impl FnMut(f64, &[f64; N]) -> [f64; N],
    t0: f64,
    y0: [f64; N],
    dt: f64,
    n: usize,
) -> [f64; N] {
    let mut y = y0;
    if n == 0 {
        return y;
    }
    let mut f_prev = f(t0, &y);
    rk4_step(f, t0, &mut y, dt);
    for k in 1..n {
        let t = t0 + k as f64 * dt;
        let fk = f(t, &y);
        for i in 0..N {
            y[i] += dt * (1.5 * fk[i] - 0.5 * f_prev[i]);
        }
        f_prev = fk;
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The right-hand side and the exact solution of a test ODE.
    type TestOde = (fn(f64, &[f64; 2]) -> [f64; 2], fn(f64) -> f64);

    /// The test ODE: a damped oscillator with a known solution.
    fn oscillator() -> TestOde {
        const W: f64 = 3.0;
        const Z: f64 = 0.1;
        fn f(_t: f64, y: &[f64; 2]) -> [f64; 2] {
            [y[1], -W * W * y[0] - 2.0 * Z * W * y[1]]
        }
        // x(0) = 1, x'(0) = 0
        fn exact(t: f64) -> f64 {
            let wd = W * (1.0 - Z * Z).sqrt();
            (-Z * W * t).exp() * ((wd * t).cos() + Z * W / wd * (wd * t).sin())
        }
        (f, exact)
    }

    fn measured_order(step: impl Fn(f64, usize) -> f64, exact: f64, dt: f64) -> f64 {
        let n = (2.0 / dt).round() as usize;
        let e1 = (step(dt, n) - exact).abs();
        let e2 = (step(dt / 2.0, 2 * n) - exact).abs();
        (e1 / e2).log2()
    }

    #[test]
    fn ab2_is_second_order() {
        let (_, exact) = oscillator();
        let p = measured_order(
            |dt, n| {
                let (mut f, _) = oscillator();
                ab2_integrate(&mut f, 0.0, [1.0, 0.0], dt, n)[0]
            },
            exact(2.0),
            0.01,
        );
        assert!((1.9..=2.1).contains(&p), "AB2 measured order {p}");
    }

    #[test]
    fn rk4_is_fourth_order() {
        // the max error over the trajectory, so that a sign change of the error at one instant
        // cannot fake an order
        let max_err = |dt: f64| {
            let (mut f, exact) = oscillator();
            let mut y = [1.0, 0.0];
            let n = (2.0 / dt).round() as usize;
            let mut e = 0.0f64;
            for k in 0..n {
                rk4_step(&mut f, k as f64 * dt, &mut y, dt);
                e = e.max((y[0] - exact((k + 1) as f64 * dt)).abs());
            }
            e
        };
        let p = (max_err(0.02) / max_err(0.01)).log2();
        assert!((3.8..=4.2).contains(&p), "RK4 measured order {p}");
    }
}
