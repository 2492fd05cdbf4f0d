//! Theorem 2 at level B: one full closed-loop step from the whole plant-and-controller state.
//! The state is cloned, `s(k)` perturbed by perturbing the plant state consistently (the cart
//! velocity for the base, the force rate for the actuator), the controller stepped, the true
//! plant integrated over `T`, the controller stepped again; `alpha_B = d s(k+1) / d s(k)` by a
//! central difference, `beta_B = s(k+1) - alpha_B s(k)` of the unperturbed step.
//!
//! Evaluated over the uncertainty box at states of a nominal run ([`nominal_snapshots`],
//! [`alpha_b_with_params`]) and per run on the run's own states ([`run_alpha_b`]). Only the
//! rigid design plant is supported: the finite difference needs to set the plant state.
use super::robust::RobustError;
use crate::config::TipSource;
use crate::controller::lanes::L2;
use crate::controller::mmi::MmiController;
use crate::controller::{Controller, Measurement, Reference};
use crate::plant::rigid::RigidPlant;
use crate::plant::{PhysicalParams, Plant};
use crate::sim::{SimSetup, Stepper, Trace};
use serde::{Deserialize, Serialize};

/// Finite-difference steps and how the plant is rebuilt for other parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelBOptions {
    /// Cart-velocity perturbation for the base, m/s.
    pub eps_velocity: f64,
    /// Force-rate perturbation for the actuator, N/s.
    pub eps_force_rate: f64,
    /// Plant substeps per sample (as the run).
    pub substeps: usize,
}

impl Default for LevelBOptions {
    fn default() -> Self {
        Self {
            eps_velocity: 1e-6,
            eps_force_rate: 1e-2,
            substeps: 10,
        }
    }
}

/// One level-B step at a state: both modules' `alpha_B` and the unperturbed `s(k)`, `s(k+1)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepB {
    /// Base `alpha_B`.
    pub alpha_x: f64,
    /// Actuator `alpha_B`.
    pub alpha_f: f64,
    /// `s_x(k)`, `s_x(k+1)`.
    pub s_x: (f64, f64),
    /// `s_F(k)`, `s_F(k+1)`.
    pub s_f: (f64, f64),
}

impl StepB {
    /// Base `beta_B = s_x(k+1) - alpha_B s_x(k)`.
    pub fn beta_x(&self) -> f64 {
        self.s_x.1 - self.alpha_x * self.s_x.0
    }
    /// Actuator `beta_B`.
    pub fn beta_f(&self) -> f64 {
        self.s_f.1 - self.alpha_f * self.s_f.0
    }
}

/// A closed-loop state: the plant state and the controller just before its step `k`.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// Sample index.
    pub k: usize,
    /// Plant state `[x, x', y, y', F, F']`.
    pub state: [f64; 6],
    /// The controller before step `k`, as a copy for the steps at `k` and `k + 1` only
    /// ([`MmiController::copy_for_two_steps`]).
    pub controller: MmiController,
}

fn measure(plant: &RigidPlant, t: f64) -> Measurement {
    Measurement::exact(t, &plant.outputs())
}

/// Step k and k+1 from the given plant and controller with the plant state shifted by `ds`:
/// `(s_x(k), s_F(k), s_x(k+1), s_F(k+1))`.
fn two_steps(
    plant: &RigidPlant,
    ctrl: &MmiController,
    k: usize,
    r: &Reference,
    t_s: f64,
    ds: [f64; 6],
) -> [f64; 4] {
    let mut pl = shifted(plant, ds);
    let t = k as f64 * t_s;
    let t1 = (k + 1) as f64 * t_s;
    let lean = ctrl.two_steps_sliding(k, &measure(&pl, t), |u| {
        pl.advance(u, 0.0);
        measure(&pl, t1)
    });
    if let Some(s) = lean {
        return s;
    }
    let mut pl = shifted(plant, ds);
    let mut c = ctrl.clone();
    let u = c.step(k, &measure(&pl, t), r);
    let s0 = c.signals();
    pl.advance(u, 0.0);
    // only the sliding variables of step k + 1 (the copy is dropped): the same bits as
    // stepping it and reading its signals
    let (sx1, sf1) = c.sliding_variables(k + 1, &measure(&pl, t1), r);
    [s0.s_x, s0.s_f, sx1, sf1]
}

/// A copy of `plant` with its state shifted by `ds`.
fn shifted(plant: &RigidPlant, ds: [f64; 6]) -> RigidPlant {
    let mut pl = plant.clone();
    let mut st = pl.state();
    for (a, b) in st.iter_mut().zip(ds) {
        *a += b;
    }
    pl.set_state(st);
    pl
}

/// [`two_steps`] of the two shifts `ds` side by side: the controller's copies in the two lanes
/// of [`MmiController::two_steps_sliding`], each result the bits of `two_steps` with its
/// shift (which it falls back to where the lanes are not ready).
fn two_steps_two(
    plant: &RigidPlant,
    ctrl: &MmiController,
    k: usize,
    r: &Reference,
    t_s: f64,
    ds: [[f64; 6]; 2],
) -> [[f64; 4]; 2] {
    let [mut pa, mut pb] = ds.map(|ds| shifted(plant, ds));
    let t = k as f64 * t_s;
    let t1 = (k + 1) as f64 * t_s;
    let lean = ctrl.two_steps_sliding(k, &[measure(&pa, t), measure(&pb, t)], |u: L2| {
        RigidPlant::advance_two(&mut pa, &mut pb, u.0[0], 0.0, u.0[1], 0.0);
        [measure(&pa, t1), measure(&pb, t1)]
    });
    match lean {
        Some(s) => [0, 1].map(|l| s.map(|v| v.0[l])),
        None => ds.map(|ds| two_steps(plant, ctrl, k, r, t_s, ds)),
    }
}

/// `alpha_B` of both modules at the closed-loop state (plant, controller before step `k`).
pub fn alpha_b(
    plant: &RigidPlant,
    ctrl: &MmiController,
    k: usize,
    r: &Reference,
    t_s: f64,
    opts: &LevelBOptions,
) -> StepB {
    let base = two_steps(plant, ctrl, k, r, t_s, [0.0; 6]);
    let dv = opts.eps_velocity;
    let df = opts.eps_force_rate;
    // each pair of shifts side by side (`two_steps_two`: the bits of `two_steps` for each)
    let [xp, xm] = two_steps_two(
        plant,
        ctrl,
        k,
        r,
        t_s,
        [
            [0.0, dv, 0.0, 0.0, 0.0, 0.0],
            [0.0, -dv, 0.0, 0.0, 0.0, 0.0],
        ],
    );
    let [fp, fm] = two_steps_two(
        plant,
        ctrl,
        k,
        r,
        t_s,
        [
            [0.0, 0.0, 0.0, 0.0, 0.0, df],
            [0.0, 0.0, 0.0, 0.0, 0.0, -df],
        ],
    );
    StepB {
        alpha_x: (xp[2] - xm[2]) / (xp[0] - xm[0]),
        alpha_f: (fp[3] - fm[3]) / (fp[1] - fm[1]),
        s_x: (base[0], base[2]),
        s_f: (base[1], base[3]),
    }
}

/// What of a [`StepB`] a caller needs: the searches over the box use one module's numbers
/// only, so they run only the finite-difference steps those need (2 or 3 of the 5; each
/// number is bit-identical to the same field of [`alpha_b`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// The base `alpha_B` (the two velocity-perturbed steps).
    AlphaX,
    /// The actuator `alpha_B` (the two force-rate-perturbed steps).
    AlphaF,
    /// The base `|beta_B|` (the unperturbed step and the base pair).
    BetaX,
    /// The actuator `|beta_B|`.
    BetaF,
    /// `|s_x(k)|` of the unperturbed step.
    SxNow,
    /// `|s_F(k)|` of the unperturbed step.
    SfNow,
}

/// One number of [`alpha_b`] at the closed-loop state, computing only the steps it needs.
pub fn alpha_b_part(
    plant: &RigidPlant,
    ctrl: &MmiController,
    k: usize,
    r: &Reference,
    t_s: f64,
    opts: &LevelBOptions,
    part: Part,
) -> f64 {
    let dv = opts.eps_velocity;
    let df = opts.eps_force_rate;
    let step = |ds: [f64; 6]| two_steps(plant, ctrl, k, r, t_s, ds);
    let pair = |ds: [[f64; 6]; 2]| two_steps_two(plant, ctrl, k, r, t_s, ds);
    let alpha_x = || {
        let [xp, xm] = pair([
            [0.0, dv, 0.0, 0.0, 0.0, 0.0],
            [0.0, -dv, 0.0, 0.0, 0.0, 0.0],
        ]);
        (xp[2] - xm[2]) / (xp[0] - xm[0])
    };
    let alpha_f = || {
        let [fp, fm] = pair([
            [0.0, 0.0, 0.0, 0.0, 0.0, df],
            [0.0, 0.0, 0.0, 0.0, 0.0, -df],
        ]);
        (fp[3] - fm[3]) / (fp[1] - fm[1])
    };
    match part {
        Part::AlphaX => alpha_x(),
        Part::AlphaF => alpha_f(),
        // the same expressions as StepB::beta_x / beta_f
        Part::BetaX => {
            let base = step([0.0; 6]);
            (base[2] - alpha_x() * base[0]).abs()
        }
        Part::BetaF => {
            let base = step([0.0; 6]);
            (base[3] - alpha_f() * base[1]).abs()
        }
        Part::SxNow => step([0.0; 6])[0].abs(),
        Part::SfNow => step([0.0; 6])[1].abs(),
    }
}

/// [`alpha_b_part`] at a nominal-run snapshot with the plant's parameters replaced by `p`.
pub fn alpha_b_part_with_params(
    p: &PhysicalParams,
    snap: &Snapshot,
    r: &Reference,
    t_s: f64,
    opts: &LevelBOptions,
    part: Part,
) -> f64 {
    let mut plant = RigidPlant::new(p.clone(), t_s, opts.substeps);
    plant.set_state(snap.state);
    alpha_b_part(&plant, &snap.controller, snap.k, r, t_s, opts, part)
}

/// [`alpha_b_part_with_params`] at each of the snapshots, in their order, with one plant
/// built for all of them: the same bits at each (the plant is only read, its state set
/// from the snapshot), without a plant's construction per snapshot (whose model id, taken
/// from one counter by every thread, was a cache line the threads passed back and forth).
pub fn alpha_b_parts_with_params<'a>(
    p: &PhysicalParams,
    snaps: &'a [Snapshot],
    r: &'a Reference,
    t_s: f64,
    opts: &'a LevelBOptions,
    part: Part,
) -> impl Iterator<Item = f64> + 'a {
    let mut plant = RigidPlant::new(p.clone(), t_s, opts.substeps);
    snaps.iter().map(move |snap| {
        plant.set_state(snap.state);
        alpha_b_part(&plant, &snap.controller, snap.k, r, t_s, opts, part)
    })
}

/// `alpha_B` at a nominal-run snapshot with the plant's parameters replaced by `p`.
pub fn alpha_b_with_params(
    p: &PhysicalParams,
    snap: &Snapshot,
    r: &Reference,
    t_s: f64,
    opts: &LevelBOptions,
) -> StepB {
    let mut plant = RigidPlant::new(p.clone(), t_s, opts.substeps);
    plant.set_state(snap.state);
    alpha_b(&plant, &snap.controller, snap.k, r, t_s, opts)
}

fn check_setup(setup: &SimSetup) -> Result<(), RobustError> {
    let n = setup.sensors.noise;
    let q = setup.sensors.quantization;
    let any = [
        n.x, n.xd, n.w, n.wd, n.f, n.fd, q.x, q.xd, q.w, q.wd, q.f, q.fd,
    ]
    .iter()
    .any(|&v| v != 0.0);
    if any || setup.sensors.tip != TipSource::True {
        return Err(RobustError::UnsupportedSensors);
    }
    Ok(())
}

/// Replay the closed loop of `setup` from the plant and controller given (the plant at its
/// initial state), calling `visit(k, plant, controller)` before every step `k < n`; returns the
/// number of steps replayed. Stops early where `trace` (when given) ended or diverged, and
/// checks the replay against it.
fn replay<V: FnMut(usize, &RigidPlant, &MmiController) -> Result<(), RobustError>>(
    plant: &RigidPlant,
    controller: &MmiController,
    setup: &SimSetup,
    trace: Option<&Trace>,
    mut visit: V,
) -> Result<usize, RobustError> {
    check_setup(setup)?;
    let t_s = setup.sample_period;
    let n = trace.map_or(setup.n_samples, |tr| tr.samples.len());
    let mut pl = plant.clone();
    let mut c = controller.clone();
    c.reset();
    let mut sim = Stepper::new(setup);
    for k in 0..n {
        let t = k as f64 * t_s;
        if let Some(tr) = trace {
            let o = pl.outputs();
            let rec = &tr.samples[k];
            let tol = 1e-9 * (1.0 + rec.x.abs() + rec.xd.abs());
            if (rec.x - o.x).abs() > tol || (rec.xd - o.xd).abs() > tol {
                return Err(RobustError::ReplayMismatch {
                    t,
                    recorded: rec.xd,
                    replayed: o.xd,
                });
            }
        }
        visit(k, &pl, &c)?;
        // the sim's own sample (exact sensors: check_setup refused any other)
        sim.step(k, &mut pl, &mut c, setup);
        if !pl.outputs().is_finite() {
            return Ok(k + 1);
        }
    }
    Ok(n)
}

/// Snapshots of a run (typically the nominal one) at every `stride`-th sample with
/// `t >= t_from`: the envelope `Z` of level B.
pub fn nominal_snapshots(
    plant: &RigidPlant,
    controller: &MmiController,
    setup: &SimSetup,
    t_from: f64,
    stride: usize,
) -> Result<Vec<Snapshot>, RobustError> {
    let mut out = Vec::new();
    let n = setup.n_samples;
    let stride = stride.max(1);
    replay(plant, controller, setup, None, |k, pl, c| {
        if k >= 2 && k + 1 < n && k % stride == 0 && k as f64 * setup.sample_period >= t_from {
            out.push(Snapshot {
                k,
                state: pl.state(),
                controller: c.copy_for_two_steps(k),
            });
        }
        Ok(())
    })?;
    Ok(out)
}

/// Level B on one run's own states.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunB {
    /// Instants evaluated.
    pub instants: usize,
    /// `[min, max]` of the base `alpha_B`.
    pub alpha_x: (f64, f64),
    /// `[min, max]` of the actuator `alpha_B`.
    pub alpha_f: (f64, f64),
    /// Time of the base's max `alpha_B`, s.
    pub t_alpha_x_max: f64,
    /// Max of the base's `|s(k+1) - alpha_B s(k)|` over the instants.
    pub resid_x_max: f64,
    /// Max of the actuator's `|s(k+1) - alpha_B s(k)|` over the instants.
    pub resid_f_max: f64,
}

/// Level B on a run's own states: the loop of `setup` replayed from `plant` (its true
/// parameters, at the initial state) and `controller`, `alpha_B` at every `stride`-th sample
/// with `t >= t_from`. With `trace` (a rigid-plant run of the same draw) the replay is checked
/// against it and stops where it stopped; without (the draw was run on another plant, e.g.
/// the FE beam), the rigid loop of the draw is replayed over `setup.n_samples`.
pub fn run_alpha_b(
    plant: &RigidPlant,
    controller: &MmiController,
    setup: &SimSetup,
    trace: Option<&Trace>,
    t_from: f64,
    stride: usize,
    opts: &LevelBOptions,
) -> Result<RunB, RobustError> {
    let t_s = setup.sample_period;
    let stride = stride.max(1);
    let n = trace.map_or(setup.n_samples, |tr| tr.samples.len());
    let mut r = RunB {
        alpha_x: (f64::INFINITY, f64::NEG_INFINITY),
        alpha_f: (f64::INFINITY, f64::NEG_INFINITY),
        ..RunB::default()
    };
    replay(plant, controller, setup, trace, |k, pl, c| {
        if k >= 2 && k + 1 < n && k % stride == 0 && k as f64 * t_s >= t_from {
            let st = alpha_b(pl, &c.copy_for_two_steps(k), k, &setup.reference, t_s, opts);
            if st.alpha_x.is_finite() && st.alpha_f.is_finite() {
                r.instants += 1;
                if st.alpha_x > r.alpha_x.1 {
                    r.t_alpha_x_max = k as f64 * t_s;
                }
                r.alpha_x = (r.alpha_x.0.min(st.alpha_x), r.alpha_x.1.max(st.alpha_x));
                r.alpha_f = (r.alpha_f.0.min(st.alpha_f), r.alpha_f.1.max(st.alpha_f));
                r.resid_x_max = r.resid_x_max.max(st.beta_x().abs());
                r.resid_f_max = r.resid_f_max.max(st.beta_f().abs());
            }
        }
        Ok(())
    })?;
    if r.instants == 0 {
        return Err(RobustError::EmptyEnvelope {
            what: "run instants",
        });
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The copy-free finite-difference steps (`two_steps` through
    /// `MmiController::two_steps_sliding`, and `two_steps_two` with its two lanes) give the bits
    /// of the copy that is stepped and read (the code they replaced), at snapshots along a run
    /// whose force filter clamps, with copies for two steps and with the full controller, for
    /// every shift of `alpha_b`; and at sample 0, where the lanes are not ready, the copy.
    #[test]
    fn the_lean_steps_give_the_copys_bits() {
        let (exp, r) = crate::controller::mmi::tests::paper_and_rectangle();
        let t_s = exp.sim.sample_period;
        let mut nominal = exp.plant.clone();
        nominal.f_max = 40.0;
        let copied = |plant: &RigidPlant, ctrl: &MmiController, k: usize, ds: [f64; 6]| {
            let mut pl = shifted(plant, ds);
            let mut c = ctrl.clone();
            let u = c.step(k, &measure(&pl, k as f64 * t_s), &r);
            let s0 = c.signals();
            pl.advance(u, 0.0);
            let (sx1, sf1) = c.sliding_variables(k + 1, &measure(&pl, (k + 1) as f64 * t_s), &r);
            [s0.s_x, s0.s_f, sx1, sf1].map(f64::to_bits)
        };
        let (dv, df) = (1e-4, 1e-1);
        let shifts = [
            [0.0; 6],
            [0.0, dv, 0.0, 0.0, 0.0, 0.0],
            [0.0, -dv, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, df],
            [0.0, 0.0, 0.0, 0.0, 0.0, -df],
        ];
        let mut plant = RigidPlant::new(exp.plant.clone(), t_s, 2);
        plant.reset(&exp.sim.initial);
        let mut c = MmiController::new(exp.controller.mmi.clone(), &nominal, t_s);
        c.set_tip_tracks(std::sync::Arc::new(crate::controller::mmi::TipTracks::new(
            3000,
        )));
        c.reset();
        // the same controller computing its tip reference
        let mut untracked = MmiController::new(exp.controller.mmi.clone(), &nominal, t_s);
        untracked.reset();
        let (mut lean, mut clamped) = (0, 0);
        for k in 0..2000 {
            if k % 97 == 0 {
                for ctrl in [c.copy_for_two_steps(k), c.clone(), untracked.clone()] {
                    lean += usize::from(
                        ctrl.two_steps_sliding(k, &measure(&plant, 0.0), |_| measure(&plant, 0.0))
                            .is_some(),
                    );
                    for ds in shifts {
                        let got = two_steps(&plant, &ctrl, k, &r, t_s, ds).map(f64::to_bits);
                        assert_eq!(got, copied(&plant, &ctrl, k, ds), "k {k} {ds:?}");
                    }
                    for pair in [[shifts[1], shifts[2]], [shifts[3], shifts[4]]] {
                        let got = two_steps_two(&plant, &ctrl, k, &r, t_s, pair);
                        for (g, ds) in got.iter().zip(pair) {
                            assert_eq!(g.map(f64::to_bits), copied(&plant, &ctrl, k, ds));
                        }
                    }
                }
            }
            let m = measure(&plant, k as f64 * t_s);
            let u = c.step(k, &m, &r);
            assert_eq!(u.to_bits(), untracked.step(k, &m, &r).to_bits());
            clamped += usize::from(c.signals().f_f.abs() == 40.0);
            plant.advance(u, 0.0);
        }
        // the replaying controller and its copies for two steps take the lanes past sample 0;
        // the untracked one computes step 1, so it is copied
        assert_eq!(lean, 2 * (2000 / 97));
        assert!(clamped > 10, "the force filter clamps: {clamped}");
    }
}
