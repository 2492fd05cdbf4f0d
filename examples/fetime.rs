use mmi_workbench::config::Experiment;
use mmi_workbench::plant::fe::{FeModel, FePlant};
use mmi_workbench::plant::Plant;
fn main() {
    let exp = Experiment::load("experiments/paper.toml".as_ref()).unwrap();
    let t0 = std::time::Instant::now();
    let m = FeModel::build(&exp.plant, &exp.fe).unwrap();
    let t1 = t0.elapsed();
    let mut p = FePlant::from_model(&m, 5, exp.sim.sample_period, exp.sim.substeps).unwrap();
    let t2 = t0.elapsed();
    p.reset(&Default::default());
    for k in 0..10000 {
        p.advance(100.0 * (k as f64 * 0.004).sin(), 0.0);
    }
    let t3 = t0.elapsed();
    let g = m.participation();
    println!("G {:?} m_tot {}", &g[..5], m.beam_and_tip_mass());
    let sh = m.shapes();
    println!(
        "shape rows {} cols {}; last rows col0: {} {}",
        sh.nrows(),
        sh.ncols(),
        sh[(sh.nrows() - 2, 0)],
        sh[(sh.nrows() - 1, 0)]
    );
    println!(
        "build {:?} from_model {:?} 10 s run {:?} tip {}",
        t1,
        t2 - t1,
        t3 - t2,
        p.outputs().y
    );
}
