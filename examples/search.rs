//! Scratch random search of MMI parameters on the nominal FE plant.
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::controller::GParams;
use mmi_workbench::sim::run::RunContext;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
fn main() {
    let exp0 = Experiment::load("experiments/paper.toml".as_ref()).unwrap();
    let ctx0 = RunContext::new(&exp0, false).unwrap();
    let n: usize = std::env::args().nth(1).map_or(200, |v| v.parse().unwrap());
    let plant = if std::env::args().nth(2).as_deref() == Some("rigid") {
        PlantKind::Rigid
    } else {
        PlantKind::Fe
    };
    let mut res: Vec<(f64, String)> = (0..n).into_par_iter().map(|i| {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(i as u64 + 1000);
        let mut ctx = ctx0.clone();
        let m = &mut ctx.exp.controller.mmi;
        let center: Option<Vec<f64>> = std::env::var("CENTER").ok().map(|c| c.split(',').map(|v| v.parse().unwrap()).collect());
        let mut ci = 0usize;
        let mut lg = |rng: &mut rand_pcg::Pcg64Mcg, a: f64, b: f64| {
            let v = match &center {
                Some(c) => { let spread: f64 = std::env::var("SPREAD").ok().map_or(0.2, |v| v.parse().unwrap()); (c[ci] * (spread * (2.0 * rng.random::<f64>() - 1.0)).exp()).clamp(a * 0.5, b * 2.0) }
                None => (a.ln() + rng.random::<f64>() * (b / a).ln()).exp(),
            };
            ci += 1;
            v
        };
        m.base.proximity = lg(&mut rng, 0.2, 0.95).min(0.98);
        m.base.slope = lg(&mut rng, 20.0, 500.0);
        m.actuator.proximity = lg(&mut rng, 0.2, 0.95).min(0.98);
        m.actuator.slope = lg(&mut rng, 20.0, 500.0);
        let tw = lg(&mut rng, 10.0, 150.0); let tz = lg(&mut rng, 0.2, 2.0);
        m.tip_law = GParams::linear(tw, tz);
        let fw = lg(&mut rng, 150.0, 1500.0); let fz = lg(&mut rng, 0.5, 1.2);
        m.force_filter = GParams::linear(fw, fz);
        let tau = lg(&mut rng, 1e-4, 3e-3);
        let pw = lg(&mut rng, 10.0, 40.0);
        let pz = lg(&mut rng, 0.5, 1.0);
        m.prefilter = GParams::linear(pw, pz);
        let ow = lg(&mut rng, 10.0, 40.0);
        let oz = lg(&mut rng, 0.7, 1.5);
        m.output_filter = GParams::linear(ow, oz);
        m.derivative_tau = tau; m.second_derivative_tau = tau;
        let desc = format!("rx {:.3} Lx {:.1} rf {:.3} LF {:.1} tip {:.1}/{:.2} ff {:.0}/{:.2} tau {:.5} pre {:.1}/{:.2} out {:.1}/{:.2} CENTER={},{},{},{},{},{},{},{},{},{},{},{},{}", m.base.proximity, m.base.slope, m.actuator.proximity, m.actuator.slope, tw, tz, fw, fz, tau, pw, pz, ow, oz, m.base.proximity, m.base.slope, m.actuator.proximity, m.actuator.slope, tw, tz, fw, fz, tau, pw, pz, ow, oz);
        let mut score = 0.0; let mut txt = String::new();
        let ndraw: usize = std::env::var("DRAWS").ok().map_or(0, |v| v.parse().unwrap());
        let names = ["cart_mass","tip_mass","beam_mass","youngs_modulus","beam_damping","k1","k3","c1","c2","c3","d0","d3","act_zeta","act_omega"];
        for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
          let mut worst = 0.0f64; let mut wtxt = String::new();
          for d in 0..=ndraw {
            let mut actual = ctx.exp.plant.clone();
            if d > 0 { let mut r2 = rand_pcg::Pcg64Mcg::seed_from_u64(d as u64 * 77); for n in names { *actual.get_mut(n).unwrap() *= 1.0 + r2.random_range(-0.1..0.1); } }
            let setup = ctx.setup(ctx.exp.reference(kind).unwrap(), vec![], 1);
            let (_tr, mt) = ctx.run(plant, ControllerKind::Mmi, &actual, &setup).unwrap();
            let mut sc = 0.0;
            let sat = mt.saturated_fraction.unwrap_or(1.0);
            let resid = mt.residual_vibration_m.unwrap_or(1.0);
            if kind == ReferenceKind::Harmonic {
                let r = mt.tip_rms_error_m.unwrap_or(1.0);
                sc += r / 1e-3 + resid / 2e-4 + sat * 100.0;
                if d == 0 { txt += &format!(" H rms {:.2e} res {:.2e} sat {:.3}", r, resid, sat); }
                if sc > worst { wtxt = format!(" [worst H rms {:.2e} res {:.2e} sat {:.3}]", r, resid, sat); }
            } else {
                let st = mt.settling_time_s.unwrap_or(10.0);
                let ov = mt.overshoot_fraction.unwrap_or(1.0);
                sc += st / 0.6 + ov / 0.02 + resid / 2e-4 + sat * 100.0;
                if d == 0 { txt += &format!(" R set {:.3} ov {:.4} res {:.2e} sat {:.3}", st, ov, resid, sat); }
                if sc > worst { wtxt = format!(" [worst R set {:.3} ov {:.4} res {:.2e} sat {:.3}]", st, ov, resid, sat); }
            }
            if d == 0 { score += sc; }
            worst = worst.max(sc);
          }
          score += worst; txt += &wtxt;
        }
        (score, format!("{score:8.3} {desc} |{txt}"))
    }).collect();
    res.sort_by(|a, b| a.0.total_cmp(&b.0));
    for r in res.iter().take(15) {
        println!("{}", r.1);
    }
}
