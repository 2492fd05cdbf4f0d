//! The robustness score rho (issue 15) on real runs: rho > 0 exactly when the run passes both
//! the decisive Theorem 1 verdict and the ground truth, on both references, on a batch wide
//! enough (uncertainty level 4) that both passing and failing runs occur; and subset
//! simulation's score (`subset_score`) has the sign of rho on every one of them, rigid and FE.
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::montecarlo::robustness::subset_score;
use mmi_workbench::montecarlo::runner::{judged_modules, Batch};
use mmi_workbench::sim::run::RunContext;

/// Check rho and the subset score on `runs` runs of `plant` at `level`; (passing, failing).
fn check_signs(path: &str, plant: PlantKind, level: f64, runs: usize) -> (usize, usize) {
    let mut e = Experiment::load(std::path::Path::new(path)).unwrap();
    e.uncertainty = e.uncertainty.at_level(level).unwrap();
    let ctx = RunContext::new(&e, false).unwrap();
    let judged = judged_modules(ControllerKind::Mmi);
    let (mut pass, mut fail) = (0, 0);
    for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
        let reference = e.reference(kind).unwrap();
        let batch = Batch::new(&ctx, plant, ControllerKind::Mmi, reference, runs);
        for i in 0..runs {
            let r = batch.run(i).unwrap().record;
            let passes = r.theorem1 && r.ground_truth;
            assert!(!r.robustness.is_nan(), "run {i}: NaN rho");
            assert_eq!(
                r.robustness > 0.0,
                passes,
                "{kind:?} run {i}: rho {} but theorem1 {} ground truth {}",
                r.robustness,
                r.theorem1,
                r.ground_truth
            );
            let s = subset_score(&r, &e.check, judged);
            assert_eq!(
                s > 0.0,
                passes,
                "{kind:?} run {i}: subset score {s}, rho {}",
                r.robustness
            );
            assert!(s <= r.robustness, "{kind:?} run {i}: {s} > rho");
            if passes {
                pass += 1
            } else {
                fail += 1
            }
        }
    }
    (pass, fail)
}

#[test]
fn rho_is_positive_exactly_when_the_run_passes() {
    let (pass, fail) = check_signs("tests/data/small.toml", PlantKind::Rigid, 4.0, 24);
    eprintln!("{pass} passing, {fail} failing");
    assert!(pass > 0 && fail > 0, "{pass} passing, {fail} failing");
}

#[test]
fn the_subset_score_has_the_sign_of_rho_on_fe_runs() {
    // the FE plant of paper.toml at level 2 (+/-20 %), where about a fifth of the runs fail
    let (pass, fail) = check_signs("experiments/paper.toml", PlantKind::Fe, 2.0, 40);
    eprintln!("{pass} passing, {fail} failing");
    assert!(pass > 0 && fail > 0, "{pass} passing, {fail} failing");
}
