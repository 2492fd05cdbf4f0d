use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::controller::mmi::MmiController;
use mmi_workbench::controller::pd::PdController;
use mmi_workbench::controller::Controller;
use mmi_workbench::plant::rigid::RigidPlant;
use mmi_workbench::plant::Plant;
use mmi_workbench::sim::{simulate, SimSetup};

fn main() {
    let exp = Experiment::load("experiments/paper.toml".as_ref()).unwrap();
    let ctl: String = std::env::args().nth(1).unwrap_or("mmi".into());
    for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
        let r = exp.reference(kind).unwrap();
        let mut plant = RigidPlant::new(exp.plant.clone(), exp.sim.sample_period, exp.sim.substeps);
        plant.reset(&exp.sim.initial);
        let mut c: Box<dyn Controller> = if ctl == "pd" {
            Box::new(PdController::new(
                exp.controller.pd,
                exp.plant.u_max,
                exp.sim.sample_period,
            ))
        } else {
            Box::new(MmiController::new(
                exp.controller.mmi.clone(),
                &exp.plant,
                exp.sim.sample_period,
            ))
        };
        let setup = SimSetup {
            sample_period: exp.sim.sample_period,
            n_samples: exp.n_samples(),
            reference: r.clone(),
            sensors: exp.sensors,
            gauge_coeffs: None,
            stations: vec![],
            pulses: vec![],
            divergence_bound: 50.0,
            noise_seed: 1,
        };
        let tr = simulate(&mut plant, c.as_mut(), &setup);
        let s: Vec<_> = tr.samples.iter().filter(|s| s.t >= 2.0).collect();
        let rms = (s.iter().map(|s| (s.y - s.y_d).powi(2)).sum::<f64>() / s.len() as f64).sqrt();
        let mx = s.iter().map(|s| (s.y - s.y_d).abs()).fold(0.0, f64::max);
        let umax = tr
            .samples
            .iter()
            .filter(|s| s.t > 0.5)
            .map(|s| s.u_raw.abs())
            .fold(0.0, f64::max);
        let sat = tr
            .samples
            .iter()
            .filter(|s| s.u_raw.abs() >= 3000.0)
            .count();
        let ef = s.iter().map(|s| (s.y - s.y_f).abs()).fold(0.0, f64::max);
        println!(
            "{:?}: stop {} rms {:.3e} max {:.3e} |y-yf|max {:.3e} peak|u_raw| {:.1} sat {}",
            kind, tr.stop, rms, mx, ef, umax, sat
        );
        let jumps = r.jumps(10.0);
        let period = std::f64::consts::PI / 4.398;
        for (tj, size) in jumps.iter().copied() {
            if tj + period > 10.0 {
                break;
            }
            let lvl = r.value(tj + 1e-9);
            let hold: Vec<_> = tr
                .samples
                .iter()
                .filter(|s| s.t >= tj && s.t < tj + period)
                .collect();
            let last_out = hold
                .iter()
                .rposition(|s| (s.y - lvl).abs() > 0.02 * size.abs())
                .map_or(0.0, |i| hold[i].t - tj + 1e-3);
            let over = hold
                .iter()
                .map(|s| (s.y - lvl) * size.signum())
                .fold(0.0, f64::max)
                / size.abs();
            let tset = hold
                .iter()
                .find(|s| s.t >= tj + last_out)
                .map(|s| s.t)
                .unwrap_or(tj + period);
            let resid = hold
                .iter()
                .filter(|s| s.t >= tset)
                .map(|s| s.w)
                .collect::<Vec<_>>();
            let mean = resid.iter().sum::<f64>() / resid.len().max(1) as f64;
            let rv = resid.iter().map(|w| (w - mean).abs()).fold(0.0, f64::max);
            println!(
                "  jump t={tj:.3} settle {last_out:.3} overshoot {:.4}% resid(w-mean) {rv:.2e}",
                over * 100.0
            );
        }
        if std::env::var("DUMP").is_ok() {
            for s in tr.samples.iter().take(40) {
                println!("{:.3} yd {:.4} yf {:.4} y {:.4} x {:.4} xd {:.4} F {:.1} Ff {:.1} Fd {:.1} u {:.1}", s.t, s.y_d, s.y_f, s.y, s.x, s.x_d, s.f, s.f_f, s.f_d, s.u);
            }
        }
    }
}
