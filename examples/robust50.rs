use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::controller::mmi::MmiController;
use mmi_workbench::plant::rigid::RigidPlant;
use mmi_workbench::plant::Plant;
use mmi_workbench::sim::{simulate, SimSetup};
use rand::{Rng, SeedableRng};

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("experiments/paper.toml".into());
    let kind = if std::env::args().nth(2).as_deref() == Some("rect") {
        ReferenceKind::Rectangular
    } else {
        ReferenceKind::Harmonic
    };
    let mut exp = Experiment::load(path.as_ref()).unwrap();
    let env = |k: &str| std::env::var(k).ok().map(|v| v.parse::<f64>().unwrap());
    {
        let m = &mut exp.controller.mmi;
        if let Some(v) = env("RHOX") {
            m.base.proximity = v;
        }
        if let Some(v) = env("LX") {
            m.base.slope = v;
        }
        if let Some(v) = env("RHOF") {
            m.actuator.proximity = v;
        }
        if let Some(v) = env("LF") {
            m.actuator.slope = v;
        }
        if let Some(v) = env("WF") {
            let z = m.force_filter.mu / (2.0 * m.force_filter.lam.sqrt());
            m.force_filter = mmi_workbench::controller::GParams::linear(v, z);
        }
        if let Some(v) = env("WT") {
            let z = env("ZT").unwrap_or(m.tip_law.mu / (2.0 * m.tip_law.lam.sqrt()));
            m.tip_law = mmi_workbench::controller::GParams::linear(v, z);
        }
        if let Some(v) = env("TAU") {
            m.derivative_tau = v;
            m.second_derivative_tau = v;
        }
    }
    let all = "cart_mass,tip_mass,beam_mass,youngs_modulus,beam_damping,k1,k3,c1,c2,c3,d0,d3,act_zeta,act_omega".to_string();
    let names_s = std::env::var("NAMES").unwrap_or(all);
    let names: Vec<&str> = names_s.split(',').collect();
    let quiet = std::env::var("Q").is_ok();
    let pct = std::env::var("PCT")
        .ok()
        .map_or(0.1, |v| v.parse::<f64>().unwrap());
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let (mut chat, mut bad) = (0, 0);
    for i in 0..50 {
        let mut p = exp.plant.clone();
        for &n in &names {
            let v = p.get_mut(n).unwrap();
            *v *= 1.0 + rng.random_range(-pct..pct);
        }
        let mut plant = RigidPlant::new(p, exp.sim.sample_period, exp.sim.substeps);
        plant.reset(&exp.sim.initial);
        let mut c = MmiController::new(
            exp.controller.mmi.clone(),
            &exp.plant,
            exp.sim.sample_period,
        );
        let setup = SimSetup {
            sample_period: exp.sim.sample_period,
            n_samples: exp.n_samples(),
            reference: exp.reference(kind).unwrap(),
            sensors: exp.sensors,
            gauge_coeffs: None,
            stations: vec![],
            pulses: vec![],
            divergence_bound: 50.0,
            noise_seed: 1,
        };
        let tr = simulate(&mut plant, &mut c, &setup);
        let s: Vec<_> = tr.samples.iter().filter(|s| s.t >= 2.0).collect();
        let rms = (s.iter().map(|s| (s.y - s.y_d).powi(2)).sum::<f64>() / s.len() as f64).sqrt();
        let sat = tr
            .samples
            .iter()
            .filter(|s| s.t > 0.5 && s.u_raw.abs() >= exp.plant.u_max)
            .count() as f64
            / tr.samples.len() as f64;
        let du: f64 = tr
            .samples
            .windows(2)
            .filter(|w| w[0].t > 2.0)
            .map(|w| (w[1].u - w[0].u).abs())
            .fold(0.0, f64::max);
        if sat > 0.01 {
            chat += 1;
        }
        if rms > 1e-3 || tr.stop.diverged() {
            bad += 1;
        }
        if !quiet {
            println!(
                "{i:2} rms {rms:.2e} sat {sat:.3} max|du| {du:.0} stop {}",
                tr.stop.label()
            );
        }
    }
    let mut worst = 0.0f64;
    let mut rmsn = 0.0;
    {
        let mut plant = RigidPlant::new(exp.plant.clone(), exp.sim.sample_period, exp.sim.substeps);
        plant.reset(&exp.sim.initial);
        let mut c = MmiController::new(
            exp.controller.mmi.clone(),
            &exp.plant,
            exp.sim.sample_period,
        );
        let setup = SimSetup {
            sample_period: exp.sim.sample_period,
            n_samples: exp.n_samples(),
            reference: exp.reference(kind).unwrap(),
            sensors: exp.sensors,
            gauge_coeffs: None,
            stations: vec![],
            pulses: vec![],
            divergence_bound: 50.0,
            noise_seed: 1,
        };
        let tr = simulate(&mut plant, &mut c, &setup);
        let s: Vec<_> = tr.samples.iter().filter(|s| s.t >= 2.0).collect();
        rmsn = (s.iter().map(|s| (s.y - s.y_d).powi(2)).sum::<f64>() / s.len() as f64).sqrt();
        worst = tr.samples.iter().map(|s| s.u.abs()).fold(0.0, f64::max);
    }
    println!("chatter(>1% sat) {chat}/50, bad tracking {bad}/50; nominal rms {rmsn:.2e} peak u {worst:.0}");
}
