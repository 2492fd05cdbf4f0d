use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::sim::run::RunContext;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let exp = Experiment::load(path.as_ref()).unwrap();
    let ctx = RunContext::new(&exp, false).unwrap();
    let setup = ctx.setup(exp.reference(ReferenceKind::Harmonic).unwrap(), vec![], 1);
    let (tr, _) = ctx
        .run(PlantKind::Fe, ControllerKind::Mmi, &exp.plant, &setup)
        .unwrap();
    for s in tr.samples.iter().take(60) {
        println!("{:.3} yf {:.5} y {:.5} x {:.5} xd {:.5} w {:.6} F {:.1} Ff {:.1} Fd {:.1} u {:.1} sx {:.4}", s.t, s.y_f, s.y, s.x, s.x_d, s.w, s.f, s.f_f, s.f_d, s.u, s.s_x);
    }
}
