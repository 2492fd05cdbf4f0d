//! Scratch tuning: `tune KEY=VALUE ...` overrides fields of [controller.mmi] (dotted, e.g.
//! base.proximity=0.7 tip_law.w=146 tip_law.z=0.6) and prints nominal FE/rigid metrics.
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::controller::GParams;
use mmi_workbench::sim::run::RunContext;
fn main() {
    let mut exp = Experiment::load("experiments/paper.toml".as_ref()).unwrap();
    let mut actual = exp.plant.clone();
    for a in std::env::args().skip(1) {
        let m = &mut exp.controller.mmi;
        let (k, v) = a.split_once('=').unwrap();
        let v: f64 = v.parse().unwrap();
        let wz = |g: &mut GParams, which: &str| {
            let (mut w, mut z) = (g.lam.sqrt(), g.mu / (2.0 * g.lam.sqrt()));
            if which == "w" {
                w = v
            } else {
                z = v
            }
            *g = GParams {
                h: g.h,
                ..GParams::linear(w, z)
            };
        };
        if let Some(pn) = k.strip_prefix("both.") {
            *actual.get_mut(pn).unwrap() = v;
            *exp.plant.get_mut(pn).unwrap() = v;
            continue;
        }
        if let Some(pn) = k.strip_prefix("plant.") {
            *actual.get_mut(pn).unwrap() = v;
            continue;
        }
        match k {
            "base.proximity" => m.base.proximity = v,
            "base.slope" => m.base.slope = v,
            "actuator.proximity" => m.actuator.proximity = v,
            "actuator.slope" => m.actuator.slope = v,
            "tau" => m.derivative_tau = v,
            "tau2" => m.second_derivative_tau = v,
            "tip_law.w" => wz(&mut m.tip_law, "w"),
            "tip_law.z" => wz(&mut m.tip_law, "z"),
            "tip_law.h" => m.tip_law.h = v,
            "force_filter.w" => wz(&mut m.force_filter, "w"),
            "force_filter.z" => wz(&mut m.force_filter, "z"),
            "output_filter.w" => wz(&mut m.output_filter, "w"),
            "prefilter.w" => wz(&mut m.prefilter, "w"),
            "ff" => {
                m.force_feedforward = [
                    mmi_workbench::controller::mmi::Feedforward::None,
                    mmi_workbench::controller::mmi::Feedforward::Rate,
                    mmi_workbench::controller::mmi::Feedforward::Full,
                ][v as usize]
            }
            "modes" => exp.fe.modes = v as usize,
            _ => panic!("unknown {k}"),
        }
    }
    let ctx = RunContext::new(&exp, false).unwrap();
    for plant in [PlantKind::Rigid, PlantKind::Fe] {
        for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
            let setup = ctx.setup(exp.reference(kind).unwrap(), vec![], 1);
            let (tr, mt) = ctx
                .run(plant, ControllerKind::Mmi, &actual, &setup)
                .unwrap();
            println!("{:5} {:11} rms {:9.3e} resid {:9.3e} settle {:?} over {:?} peak {:6.0} sat {:.4} chat {:?} {}",
                plant.as_str(), setup.reference.name(), mt.tip_rms_error_m.unwrap_or(f64::NAN), mt.residual_vibration_m.unwrap_or(f64::NAN),
                mt.settling_time_s.map(|v| (v * 1000.0).round() / 1000.0), mt.overshoot_fraction.map(|v| (v * 1e4).round() / 1e4), mt.peak_command_n.unwrap_or(0.0), mt.saturated_fraction.unwrap_or(1.0), mt.chatter_hz.map(|v| v.round()), tr.stop.label());
        }
    }
}
