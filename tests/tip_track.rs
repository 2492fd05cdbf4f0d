//! MMI's tip reference replayed from a batch's shared tracks (`controller::mmi::TipTracks`)
//! against the controller that computes it at every sample: the same plain and pulsed runs,
//! bit for bit, on both plants and references; through a track shorter than the run (the
//! filters continue from its end state); and a run with another start records its own track
//! instead of replaying the wrong one.
use crate::util::small as exp;
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::controller::mmi::{MmiController, TipTracks};
use mmi_workbench::controller::Controller;
use mmi_workbench::montecarlo::incremental::pulse_schedule;
use mmi_workbench::montecarlo::runner::{draw, Batch};
use mmi_workbench::montecarlo::sampling::{run_rng, stream};
use mmi_workbench::sim::run::RunContext;
use mmi_workbench::sim::{simulate_pair, Trace};
use std::sync::Arc;

/// Every sample field, printed (Debug prints the shortest round-trip form: equal strings are
/// equal bits).
pub(crate) fn bits(t: &Trace) -> Vec<String> {
    t.samples.iter().map(|s| format!("{s:?}")).collect()
}

/// Run `i`'s plain and pulsed traces, with the controller sharing `tips` when given; and
/// whether the plain run's controller ended replaying a track.
pub(crate) fn pair(
    e: &Experiment,
    ctx: &RunContext,
    batch: &Batch,
    i: usize,
    tips: Option<&Arc<TipTracks>>,
) -> (Trace, Trace, bool) {
    let d = draw(e, &batch.sampler, &batch.reference, i);
    let pulses = pulse_schedule(
        &e.check,
        e.sim.duration,
        &mut run_rng(e.seed, stream::PULSES, i as u64),
    );
    let setup = ctx.setup(d.reference.clone(), Vec::new(), d.seed);
    let mut p = ctx.plant(batch.plant, &d.params).unwrap();
    p.reset(&d.initial);
    let mut c = MmiController::new(e.controller.mmi.clone(), &e.plant, e.sim.sample_period);
    if let Some(t) = tips {
        c.set_tip_tracks(Arc::clone(t));
    }
    c.reset();
    let init = d.initial;
    let (plain, pulsed) = simulate_pair(p.as_mut(), &mut c, &setup, &pulses, &|p| p.reset(&init));
    (plain, pulsed, c.replays_tip_track())
}

fn check(plant: PlantKind, reference: ReferenceKind) {
    let mut e = exp();
    let ctx = RunContext::new(&e, false).unwrap();
    let r = e.reference(reference).unwrap();
    let batch = Batch::new(&ctx, plant, ControllerKind::Mmi, r.clone(), 8);
    let n = e.n_samples();
    let full = Arc::new(TipTracks::new(n));
    let short = Arc::new(TipTracks::new(n / 3));
    for i in 0..3 {
        let (plain_ref, pulsed_ref, replayed) = pair(&e, &ctx, &batch, i, None);
        assert!(!replayed);
        for (name, tips) in [("full", &full), ("short", &short)] {
            let (plain, pulsed, replayed) = pair(&e, &ctx, &batch, i, Some(tips));
            let what = format!("{plant:?} {reference:?} run {i}, {name} track");
            assert_eq!(bits(&plain), bits(&plain_ref), "plain, {what}");
            assert_eq!(bits(&pulsed), bits(&pulsed_ref), "pulsed, {what}");
            // a full track is replayed to the end; past a short one the filters compute on
            assert_eq!(replayed, name == "full", "{what}");
        }
        assert_ne!(bits(&plain_ref), bits(&pulsed_ref));
    }
    // one start, one reference: one track each, recorded once
    assert_eq!((full.len(), short.len()), (1, 1));
    // another start is another track, and its runs are still the computed ones
    e.sim.initial.x0 += 1e-3;
    let ctx = RunContext::new(&e, false).unwrap();
    let batch = Batch::new(&ctx, plant, ControllerKind::Mmi, r, 8);
    let (plain_ref, pulsed_ref, _) = pair(&e, &ctx, &batch, 0, None);
    let (plain, pulsed, replayed) = pair(&e, &ctx, &batch, 0, Some(&full));
    assert!(replayed);
    assert_eq!(full.len(), 2);
    assert_eq!(bits(&plain), bits(&plain_ref));
    assert_eq!(bits(&pulsed), bits(&pulsed_ref));
}

#[test]
fn replayed_tip_tracks_give_the_computed_runs_rigid() {
    check(PlantKind::Rigid, ReferenceKind::Harmonic);
    check(PlantKind::Rigid, ReferenceKind::Rectangular);
}

#[test]
fn replayed_tip_tracks_give_the_computed_runs_fe() {
    check(PlantKind::Fe, ReferenceKind::Harmonic);
}

/// The batch's own runs replay its track: after a few runs of `Batch::run` it holds one, and
/// the records are those of the same batch with a track of no rows (every run computing its
/// tip reference from sample 0 on).
#[test]
fn batch_runs_share_one_track() {
    let e = exp();
    let ctx = RunContext::new(&e, false).unwrap();
    let r = e.reference(ReferenceKind::Harmonic).unwrap();
    let batch = Batch::new(&ctx, PlantKind::Rigid, ControllerKind::Mmi, r, 8);
    let mut computed = batch.clone();
    computed.tips = Arc::new(TipTracks::new(0));
    for i in 0..4 {
        let a = batch.run(i).unwrap();
        let b = computed.run(i).unwrap();
        assert_eq!(
            format!("{:?}", a.record),
            format!("{:?}", b.record),
            "run {i}"
        );
        assert_eq!(bits(&a.plain), bits(&b.plain), "run {i}");
    }
    assert_eq!(batch.tips.len(), 1);
}

/// `MmiController::copy_for_two_steps` (level B's finite-difference copies): of a controller
/// replaying a track, the steps at `k` and the sliding variables at `k + 1` are a plain
/// clone's of a controller that computes its tip reference, bit for bit, at samples along a
/// rigid run, the last two included (where the track ends within the two samples and the
/// copy keeps it).
#[test]
fn copies_for_two_steps_give_a_clones_bits() {
    use mmi_workbench::controller::Measurement;
    use mmi_workbench::plant::rigid::RigidPlant;
    use mmi_workbench::plant::Plant;
    let e = exp();
    let t_s = e.sim.sample_period;
    let r = e.reference(ReferenceKind::Harmonic).unwrap();
    let n = e.n_samples();
    let mut plant = RigidPlant::new(e.plant.clone(), t_s, 2);
    plant.reset(&e.sim.initial);
    let new = || MmiController::new(e.controller.mmi.clone(), &e.plant, t_s);
    let (mut plain, mut tracked) = (new(), new());
    tracked.set_tip_tracks(Arc::new(TipTracks::new(n)));
    plain.reset();
    tracked.reset();
    let measure = |p: &RigidPlant, k: usize| Measurement::exact(k as f64 * t_s, &p.outputs());
    let mut checked = 0;
    for k in 0..n {
        if k % 97 == 5 || k + 2 >= n {
            let two = |c: &MmiController| {
                let mut c = c.clone();
                let mut p = plant.clone();
                let u = c.step(k, &measure(&p, k), &r);
                let s = c.signals();
                p.advance(u, 0.0);
                let (sx1, sf1) = c.sliding_variables(k + 1, &measure(&p, k + 1), &r);
                [u, s.s_x, s.s_f, s.y_f, sx1, sf1].map(f64::to_bits)
            };
            let copy = tracked.copy_for_two_steps(k);
            assert_eq!(two(&copy), two(&plain), "sample {k}");
            checked += 1;
        }
        let m = measure(&plant, k);
        let u = plain.step(k, &m, &r);
        assert_eq!(tracked.step(k, &m, &r).to_bits(), u.to_bits());
        plant.advance(u, 0.0);
    }
    assert!(tracked.replays_tip_track() && checked > 10, "{checked}");
}
