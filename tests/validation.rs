//! SPEC 3d: every Theorem 1 criterion on cases whose answer is known, then the decisive verdict
//! against the ground truth on a set of Monte Carlo draws where failures exist.
//! `cargo test --release --test validation -- --nocapture` prints the tables of
//! docs/validation.md; `-- --ignored` runs the larger mixed set.
use mmi_workbench::cli::PlantKind;
use mmi_workbench::config::ReferenceKind;
use mmi_workbench::montecarlo::runner::RunRecord;
use mmi_workbench::montecarlo::validation::{
    case_from_runs, case_rows, mixed_sources, mmi_case, run_known_case, run_ratios, run_source,
    simulate_known, CaseVerdict, Confusion, KnownCase, KnownSystem,
};
use mmi_workbench::sim::Pulse;
use std::f64::consts::PI;
use std::path::Path;

const SEED: u64 = 20241214;

fn case(system: KnownSystem, slots_tau: f64) -> CaseVerdict {
    let c = run_known_case(&KnownCase::new(system, slots_tau, 8, SEED)).unwrap();
    eprintln!("{}", case_rows(std::slice::from_ref(&c)));
    c
}

// The known systems' integrator against the closed form of the damped oscillator
// x'' + 2 zeta omega x' + omega^2 x = 0: x(t) = exp(-zeta omega t) (x0 cos(wd t) + (v0 + zeta
// omega x0) / wd sin(wd t)), wd = omega sqrt(1 - zeta^2). RK4 at 1000 steps a period is
// accurate to ~1e-11 of the amplitude; a kick (one force pulse held over whole substeps) adds
// its impulse to the velocity, and the free response from the kicked state is the closed form
// again.
#[test]
fn known_oscillator_integrator_matches_the_closed_form() {
    let (zeta, omega) = (0.1, 3.0);
    let sys = KnownSystem::Oscillator { zeta, omega };
    let wd = omega * (1.0 - zeta * zeta).sqrt();
    let exact = |x0: f64, v0: f64, t: f64| {
        let a = (v0 + zeta * omega * x0) / wd;
        let env = (-zeta * omega * t).exp();
        let x = env * (x0 * (wd * t).cos() + a * (wd * t).sin());
        let v = -zeta * omega * x + env * (-x0 * wd * (wd * t).sin() + a * wd * (wd * t).cos());
        (x, v)
    };
    let period = 2.0 * PI / omega;
    let (t_s, substeps, n) = (period / 100.0, 10, 400);
    let (x0, v0) = (0.7, -1.3);
    let tr = simulate_known(&sys, (x0, v0), t_s, substeps, n, &[]);
    assert_eq!(tr.samples.len(), n);
    for s in &tr.samples {
        let (x, v) = exact(x0, v0, s.t);
        assert!((s.y - x).abs() < 1e-9, "x at t {}: {} vs {x}", s.t, s.y);
        assert!((s.yd - v).abs() < 1e-8, "v at t {}: {} vs {v}", s.t, s.yd);
    }
    // one kick of impulse J (unit mass) over two whole substeps starting on a sample: over so
    // short a pulse the state after it is the free one plus J in velocity, to O(J h)
    let h = t_s / substeps as f64;
    let (t_k, j) = (100.0 * t_s, 1e-3);
    let pulse = Pulse {
        t: t_k,
        duration: 2.0 * h,
        force: j / (2.0 * h),
    };
    let kicked = simulate_known(&sys, (x0, v0), t_s, substeps, n, &[pulse]);
    let (xk, vk) = exact(x0, v0, t_k);
    for s in kicked.samples.iter().filter(|s| s.t > t_k + t_s) {
        // the free response from (x, v + J) at the kick's centre, differenced against the plain
        // run's, is the kick's own response
        let (x, v) = exact(xk, vk + j, s.t - t_k - h);
        let (xp, vp) = exact(xk, vk, s.t - t_k - h);
        let (dx, dv) = (s.y - exact(x0, v0, s.t).0, s.yd - exact(x0, v0, s.t).1);
        assert!(
            (dx - (x - xp)).abs() < 2e-3 * j,
            "kick response x at t {}: {dx} vs {}",
            s.t,
            x - xp
        );
        assert!((dv - (v - vp)).abs() < 2e-3 * j * omega);
    }
}

#[test]
fn damped_oscillators_pass_every_criterion() {
    for &(zeta, omega) in &[
        (0.05, 2.0 * PI),
        (0.2, 2.0 * PI),
        (0.7, 2.0 * PI),
        (0.2, 20.0 * PI),
    ] {
        // six slowest time constants per pulse slot: the tail starts after >= 3.6 of them
        let c = case(KnownSystem::Oscillator { zeta, omega }, 6.0);
        let (paper, decisive) = c.agrees();
        assert!(paper, "3a rejects a damped oscillator: {}", c.label);
        assert!(
            decisive,
            "3b rejects a damped oscillator: {} (max decay ratio {})",
            c.label, c.decay_ratio_max
        );
    }
}

#[test]
fn overdamped_oscillator_decays_but_the_papers_spread_ratio_depends_on_the_window() {
    let sys = KnownSystem::Oscillator {
        zeta: 1.5,
        omega: 2.0 * PI,
    };
    let c = case(sys, 6.0);
    assert!(
        c.decay_pass,
        "3b rejects an overdamped oscillator (max decay ratio {})",
        c.decay_ratio_max
    );
    // An overdamped state changes the sign of x' at most once, so its repulsion samples sit at
    // the start, at the initial amplitude, while the attraction samples go on shrinking to 0:
    // q90(|e| stable) / q90(|e| unstable) then falls as the window grows, whatever the system.
    let short = run_known_case(&KnownCase::new(sys, 1.0, 8, SEED)).unwrap();
    eprintln!("{}", case_rows(std::slice::from_ref(&short)));
    // one time constant per slot puts the tail at 0.6 tau, e^-0.6 = 0.55 of the peak: the
    // decay test must say the window is too short
    assert!(
        !short.decay_pass,
        "3b passes on a window of one time constant (max decay ratio {})",
        short.decay_ratio_max
    );
    assert!(
        c.paper[0].spread_ratio_e < short.paper[0].spread_ratio_e,
        "S_e does not fall with the window: {} (6 tau) vs {} (1 tau)",
        c.paper[0].spread_ratio_e,
        short.paper[0].spread_ratio_e
    );
}

#[test]
fn unstable_oscillator_fails_every_criterion() {
    // short window (3 slots of 2 growth time constants): the state grows by e^6.3, no blow-up
    let c = case(
        KnownSystem::Oscillator {
            zeta: -0.05,
            omega: 2.0 * PI,
        },
        2.0,
    );
    let (paper, decisive) = c.agrees();
    assert!(paper, "3a passes an unstable oscillator");
    assert!(decisive, "3b passes an unstable oscillator");
}

#[test]
fn van_der_pol_limit_cycles_fail_every_criterion() {
    for mu in [0.5, 2.0] {
        let c = case(KnownSystem::VanDerPol { mu }, 3.0);
        let (paper, decisive) = c.agrees();
        assert!(paper, "3a passes a Van der Pol limit cycle, mu = {mu}");
        assert!(
            decisive,
            "3b passes a Van der Pol limit cycle, mu = {mu} (pass share {})",
            c.theorem1_pass_fraction
        );
    }
}

#[test]
fn mmi_with_exponents_0_6_fails() {
    let sources = mixed_sources(Path::new("experiments")).unwrap();
    let src = sources.iter().find(|s| s.label.contains("0.6")).unwrap();
    let c = mmi_case(src, PlantKind::Rigid, 6).unwrap();
    eprintln!("{}", case_rows(std::slice::from_ref(&c)));
    assert_eq!(
        c.theorem1_pass_fraction, 0.0,
        "the decisive verdict passes an exponent-0.6 MMI run"
    );
    assert!(
        !c.paper_pass,
        "the paper's pooled criteria pass the exponent-0.6 MMI loop"
    );
}

fn mixed(runs_each: usize, plant: PlantKind) -> Vec<(String, RunRecord)> {
    let sources = mixed_sources(Path::new("experiments")).unwrap();
    let mut all = Vec::new();
    let mut cases = Vec::new();
    // per module and number (S_e, S_de, stable share): their spread over the good draws
    let mut good: [[Vec<f64>; 3]; 3] = Default::default();
    for s in &sources {
        let (recs, traces) = run_source(s, plant, runs_each).unwrap();
        cases.push(case_from_runs(s, plant, &recs, &traces).unwrap());
        let reference = s.ctx.exp.reference(ReferenceKind::Harmonic).unwrap();
        for (r, tr) in recs.iter().zip(&traces) {
            if r.ground_truth {
                let q = run_ratios(s, tr, &reference);
                for m in 0..3 {
                    for j in 0..3 {
                        good[m][j].push(q[m][j]);
                    }
                }
            }
        }
        all.extend(recs.into_iter().map(|r| (s.label.clone(), r)));
    }
    // the paper's criteria pooled per source, beside the per-run tables
    eprintln!("{}", case_rows(&cases));
    eprintln!("| module | number | min | q10 | median | q90 | max | share > 1 (or > 0.5) |");
    eprintln!("|---|---|---|---|---|---|---|---|");
    for (m, name) in ["output", "base", "actuator"].iter().enumerate() {
        for (j, what) in ["S_e", "S_de", "stable share"].iter().enumerate() {
            let mut v = good[m][j].clone();
            v.sort_by(f64::total_cmp);
            let n = v.len();
            if n == 0 {
                continue;
            }
            let at = |p: f64| v[((n - 1) as f64 * p).round() as usize];
            let cut = if j == 2 { 0.5 } else { 1.0 };
            eprintln!(
                "| {name} | {what} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} |",
                at(0.0),
                at(0.1),
                at(0.5),
                at(0.9),
                at(1.0),
                v.iter().filter(|&&x| x > cut).count() as f64 / n as f64
            );
        }
    }
    all
}

fn report(all: &[(String, RunRecord)]) -> (Confusion, Confusion) {
    eprintln!("| source | run | ground truth | Theorem 1 | paper (out, base, act) | tip RMS mm | resid mm | sat | chatter Hz / N | decay max (out, base, act) |");
    eprintln!("|---|---|---|---|---|---|---|---|---|---|");
    for (l, r) in all {
        eprintln!(
            "| {l} | {} | {} | {} | {:?} | {} | {} | {:.4} | {:.0} / {:.1} | {:.2e} {:.2e} {:.2e} |",
            r.index,
            r.ground_truth,
            r.theorem1,
            r.paper_module_pass,
            r.tip_rms_error_m
                .map_or("-".into(), |v| format!("{:.3}", v * 1e3)),
            r.residual_vibration_m
                .map_or("-".into(), |v| format!("{:.3}", v * 1e3)),
            r.saturated_fraction,
            r.chatter_hz.unwrap_or(f64::NAN),
            r.chatter_amplitude_n.unwrap_or(f64::NAN),
            r.decay_ratio_max[0],
            r.decay_ratio_max[1],
            r.decay_ratio_max[2],
        );
    }
    let recs = || all.iter().map(|(_, r)| r);
    let t1 = Confusion::of(recs(), |r| r.theorem1);
    let paper = Confusion::of(recs(), |r| r.paper_pass);
    let tables = [
        ("theorem1 (decisive: 3b and 3c)", t1),
        (
            "3b alone (decay)",
            Confusion::of(recs(), |r| r.decay_pass.iter().all(|&p| p)),
        ),
        (
            "3c alone (saturation)",
            Confusion::of(recs(), |r| r.saturation_pass),
        ),
        ("paper_pass (3a per run)", paper),
        (
            "3a per run, output",
            Confusion::of(recs(), |r| r.paper_module_pass[0]),
        ),
        (
            "3a per run, base",
            Confusion::of(recs(), |r| r.paper_module_pass[1]),
        ),
        (
            "3a per run, actuator",
            Confusion::of(recs(), |r| r.paper_module_pass[2]),
        ),
    ];
    eprintln!("| verdict | good: pass | good: fail | bad: pass | bad: fail | pass rate on good | fail rate on bad |");
    eprintln!("|---|---|---|---|---|---|---|");
    for (name, c) in tables {
        eprintln!(
            "| {name} | {} | {} | {} | {} | {:.3} | {:.3} |",
            c.true_pass,
            c.true_fail,
            c.false_pass,
            c.false_fail,
            c.pass_rate_on_good(),
            c.fail_rate_on_bad()
        );
    }
    (t1, paper)
}

fn judge(t1: Confusion) {
    assert!(
        t1.true_pass + t1.true_fail >= 10 && t1.false_pass + t1.false_fail >= 10,
        "the mixed set needs both kinds of draws: {t1:?}"
    );
    assert!(
        t1.pass_rate_on_good() >= 0.95,
        "decisive verdict passes only {:.3} of the good draws: {t1:?}",
        t1.pass_rate_on_good()
    );
    assert!(
        t1.fail_rate_on_bad() >= 0.90,
        "decisive verdict fails only {:.3} of the bad draws: {t1:?}",
        t1.fail_rate_on_bad()
    );
}

// 16 draws per source, 64 in all, on each plant: a few seconds in release
#[test]
fn decisive_verdict_separates_a_mixed_set_rigid() {
    let all = mixed(16, PlantKind::Rigid);
    let (t1, _) = report(&all);
    judge(t1);
}

#[test]
fn decisive_verdict_separates_a_mixed_set_fe() {
    let all = mixed(16, PlantKind::Fe);
    let (t1, _) = report(&all);
    judge(t1);
}

#[test]
#[ignore = "larger mixed set: 400 draws on the rigid plant"]
fn decisive_verdict_separates_a_larger_mixed_set_rigid() {
    let all = mixed(100, PlantKind::Rigid);
    let (t1, _) = report(&all);
    judge(t1);
}

#[test]
#[ignore = "larger mixed set: 400 draws on the FE plant"]
fn decisive_verdict_separates_a_larger_mixed_set_fe() {
    let all = mixed(100, PlantKind::Fe);
    let (t1, _) = report(&all);
    judge(t1);
}

/// Why a draw's verdicts disagree: the decay of each transient, the saturation and chatter of
/// the plain and the pulsed run. Diagnostic, prints only.
#[test]
#[ignore = "diagnostic: prints the disagreeing draws of the mixed set"]
fn diagnose_disagreements() {
    use mmi_workbench::cli::ControllerKind;
    use mmi_workbench::montecarlo::incremental::{decay, pulse_schedule};
    use mmi_workbench::montecarlo::runner::{draw, saturated_fraction, Batch};
    use mmi_workbench::montecarlo::sampling::{run_rng, stream};
    let sources = mixed_sources(Path::new("experiments")).unwrap();
    let which: Vec<usize> = std::env::var("DIAG_RUNS")
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|_| vec![8, 12]);
    let src_label = std::env::var("DIAG_SOURCE").unwrap_or_else(|_| "prototype".into());
    let src = sources.iter().find(|s| s.label == src_label).unwrap();
    let ctx = &src.ctx;
    let e = &ctx.exp;
    let reference = e.reference(ReferenceKind::Harmonic).unwrap();
    let runs = 16;
    let batch = Batch::new(ctx, PlantKind::Rigid, ControllerKind::Mmi, reference, runs);
    for &i in &which {
        let d = draw(e, &batch.sampler, &batch.reference, i);
        let mut rng = run_rng(e.seed, stream::PULSES, i as u64);
        let pulses = pulse_schedule(&e.check, e.sim.duration, &mut rng);
        let mut setup = ctx.setup(d.reference.clone(), Vec::new(), d.seed);
        setup.stations.clear();
        let mut ps = setup.clone();
        ps.pulses = pulses.clone();
        let (plain, mp) = ctx
            .run(PlantKind::Rigid, ControllerKind::Mmi, &d.params, &setup)
            .unwrap();
        let (pulsed, mq) = ctx
            .run(PlantKind::Rigid, ControllerKind::Mmi, &d.params, &ps)
            .unwrap();
        let dec = decay(&plain, &pulsed, &pulses, e.check.decay_threshold);
        eprintln!(
            "run {i}: pulses {:?}",
            pulses.iter().map(|p| p.t).collect::<Vec<_>>()
        );
        for (m, md) in dec.iter().enumerate() {
            eprintln!("  module {m}: ratios {:?}", md.ratios);
        }
        for (name, tr, mm) in [("plain", &plain, &mp), ("pulsed", &pulsed, &mq)] {
            eprintln!(
                "  {name}: sat {:.4} peak u {:?} chatter {:?} Hz amp {:?} N, rms {:?}",
                saturated_fraction(tr, e.plant.u_max, e.check.startup),
                mm.peak_command_n,
                mm.chatter_hz,
                mm.chatter_amplitude_n,
                mm.tip_rms_error_m
            );
        }
        // the difference signal, 0.1 s bins: its envelope shows whether it decays or persists
        for m in 0..3 {
            let mut line = String::new();
            for b in (0..plain.samples.len().min(pulsed.samples.len())).step_by(250) {
                let end = (b + 250).min(plain.samples.len());
                let mx = (b..end)
                    .map(|k| {
                        (pulsed.samples[k].module_errors()[m].0
                            - plain.samples[k].module_errors()[m].0)
                            .abs()
                    })
                    .fold(0.0, f64::max);
                line.push_str(&format!("{mx:.1e} "));
            }
            eprintln!("  |delta e_{m}| per 0.25 s: {line}");
        }
        let du: Vec<f64> = (0..plain.samples.len())
            .step_by(250)
            .map(|b| {
                (b..(b + 250).min(plain.samples.len()))
                    .map(|k| (plain.samples[k].u_raw).abs())
                    .fold(0.0, f64::max)
            })
            .collect();
        eprintln!("  plain max|u_raw| per 0.25 s: {du:.0?}");
    }
}

/// Other failing sources: paper.toml with exponents `PROBE_EXP` (default 0.8, 0.9), or with the
/// text edit `PROBE_EDIT=from=>to`, to look for draws that miss the ground truth without
/// saturating. Diagnostic, prints only.
#[test]
#[ignore = "diagnostic: probes further sources"]
fn probe_exponents() {
    let text = std::fs::read_to_string("experiments/paper.toml").unwrap();
    let exps: Vec<f64> = std::env::var("PROBE_EXP")
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|_| vec![0.8, 0.9]);
    let mut all = Vec::new();
    if let Ok(edit) = std::env::var("PROBE_EDIT") {
        let (from, to) = edit.split_once("=>").unwrap();
        let edited = text.replace(from, to);
        assert_ne!(edited, text, "PROBE_EDIT matches nothing");
        let s = mmi_workbench::montecarlo::validation::source_from(
            &edit,
            &edited,
            Path::new("experiments/paper.toml"),
        )
        .unwrap();
        let (recs, _) = run_source(&s, PlantKind::Rigid, 32).unwrap();
        all.extend(recs.into_iter().map(|r| (edit.clone(), r)));
        report(&all);
        return;
    }
    for x in exps {
        let label = format!("exponents {x}");
        let s = mmi_workbench::montecarlo::validation::source_from(
            &label,
            &mmi_workbench::montecarlo::validation::with_exponents(&text, x),
            Path::new("experiments/paper.toml"),
        )
        .unwrap();
        let (recs, _) = run_source(&s, PlantKind::Rigid, 32).unwrap();
        all.extend(recs.into_iter().map(|r| (label.clone(), r)));
    }
    report(&all);
}
