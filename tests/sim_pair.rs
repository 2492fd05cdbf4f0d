//! `sim::simulate_pair` (the Monte Carlo's plain and pulsed runs sharing their prefix) against
//! two independent `sim::simulate` calls from the start: the same samples, bit for bit, on
//! both plants, and through the fallback for a plant that cannot be copied.
use crate::util::small as exp;
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::ReferenceKind;
use mmi_workbench::montecarlo::incremental::pulse_schedule;
use mmi_workbench::montecarlo::runner::{draw, Batch};
use mmi_workbench::montecarlo::sampling::{run_rng, stream};
use mmi_workbench::plant::{InitialConditions, Plant, PlantOutputs};
use mmi_workbench::sim::run::RunContext;
use mmi_workbench::sim::{first_pulse_sample, simulate, simulate_pair, Stepper, Trace};

/// Every sample field, printed (Debug prints the shortest round-trip form, so equal strings
/// are equal bits; NaN compares equal to NaN here, as the gauge field needs).
fn bits(t: &Trace) -> Vec<String> {
    t.samples.iter().map(|s| format!("{s:?}")).collect()
}

/// A plant that hides its `box_clone` (the trait's default `None`).
struct Opaque(Box<dyn Plant>);

impl Plant for Opaque {
    fn name(&self) -> &'static str {
        "opaque"
    }
    fn reset(&mut self, ic: &InitialConditions) {
        self.0.reset(ic)
    }
    fn advance(&mut self, u: f64, f_ext: f64) {
        self.0.advance(u, f_ext)
    }
    fn outputs(&self) -> PlantOutputs {
        self.0.outputs()
    }
    fn deflection_at(&self, s: &[f64], out: &mut [f64]) {
        self.0.deflection_at(s, out)
    }
}

/// Each setup's run on a fresh plant and MMI controller of its own, from the start.
fn separately(
    ctx: &RunContext,
    fresh: &dyn Fn() -> Box<dyn Plant>,
    setups: [&mmi_workbench::sim::SimSetup; 2],
) -> [Trace; 2] {
    setups.map(|s| {
        simulate(
            fresh().as_mut(),
            ctx.controller(ControllerKind::Mmi).as_mut(),
            s,
        )
    })
}

fn compare(plant_kind: PlantKind, opaque: bool) {
    let e = exp();
    let ctx = RunContext::new(&e, false).unwrap();
    let reference = e.reference(ReferenceKind::Harmonic).unwrap();
    let batch = Batch::new(&ctx, plant_kind, ControllerKind::Mmi, reference, 8);
    for i in [1, 5] {
        let d = draw(&e, &batch.sampler, &batch.reference, i);
        let pulses = pulse_schedule(
            &e.check,
            e.sim.duration,
            &mut run_rng(e.seed, stream::PULSES, i as u64),
        );
        let setup = ctx.setup(d.reference.clone(), Vec::new(), d.seed);
        let mut pulsed_setup = setup.clone();
        pulsed_setup.pulses = pulses.clone();
        assert!(first_pulse_sample(&setup, &pulses) > 0);
        let fresh = || -> Box<dyn Plant> {
            let mut p = ctx.plant(plant_kind, &d.params).unwrap();
            p.reset(&d.initial);
            if opaque {
                Box::new(Opaque(p))
            } else {
                p
            }
        };
        // reference: each run on its own plant and controller, from the start
        let [plain_ref, pulsed_ref] = separately(&ctx, &fresh, [&setup, &pulsed_setup]);
        let mut p = fresh();
        let mut c = ctx.controller(ControllerKind::Mmi);
        let init = d.initial;
        let (plain, pulsed) =
            simulate_pair(p.as_mut(), c.as_mut(), &setup, &pulses, &|p| p.reset(&init));
        assert_eq!(plain.samples.len(), e.n_samples());
        assert_eq!(bits(&plain), bits(&plain_ref), "plain run {i}");
        assert_eq!(bits(&pulsed), bits(&pulsed_ref), "pulsed run {i}");
        assert_eq!(pulsed.stations_w, pulsed_ref.stations_w);
        assert_eq!(plain.stations_w, plain_ref.stations_w);
        // the pulses did act: the pulsed run differs after the first one
        assert_ne!(bits(&plain), bits(&pulsed));
    }
}

#[test]
fn pair_equals_two_runs_rigid() {
    compare(PlantKind::Rigid, false);
}

#[test]
fn pair_equals_two_runs_fe() {
    compare(PlantKind::Fe, false);
}

#[test]
fn pair_without_copies_equals_two_runs() {
    compare(PlantKind::Rigid, true);
}

/// The pilot's plain-only run (`Batch::plain`) is the plain run of `Batch::run`, bit for bit,
/// on both plants.
#[test]
fn batch_plain_is_the_plain_run_of_batch_run() {
    let e = exp();
    let ctx = RunContext::new(&e, false).unwrap();
    let reference = e.reference(ReferenceKind::Harmonic).unwrap();
    for kind in [PlantKind::Rigid, PlantKind::Fe] {
        let batch = Batch::new(&ctx, kind, ControllerKind::Mmi, reference.clone(), 8);
        for i in [0, 3] {
            let full = batch.run(i).unwrap().plain;
            let plain = batch.plain(i).unwrap();
            assert!(!plain.samples.is_empty());
            assert_eq!(bits(&full), bits(&plain), "{kind:?} run {i}");
            assert_eq!(full.stop, plain.stop);
        }
    }
}

/// `sim::Stepper` (the loop stepped without a record, as Theorem 2's level B replays it) is
/// `simulate`'s loop: with sensor noise and the pulses on, the plant it advances passes through
/// the recorded states bit for bit, and the commands are the recorded ones.
#[test]
fn stepper_is_the_loop_of_simulate() {
    let mut e = exp();
    e.sensors.noise.x = 1e-5;
    e.sensors.noise.f = 1e-2;
    let ctx = RunContext::new(&e, false).unwrap();
    let reference = e.reference(ReferenceKind::Harmonic).unwrap();
    let pulses = pulse_schedule(
        &e.check,
        e.sim.duration,
        &mut run_rng(e.seed, stream::PULSES, 0),
    );
    assert!(!pulses.is_empty());
    let setup = ctx.setup(reference, pulses, 7);
    let fresh = || {
        let mut p = ctx.plant(PlantKind::Rigid, &e.plant).unwrap();
        p.reset(&e.sim.initial);
        p
    };
    let trace = simulate(
        fresh().as_mut(),
        ctx.controller(ControllerKind::Mmi).as_mut(),
        &setup,
    );
    assert_eq!(trace.samples.len(), setup.n_samples);
    let mut p = fresh();
    let mut c = ctx.controller(ControllerKind::Mmi);
    c.reset();
    let mut stepper = Stepper::new(&setup);
    for (k, s) in trace.samples.iter().enumerate() {
        let o = p.outputs();
        assert_eq!(
            (o.x.to_bits(), o.f.to_bits()),
            (s.x.to_bits(), s.f.to_bits()),
            "sample {k}"
        );
        let u = stepper.step(k, p.as_mut(), c.as_mut(), &setup);
        assert_eq!(u.to_bits(), s.u.to_bits(), "sample {k}");
    }
}

/// The plain and pulsed runs stepped side by side (`MmiController::step_two` on a shared tip
/// track, `FePlant::advance_two`) against two `simulate` calls of controllers that share
/// nothing, on the FE plant in the cases where the lanes part: sensor noise (each loop draws
/// its own), a saturating actuator (a lane whose force reaches its bound takes the substep
/// path alone), and a pulse so strong that the pulsed run diverges while the plain one goes on;
/// and at substep counts whose node rows take the other forms of the composed step.
#[test]
fn side_by_side_lanes_equal_two_runs_with_noise_saturation_and_divergence() {
    use mmi_workbench::controller::mmi::{MmiController, TipTracks};
    use std::sync::Arc;
    for case in [
        "noise",
        "saturation",
        "divergence",
        "16 substeps",
        "20 substeps",
    ] {
        let mut e = exp();
        match case {
            // other node-row sizes: a padded fixed width of 32 rows, and the general loop
            "16 substeps" => e.sim.substeps = 16,
            "20 substeps" => e.sim.substeps = 20,
            "noise" => {
                e.sensors.noise.x = 1e-5;
                e.sensors.noise.w = 1e-6;
                e.sensors.noise.f = 1e-2;
            }
            "saturation" => {
                e.plant.f_max = 0.5;
            }
            _ => {}
        }
        let ctx = RunContext::new(&e, false).unwrap();
        let reference = e.reference(ReferenceKind::Harmonic).unwrap();
        let batch = Batch::new(&ctx, PlantKind::Fe, ControllerKind::Mmi, reference, 8);
        let d = draw(&e, &batch.sampler, &batch.reference, 2);
        let mut pulses = pulse_schedule(
            &e.check,
            e.sim.duration,
            &mut run_rng(e.seed, stream::PULSES, 2),
        );
        if case == "divergence" {
            pulses[0].force *= 1e6;
        }
        let setup = ctx.setup(d.reference.clone(), Vec::new(), d.seed);
        let mut pulsed_setup = setup.clone();
        pulsed_setup.pulses = pulses.clone();
        let fresh = || {
            let mut p = ctx.plant(PlantKind::Fe, &d.params).unwrap();
            p.reset(&d.initial);
            p
        };
        let [plain_ref, pulsed_ref] = separately(&ctx, &fresh, [&setup, &pulsed_setup]);
        let mut c = MmiController::new(e.controller.mmi.clone(), &e.plant, e.sim.sample_period);
        c.set_tip_tracks(Arc::new(TipTracks::new(e.n_samples())));
        let mut p = fresh();
        let init = d.initial;
        let (plain, pulsed) =
            simulate_pair(p.as_mut(), &mut c, &setup, &pulses, &|p| p.reset(&init));
        // the lanes ran: both controllers replayed the one track to the end
        assert!(c.replays_tip_track(), "{case}");
        assert_eq!(bits(&plain), bits(&plain_ref), "plain, {case}");
        assert_eq!(bits(&pulsed), bits(&pulsed_ref), "pulsed, {case}");
        assert_eq!(
            (&plain.stop, &pulsed.stop),
            (&plain_ref.stop, &pulsed_ref.stop)
        );
        match case {
            "saturation" => {
                let at_bound = |t: &Trace| t.samples.iter().filter(|s| s.f.abs() == 0.5).count();
                let max_f = plain.samples.iter().map(|s| s.f.abs()).fold(0.0, f64::max);
                assert!(
                    at_bound(&plain) > 10,
                    "the force reaches its bound: max {max_f}, {} samples, {:?}",
                    plain.samples.len(),
                    plain.stop
                );
            }
            "divergence" => {
                assert!(pulsed.stop.diverged() && !plain.stop.diverged());
                assert!(pulsed.samples.len() < plain.samples.len());
            }
            "noise" => assert!(
                plain.samples.iter().any(|s| s.w_meas != s.w),
                "the tip is measured with noise"
            ),
            _ => assert_ne!(bits(&plain), bits(&pulsed), "the pulses acted, {case}"),
        }
    }
}
