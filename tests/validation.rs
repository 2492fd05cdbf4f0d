//! SPEC 3d: every Theorem 1 criterion on cases whose answer is known, then the decisive verdict
//! against the ground truth on a set of Monte Carlo draws where failures exist.
//! `cargo test --release --test validation -- --nocapture` prints the tables of
//! docs/validation.md; `-- --ignored` runs the larger mixed set.
use mmi_workbench::cli::PlantKind;
use mmi_workbench::montecarlo::runner::RunRecord;
use mmi_workbench::stability::validation::{
    case_rows, mixed_sources, mmi_case, run_known_case, run_source, CaseVerdict, Confusion,
    KnownCase, KnownSystem,
};
use std::f64::consts::PI;
use std::path::Path;

const SEED: u64 = 20241214;

fn case(system: KnownSystem, slots_tau: f64) -> CaseVerdict {
    let c = run_known_case(&KnownCase::new(system, slots_tau, 8, SEED)).unwrap();
    eprintln!("{}", case_rows(std::slice::from_ref(&c)));
    c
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
    // short window (3 slots of 2 growth time constants): the state grows by e^6.5, no blow-up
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

fn mixed(runs_each: usize) -> Vec<(String, RunRecord)> {
    let sources = mixed_sources(Path::new("experiments")).unwrap();
    let mut all = Vec::new();
    for s in &sources {
        let (recs, _) = run_source(s, PlantKind::Rigid, runs_each).unwrap();
        all.extend(recs.into_iter().map(|r| (s.label.clone(), r)));
    }
    all
}

fn report(all: &[(String, RunRecord)]) -> (Confusion, Confusion) {
    eprintln!("| source | run | ground truth | Theorem 1 | paper | tip RMS mm | sat | decay max (out, base, act) |");
    eprintln!("|---|---|---|---|---|---|---|---|");
    for (l, r) in all {
        eprintln!(
            "| {l} | {} | {} | {} | {} | {} | {:.4} | {:.2e} {:.2e} {:.2e} |",
            r.index,
            r.ground_truth,
            r.theorem1,
            r.paper_pass,
            r.tip_rms_error_m
                .map_or("-".into(), |v| format!("{:.3}", v * 1e3)),
            r.saturated_fraction,
            r.decay_ratio_max[0],
            r.decay_ratio_max[1],
            r.decay_ratio_max[2],
        );
    }
    let recs = || all.iter().map(|(_, r)| r);
    let t1 = Confusion::of(recs(), |r| r.theorem1);
    let paper = Confusion::of(recs(), |r| r.paper_pass);
    for (name, c) in [("theorem1 (decisive)", t1), ("paper_pass (per run)", paper)] {
        eprintln!(
            "{name}: good pass {} fail {}; bad pass {} fail {}; pass rate on good {:.3}, fail rate on bad {:.3}",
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

#[test]
fn decisive_verdict_separates_a_mixed_set() {
    let all = mixed(16);
    let (t1, _) = report(&all);
    judge(t1);
}

#[test]
#[ignore = "larger mixed set, about four times the default test"]
fn decisive_verdict_separates_a_larger_mixed_set() {
    let all = mixed(64);
    let (t1, _) = report(&all);
    judge(t1);
}
