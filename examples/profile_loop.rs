//! Fixed work for instruction-count profiling (`valgrind --tool=callgrind`): `N` 10 s rigid
//! closed-loop runs of paper.toml (the `closed_loop_rigid_10s` bench's work) and `M` Monte
//! Carlo FE runs of `mmi check` (draw, FE build, plain and pulsed simulation, metrics).
//! Usage: `profile_loop [N] [M] [RIGID_SUBSTEPS]` (defaults 10, 0 and paper.toml's). Prints the
//! total sample count, and on stderr the fastest rigid run's wall time (a latency-bound run on
//! a VM whose speed drifts is best compared by its minimum).
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::montecarlo::runner::Batch;
use mmi_workbench::sim::run::RunContext;
use mmi_workbench::sim::simulate;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(Ok(10), |s| s.parse())?;
    let m: usize = args.next().map_or(Ok(0), |s| s.parse())?;
    let substeps: Option<usize> = args.next().map(|s| s.parse()).transpose()?;
    let mut exp = Experiment::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/experiments/paper.toml"
    )))?;
    if substeps.is_some() {
        exp.sim.rigid_substeps = substeps;
    }
    let ctx = RunContext::new(&exp, false)?;
    let reference = exp.reference(ReferenceKind::Harmonic)?;
    let mut setup = ctx.setup(reference, vec![], 1);
    setup.stations.clear();
    let mut p = ctx.plant(PlantKind::Rigid, &exp.plant)?;
    let mut ctl = ctx.controller(ControllerKind::Mmi);
    let mut total = 0;
    let mut fastest = f64::INFINITY;
    for _ in 0..n {
        let t0 = std::time::Instant::now();
        p.reset(&exp.sim.initial);
        total += simulate(p.as_mut(), ctl.as_mut(), &setup).samples.len();
        fastest = fastest.min(t0.elapsed().as_secs_f64());
    }
    if n > 0 {
        eprintln!("fastest rigid run: {:.3} ms", fastest * 1e3);
    }
    let batch = Batch::new(
        &ctx,
        PlantKind::Fe,
        ControllerKind::Mmi,
        setup.reference,
        1000,
    );
    for i in 0..m {
        total += usize::from(batch.run(i)?.record.theorem1);
    }
    println!("{total}");
    Ok(())
}
