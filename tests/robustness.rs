//! The robustness score rho (issue 15) on real runs: rho > 0 exactly when the run passes both
//! the decisive Theorem 1 verdict and the ground truth, on both references, on a batch wide
//! enough (uncertainty level 4) that both passing and failing runs occur.
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::montecarlo::runner::Batch;
use mmi_workbench::sim::run::RunContext;

#[test]
fn rho_is_positive_exactly_when_the_run_passes() {
    let mut e = Experiment::load(std::path::Path::new("tests/data/small.toml")).unwrap();
    e.uncertainty = e.uncertainty.at_level(4.0).unwrap();
    let ctx = RunContext::new(&e, false).unwrap();
    let (mut pass, mut fail) = (0, 0);
    for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
        let reference = e.reference(kind).unwrap();
        let batch = Batch::new(&ctx, PlantKind::Rigid, ControllerKind::Mmi, reference, 24);
        for i in 0..24 {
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
            if passes {
                pass += 1
            } else {
                fail += 1
            }
        }
    }
    eprintln!("{pass} passing, {fail} failing");
    assert!(pass > 0 && fail > 0, "{pass} passing, {fail} failing");
}
