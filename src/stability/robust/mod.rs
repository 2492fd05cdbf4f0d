//! The Theorem 2 analysis (SPEC section 4): the uncertainty box, the typed errors, the result
//! types that `mmi check` writes into `check.json` (`robust`), and the drivers that evaluate
//! both levels over the box: `[inf alpha, sup alpha]`, `sup |beta|`, the ultimate bound
//! `r_ult = sup |beta| / (1 - sup |alpha|)`, the verdict `-1 < inf alpha <= sup alpha < 1`, the
//! empirical residual beside it, the robustness margin and the worst-case parameters.
use crate::controller::mmi::{MmiController, MmiParams};
use crate::plant::rigid::RigidPlant;
use crate::plant::PhysicalParams;
use crate::sim::{SimSetup, Trace};
use crate::stability::level_a::{self, ActuatorState, BaseState, Design};
use crate::stability::level_b::{self, LevelBOptions, RunB, Snapshot};
use crate::stability::search::{self, Margin, SearchOptions, SearchResult};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

mod drive_a;
mod drive_b;
mod param_box;
mod results;
pub use drive_a::*;
pub use drive_b::*;
pub use param_box::*;
pub use results::*;

/// The whole Theorem 2 analysis of a nominal run and its draws over the box `pbox`.
pub fn analyze(
    pbox: &ParamBox,
    runs: &Runs,
    opts: &RobustOptions,
) -> Result<RobustReport, RobustError> {
    pbox.validate()?;
    opts.validate()?;
    let (a, ma, mut env) = level_a(pbox, runs, opts)?;
    let (b, runs_b, mb, sbox, nb) = level_b(pbox, runs, opts, Some(&env.draw_in_envelope))?;
    env.level_b_states = nb;
    env.level_b_state_box = Some(sbox);
    let mut worst: Option<WorstCase> = None;
    for (level, mb_) in [("level_a", &a), ("level_b", &b)] {
        for (module, m) in [(Module::Base, &mb_.base), (Module::Actuator, &mb_.actuator)] {
            let closeness = m.worst_alpha.abs();
            if worst.as_ref().is_none_or(|w| closeness > w.alpha.abs()) {
                worst = Some(WorstCase {
                    level: level.to_string(),
                    module,
                    alpha: m.worst_alpha,
                    params: m.worst_case.clone(),
                });
            }
        }
    }
    let pass = a.base.pass && a.actuator.pass && b.base.pass && b.actuator.pass;
    Ok(RobustReport {
        level_a: a,
        level_b: b,
        level_b_runs: runs_b,
        margin: Margins {
            level_a: ma,
            level_b: mb,
        },
        worst_case: worst.ok_or(RobustError::EmptyEnvelope { what: "modules" })?,
        envelope: env,
        pass,
    })
}

/// Theorem 2 of an experiment on the rigid design plant: the nominal run and one run per
/// parameter draw are simulated here (in parallel, results in draw order), then [`analyze`].
/// The plant's substeps are the experiment's for the rigid plant (`sim.rigid_substeps`, else
/// `sim.substeps`), as in the Monte Carlo runs on the rigid plant.
pub fn analyze_rigid(
    exp: &crate::config::Experiment,
    kind: crate::config::ReferenceKind,
    pbox: &ParamBox,
    draws: &[PhysicalParams],
    opts: &RobustOptions,
) -> Result<RobustReport, RobustError> {
    let t_s = exp.sim.sample_period;
    let substeps = exp.sim.rigid_substeps.unwrap_or(exp.sim.substeps);
    let reference = exp.reference(kind).map_err(|e| RobustError::Experiment {
        reason: e.to_string(),
    })?;
    let setup = SimSetup {
        sample_period: t_s,
        n_samples: exp.n_samples(),
        reference,
        sensors: exp.sensors,
        gauge_coeffs: None,
        stations: vec![],
        pulses: vec![],
        divergence_bound: exp.sim.divergence_bound_m,
        noise_seed: exp.seed,
    };
    let run = |p: &PhysicalParams| -> Trace {
        let mut plant = RigidPlant::new(p.clone(), t_s, substeps);
        crate::plant::Plant::reset(&mut plant, &exp.sim.initial);
        let mut c = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t_s);
        crate::sim::simulate(&mut plant, &mut c, &setup)
    };
    let nominal = run(&exp.plant);
    let traced: Vec<(PhysicalParams, Trace)> = draws
        .par_iter()
        .with_max_len(1)
        .map(|p| (p.clone(), run(p)))
        .collect();
    let opts = RobustOptions {
        level_b: LevelBOptions {
            substeps,
            ..opts.level_b
        },
        ..opts.clone()
    };
    let runs = Runs {
        p0: &exp.plant,
        mmi: &exp.controller.mmi,
        setup: &setup,
        initial: exp.sim.initial,
        nominal: &nominal,
        draws: &traced,
        rigid_traces: true,
    };
    analyze(pbox, &runs, &opts)
}

#[cfg(test)]
mod tests {
    //! Theorem 2's verdict and ultimate bound just on either side of their limits.
    use super::*;

    #[test]
    fn verdict_is_the_open_unit_interval() {
        assert!(verdict(-0.5, 0.5));
        assert!(verdict(0.2, 0.2));
        assert!(verdict(-1.0 + 1e-12, 1.0 - 1e-12));
        assert!(!verdict(0.0, 1.0), "sup alpha = 1 fails");
        assert!(!verdict(0.0, 1.0 + 1e-12));
        assert!(!verdict(0.0, 1.5), "sup alpha 1.5 fails");
        assert!(!verdict(-1.0, 0.0), "inf alpha = -1 fails");
        assert!(!verdict(-1.0 - 1e-12, 0.0));
        assert!(!verdict(0.5, 0.4), "inf above sup is not a range");
        assert!(!verdict(f64::NAN, 0.5) && !verdict(0.0, f64::NAN));
    }

    #[test]
    fn ultimate_bound_only_under_contraction() {
        assert_eq!(ultimate_bound(0.0, 0.5, 2.0), Some(4.0));
        assert_eq!(ultimate_bound(-0.75, 0.5, 1.0), Some(4.0), "|inf| binds");
        assert!((ultimate_bound(0.1, 0.9, 1.0).unwrap() - 10.0).abs() < 1e-9);
        assert_eq!(ultimate_bound(0.0, 1.0, 1.0), None);
        assert_eq!(ultimate_bound(-1.0, 0.0, 1.0), None);
        assert_eq!(ultimate_bound(0.0, 1.2, 1.0), None);
    }

    #[test]
    fn box_scaling_about_nominal() {
        let b = ParamBox::new(
            vec!["cart_mass".into(), "k1".into()],
            vec![1.0, 3.0],
            vec![0.9, 2.0],
            vec![1.2, 3.5],
        )
        .unwrap();
        let s = b.scaled(2.0).unwrap();
        assert!((s.lo[0] - 0.8).abs() < 1e-12 && (s.hi[0] - 1.4).abs() < 1e-12);
        assert!((s.lo[1] - 1.0).abs() < 1e-12 && (s.hi[1] - 4.0).abs() < 1e-12);
        let z = b.scaled(0.0).unwrap();
        assert_eq!(z.lo, b.nominal);
        assert!(b.scaled(-1.0).is_err() && b.scaled(f64::NAN).is_err());
        // k1 reaches zero at scaling 3 (3 - 3 * 1), cart_mass at 10
        assert!((b.sign_preserving_limit() - 3.0).abs() < 1e-12);
    }
}
