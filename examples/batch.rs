use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::montecarlo::runner::Batch;
use mmi_workbench::sim::run::RunContext;
use rayon::prelude::*;
fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("experiments/paper.toml".into());
    let n: usize = std::env::args().nth(2).map_or(50, |v| v.parse().unwrap());
    let kind = if std::env::args().nth(3).as_deref() == Some("rect") {
        ReferenceKind::Rectangular
    } else {
        ReferenceKind::Harmonic
    };
    let plant = if std::env::args().nth(4).as_deref() == Some("rigid") {
        PlantKind::Rigid
    } else {
        PlantKind::Fe
    };
    let exp = Experiment::load(path.as_ref()).unwrap();
    let ctx = RunContext::new(&exp, false).unwrap();
    let t0 = std::time::Instant::now();
    let b = Batch::new(
        &ctx,
        plant,
        ControllerKind::Mmi,
        exp.reference(kind).unwrap(),
        n,
    );
    let recs: Vec<_> = (0..n)
        .into_par_iter()
        .map(|i| b.run(i).unwrap().record)
        .collect();
    let gt = recs.iter().filter(|r| r.ground_truth).count();
    let t1 = recs.iter().filter(|r| r.theorem1).count();
    let both = recs.iter().filter(|r| r.theorem1 && r.ground_truth).count();
    let sat = recs.iter().filter(|r| !r.saturation_pass).count();
    for r in recs
        .iter()
        .filter(|r| !r.ground_truth || !r.theorem1)
        .take(10)
    {
        println!(
            "{} rms {:?} res {:?} set {:?} ov {:?} sat {:.3} decay {:?} stop {}",
            r.index,
            r.tip_rms_error_m,
            r.residual_vibration_m,
            r.settling_time_s,
            r.overshoot_fraction,
            r.saturated_fraction,
            r.decay_ratio_max,
            r.stop
        );
    }
    let worst = recs
        .iter()
        .filter_map(|r| r.tip_rms_error_m)
        .fold(0.0, f64::max);
    let maxdec = recs
        .iter()
        .map(|r| r.decay_ratio_max)
        .fold([0.0f64; 3], |a, b| {
            [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])]
        });
    println!("{n} runs in {:?}: ground truth {gt}, theorem1 {t1}, both {both}, sustained saturation {sat}; worst rms {worst:.3e}; max decay {maxdec:?}", t0.elapsed());
}
