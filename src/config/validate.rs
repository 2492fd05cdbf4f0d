//! One rule per field: the validation that turns a [`RawExperiment`] into an [`Experiment`].
use super::uncertainty::Uncertainty;
use super::{hash_raw, ConfigError, Experiment, RawExperiment, ReferenceKind, SweepConfig};
use crate::controller::{GParams, Reference};
use std::path::Path;

struct Checker<'a> {
    file: &'a Path,
}

impl Checker<'_> {
    fn fail(&self, field: &str, value: impl std::fmt::Display, reason: &str) -> ConfigError {
        ConfigError::Invalid {
            file: self.file.to_path_buf(),
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }
    fn finite(&self, field: &str, v: f64) -> Result<(), ConfigError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.fail(field, v, "must be a finite number"))
        }
    }
    fn positive(&self, field: &str, v: f64) -> Result<(), ConfigError> {
        self.finite(field, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(self.fail(field, v, "must be > 0"))
        }
    }
    fn non_negative(&self, field: &str, v: f64) -> Result<(), ConfigError> {
        self.finite(field, v)?;
        if v >= 0.0 {
            Ok(())
        } else {
            Err(self.fail(field, v, "must be >= 0"))
        }
    }
    fn range(
        &self,
        field: &str,
        v: f64,
        lo: f64,
        hi: f64,
        reason: &str,
    ) -> Result<(), ConfigError> {
        self.finite(field, v)?;
        if v >= lo && v <= hi {
            Ok(())
        } else {
            Err(self.fail(field, v, reason))
        }
    }
    fn gparams(&self, field: &str, g: &GParams) -> Result<(), ConfigError> {
        self.non_negative(&format!("{field}.lam"), g.lam)?;
        self.non_negative(&format!("{field}.mu"), g.mu)?;
        self.range(
            &format!("{field}.gam"),
            g.gam,
            0.05,
            5.0,
            "exponent must lie in [0.05, 5]",
        )?;
        self.range(
            &format!("{field}.nu"),
            g.nu,
            0.05,
            5.0,
            "exponent must lie in [0.05, 5]",
        )?;
        self.non_negative(&format!("{field}.h"), g.h)?;
        if g.lam == 0.0 && g.mu == 0.0 {
            return Err(self.fail(
                &format!("{field}.lam"),
                g.lam,
                "lam and mu are both zero: the module would have no feedback",
            ));
        }
        Ok(())
    }
}

pub(super) fn validate(raw: RawExperiment, path: &Path) -> Result<Experiment, ConfigError> {
    let c = Checker { file: path };
    validate_name(&c, &raw)?;
    validate_plant(&c, &raw)?;
    validate_fe(&c, &raw)?;
    validate_sim(&c, &raw)?;
    let reference_table = validate_reference(&c, &raw, path)?;
    validate_sensors(&c, &raw)?;
    validate_mmi(&c, &raw)?;
    validate_pd(&c, &raw)?;
    validate_shapers(&c, &raw)?;
    validate_lqr(&c, &raw)?;
    validate_mpc(&c, &raw)?;
    validate_metrics(&c, &raw)?;
    let uncertainty = Uncertainty::from_raw(
        &raw.uncertainty,
        &raw.plant,
        &raw.sim.initial,
        &raw.reference,
        path,
    )?;
    validate_check(&c, &raw)?;
    let sweeps = validate_sweeps(&c, &raw)?;
    validate_compare(&c, &raw)?;
    validate_sensitivity(&c, &raw, &uncertainty)?;
    validate_worst(&c, &raw, &uncertainty)?;
    validate_fragility(&c, &raw, &uncertainty)?;
    let hash = hash_raw(&raw);
    Ok(Experiment {
        path: path.to_path_buf(),
        hash,
        name: raw.name,
        seed: raw.seed,
        description: raw.description,
        plant: raw.plant,
        fe: raw.fe,
        sim: raw.sim,
        reference: raw.reference,
        reference_table,
        sensors: raw.sensors,
        controller: raw.controller,
        metrics: raw.metrics,
        uncertainty_raw: raw.uncertainty,
        uncertainty,
        check: raw.check,
        compare: raw.compare,
        worst: raw.worst,
        fragility: raw.fragility,
        sweep_raw: raw.sweep,
        sweeps,
        sensitivity: raw.sensitivity,
    })
}

/// Check the experiment's name.
fn validate_name(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    if raw.name.trim().is_empty()
        || !raw
            .name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch))
    {
        return Err(c.fail(
            "name",
            format!("{:?}", raw.name),
            "must be non-empty, letters, digits, '-', '_' or '.' (it names the report folder)",
        ));
    }
    Ok(())
}

/// Check `[plant]`.
fn validate_plant(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    let p = &raw.plant;
    for (f, v) in [
        ("plant.cart_mass", p.cart_mass),
        ("plant.beam_mass", p.beam_mass),
        ("plant.length", p.length),
        ("plant.diameter", p.diameter),
        ("plant.youngs_modulus", p.youngs_modulus),
        ("plant.act_omega", p.act_omega),
        ("plant.act_zeta", p.act_zeta),
        ("plant.u_max", p.u_max),
        ("plant.f_max", p.f_max),
    ] {
        c.positive(f, v)?;
    }
    for (f, v) in [
        ("plant.tip_mass", p.tip_mass),
        ("plant.k_e3", p.k_e3),
        ("plant.k1", p.k1),
        ("plant.k3", p.k3),
        ("plant.c1", p.c1),
        ("plant.c2", p.c2),
        ("plant.c3", p.c3),
        ("plant.x_v", p.x_v),
    ] {
        c.non_negative(f, v)?;
    }
    c.finite("plant.d0", p.d0)?;
    c.finite("plant.d3", p.d3)?;
    c.range(
        "plant.effective_mass_coeff",
        p.effective_mass_coeff,
        0.0,
        1.0,
        "the Rayleigh effective-mass coefficient must lie in [0, 1] (0.2235 printed, 33/140 textbook)",
    )?;
    c.range(
        "plant.beam_damping",
        p.beam_damping,
        0.0,
        0.99,
        "a damping ratio must lie in [0, 0.99]",
    )?;
    c.range(
        "plant.act_zeta",
        p.act_zeta,
        0.0,
        5.0,
        "a damping ratio must lie in (0, 5]",
    )?;
    if p.diameter >= p.length {
        return Err(c.fail(
            "plant.diameter",
            p.diameter,
            "must be smaller than the beam length (a slender beam)",
        ));
    }
    Ok(())
}

/// Check `[fe]`.
fn validate_fe(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    let fe = &raw.fe;
    if fe.elements < 2 || fe.elements > 2000 {
        return Err(c.fail("fe.elements", fe.elements, "must lie in [2, 2000]"));
    }
    if fe.modes > 2 * fe.elements {
        return Err(c.fail(
            "fe.modes",
            fe.modes,
            "cannot exceed the number of beam degrees of freedom (2 x elements); 0 = automatic",
        ));
    }
    c.range(
        "fe.mode_tolerance",
        fe.mode_tolerance,
        1e-12,
        0.1,
        "must lie in [1e-12, 0.1]",
    )?;
    for (i, &g) in fe.gauge_elements.iter().enumerate() {
        if g < 1 || g > fe.elements {
            return Err(c.fail(
                &format!("fe.gauge_elements[{i}]"),
                g,
                "must be an element number in [1, elements]",
            ));
        }
    }
    if fe.gauge_elements[0] == fe.gauge_elements[1] {
        return Err(c.fail(
            "fe.gauge_elements[1]",
            fe.gauge_elements[1],
            "the two gauges must be on different elements",
        ));
    }
    Ok(())
}

/// Check `[sim]`.
fn validate_sim(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    let s = &raw.sim;
    c.range(
        "sim.sample_period",
        s.sample_period,
        1e-6,
        0.1,
        "must lie in [1e-6, 0.1] s",
    )?;
    if s.substeps < 1 || s.substeps > 10_000 {
        return Err(c.fail("sim.substeps", s.substeps, "must lie in [1, 10000]"));
    }
    if let Some(n) = s.rigid_substeps {
        if !(1..=10_000).contains(&n) {
            return Err(c.fail("sim.rigid_substeps", n, "must lie in [1, 10000]"));
        }
    }
    c.positive("sim.duration", s.duration)?;
    if s.duration < 2.0 * s.sample_period || s.duration > 1e4 {
        return Err(c.fail(
            "sim.duration",
            s.duration,
            "must be at least two sample periods and at most 1e4 s",
        ));
    }
    c.finite("sim.initial.x0", s.initial.x0)?;
    c.finite("sim.initial.v0", s.initial.v0)?;
    c.finite("sim.initial.w0", s.initial.w0)?;
    c.positive("sim.divergence_bound_m", s.divergence_bound_m)?;
    Ok(())
}

/// Check `[reference]`; read its table when it names a file.
fn validate_reference(
    c: &Checker,
    raw: &RawExperiment,
    path: &Path,
) -> Result<Option<Reference>, ConfigError> {
    let r = &raw.reference;
    c.positive("reference.amplitude", r.amplitude)?;
    c.positive("reference.omega", r.omega)?;
    if r.omega * raw.sim.sample_period > 0.5 {
        return Err(c.fail(
            "reference.omega",
            r.omega,
            "too fast for the sample period (omega T must be below 0.5)",
        ));
    }
    match &r.file {
        None => Ok(None),
        Some(f) => Ok(Some(load_reference_csv(c, path, f)?)),
    }
}

/// Check `[sensors]`.
fn validate_sensors(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    for (f, v) in [
        ("sensors.noise.x", raw.sensors.noise.x),
        ("sensors.noise.xd", raw.sensors.noise.xd),
        ("sensors.noise.w", raw.sensors.noise.w),
        ("sensors.noise.wd", raw.sensors.noise.wd),
        ("sensors.noise.f", raw.sensors.noise.f),
        ("sensors.noise.fd", raw.sensors.noise.fd),
        ("sensors.quantization.x", raw.sensors.quantization.x),
        ("sensors.quantization.xd", raw.sensors.quantization.xd),
        ("sensors.quantization.w", raw.sensors.quantization.w),
        ("sensors.quantization.wd", raw.sensors.quantization.wd),
        ("sensors.quantization.f", raw.sensors.quantization.f),
        ("sensors.quantization.fd", raw.sensors.quantization.fd),
    ] {
        c.non_negative(f, v)?;
    }
    Ok(())
}

/// Check `[controller.mmi]`.
fn validate_mmi(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    let m = &raw.controller.mmi;
    if m.prefilter_stages > 10 {
        return Err(c.fail(
            "controller.mmi.prefilter_stages",
            m.prefilter_stages,
            "must lie in [0, 10]",
        ));
    }
    c.gparams("controller.mmi.prefilter", &m.prefilter)?;
    c.gparams("controller.mmi.output_filter", &m.output_filter)?;
    c.gparams("controller.mmi.tip_law", &m.tip_law)?;
    c.gparams("controller.mmi.force_filter", &m.force_filter)?;
    for (name, sm) in [("base", &m.base), ("actuator", &m.actuator)] {
        c.positive(&format!("controller.mmi.{name}.slope"), sm.slope)?;
        if !(0.0..1.0).contains(&sm.proximity) {
            return Err(c.fail(
                &format!("controller.mmi.{name}.proximity"),
                sm.proximity,
                "the proximity coefficient must lie in [0, 1) (P12): |s(k+1)| < |s(k)|",
            ));
        }
    }
    c.non_negative("controller.mmi.derivative_tau", m.derivative_tau)?;
    c.non_negative(
        "controller.mmi.second_derivative_tau",
        m.second_derivative_tau,
    )?;
    c.non_negative("controller.mmi.feedforward_ramp", m.feedforward_ramp)?;
    Ok(())
}

/// Check `[controller.pd]`.
fn validate_pd(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    c.non_negative("controller.pd.kp", raw.controller.pd.kp)?;
    c.non_negative("controller.pd.kd", raw.controller.pd.kd)?;
    Ok(())
}

/// Check `[controller.shaper]`, `[controller.zv]`, `[controller.zvd]`.
fn validate_shapers(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    let sh = &raw.controller.shaper;
    if let Some(f) = sh.frequency_hz {
        c.positive("controller.shaper.frequency_hz", f)?;
    }
    if let Some(z) = sh.damping {
        c.finite("controller.shaper.damping", z)?;
        if !(0.0..1.0).contains(&z) {
            return Err(c.fail(
                "controller.shaper.damping",
                z,
                "the shaped mode's damping ratio must lie in [0, 1) (an underdamped mode)",
            ));
        }
    }
    for (name, own) in [("zv", raw.controller.zv), ("zvd", raw.controller.zvd)] {
        let Some(own) = own else { continue };
        c.non_negative(&format!("controller.{name}.kp"), own.kp)?;
        c.non_negative(&format!("controller.{name}.kd"), own.kd)?;
        c.positive(&format!("controller.{name}.frequency_hz"), own.frequency_hz)?;
        c.finite(&format!("controller.{name}.damping"), own.damping)?;
        if !(0.0..1.0).contains(&own.damping) {
            return Err(c.fail(
                &format!("controller.{name}.damping"),
                own.damping,
                "the shaped mode's damping ratio must lie in [0, 1) (an underdamped mode)",
            ));
        }
    }
    Ok(())
}

/// Check `[controller.lqr]`.
fn validate_lqr(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    let lq = &raw.controller.lqr;
    for (name, v) in [
        ("q_tip", lq.q_tip),
        ("q_deflection", lq.q_deflection),
        ("q_tip_rate", lq.q_tip_rate),
        ("q_deflection_rate", lq.q_deflection_rate),
        ("q_force", lq.q_force),
        ("q_force_rate", lq.q_force_rate),
        ("disturbance_tau", lq.disturbance_tau),
    ] {
        c.non_negative(&format!("controller.lqr.{name}"), v)?;
    }
    c.positive("controller.lqr.r", lq.r)?;
    if lq.q_tip == 0.0 {
        return Err(c.fail(
            "controller.lqr.q_tip",
            lq.q_tip,
            "must be > 0: without a tip weight the LQR does not track",
        ));
    }
    Ok(())
}

/// Check `[controller.mpc]`.
fn validate_mpc(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    let mpc = &raw.controller.mpc;
    if mpc.horizon < 1 || mpc.horizon > 200 {
        return Err(c.fail(
            "controller.mpc.horizon",
            mpc.horizon,
            "must lie in [1, 200] blocks (the QP has one variable per block)",
        ));
    }
    if mpc.step < 1 || mpc.step > 1000 {
        return Err(c.fail(
            "controller.mpc.step",
            mpc.step,
            "must lie in [1, 1000] samples per block",
        ));
    }
    c.positive("controller.mpc.q_tip", mpc.q_tip)?;
    c.non_negative("controller.mpc.q_tip_rate", mpc.q_tip_rate)?;
    c.non_negative("controller.mpc.q_deflection", mpc.q_deflection)?;
    c.positive("controller.mpc.q_terminal", mpc.q_terminal)?;
    c.non_negative("controller.mpc.r", mpc.r)?;
    c.non_negative("controller.mpc.r_rate", mpc.r_rate)?;
    if mpc.r == 0.0 && mpc.r_rate == 0.0 {
        return Err(c.fail(
            "controller.mpc.r_rate",
            mpc.r_rate,
            "r and r_rate are both zero: the QP Hessian may be singular (no input weight)",
        ));
    }
    c.range(
        "controller.mpc.disturbance_gain",
        mpc.disturbance_gain,
        0.0,
        1.0,
        "must lie in [0, 1] (0: no disturbance estimate)",
    )?;
    c.positive("controller.mpc.disturbance_tau", mpc.disturbance_tau)?;
    if mpc.max_iter < 1 || mpc.max_iter > 1_000_000 {
        return Err(c.fail(
            "controller.mpc.max_iter",
            mpc.max_iter,
            "must lie in [1, 1000000]",
        ));
    }
    c.range(
        "controller.mpc.eps",
        mpc.eps,
        1e-10,
        0.1,
        "must lie in [1e-10, 0.1]",
    )?;
    if let Some(reason) = mpc.solver.unavailable_reason() {
        return Err(c.fail("controller.mpc.solver", mpc.solver.as_str(), reason));
    }
    Ok(())
}

/// Check `[metrics]`.
fn validate_metrics(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    let s = &raw.sim;
    c.non_negative("metrics.t_start", raw.metrics.t_start)?;
    if raw.metrics.t_start >= s.duration {
        return Err(c.fail(
            "metrics.t_start",
            raw.metrics.t_start,
            "must be shorter than sim.duration",
        ));
    }
    c.range(
        "metrics.settle_band",
        raw.metrics.settle_band,
        1e-6,
        0.5,
        "must lie in (0, 0.5]",
    )?;
    Ok(())
}

/// Check `[check]`.
fn validate_check(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    let s = &raw.sim;
    let ck = &raw.check;
    if ck.runs < 1 || ck.runs > 10_000_000 {
        return Err(c.fail("check.runs", ck.runs, "must lie in [1, 1e7]"));
    }
    if ck.pulse_count < 1 || ck.pulse_count > 20 {
        return Err(c.fail("check.pulse_count", ck.pulse_count, "must lie in [1, 20]"));
    }
    c.positive("check.pulse_duration", ck.pulse_duration)?;
    if ck.pulse_duration < s.sample_period {
        return Err(c.fail(
            "check.pulse_duration",
            ck.pulse_duration,
            "must be at least one sample period",
        ));
    }
    c.positive("check.pulse_impulse", ck.pulse_impulse)?;
    c.non_negative("check.pulse_start", ck.pulse_start)?;
    if ck.pulse_start >= s.duration {
        return Err(c.fail(
            "check.pulse_start",
            ck.pulse_start,
            "must be shorter than sim.duration",
        ));
    }
    c.range(
        "check.decay_threshold",
        ck.decay_threshold,
        1e-6,
        1.0,
        "must lie in (0, 1]",
    )?;
    c.range(
        "check.pass_level",
        ck.pass_level,
        0.0,
        1.0,
        "must lie in [0, 1]",
    )?;
    c.finite("check.confidence", ck.confidence)?;
    if !(ck.confidence > 0.0 && ck.confidence < 1.0) {
        return Err(c.fail(
            "check.confidence",
            ck.confidence,
            "must lie strictly between 0 and 1 (e.g. 0.95)",
        ));
    }
    c.range(
        "check.saturation_max",
        ck.saturation_max,
        0.0,
        1.0,
        "must lie in [0, 1]",
    )?;
    c.non_negative("check.startup", ck.startup)?;
    c.positive(
        "check.ground_truth.harmonic_rms_max_m",
        ck.ground_truth.harmonic_rms_max_m,
    )?;
    c.positive(
        "check.ground_truth.settle_max_s",
        ck.ground_truth.settle_max_s,
    )?;
    c.positive(
        "check.ground_truth.overshoot_max",
        ck.ground_truth.overshoot_max,
    )?;
    c.positive(
        "check.ground_truth.residual_max_m",
        ck.ground_truth.residual_max_m,
    )?;
    Ok(())
}

/// Check `[compare]`.
fn validate_compare(c: &Checker, raw: &RawExperiment) -> Result<(), ConfigError> {
    if raw.compare.runs == Some(0) {
        return Err(c.fail("compare.runs", 0, "must be at least 1"));
    }
    let kinds = &raw.compare.controllers;
    if let Some(k) = kinds
        .iter()
        .enumerate()
        .find_map(|(i, k)| kinds[..i].contains(k).then_some(k))
    {
        return Err(c.fail(
            "compare.controllers",
            k.as_str(),
            "lists this controller twice",
        ));
    }
    Ok(())
}

/// Check `[sensitivity]`.
fn validate_sensitivity(
    c: &Checker,
    raw: &RawExperiment,
    uncertainty: &Uncertainty,
) -> Result<(), ConfigError> {
    if let Some(sa) = &raw.sensitivity {
        let names: Vec<String> = uncertainty.items.iter().map(|i| i.name.clone()).collect();
        super::sensitivity::validate_options(sa, &names)
            .map_err(|(field, value, reason)| c.fail(&field, value, &reason))?;
    }
    Ok(())
}

/// Check `[worst]`.
fn validate_worst(
    c: &Checker,
    raw: &RawExperiment,
    uncertainty: &Uncertainty,
) -> Result<(), ConfigError> {
    if let Some(w) = &raw.worst {
        if w.budget == 0 {
            return Err(c.fail("worst.budget", 0, "must be at least 1"));
        }
        if w.reference == ReferenceKind::File {
            return Err(c.fail("worst.reference", "file", "harmonic or rectangular"));
        }
        if let Err(why) = uncertainty.at_level(w.level) {
            return Err(c.fail("worst.level", w.level, &why));
        }
    }
    Ok(())
}

/// Check `[fragility]`.
fn validate_fragility(
    c: &Checker,
    raw: &RawExperiment,
    uncertainty: &Uncertainty,
) -> Result<(), ConfigError> {
    if let Some(f) = &raw.fragility {
        if f.runs == 0 {
            return Err(c.fail("fragility.runs", 0, "must be at least 1"));
        }
        if f.reference == ReferenceKind::File {
            return Err(c.fail("fragility.reference", "file", "harmonic or rectangular"));
        }
        if !matches!(f.method.as_str(), "mc" | "subset" | "auto") {
            return Err(c.fail("fragility.method", &f.method, "one of mc, subset, auto"));
        }
        if let Err(why) = super::uncertainty::check_levels(&f.levels, uncertainty) {
            return Err(c.fail("fragility.levels", format!("{:?}", f.levels), &why));
        }
    }
    Ok(())
}

/// Largest number of points a `[[sweep]]` may have.
const MAX_SWEEP_POINTS: usize = 1_000_000;

/// The `[[sweep]]` tables: each range parsed as `mmi sweep --param` would, each path naming a
/// numeric field of the experiment (an integer field only taking whole values), names unique.
fn validate_sweeps(c: &Checker, raw: &RawExperiment) -> Result<Vec<SweepConfig>, ConfigError> {
    use super::sweep_spec::{get_path, points, set_path, ParamSpec, SweepSpec};
    if raw.sweep.is_empty() {
        return Ok(Vec::new());
    }
    let full = toml::Value::try_from(raw).map_err(|e| {
        c.fail(
            "sweep",
            "(the experiment)",
            &format!("cannot serialize: {e}"),
        )
    })?;
    let mut out: Vec<SweepConfig> = Vec::with_capacity(raw.sweep.len());
    for (i, sw) in raw.sweep.iter().enumerate() {
        let f = |k: &str| format!("sweep[{i}].{k}");
        if sw.name.trim().is_empty()
            || !sw
                .name
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch))
            || sw.name.starts_with('.')
        {
            return Err(c.fail(
                &f("name"),
                format!("{:?}", sw.name),
                "must be non-empty, letters, digits, '-', '_' or '.', not starting with '.' (it names the sweep's folder)",
            ));
        }
        if let Some(j) = out.iter().position(|o| o.name == sw.name) {
            return Err(c.fail(
                &f("name"),
                format!("{:?}", sw.name),
                &format!("already the name of sweep[{j}]: sweep names must be unique"),
            ));
        }
        if let Some(0) = sw.sobol {
            return Err(c.fail(&f("sobol"), 0, "must be at least 1 (Sobol points)"));
        }
        if let Some(r) = sw.runs {
            if !(1..=10_000_000).contains(&r) {
                return Err(c.fail(&f("runs"), r, "must lie in [1, 1e7]"));
            }
        }
        let plant = match sw.plant.as_str() {
            "rigid" => crate::config::PlantKind::Rigid,
            "fe" => crate::config::PlantKind::Fe,
            other => {
                return Err(c.fail(
                    &f("plant"),
                    format!("{other:?}"),
                    "must be \"rigid\" or \"fe\"",
                ))
            }
        };
        let reference = match sw.reference.as_str() {
            "harmonic" => super::ReferenceKind::Harmonic,
            "rectangular" => super::ReferenceKind::Rectangular,
            other => {
                return Err(c.fail(
                    &f("reference"),
                    format!("{other:?}"),
                    "must be \"harmonic\" or \"rectangular\"",
                ))
            }
        };
        if sw.params.is_empty() {
            return Err(c.fail(
                &f("params"),
                "[]",
                "needs at least one range PATH=START:STOP:N (or PATH=START:STOP with sobol)",
            ));
        }
        let mut params: Vec<ParamSpec> = Vec::with_capacity(sw.params.len());
        for (j, text) in sw.params.iter().enumerate() {
            let field = f(&format!("params[{j}]"));
            let p = ParamSpec::parse(text, sw.sobol.is_some())
                .map_err(|e| c.fail(&field, format!("{text:?}"), &e.to_string()))?;
            if params.iter().any(|q| q.path == p.path) {
                return Err(c.fail(
                    &field,
                    format!("{text:?}"),
                    &format!("`{}` is already swept by an earlier range", p.path),
                ));
            }
            match get_path(&full, &p.path) {
                Some(toml::Value::Float(_)) => {}
                Some(toml::Value::Integer(_)) => {
                    let whole = |x: f64| x.fract() == 0.0 && x.abs() <= 9.0e15;
                    let vals = match p.n {
                        Some(_) => p.values(),
                        None => vec![p.start, p.stop],
                    };
                    if sw.sobol.is_some() || !vals.iter().all(|&x| whole(x)) {
                        return Err(c.fail(
                            &field,
                            format!("{text:?}"),
                            &format!("`{}` is a whole-number field: every grid value must be whole (and Sobol points are not)", p.path),
                        ));
                    }
                }
                Some(_) => {
                    return Err(c.fail(
                        &field,
                        format!("{text:?}"),
                        &format!("`{}` is not a numeric field", p.path),
                    ))
                }
                None => {
                    // set_path names the unknown segment and the fields that exist there
                    let why = set_path(&mut full.clone(), &p.path, "0")
                        .err()
                        .map_or_else(|| format!("`{}` is not a field", p.path), |e| e.to_string());
                    return Err(c.fail(&field, format!("{text:?}"), &why));
                }
            }
            params.push(p);
        }
        let count = match sw.sobol {
            Some(m) => m,
            None => params
                .iter()
                .try_fold(1usize, |a, p| a.checked_mul(p.n.unwrap_or(1)))
                .unwrap_or(usize::MAX),
        };
        if count > MAX_SWEEP_POINTS {
            return Err(c.fail(
                &f(if sw.sobol.is_some() {
                    "sobol"
                } else {
                    "params"
                }),
                count,
                "too many points (at most 1e6)",
            ));
        }
        let spec = SweepSpec {
            params,
            sobol: sw.sobol,
            runs: sw.runs,
            plant,
            reference,
        };
        let pts = points(&spec.params, spec.sobol, raw.seed);
        out.push(SweepConfig {
            name: sw.name.clone(),
            spec,
            points: pts,
        });
    }
    Ok(out)
}

fn load_reference_csv(c: &Checker, exp_path: &Path, file: &str) -> Result<Reference, ConfigError> {
    let p = exp_path
        .parent()
        .map(|d| d.join(file))
        .unwrap_or_else(|| file.into());
    let field = "reference.file";
    let mut rdr = csv::Reader::from_path(&p)
        .map_err(|e| c.fail(field, p.display(), &format!("cannot read: {e}")))?;
    let (mut ts, mut ys) = (Vec::new(), Vec::new());
    for (i, rec) in rdr.records().enumerate() {
        let row = i + 2;
        let rec = rec.map_err(|e| c.fail(field, p.display(), &format!("row {row}: {e}")))?;
        let get = |j: usize| -> Result<f64, ConfigError> {
            let cell = rec.get(j).unwrap_or("");
            cell.trim().parse::<f64>().map_err(|_| {
                c.fail(
                    field,
                    p.display(),
                    &format!("row {row}, column {}: {cell:?} is not a number", j + 1),
                )
            })
        };
        let (t, y) = (get(0)?, get(1)?);
        if !t.is_finite() || !y.is_finite() {
            return Err(c.fail(field, p.display(), &format!("row {row}: non-finite value")));
        }
        if let Some(&last) = ts.last() {
            if t < last {
                return Err(c.fail(
                    field,
                    p.display(),
                    &format!("row {row}: time {t} goes backwards (previous {last})"),
                ));
            }
        }
        ts.push(t);
        ys.push(y);
    }
    if ts.len() < 2 {
        return Err(c.fail(field, p.display(), "needs at least two rows `t,y`"));
    }
    Ok(Reference::Table { t: ts, y: ys })
}
