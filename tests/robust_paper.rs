//! Theorem 2 on paper.toml (experiments/paper.toml; `EXP=prototype` for
//! experiments/prototype.toml) (rigid plant, harmonic reference, 50 draws +-10 % on SPEC
//! section 6's fourteen parameters, seed 7). Slow: run with
//! `cargo test --release --test robust_paper -- --ignored --nocapture`; prints the report
//! (`REF=rect` for the rectangular reference, `MARGIN_B=1` for the level-B margins).
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::controller::mmi::MmiController;
use mmi_workbench::plant::rigid::RigidPlant;
use mmi_workbench::plant::{PhysicalParams, Plant};
use mmi_workbench::sim::{simulate, SimSetup, Trace};
use mmi_workbench::stability::level_b::LevelBOptions;
use mmi_workbench::stability::robust::{self, RobustOptions, Runs};
use mmi_workbench::stability::ParamBox;
use rand::{Rng, SeedableRng};
use std::path::Path;

const UNCERTAIN: [&str; 14] = [
    "cart_mass",
    "tip_mass",
    "beam_mass",
    "youngs_modulus",
    "beam_damping",
    "k1",
    "k3",
    "c1",
    "c2",
    "c3",
    "d0",
    "d3",
    "act_zeta",
    "act_omega",
];

/// `experiments/$EXP.toml` (default `paper`).
fn experiment() -> std::path::PathBuf {
    let name = std::env::var("EXP").unwrap_or_else(|_| "paper".into());
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("experiments/{name}.toml"))
}

#[test]
#[ignore = "slow: the full Theorem 2 analysis of paper.toml"]
fn paper_theorem2() {
    let exp = Experiment::load(&experiment()).unwrap();
    let n_draws: usize = std::env::var("DRAWS")
        .ok()
        .map_or(50, |v| v.parse().unwrap());
    let t = exp.sim.sample_period;
    let su = SimSetup {
        sample_period: t,
        n_samples: exp.n_samples(),
        reference: exp
            .reference(if std::env::var("REF").as_deref() == Ok("rect") {
                ReferenceKind::Rectangular
            } else {
                ReferenceKind::Harmonic
            })
            .unwrap(),
        sensors: exp.sensors,
        gauge_coeffs: None,
        stations: vec![],
        pulses: vec![],
        divergence_bound: 50.0,
        noise_seed: 1,
    };
    let run = |p: &PhysicalParams| -> Trace {
        let mut plant = RigidPlant::new(p.clone(), t, exp.sim.substeps);
        plant.reset(&exp.sim.initial);
        let mut c = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
        simulate(&mut plant, &mut c, &su)
    };
    let t0 = std::time::Instant::now();
    let nominal = run(&exp.plant);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let mut draws = Vec::new();
    for _ in 0..n_draws {
        let mut p = exp.plant.clone();
        for n in UNCERTAIN {
            *p.get_mut(n).unwrap() *= 1.0 + rng.random_range(-0.1..0.1);
        }
        let tr = run(&p);
        draws.push((p, tr));
    }
    let sat: Vec<f64> = draws
        .iter()
        .map(|(_, tr)| {
            tr.samples
                .iter()
                .filter(|s| s.t > 0.5 && s.u_raw.abs() >= exp.plant.u_max)
                .count() as f64
                / tr.samples.len() as f64
        })
        .collect();
    eprintln!(
        "simulated {} runs in {:.1} s",
        n_draws + 1,
        t0.elapsed().as_secs_f64()
    );
    let pbox = ParamBox::uniform_percent(&exp.plant, &UNCERTAIN, 10.0).unwrap();
    let opts = RobustOptions {
        level_b: LevelBOptions {
            substeps: exp.sim.substeps,
            ..LevelBOptions::default()
        },
        level_b_margin: std::env::var("MARGIN_B").is_ok(),
        ..RobustOptions::default()
    };
    let runs = Runs {
        p0: &exp.plant,
        mmi: &exp.controller.mmi,
        setup: &su,
        initial: exp.sim.initial,
        nominal: &nominal,
        draws: &draws,
        rigid_traces: true,
    };
    let t1 = std::time::Instant::now();
    let r = robust::analyze(&pbox, &runs, &opts).unwrap();
    eprintln!("analysis in {:.1} s", t1.elapsed().as_secs_f64());
    let mut v = serde_json::to_value(&r).unwrap();
    let per_run = v["level_b_runs"]["runs"].take();
    println!("{}", serde_json::to_string_pretty(&v).unwrap());
    let mut chat = (f64::INFINITY, f64::NEG_INFINITY, 0usize);
    let mut clean = (f64::INFINITY, f64::NEG_INFINITY, 0usize);
    for (i, rb) in r.level_b_runs.runs.iter().enumerate() {
        let rb = rb.as_ref().unwrap();
        let a = rb.alpha_x.1;
        let c = if sat[i] > 0.01 { &mut chat } else { &mut clean };
        *c = (c.0.min(a), c.1.max(a), c.2 + 1);
        println!(
            "draw {i:2} sat {:.3} max alpha_B base {:.3} act {:.3} (t {:.3})",
            sat[i], a, rb.alpha_f.1, rb.t_alpha_x_max
        );
    }
    println!(
        "chattering ({}): base max alpha_B in [{:.3}, {:.3}]; clean ({}): [{:.3}, {:.3}]",
        chat.2, chat.0, chat.1, clean.2, clean.0, clean.1
    );
    let _ = per_run;
    // what SPEC section 4 reports, as assertions: level A passes, the bound dominates the
    // residual of the draws that stay in the envelope, level B per run separates the draws
    assert!(r.level_a.base.pass && r.level_a.actuator.pass);
    for m in [
        &r.level_a.base,
        &r.level_a.actuator,
        &r.level_b.base,
        &r.level_b.actuator,
    ] {
        if let Some(e) = m.empirical_max {
            assert!(e <= m.beta_sup, "empirical {e} > sup |beta| {}", m.beta_sup);
        }
    }
    if std::env::var("REF").is_err() {
        // harmonic only: on the rectangle a few draws chatter briefly after the first jump
        // (saturated < 1 % of the run) and are counted clean by the saturation threshold
        // (paper.toml's rigid draws may all be clean; the prototype's are not)
        assert!(clean.2 > 0 && clean.1 < 1.0);
        if chat.2 > 0 {
            assert!(chat.0 > 1.0);
        }
    }
    // the level-B worst case of the box, simulated: does that plant chatter?
    let mut pw = exp.plant.clone();
    for (k, v) in &r.level_b.base.worst_case {
        *pw.get_mut(k).unwrap() = *v;
    }
    let trw = run(&pw);
    let satw = trw
        .samples
        .iter()
        .filter(|s| s.t > 0.5 && s.u_raw.abs() >= exp.plant.u_max)
        .count() as f64
        / trw.samples.len() as f64;
    let mut pl = RigidPlant::new(pw.clone(), t, exp.sim.substeps);
    pl.reset(&exp.sim.initial);
    let c = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
    let rb = mmi_workbench::stability::level_b::run_alpha_b(
        &pl,
        &c,
        &su,
        Some(&trw),
        0.5,
        20,
        &opts.level_b,
    )
    .unwrap();
    println!(
        "level-B worst case simulated: saturated fraction {satw:.3}, own-state max alpha_B base {:.3}, stop {}",
        rb.alpha_x.1,
        trw.stop.label()
    );
}

// Diagnostics: per draw, the level-A residual max of both modules and the actuator's parts
// (hold remainder, saturation piece): where the empirical residual comes from.
#[test]
#[ignore = "slow: diagnostics"]
fn paper_level_a_residuals() {
    use mmi_workbench::stability::level_a::{self, Design};
    let exp = Experiment::load(&experiment()).unwrap();
    let t = exp.sim.sample_period;
    let su = SimSetup {
        sample_period: t,
        n_samples: exp.n_samples(),
        reference: exp.reference(ReferenceKind::Harmonic).unwrap(),
        sensors: exp.sensors,
        gauge_coeffs: None,
        stations: vec![],
        pulses: vec![],
        divergence_bound: 50.0,
        noise_seed: 1,
    };
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let db = Design::base(&exp.controller.mmi, t);
    let da = Design::actuator(&exp.controller.mmi, t);
    for i in 0..50 {
        let mut p = exp.plant.clone();
        for n in UNCERTAIN {
            *p.get_mut(n).unwrap() *= 1.0 + rng.random_range(-0.1..0.1);
        }
        let mut plant = RigidPlant::new(p.clone(), t, exp.sim.substeps);
        plant.reset(&exp.sim.initial);
        let mut c = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
        let tr = simulate(&mut plant, &mut c, &su);
        let zb = level_a::base_states(&tr, &exp.controller.mmi, &p, 0.5, 1).unwrap();
        let za = level_a::actuator_states(&tr, &exp.controller.mmi, &p, 0.5, 1).unwrap();
        let rb = zb
            .iter()
            .map(|z| level_a::base_beta(&p, &exp.plant, &db, z).abs())
            .fold(0.0, f64::max);
        let ra = za
            .iter()
            .map(|z| level_a::actuator_beta(&p, &exp.plant, &da, z).abs())
            .fold(0.0, f64::max);
        let smax = za.iter().map(|z| z.s.abs()).fold(0.0, f64::max);
        let hmax = za.iter().map(|z| z.hold_rem.abs()).fold(0.0, f64::max);
        let satmax = za.iter().map(|z| z.sat_dev.abs()).fold(0.0, f64::max);
        println!("draw {i} stop {} base {rb:.3e} act {ra:.3e} |s_F| {smax:.3e} hold {hmax:.3e} sat {satmax:.3e}", tr.stop.label());
    }
}
