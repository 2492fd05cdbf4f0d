//! One test per validation rule of the experiment file: each case breaks exactly one field of
//! `experiments/paper.toml` and expects the rejection to name that field.
use mmi_workbench::config::{ConfigError, Experiment};
use std::path::Path;

fn paper_value() -> toml::Value {
    let text = std::fs::read_to_string("experiments/paper.toml").unwrap();
    toml::from_str(&text).unwrap()
}

fn set(v: &mut toml::Value, path: &str, new: toml::Value) {
    let mut cur = v;
    let parts: Vec<&str> = path.split('.').collect();
    for p in &parts[..parts.len() - 1] {
        cur = cur
            .get_mut(*p)
            .unwrap_or_else(|| panic!("no {p} in {path}"));
    }
    cur.as_table_mut()
        .unwrap()
        .insert(parts[parts.len() - 1].to_string(), new);
}

fn load(v: &toml::Value) -> Result<Experiment, ConfigError> {
    Experiment::from_str(&toml::to_string(v).unwrap(), Path::new("case.toml"))
}

fn expect_invalid(path: &str, new: toml::Value, field: &str) {
    expect_invalid_in(paper_value(), path, new, field)
}

fn expect_invalid_in(mut v: toml::Value, path: &str, new: toml::Value, field: &str) {
    set(&mut v, path, new);
    match load(&v) {
        Err(ConfigError::Invalid {
            field: f, reason, ..
        }) => {
            assert_eq!(f, field, "reason given: {reason}");
            assert!(!reason.is_empty());
        }
        other => panic!("{path}: expected a rejection of {field}, got {other:?}"),
    }
}

#[test]
fn paper_toml_is_valid() {
    let e = crate::util::paper();
    assert_eq!(e.name, "paper");
    assert_eq!(e.n_samples(), 10_000);
    assert!(
        (e.plant.k_e() - 19085.0).abs() < 1.0,
        "k_e {}",
        e.plant.k_e()
    );
    assert!((e.plant.m_e() - 1.942).abs() < 1e-3);
    assert!((e.plant.m_b() - 2.537).abs() < 1e-3);
    assert_eq!(e.hash.len(), 64);
}

#[test]
fn hash_changes_with_content_only() {
    let v = paper_value();
    let a = load(&v).unwrap();
    let b = load(&v).unwrap();
    assert_eq!(a.hash, b.hash);
    let mut v2 = v.clone();
    set(&mut v2, "plant.k1", toml::Value::Float(3.5));
    assert_ne!(load(&v2).unwrap().hash, a.hash);
}

macro_rules! rule {
    ($name:ident, $path:expr, $value:expr, $field:expr) => {
        #[test]
        fn $name() {
            expect_invalid($path, toml::Value::from($value), $field);
        }
    };
}

rule!(name_must_be_a_folder_name, "name", "a/b", "name");
rule!(name_must_not_be_empty, "name", "", "name");
rule!(
    cart_mass_positive,
    "plant.cart_mass",
    0.0,
    "plant.cart_mass"
);
rule!(
    beam_mass_positive,
    "plant.beam_mass",
    -1.0,
    "plant.beam_mass"
);
rule!(
    tip_mass_non_negative,
    "plant.tip_mass",
    -0.1,
    "plant.tip_mass"
);
rule!(length_positive, "plant.length", 0.0, "plant.length");
rule!(diameter_positive, "plant.diameter", 0.0, "plant.diameter");
rule!(
    diameter_below_length,
    "plant.diameter",
    2.0,
    "plant.diameter"
);
rule!(
    youngs_positive,
    "plant.youngs_modulus",
    -1e9,
    "plant.youngs_modulus"
);
rule!(
    effective_mass_in_unit_interval,
    "plant.effective_mass_coeff",
    1.5,
    "plant.effective_mass_coeff"
);
rule!(
    beam_damping_ratio_range,
    "plant.beam_damping",
    1.2,
    "plant.beam_damping"
);
rule!(stiffening_non_negative, "plant.k_e3", -1.0, "plant.k_e3");
rule!(k1_non_negative, "plant.k1", -3.0, "plant.k1");
rule!(k3_non_negative, "plant.k3", -4.0, "plant.k3");
rule!(c1_non_negative, "plant.c1", -4.0, "plant.c1");
rule!(c2_non_negative, "plant.c2", -3.0, "plant.c2");
rule!(c3_non_negative, "plant.c3", -3.0, "plant.c3");
rule!(x_v_non_negative, "plant.x_v", -2.0, "plant.x_v");
rule!(d0_finite, "plant.d0", f64::NAN, "plant.d0");
rule!(d3_finite, "plant.d3", f64::INFINITY, "plant.d3");
rule!(
    actuator_damping_positive,
    "plant.act_zeta",
    0.0,
    "plant.act_zeta"
);
rule!(
    actuator_damping_range,
    "plant.act_zeta",
    7.0,
    "plant.act_zeta"
);
rule!(
    actuator_frequency_positive,
    "plant.act_omega",
    0.0,
    "plant.act_omega"
);
rule!(
    command_saturation_positive,
    "plant.u_max",
    0.0,
    "plant.u_max"
);
rule!(force_bound_positive, "plant.f_max", -3000.0, "plant.f_max");
rule!(elements_range, "fe.elements", 1, "fe.elements");
rule!(modes_at_most_dofs, "fe.modes", 500, "fe.modes");
rule!(
    mode_tolerance_range,
    "fe.mode_tolerance",
    0.5,
    "fe.mode_tolerance"
);
rule!(
    gauge_on_beam,
    "fe.gauge_elements",
    vec![30, 101],
    "fe.gauge_elements[1]"
);
rule!(
    gauge_not_zero,
    "fe.gauge_elements",
    vec![0, 70],
    "fe.gauge_elements[0]"
);
rule!(
    gauges_distinct,
    "fe.gauge_elements",
    vec![30, 30],
    "fe.gauge_elements[1]"
);
rule!(
    sample_period_range,
    "sim.sample_period",
    0.0,
    "sim.sample_period"
);
rule!(substeps_at_least_one, "sim.substeps", 0, "sim.substeps");
rule!(
    rigid_substeps_at_least_one,
    "sim.rigid_substeps",
    0,
    "sim.rigid_substeps"
);
rule!(duration_positive, "sim.duration", -1.0, "sim.duration");
rule!(duration_two_samples, "sim.duration", 0.0015, "sim.duration");
rule!(
    divergence_bound_positive,
    "sim.divergence_bound_m",
    0.0,
    "sim.divergence_bound_m"
);
rule!(
    amplitude_positive,
    "reference.amplitude",
    0.0,
    "reference.amplitude"
);
rule!(omega_positive, "reference.omega", -4.4, "reference.omega");
rule!(
    omega_below_nyquist_margin,
    "reference.omega",
    900.0,
    "reference.omega"
);
rule!(
    reference_file_exists,
    "reference.file",
    "no-such-file.csv",
    "reference.file"
);
rule!(
    noise_non_negative,
    "sensors.noise",
    toml::Value::Table(toml::toml! { x = -1.0 }),
    "sensors.noise.x"
);
rule!(
    quantization_non_negative,
    "sensors.quantization",
    toml::Value::Table(toml::toml! { f = -1.0 }),
    "sensors.quantization.f"
);
rule!(
    prefilter_stages_range,
    "controller.mmi.prefilter_stages",
    11,
    "controller.mmi.prefilter_stages"
);
rule!(
    exponent_range,
    "controller.mmi.tip_law.gam",
    0.0,
    "controller.mmi.tip_law.gam"
);
rule!(
    rate_exponent_range,
    "controller.mmi.output_filter.nu",
    9.0,
    "controller.mmi.output_filter.nu"
);
rule!(
    gain_non_negative,
    "controller.mmi.prefilter.lam",
    -1.0,
    "controller.mmi.prefilter.lam"
);
rule!(
    rate_gain_non_negative,
    "controller.mmi.force_filter.mu",
    -1.0,
    "controller.mmi.force_filter.mu"
);
rule!(
    horizon_non_negative,
    "controller.mmi.tip_law.h",
    -0.1,
    "controller.mmi.tip_law.h"
);
rule!(
    slope_positive,
    "controller.mmi.base.slope",
    0.0,
    "controller.mmi.base.slope"
);
rule!(
    proximity_below_one,
    "controller.mmi.actuator.proximity",
    1.0,
    "controller.mmi.actuator.proximity"
);
rule!(
    proximity_non_negative,
    "controller.mmi.base.proximity",
    -0.1,
    "controller.mmi.base.proximity"
);
rule!(
    derivative_tau_non_negative,
    "controller.mmi.derivative_tau",
    -1e-3,
    "controller.mmi.derivative_tau"
);
rule!(
    second_tau_non_negative,
    "controller.mmi.second_derivative_tau",
    -1e-3,
    "controller.mmi.second_derivative_tau"
);
rule!(
    shaper_frequency_positive,
    "controller.shaper.frequency_hz",
    0.0,
    "controller.shaper.frequency_hz"
);
rule!(
    shaper_frequency_finite,
    "controller.shaper.frequency_hz",
    f64::INFINITY,
    "controller.shaper.frequency_hz"
);
rule!(
    zv_damping_below_one,
    "controller.zv.damping",
    1.0,
    "controller.zv.damping"
);
rule!(
    zvd_frequency_positive,
    "controller.zvd.frequency_hz",
    0.0,
    "controller.zvd.frequency_hz"
);
rule!(
    zv_kp_non_negative,
    "controller.zv.kp",
    -1.0,
    "controller.zv.kp"
);
rule!(
    mpc_disturbance_tau_positive,
    "controller.mpc.disturbance_tau",
    0.0,
    "controller.mpc.disturbance_tau"
);
rule!(
    shaper_damping_below_one,
    "controller.shaper.damping",
    1.0,
    "controller.shaper.damping"
);
rule!(
    shaper_damping_non_negative,
    "controller.shaper.damping",
    -0.01,
    "controller.shaper.damping"
);
rule!(
    lqr_tip_weight_positive,
    "controller.lqr.q_tip",
    0.0,
    "controller.lqr.q_tip"
);
rule!(
    lqr_rate_weight_non_negative,
    "controller.lqr.q_tip_rate",
    -0.1,
    "controller.lqr.q_tip_rate"
);
rule!(
    lqr_deflection_weight_non_negative,
    "controller.lqr.q_deflection",
    -1.0,
    "controller.lqr.q_deflection"
);
rule!(
    lqr_force_weight_finite,
    "controller.lqr.q_force",
    f64::NAN,
    "controller.lqr.q_force"
);
rule!(
    lqr_command_weight_positive,
    "controller.lqr.r",
    0.0,
    "controller.lqr.r"
);
rule!(
    lqr_disturbance_tau_non_negative,
    "controller.lqr.disturbance_tau",
    -0.005,
    "controller.lqr.disturbance_tau"
);
rule!(
    ramp_non_negative,
    "controller.mmi.feedforward_ramp",
    -0.2,
    "controller.mmi.feedforward_ramp"
);
rule!(
    pd_kp_non_negative,
    "controller.pd.kp",
    -1.0,
    "controller.pd.kp"
);
rule!(
    pd_kd_non_negative,
    "controller.pd.kd",
    -1.0,
    "controller.pd.kd"
);
rule!(
    metrics_start_before_end,
    "metrics.t_start",
    20.0,
    "metrics.t_start"
);
rule!(
    settle_band_range,
    "metrics.settle_band",
    0.0,
    "metrics.settle_band"
);

#[test]
fn both_gains_zero_rejected() {
    let mut v = paper_value();
    set(&mut v, "controller.mmi.tip_law.lam", 0.0.into());
    set(&mut v, "controller.mmi.tip_law.mu", 0.0.into());
    match load(&v) {
        Err(ConfigError::Invalid { field, .. }) => assert_eq!(field, "controller.mmi.tip_law.lam"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn unknown_field_is_a_parse_error_with_position() {
    let text = std::fs::read_to_string("experiments/paper.toml")
        .unwrap()
        .replace("k1 = 3.0", "k1 = 3.0\nk9 = 1.0");
    match Experiment::from_str(&text, Path::new("x.toml")) {
        Err(ConfigError::Parse { line, message, .. }) => {
            let expect = text.lines().position(|l| l.starts_with("k9")).unwrap() + 1;
            assert_eq!(line, expect, "{message}");
            assert!(message.contains("k9"), "{message}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn malformed_toml_reports_line_and_column() {
    let text = "name = \"x\"\nseed = 1\n[plant\ncart_mass = 1\n";
    match Experiment::from_str(text, Path::new("bad.toml")) {
        Err(e @ ConfigError::Parse { line, column, .. }) => {
            assert_eq!(line, 3, "{e}");
            assert!(column >= 1);
            assert!(e.to_string().starts_with("bad.toml:3:"), "{e}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn wrong_type_reports_field() {
    let text = std::fs::read_to_string("experiments/paper.toml")
        .unwrap()
        .replace("k1 = 3.0 ", "k1 = \"three\" ");
    match Experiment::from_str(&text, Path::new("x.toml")) {
        Err(ConfigError::Parse { line, .. }) => {
            let expect = text.lines().position(|l| l.starts_with("k1 =")).unwrap() + 1;
            assert_eq!(line, expect);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let e = Experiment::load(Path::new("experiments/none.toml")).unwrap_err();
    assert!(matches!(e, ConfigError::Io { .. }));
    assert!(e.to_string().contains("experiments/none.toml"));
}

#[test]
fn reference_csv_is_loaded_and_bad_cells_named() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("ref.csv"),
        "t,y\n0,0\n1,0.5\n1,0.7\n2,0.7\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("bad.csv"), "t,y\n0,0\n1,abc\n").unwrap();
    let mut v = paper_value();
    set(&mut v, "reference.file", "ref.csv".into());
    let text = toml::to_string(&v).unwrap();
    let e = Experiment::from_str(&text, &dir.path().join("e.toml")).unwrap();
    let r = e
        .reference(mmi_workbench::config::ReferenceKind::File)
        .unwrap();
    assert_eq!(r.value(1.5), 0.7);
    assert_eq!(r.jumps(5.0), vec![(1.0, 0.7 - 0.5)]);
    set(&mut v, "reference.file", "bad.csv".into());
    let text = toml::to_string(&v).unwrap();
    let err = Experiment::from_str(&text, &dir.path().join("e.toml")).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("row 3") && msg.contains("abc"), "{msg}");
}

// [controller.mpc]
rule!(
    mpc_horizon_positive,
    "controller.mpc.horizon",
    0,
    "controller.mpc.horizon"
);
rule!(
    mpc_horizon_bounded,
    "controller.mpc.horizon",
    1000,
    "controller.mpc.horizon"
);
rule!(
    mpc_step_positive,
    "controller.mpc.step",
    0,
    "controller.mpc.step"
);
rule!(
    mpc_step_bounded,
    "controller.mpc.step",
    5000,
    "controller.mpc.step"
);
rule!(
    mpc_q_tip_positive,
    "controller.mpc.q_tip",
    0.0,
    "controller.mpc.q_tip"
);
rule!(
    mpc_q_tip_rate_non_negative,
    "controller.mpc.q_tip_rate",
    -1.0,
    "controller.mpc.q_tip_rate"
);
rule!(
    mpc_q_deflection_non_negative,
    "controller.mpc.q_deflection",
    -1.0,
    "controller.mpc.q_deflection"
);
rule!(
    mpc_q_terminal_positive,
    "controller.mpc.q_terminal",
    0.0,
    "controller.mpc.q_terminal"
);
rule!(
    mpc_r_non_negative,
    "controller.mpc.r",
    -1e-3,
    "controller.mpc.r"
);
rule!(
    mpc_r_rate_non_negative,
    "controller.mpc.r_rate",
    -1e-3,
    "controller.mpc.r_rate"
);
rule!(
    mpc_disturbance_gain_in_unit_interval,
    "controller.mpc.disturbance_gain",
    1.5,
    "controller.mpc.disturbance_gain"
);
rule!(
    mpc_max_iter_positive,
    "controller.mpc.max_iter",
    0,
    "controller.mpc.max_iter"
);
rule!(
    mpc_eps_in_range,
    "controller.mpc.eps",
    0.5,
    "controller.mpc.eps"
);

// OSQP is refused by name in a build without the cargo feature `osqp`
#[cfg(not(feature = "osqp"))]
rule!(
    mpc_osqp_needs_the_feature,
    "controller.mpc.solver",
    "osqp",
    "controller.mpc.solver"
);

#[test]
fn mpc_solver_field() {
    // "clarabel" is the default: written out, the same experiment (hash) as without the field
    let mut v = paper_value();
    v["controller"]["mpc"]
        .as_table_mut()
        .unwrap()
        .remove("solver");
    let without = load(&v).unwrap();
    set(&mut v, "controller.mpc.solver", "clarabel".into());
    assert_eq!(load(&v).unwrap().hash, without.hash);
    // an unknown solver is refused
    set(&mut v, "controller.mpc.solver", "gurobi".into());
    let err = load(&v).unwrap_err().to_string();
    assert!(err.contains("gurobi") || err.contains("solver"), "{err}");
}

#[cfg(not(feature = "osqp"))]
#[test]
fn mpc_osqp_without_the_feature_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let mut v = paper_value();
    set(&mut v, "controller.mpc.solver", "osqp".into());
    let file = dir.path().join("osqp.toml");
    std::fs::write(&file, toml::to_string(&v).unwrap()).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mmi"))
        .args(["simulate"])
        .arg(&file)
        .args([
            "--plant",
            "rigid",
            "--controller",
            "mpc",
            "--reference",
            "harmonic",
            "--out",
        ])
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("controller.mpc.solver") && stderr.contains("--features osqp"),
        "{stderr}"
    );
}

#[test]
fn mpc_needs_an_input_weight() {
    // r = 0 already in paper.toml: r_rate = 0 leaves no input weight
    let mut v = paper_value();
    set(&mut v, "controller.mpc.r", toml::Value::from(0.0));
    expect_invalid_in(
        v,
        "controller.mpc.r_rate",
        toml::Value::from(0.0),
        "controller.mpc.r_rate",
    );
}

#[test]
fn mpc_section_is_optional_with_the_code_defaults() {
    // paper.toml carries the tuned weights (mmi tune); without the section the code defaults
    // (the hand-tuned weights, the tuning's candidate 0) apply
    let mut v = paper_value();
    v.get_mut("controller")
        .unwrap()
        .as_table_mut()
        .unwrap()
        .remove("mpc");
    let d = load(&v).unwrap();
    assert_eq!(
        d.controller.mpc,
        mmi_workbench::controller::mpc::MpcParams::default()
    );
}

// ---------------------------------------------------------------------------------------------
// [[sweep]] tables: one rule each

/// `[[sweep]]` tables written as TOML (each string one table's body), as the value of `sweep`.
fn sweeps(bodies: &[&str]) -> toml::Value {
    let text: String = bodies.iter().map(|b| format!("[[sweep]]\n{b}\n")).collect();
    let v: toml::Value = toml::from_str(&text).unwrap();
    v["sweep"].clone()
}

const OK_PARAMS: &str = r#"params = ["controller.mmi.base.slope=40:90:3"]"#;

fn one_sweep(extra: &str) -> toml::Value {
    sweeps(&[&format!("{OK_PARAMS}\n{extra}")])
}

#[test]
fn a_valid_sweep_table_gives_its_grid() {
    let mut v = paper_value();
    set(
        &mut v,
        "sweep",
        sweeps(&[
            r#"name = "g"
params = ["controller.mmi.base.slope=40:90:3", "controller.mmi.base.proximity=0.5:0.9:5"]
runs = 4
plant = "rigid"
reference = "rectangular""#,
            r#"name = "s"
params = ["plant.k1=1:5", "plant.c1=1:2"]
sobol = 7"#,
        ]),
    );
    let e = load(&v).unwrap();
    assert_eq!(e.sweeps.len(), 2);
    let g = &e.sweeps[0];
    assert_eq!(g.points.len(), 15);
    assert_eq!(g.points[0], vec![40.0, 0.5]);
    assert_eq!(g.points[14], vec![90.0, 0.9]);
    assert_eq!(g.spec.runs, Some(4));
    assert_eq!(g.spec.plant, mmi_workbench::cli::PlantKind::Rigid);
    let s = &e.sweeps[1];
    assert_eq!(s.points.len(), 7);
    assert!(s.points.iter().all(|p| (1.0..=5.0).contains(&p[0])));
    assert_eq!(s.spec.plant, mmi_workbench::cli::PlantKind::Fe);
    // the sweeps are part of the content: echoed and hashed
    assert!(e.echo_toml().contains("[[sweep]]"));
    assert_ne!(e.hash, load(&paper_value_without_sweeps()).unwrap().hash);
}

fn paper_value_without_sweeps() -> toml::Value {
    let mut v = paper_value();
    v.as_table_mut().unwrap().remove("sweep");
    v
}

#[test]
fn an_unknown_sweep_path_names_the_fields_that_exist() {
    let mut v = paper_value();
    set(
        &mut v,
        "sweep",
        sweeps(&[r#"name = "a"
params = ["controller.mmi.base.slop=1:2:2"]"#]),
    );
    let e = load(&v).unwrap_err().to_string();
    assert!(
        e.contains("sweep[0].params[0]") && e.contains("slop") && e.contains("proximity"),
        "{e}"
    );
}

rule!(
    sweep_name_must_be_a_folder_name,
    "sweep",
    one_sweep(r#"name = "a/b""#),
    "sweep[0].name"
);
rule!(
    sweep_names_must_be_unique,
    "sweep",
    sweeps(&[
        &format!("name = \"a\"\n{OK_PARAMS}"),
        &format!("name = \"a\"\n{OK_PARAMS}")
    ]),
    "sweep[1].name"
);
rule!(
    sweep_needs_a_range,
    "sweep",
    sweeps(&["name = \"a\"\nparams = []"]),
    "sweep[0].params"
);
rule!(
    sweep_range_must_parse,
    "sweep",
    sweeps(&["name = \"a\"\nparams = [\"controller.mmi.base.slope=40:90\"]"]),
    "sweep[0].params[0]"
);
rule!(
    sweep_range_count_must_be_whole,
    "sweep",
    sweeps(&["name = \"a\"\nparams = [\"controller.mmi.base.slope=40:90:2.5\"]"]),
    "sweep[0].params[0]"
);
rule!(
    sweep_path_swept_once,
    "sweep",
    sweeps(&[
        "name = \"a\"\nparams = [\"plant.k1=1:2:2\", \"controller.mmi.base.slope=40:90:2\", \"plant.k1=3:4:2\"]"
    ]),
    "sweep[0].params[2]"
);
rule!(
    sweep_path_must_exist,
    "sweep",
    sweeps(&["name = \"a\"\nparams = [\"plant.k9=1:2:2\"]"]),
    "sweep[0].params[0]"
);
rule!(
    sweep_path_must_be_numeric,
    "sweep",
    sweeps(&["name = \"a\"\nparams = [\"check.window=1:2:2\"]"]),
    "sweep[0].params[0]"
);
rule!(
    sweep_path_must_not_be_a_table,
    "sweep",
    sweeps(&["name = \"a\"\nparams = [\"controller.mmi.base=1:2:2\"]"]),
    "sweep[0].params[0]"
);
rule!(
    sweep_integer_field_takes_whole_values,
    "sweep",
    sweeps(&["name = \"a\"\nparams = [\"fe.elements=10:15:3\"]"]),
    "sweep[0].params[0]"
);
rule!(
    sweep_sobol_at_least_one,
    "sweep",
    sweeps(&["name = \"a\"\nsobol = 0\nparams = [\"plant.k1=1:2\"]"]),
    "sweep[0].sobol"
);
rule!(
    sweep_sobol_ranges_have_no_count,
    "sweep",
    sweeps(&["name = \"a\"\nsobol = 4\nparams = [\"plant.k1=1:2:3\"]"]),
    "sweep[0].params[0]"
);
rule!(
    sweep_runs_at_least_one,
    "sweep",
    one_sweep("name = \"a\"\nruns = 0"),
    "sweep[0].runs"
);
rule!(
    sweep_plant_rigid_or_fe,
    "sweep",
    one_sweep("name = \"a\"\nplant = \"beam\""),
    "sweep[0].plant"
);
rule!(
    sweep_reference_harmonic_or_rectangular,
    "sweep",
    one_sweep("name = \"a\"\nreference = \"file\""),
    "sweep[0].reference"
);
rule!(
    sweep_grid_not_too_large,
    "sweep",
    sweeps(&[
        "name = \"a\"\nparams = [\"plant.k1=1:2:1000\", \"plant.k3=1:2:1000\", \"plant.c1=1:2:2\"]"
    ]),
    "sweep[0].params"
);

// [compare]
rule!(compare_runs_at_least_one, "compare.runs", 0, "compare.runs");
rule!(
    compare_controllers_listed_once,
    "compare.controllers",
    toml::Value::Array(vec!["mmi".into(), "lqr".into(), "mmi".into()]),
    "compare.controllers"
);

#[test]
fn compare_unknown_controller_is_named() {
    let mut v = paper_value();
    set(
        &mut v,
        "compare.controllers",
        toml::Value::Array(vec!["mmi".into(), "hinf".into()]),
    );
    let e = load(&v).unwrap_err().to_string();
    assert!(e.contains("hinf"), "{e}");
}

#[test]
fn compare_section_defaults_to_every_controller() {
    let e = Experiment::load(Path::new("tests/data/small.toml")).unwrap();
    let names: Vec<&str> = e.compare.controllers().iter().map(|c| c.as_str()).collect();
    assert_eq!(names, ["mmi", "pd", "zv", "zvd", "lqr", "mpc"]);
    assert_eq!(e.compare.runs, None);
}

rule!(
    confidence_below_one,
    "check.confidence",
    1.0,
    "check.confidence"
);
rule!(
    confidence_above_zero,
    "check.confidence",
    0.0,
    "check.confidence"
);

#[test]
fn confidence_defaults_to_95_percent() {
    let e = crate::util::paper();
    assert_eq!(e.check.confidence, 0.95);
}
