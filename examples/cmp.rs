use mmi_workbench::config::Experiment;
use mmi_workbench::plant::fe::FePlant;
use mmi_workbench::plant::rigid::RigidPlant;
use mmi_workbench::plant::Plant;
fn main() {
    let mut exp = Experiment::load("experiments/paper.toml".as_ref()).unwrap();
    exp.fe.modes = 1;
    let mut a = RigidPlant::new(exp.plant.clone(), 1e-3, 10);
    let mut b = FePlant::new(exp.plant.clone(), &exp.fe, 1e-3, 10).unwrap();
    a.reset(&Default::default());
    b.reset(&Default::default());
    for k in 0..300 {
        let u = 100.0 * (k as f64 * 0.02).sin();
        a.advance(u, 0.0);
        b.advance(u, 0.0);
        if k % 30 == 0 {
            let (oa, ob) = (a.outputs(), b.outputs());
            println!("{k} rigid x {:.5} xd {:.5} y {:.5} yd {:.5} f {:.2} fd {:.1}\n    fe    x {:.5} xd {:.5} y {:.5} yd {:.5} f {:.2} fd {:.1}", oa.x, oa.xd, oa.y, oa.yd, oa.f, oa.fd, ob.x, ob.xd, ob.y, ob.yd, ob.f, ob.fd);
        }
    }
}
