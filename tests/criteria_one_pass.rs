//! `stability::theorem1::run_criteria`, the paper's per-run criteria, computed for the three
//! modules in one pass (2026-12-24), against the per-module form it replaced; and the pooling
//! of a run into the Theorem 1 accumulators, in one pass too, against the pair-by-pair sum.
use crate::tip_track::pair;
use crate::util::small as exp;
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::ReferenceKind;
use mmi_workbench::montecarlo::runner::Batch;
use mmi_workbench::sim::run::RunContext;
use mmi_workbench::sim::Trace;

/// `stability::theorem1::run_criteria` (the three modules in one pass since 2026-12-24)
/// against the per-module form it replaced, kept here: the same verdicts on simulated runs of
/// both references in every window, and on a run with a third of its samples made non-finite
/// or with a zero rate.
#[test]
fn run_criteria_in_one_pass_is_the_per_module_form() {
    use mmi_workbench::config::Window;
    use mmi_workbench::stability::theorem1::{run_criteria, window_mask};
    fn per_module(tr: &Trace, w: Window, r: &mmi_workbench::controller::Reference) -> [bool; 3] {
        let mask = window_mask(tr, w, r, 0.3, 2.0);
        std::array::from_fn(|m| {
            let (mut es, mut eu, mut rs, mut ru) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for (s, _) in tr.samples.iter().zip(&mask).filter(|(_, &inside)| inside) {
                let (e, r) = s.module_errors()[m];
                if !(e.is_finite() && r.is_finite()) {
                    continue;
                }
                if e * r < 0.0 {
                    es.push(e.abs());
                    rs.push(r.abs());
                } else if e * r > 0.0 {
                    eu.push(e.abs());
                    ru.push(r.abs());
                }
            }
            let q90 = |v: &mut Vec<f64>| -> f64 {
                if v.is_empty() {
                    return f64::NAN;
                }
                let k = ((v.len() as f64 * 0.9) as usize).min(v.len() - 1);
                *v.select_nth_unstable_by(k, f64::total_cmp).1
            };
            let ratio = |a: f64, b: f64| {
                if b > 0.0 {
                    a / b
                } else if a > 0.0 {
                    f64::INFINITY
                } else {
                    f64::NAN
                }
            };
            let se = ratio(q90(&mut es), q90(&mut eu));
            let sr = ratio(q90(&mut rs), q90(&mut ru));
            se > 1.0 && sr > 1.0 && es.len() > eu.len()
        })
    }
    let e = exp();
    let ctx = RunContext::new(&e, false).unwrap();
    let mut verdicts = std::collections::HashSet::new();
    for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
        let r = e.reference(kind).unwrap();
        let batch = Batch::new(&ctx, PlantKind::Rigid, ControllerKind::Mmi, r.clone(), 8);
        let (plain, pulsed, _) = pair(&e, &ctx, &batch, 0, None);
        let mut spoiled = pulsed.clone();
        for (k, s) in spoiled.samples.iter_mut().enumerate() {
            match k % 6 {
                0 => s.yd = f64::NAN,
                1 => s.x = f64::INFINITY,
                2 => s.fd = s.f_f_rate,
                _ => {}
            }
        }
        for tr in [&plain, &pulsed, &spoiled] {
            for w in [Window::All, Window::Steady, Window::Transients] {
                let got = run_criteria(tr, w, &r, 0.3, 2.0);
                assert_eq!(got, per_module(tr, w, &r), "{kind:?} {w:?}");
                verdicts.insert(got);
            }
        }
    }
    // the cases do not all give one answer
    assert!(verdicts.len() > 1, "{verdicts:?}");
}

/// `Pooled::add_trace` (the three modules' buffers filled in one pass since 2026-12-24) gives
/// the accumulators of `ModuleAccum::add` called pair by pair on the windowed finite pairs,
/// to the bit (the accumulators' sums are exact integers), on a run and on a spoiled copy.
#[test]
fn pooling_in_one_pass_is_the_pair_by_pair_sum() {
    use mmi_workbench::config::Window;
    use mmi_workbench::stability::theorem1::{window_mask, ModuleLimits, Pooled};
    let e = exp();
    let ctx = RunContext::new(&e, false).unwrap();
    let r = e.reference(ReferenceKind::Rectangular).unwrap();
    let batch = Batch::new(&ctx, PlantKind::Rigid, ControllerKind::Mmi, r.clone(), 8);
    let (plain, _, _) = pair(&e, &ctx, &batch, 1, None);
    let mut spoiled = plain.clone();
    for (k, s) in spoiled.samples.iter_mut().enumerate() {
        if k % 5 == 0 {
            s.xd = f64::NAN;
        }
    }
    // grids narrower than the data, so some pairs fall outside
    let limits = [
        ModuleLimits::symmetric(0.02, 0.2),
        ModuleLimits::symmetric(0.05, 0.5),
        ModuleLimits::symmetric(50.0, 5e3),
    ];
    for tr in [&plain, &spoiled] {
        for w in [Window::All, Window::Steady, Window::Transients] {
            let mut pooled = Pooled::new(limits).unwrap();
            pooled.add_trace(tr, w, &r, 0.3, 2.0).unwrap();
            let mut by_pair = Pooled::new(limits).unwrap();
            let mask = window_mask(tr, w, &r, 0.3, 2.0);
            for (s, _) in tr.samples.iter().zip(&mask).filter(|(_, &inside)| inside) {
                for ((e, r), acc) in s.module_errors().into_iter().zip(&mut by_pair.modules) {
                    if e.is_finite() && r.is_finite() {
                        acc.add(e, r).unwrap();
                    }
                }
            }
            assert!(pooled.modules[0].joint.n() > 0);
            assert_eq!(pooled, by_pair, "{w:?}");
        }
    }
}
