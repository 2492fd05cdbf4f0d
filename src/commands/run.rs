//! `mmi run`: the main job. Everything the experiment file asks for — the FE modes, the nominal
//! runs (both references, both plants, MMI and the baselines), the gauge calibration, the Theorem 1 and 2
//! check on both references, the comparison of controllers on both references (`[compare]`),
//! the sweeps the file lists — written as `index.html` (a page that needs nothing but its own
//! folder) and `summary.json` with every number on the page. Everything is written into a
//! staging sibling folder and swapped into place at the end ([`crate::io::out::OutDir`]): an
//! interrupted run leaves the previous report intact, and a folder holding anything mmi did not
//! write is refused.
use super::progress::Terminal;
use crate::cli::RunArgs;
use crate::config::{ControllerKind, PlantKind};
use crate::config::{Experiment, ReferenceKind};
use crate::montecarlo::check::{finalize, run_part, table, write_runs_csv, CheckSpec, Shard};
use crate::plant::fe::exact_frequencies_hz;
use crate::report::html::{Page, Section};
use crate::sim::run::RunContext;
use anyhow::Context as _;
use serde_json::json;
use std::path::Path;

/// `mmi run`.
pub fn run_main_job(args: &RunArgs, quiet: bool) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let exp = Experiment::load(&args.experiment)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("reports").join(&exp.name));
    // refused (exit 2) when `out` holds anything mmi did not write (crate::io::out)
    let staged = crate::io::out::OutDir::prepare(&out, "run")?;
    let tmp = staged.path().to_path_buf();
    let say = |s: &str| {
        if !quiet {
            eprintln!("{s}");
        }
    };
    let mut page = Page::new(&exp);
    let mut timing = serde_json::Map::new();

    // 1. modes
    let t = std::time::Instant::now();
    say("FE modes ...");
    let ctx = RunContext::new(&exp, true)?;
    let fe_hz: Vec<f64> = ctx.fe_model.frequencies_hz().into_iter().take(5).collect();
    let exact_hz = exact_frequencies_hz(&exp.plant, fe_hz.len());
    let rigid_hz = exp.plant.rigid_omega() / (2.0 * std::f64::consts::PI);
    let modes = json!({"fe_hz": fe_hz, "exact_hz": exact_hz, "rigid_hz": rigid_hz, "modes_kept": ctx.modes});
    page.modes(&fe_hz, &exact_hz, rigid_hz, ctx.modes);
    timing.insert("modes".into(), t.elapsed().as_secs_f64().into());

    // 2. nominal runs and their figures
    let t = std::time::Instant::now();
    say("nominal runs ...");
    let mut nominal = serde_json::Map::new();
    let mut rows = Vec::new();
    // every controller of the comparison (MMI and the baselines); Figure 8 for some of them
    let mut nominal_controllers = exp.compare.controllers();
    for c in [ControllerKind::Mmi, ControllerKind::Pd] {
        if !nominal_controllers.contains(&c) {
            nominal_controllers.push(c);
        }
    }
    for plant in [PlantKind::Rigid, PlantKind::Fe] {
        for &controller in &nominal_controllers {
            for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
                let setup = ctx.setup(exp.reference(kind)?, Vec::new(), exp.seed);
                let (trace, m) = ctx.run(plant, controller, &exp.plant, &setup)?;
                let key = format!(
                    "{}_{}_{}",
                    plant.as_str(),
                    controller.as_str(),
                    setup.reference.name()
                );
                if plant == PlantKind::Fe && controller == ControllerKind::Mmi {
                    let dir = tmp.join("nominal").join(&key);
                    let files = crate::report::run::write_run(
                        &dir,
                        &crate::report::run::RunReport {
                            trace: &trace,
                            metrics: &m,
                            u_max: exp.plant.u_max,
                            fig2_lam: 1.0,
                            title: format!("FE / MMI / {}", setup.reference.name()),
                            size: (1100, 760),
                            fig6_instants: None,
                        },
                    )?;
                    // the page links figures; the time series stays out of the report (size)
                    let _ = std::fs::remove_file(&files.timeseries);
                    // Figures 2 and 7 do not depend on the reference: keep one copy (report size)
                    let keep = |stem: &str| {
                        kind == ReferenceKind::Harmonic
                            || !matches!(stem, "fig2_generalized" | "fig7_gauge")
                    };
                    for (stem, saved) in &files.figures {
                        if !keep(stem) {
                            let _ = std::fs::remove_file(&saved.png);
                            let _ = std::fs::remove_file(&saved.svg);
                            continue;
                        }
                        page.figure(
                            Section::Nominal,
                            &rel(&tmp, &saved.png),
                            &rel(&tmp, &saved.svg),
                            &format!(
                                "{stem}: FE plant, MMI, {} reference",
                                setup.reference.name()
                            ),
                        );
                    }
                }
                if matches!(
                    (plant, controller),
                    (PlantKind::Rigid, ControllerKind::Mmi) | (PlantKind::Fe, ControllerKind::Pd)
                ) {
                    // the design model and the baseline: Figure 8 only (report size)
                    let fig = crate::report::figures::Fig8Time {
                        trace: &trace,
                        opts: crate::report::figures::Fig8Options {
                            u_max: exp.plant.u_max,
                            title: format!(
                                "{} / {} / {}: tracking (Figure 8)",
                                if plant == PlantKind::Fe {
                                    "FE"
                                } else {
                                    "rigid"
                                },
                                controller.as_str().to_uppercase(),
                                setup.reference.name()
                            ),
                            ..Default::default()
                        },
                    };
                    let dir = tmp.join("nominal").join(&key);
                    let saved =
                        crate::report::plot::save_both(&dir, "fig8_time", (1100, 760), &fig)?;
                    crate::io::write_json(&dir.join("metrics.json"), &m)?;
                    page.figure(
                        Section::Nominal,
                        &rel(&tmp, &saved.png),
                        &rel(&tmp, &saved.svg),
                        &format!(
                            "fig8_time: {} plant, {}, {} reference",
                            plant.as_str(),
                            controller.as_str().to_uppercase(),
                            setup.reference.name()
                        ),
                    );
                }
                rows.push((
                    plant.as_str(),
                    controller.as_str(),
                    setup.reference.name(),
                    m.clone(),
                ));
                nominal.insert(key, serde_json::to_value(&m)?);
            }
        }
    }
    page.nominal(&rows);
    timing.insert("nominal".into(), t.elapsed().as_secs_f64().into());

    // 3. gauge calibration
    let gauges = ctx.gauges.as_ref().map(
        |g| json!({"coeffs": g.coeffs, "fit": g.fit, "validation": g.validation, "modes": g.modes}),
    );
    if let Some(g) = &ctx.gauges {
        page.gauges(g);
    }

    // 4. the Theorem 1 / 2 check, both references
    let t = std::time::Instant::now();
    let mut check = serde_json::Map::new();
    for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
        say(&format!(
            "check, {:?} reference, {} runs ...",
            kind, exp.check.runs
        ));
        let spec = CheckSpec {
            plant: PlantKind::Fe,
            reference: kind,
            controller: ControllerKind::Mmi,
            runs: exp.check.runs,
        };
        let part = run_part(&ctx, &spec, Shard::ALL, &Terminal::unless(quiet))?;
        let (result, records, crits) = finalize(&ctx, std::slice::from_ref(&part))?;
        let name = exp.reference(kind)?.name().to_string();
        let dir = tmp.join(format!("check-{name}"));
        std::fs::create_dir_all(&dir)?;
        crate::io::write_json(&dir.join("check.json"), &result)?;
        write_runs_csv(&dir.join("runs.csv"), &ctx, &records)?;
        crate::report::check_figures(&dir, &crits)?;
        // the section first: its figures go beside its verdict
        page.check(&name, &result);
        let mut pngs: Vec<std::path::PathBuf> = std::fs::read_dir(&dir)?
            .flatten()
            .map(|e| e.path())
            .collect();
        pngs.sort();
        for p in pngs {
            if p.extension().is_some_and(|e| e == "png") {
                let svg = p.with_extension("svg");
                let stem = p
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                page.figure(
                    Section::Check,
                    &rel(&tmp, &p),
                    &rel(&tmp, &svg),
                    &format!("{stem}: {name} reference"),
                );
            }
        }
        if !quiet {
            eprint!("{}", table(&result));
        }
        check.insert(name, serde_json::to_value(&result)?);
    }
    timing.insert("check".into(), t.elapsed().as_secs_f64().into());

    // 5. the comparison of controllers, both references
    let t = std::time::Instant::now();
    let mut compare = serde_json::Map::new();
    let mut step_times = serde_json::Map::new();
    let controllers = exp.compare.controllers();
    let compare_runs = exp.compare.runs.unwrap_or(exp.check.runs);
    for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
        say(&format!(
            "comparison of controllers, {kind:?} reference, {compare_runs} runs each ..."
        ));
        let spec = crate::montecarlo::compare::CompareSpec {
            plant: PlantKind::Fe,
            reference: kind,
            runs: compare_runs,
            controllers: controllers.clone(),
        };
        let part = crate::montecarlo::compare::run_compare_part(
            &ctx,
            &spec,
            Shard::ALL,
            &Terminal::unless(quiet),
        )?;
        let name = exp.reference(kind)?.name().to_string();
        let dir = tmp.join(format!("compare-{name}"));
        let (result, stems) = crate::commands::compare::write_outputs(
            &ctx,
            std::slice::from_ref(&part),
            &dir,
            false,
        )?;
        let timing_json = crate::montecarlo::compare::merged_timing(std::slice::from_ref(&part));
        // the section first: its figures go beside its verdict
        page.compare(&result, &controllers, &timing_json);
        for stem in stems {
            page.figure(
                Section::Compare,
                &rel(&tmp, &dir.join(format!("{stem}.png"))),
                &rel(&tmp, &dir.join(format!("{stem}.svg"))),
                &format!("{stem}: {name} reference"),
            );
        }
        // the per-run rows stay out of the committed report (size); compare.json has the
        // summary and `mmi compare` writes them
        for k in &controllers {
            let _ = std::fs::remove_file(dir.join(format!("runs-{}.csv", k.as_str())));
        }
        if !quiet {
            eprint!(
                "{}",
                crate::montecarlo::compare::table(&result, &controllers)
            );
        }
        step_times.insert(name.clone(), timing_json["controllers"].clone());
        compare.insert(name, serde_json::to_value(&result)?);
    }
    timing.insert("compare".into(), t.elapsed().as_secs_f64().into());
    timing.insert("step_time_ns".into(), step_times.into());

    // 6. the sweeps the file lists
    let t = std::time::Instant::now();
    let sweeps = run_sweeps(&exp, &tmp, &mut page, quiet)?;
    timing.insert("sweeps".into(), t.elapsed().as_secs_f64().into());

    // 6b. the global sensitivity of `[sensitivity]`
    let t = std::time::Instant::now();
    let sensitivity = run_sensitivity(&ctx, &tmp, &mut page, quiet)?;
    timing.insert("sensitivity".into(), t.elapsed().as_secs_f64().into());

    // 7. the worst plant and the fragility curve, when the experiment asks for them
    let t = std::time::Instant::now();
    let (worst, fragility) = run_worst_fragility(&exp, &ctx, &tmp, &mut page, quiet)?;
    timing.insert("worst".into(), t.elapsed().as_secs_f64().into());

    // 8. summary, page, echo, and the atomic swap
    let total = t0.elapsed().as_secs_f64();
    timing.insert("total".into(), total.into());

    let summary = json!({
        "experiment": exp.name,
        "hash": exp.hash,
        "seed": exp.seed,
        "version": env!("CARGO_PKG_VERSION"),
        "modes": modes,
        "nominal": nominal,
        "gauges": gauges,
        "check": check,
        "compare": compare,
        "sweeps": sweeps,
        "sensitivity": sensitivity,
        "worst": worst,
        "fragility": fragility,
        "timing_s": timing,
    });
    crate::io::write_json(&tmp.join("summary.json"), &summary)?;
    crate::io::write_atomic_str(&tmp.join("experiment.toml"), &exp.echo_toml())?;
    crate::io::write_atomic_str(&tmp.join("index.html"), &page.render(total))?;

    // swap the finished folder into place (its marker lists every file)
    let out = staged.finish()?;
    println!(
        "wrote {} in {:.1} s",
        out.join("index.html").display(),
        total
    );
    Ok(())
}

/// Step 6: every `[[sweep]]` of the experiment through the code of `mmi sweep`
/// ([`crate::montecarlo::sweep`]): `sweep-<name>/sweep.csv` and its figures in the report, a
/// table and the figures on the page; returns the summary's `sweeps` array.
fn run_sweeps(
    exp: &Experiment,
    tmp: &Path,
    page: &mut Page,
    quiet: bool,
) -> anyhow::Result<serde_json::Value> {
    use crate::montecarlo::sweep::{csv_text, full_value, run_point};
    let mut out = Vec::new();
    if exp.sweeps.is_empty() {
        return Ok(serde_json::Value::Array(out));
    }
    // the points are edited copies of the experiment without its sweeps
    let mut base = full_value(exp)?;
    if let Some(t) = base.as_table_mut() {
        t.remove("sweep");
    }
    for sw in &exp.sweeps {
        let spec = &sw.spec;
        let runs = spec.runs.unwrap_or(exp.check.runs);
        if !quiet {
            eprintln!(
                "sweep {}: {} points x {runs} runs ...",
                sw.name,
                sw.points.len()
            );
        }
        let bar = super::progress::progress_bar(sw.points.len() as u64, "points", !quiet);
        let mut rows = Vec::with_capacity(sw.points.len());
        for (i, pt) in sw.points.iter().enumerate() {
            rows.push(
                run_point(&base, exp, spec, i, pt).with_context(|| format!("sweep {}", sw.name))?,
            );
            bar.inc(1);
        }
        bar.finish_and_clear();
        let dir = tmp.join(format!("sweep-{}", sw.name));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        crate::io::write_atomic_str(&dir.join("sweep.csv"), &csv_text(&spec.params, &rows)?)?;
        let names: Vec<String> = spec.params.iter().map(|p| p.path.clone()).collect();
        let stems =
            crate::report::sweep_figs::sweep_figures(&dir, &names, &rows, spec.sobol.is_none())?;
        page.sweep(sw, runs, &rows);
        for stem in &stems {
            page.figure(
                Section::Sweep,
                &rel(tmp, &dir.join(format!("{stem}.png"))),
                &rel(tmp, &dir.join(format!("{stem}.svg"))),
                &format!("{stem}: sweep {}", sw.name),
            );
        }
        out.push(json!({
            "name": sw.name,
            "params": spec.params,
            "runs": runs,
            "sobol": spec.sobol,
            "plant": spec.plant.as_str(),
            "reference": format!("{:?}", spec.reference).to_lowercase(),
            "points": rows,
        }));
    }
    Ok(serde_json::Value::Array(out))
}

/// Step 6b: with a `[sensitivity]` section, the analysis of `mmi sensitivity` with the
/// section's settings ([`crate::montecarlo::sensitivity`]) into `sensitivity/`: its JSON
/// (without the per-simulation rows, report size), figures, a section of the page; returns the
/// summary's `sensitivity` (null without the section).
fn run_sensitivity(
    ctx: &RunContext,
    tmp: &Path,
    page: &mut Page,
    quiet: bool,
) -> anyhow::Result<serde_json::Value> {
    use crate::montecarlo::sensitivity as sa;
    let exp = &ctx.exp;
    if exp.sensitivity.is_none() {
        return Ok(serde_json::Value::Null);
    }
    let spec = sa::resolve_spec(exp, None, None, None, &[], None)?;
    if !quiet {
        eprintln!(
            "global sensitivity: {} base samples, {} plant ...",
            spec.samples,
            spec.plant.as_str()
        );
    }
    let part = sa::run_part(ctx, &spec, Shard::ALL, &Terminal::unless(quiet))?;
    let dir = tmp.join("sensitivity");
    let w =
        crate::commands::sensitivity::write_outputs(ctx, std::slice::from_ref(&part), &dir, false)?;
    // the per-simulation rows stay out of the committed report (size); `mmi sensitivity`
    // writes them
    let _ = std::fs::remove_file(dir.join("runs.csv"));
    for stem in &w.stems {
        page.figure(
            Section::Sensitivity,
            &rel(tmp, &dir.join(format!("{stem}.png"))),
            &rel(tmp, &dir.join(format!("{stem}.svg"))),
            &format!("{stem}: global sensitivity"),
        );
    }
    if !quiet {
        eprint!("{}", sa::table(&w.result));
    }
    page.sensitivity(&w.result);
    Ok(serde_json::to_value(&w.result)?)
}

/// Step 7: `[worst]` and `[fragility]` through the code of `mmi worst` and `mmi fragility`
/// ([`crate::montecarlo::worst`], [`crate::montecarlo::fragility`]): `worst/` and `fragility/` in the report, the summary's
/// `worst` and `fragility` (null when the section is absent).
fn run_worst_fragility(
    exp: &Experiment,
    ctx: &RunContext,
    tmp: &Path,
    page: &mut Page,
    quiet: bool,
) -> anyhow::Result<(serde_json::Value, serde_json::Value)> {
    use crate::montecarlo::fragility as f;
    use crate::montecarlo::worst as w;
    let mut worst = serde_json::Value::Null;
    let mut fragility = serde_json::Value::Null;
    if let Some(o) = &exp.worst {
        if !quiet {
            eprintln!(
                "worst plant, {} plant, level {}, budget {} ...",
                o.plant.as_str(),
                o.level,
                o.budget
            );
        }
        let spec = w::WorstSpec {
            budget: o.budget,
            plant: o.plant,
            reference: o.reference,
            level: o.level,
            stop_at_failure: false,
        };
        let (r, trace) = w::worst(ctx, &spec, true)?;
        let dir = tmp.join("worst");
        for stem in
            crate::commands::worst::write_worst(&dir, &r, trace.as_ref(), exp.plant.u_max, true)?
        {
            page.figure(
                Section::Worst,
                &rel(tmp, &dir.join(format!("{stem}.png"))),
                &rel(tmp, &dir.join(format!("{stem}.svg"))),
                &format!("{stem}: the worst plant found, {} reference", r.reference),
            );
        }
        if !quiet {
            eprint!("{}", w::worst_table(&r));
        }
        page.worst(&r);
        worst = serde_json::to_value(&r)?;
    }
    if let Some(o) = &exp.fragility {
        if !quiet {
            eprintln!(
                "fragility, {} plant, levels {:?}, {} runs ...",
                o.plant.as_str(),
                o.levels,
                o.runs
            );
        }
        let spec = f::FragilitySpec {
            levels: o.levels.clone(),
            runs: o.runs,
            method: f::Method::parse(&o.method)?,
            plant: o.plant,
            reference: o.reference,
            margin_budget: o.margin_budget,
        };
        let r = f::fragility(ctx, &spec, true)?;
        let dir = tmp.join("fragility");
        // the section first, so its figure goes into it (not into the worst plant's)
        page.fragility(&r);
        for stem in crate::commands::fragility::write_fragility(&dir, &r, true)? {
            page.figure(
                Section::Worst,
                &rel(tmp, &dir.join(format!("{stem}.png"))),
                &rel(tmp, &dir.join(format!("{stem}.svg"))),
                &format!("{stem}: P(fail) against the uncertainty level"),
            );
        }
        if !quiet {
            eprint!("{}", f::fragility_table(&r));
        }
        fragility = serde_json::to_value(&r)?;
    }
    Ok((worst, fragility))
}

fn rel(base: &Path, p: &Path) -> String {
    p.strip_prefix(base)
        .unwrap_or(p)
        .to_string_lossy()
        .replace('\\', "/")
}
