//! The report page: plain HTML with the figures beside it by relative path, no network and no
//! JavaScript. The verdicts come first, then the tables, the figures, and the experiment echo.
use crate::config::Experiment;
use crate::config::SweepConfig;
use crate::montecarlo::check::CheckResult;
use crate::montecarlo::sweep::PointResult;
use crate::plant::fe::GaugeCalibration;
use crate::sim::metrics::Metrics;

/// Where a figure goes on the page.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Section {
    /// Nominal runs.
    Nominal,
    /// Monte Carlo check.
    Check,
    /// Comparison of controllers.
    Compare,
    /// Parameter sweeps.
    Sweep,
    /// The worst plant and the fragility curve (issue 15).
    Worst,
}

/// The page under construction.
#[derive(Clone, Debug)]
pub struct Page {
    title: String,
    echo: String,
    seed: u64,
    hash: String,
    verdicts: Vec<String>,
    tables: Vec<String>,
    figures: Vec<(Section, String, String, String)>,
}

/// Escape text for HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn num(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or("&ndash;".into(), |x| format!("{:.*}", digits, x * scale))
}

impl Page {
    /// A page for an experiment.
    pub fn new(exp: &Experiment) -> Self {
        Self {
            title: format!("mmi-workbench report: {}", exp.name),
            echo: exp.echo_toml(),
            seed: exp.seed,
            hash: exp.hash.clone(),
            verdicts: Vec::new(),
            tables: Vec::new(),
            figures: Vec::new(),
        }
    }

    /// The modes table.
    pub fn modes(&mut self, fe: &[f64], exact: &[f64], rigid: f64, kept: usize) {
        let mut t = String::from("<h2>Natural frequencies</h2><table><tr><th>mode</th><th>FE (Hz)</th><th>exact (Hz)</th><th>difference</th></tr>");
        for (i, (a, b)) in fe.iter().zip(exact).enumerate() {
            t += &format!(
                "<tr><td>{}</td><td>{a:.4}</td><td>{b:.4}</td><td>{:+.2e}</td></tr>",
                i + 1,
                (a - b) / b
            );
        }
        t += &format!("</table><p>Rigid equivalent sqrt(k_e/m_e)/2&pi; = {rigid:.4} Hz ({:+.2} % of FE mode 1). Modes kept in the modal model: {kept} (by convergence).</p>", 100.0 * (rigid / fe[0] - 1.0));
        self.tables.push(t);
    }

    /// The nominal runs' table.
    pub fn nominal(&mut self, rows: &[(&str, &str, &str, Metrics)]) {
        let mut t = String::from("<h2>Nominal runs</h2><table><tr><th>plant</th><th>controller</th><th>reference</th><th>tip RMS error (mm)</th><th>residual vibration (mm)</th><th>settling (s)</th><th>overshoot (%)</th><th>peak |u| (N)</th><th>saturated (%)</th><th>stop</th></tr>");
        for (p, c, r, m) in rows {
            t += &format!(
                "<tr><td>{p}</td><td>{c}</td><td>{r}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                num(m.tip_rms_error_m, 1e3, 3),
                num(m.residual_vibration_m, 1e3, 4),
                num(m.settling_time_s, 1.0, 3),
                num(m.overshoot_fraction, 100.0, 2),
                num(m.peak_command_n, 1.0, 0),
                num(m.saturated_fraction, 100.0, 2),
                esc(&m.stop)
            );
        }
        t += "</table><p>Tip RMS error over t &ge; 2 s against the prescribed reference (for the rectangle it includes every jump, so it is large by construction; settling and overshoot are the rectangle's measures).</p>";
        self.tables.push(t);
    }

    /// The gauge calibration.
    pub fn gauges(&mut self, g: &GaugeCalibration) {
        self.tables.push(format!(
            "<h2>Strain-gauge tip estimate (P21)</h2><p>w_tip &asymp; {:.3e} + {:.4} &epsilon;<sub>1</sub> + {:.4} &epsilon;<sub>2</sub> (least squares, {} modes). Validation run: R<sup>2</sup> = {:.7}, bias {:.2e} m, RMS error {:.2e} m (RMS tip deflection {:.2e} m).</p>",
            g.coeffs[0], g.coeffs[1], g.coeffs[2], g.modes, g.validation.r2, g.validation.bias, g.validation.rms_error, g.validation.rms_tip
        ));
    }

    /// A check result (one reference).
    pub fn check(&mut self, reference: &str, r: &CheckResult) {
        self.verdicts.push(format!(
            "<li><b>{reference} reference, {} FE runs:</b> Theorem 1 (decisive) <b class=\"{}\">{}</b> ({:.1} % of runs pass, level {:.0} %); Theorem 2 <b class=\"{}\">{}</b>; the paper's pooled criteria {}; ground truth met by {:.1} % of runs; {} diverged.</li>",
            r.runs,
            if r.theorem1 { "pass" } else { "fail" },
            if r.theorem1 { "PASS" } else { "FAIL" },
            100.0 * r.theorem1_pass_fraction,
            100.0 * r.pass_level,
            if r.theorem2 == Some(true) { "pass" } else { "fail" },
            match r.theorem2 { Some(true) => "PASS", Some(false) => "FAIL", None => "not computed" },
            if r.paper_criteria { "pass" } else { "fail" },
            100.0 * r.ground_truth_fraction,
            r.diverged
        ));
        let mut t = format!("<h2>Theorem 1, {reference} reference</h2><p>{}</p><table><tr><th>module</th><th>r_cross</th><th>S_e</th><th>S_de</th><th>area II+IV</th><th>area I+III</th><th>mass I, II, III, IV</th><th>paper</th><th>max decay ratio</th><th>decay pass (%)</th></tr>", esc(&r.paper_criteria_note));
        for (name, m) in &r.modules {
            let c = &m.criteria;
            t += &format!(
                "<tr><td>{name}</td><td>{:.3e}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3e}</td><td>{:.3e}</td><td>{:.3}, {:.3}, {:.3}, {:.3}</td><td>{}</td><td>{:.2e}</td><td>{:.1}</td></tr>",
                c.r_cross, c.spread_ratio_e, c.spread_ratio_rate, c.area_stable, c.area_unstable,
                c.quadrant_mass[0], c.quadrant_mass[1], c.quadrant_mass[2], c.quadrant_mass[3],
                if c.pass { "pass" } else { "fail" }, m.decay_ratio_max, 100.0 * m.decay_pass_fraction
            );
        }
        t += "</table><h3>Confusion against the ground truth</h3><table><tr><th>criterion</th><th>pass / truth pass</th><th>pass / truth fail</th><th>fail / truth pass</th><th>fail / truth fail</th><th>agreement</th></tr>";
        for (k, c) in &r.confusion {
            t += &format!(
                "<tr><td>{k}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1} %</td></tr>",
                c.pass_pass,
                c.pass_fail,
                c.fail_pass,
                c.fail_fail,
                100.0 * c.agreement
            );
        }
        t += "</table>";
        if let Some(rb) = &r.robust {
            t += &format!("<h3>Theorem 2, {reference} reference</h3><table><tr><th>level</th><th>module</th><th>inf &alpha;</th><th>sup &alpha;</th><th>sup |&beta;|</th><th>bound r_ult</th><th>empirical max</th><th>verdict</th></tr>");
            for level in ["level_a", "level_b"] {
                for module in ["base", "actuator"] {
                    let m = &rb[level][module];
                    let f = |k: &str| {
                        m[k].as_f64()
                            .map_or("&ndash;".to_string(), |v| format!("{v:.4}"))
                    };
                    t += &format!(
                        "<tr><td>{level}</td><td>{module}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                        f("alpha_inf"), f("alpha_sup"), f("beta_sup"), f("bound"), f("empirical_max"),
                        if m["pass"].as_bool() == Some(true) { "pass" } else { "fail" }
                    );
                }
            }
            t += &format!(
                "</table><p>Robustness margin: <code>{}</code>. Worst case: <code>{}</code>.</p>",
                esc(&rb["margin"].to_string()),
                esc(&rb["worst_case"].to_string())
            );
        }
        self.tables.push(t);
    }

    /// The comparison of controllers on one reference: its verdict line and table (medians
    /// with 95th percentiles, the share meeting the ground truth, the decisive verdict, the
    /// measured compute per sample from `timing`, `timing.json`'s content).
    pub fn compare(
        &mut self,
        r: &crate::montecarlo::compare::CompareResult,
        order: &[crate::cli::ControllerKind],
        timing: &serde_json::Value,
    ) {
        let rows: Vec<_> = order
            .iter()
            .filter_map(|k| r.controllers.get(k.as_str()).map(|c| (k.as_str(), c)))
            .collect();
        let passing: Vec<&str> = rows
            .iter()
            .filter(|(_, c)| c.theorem1)
            .map(|(n, _)| *n)
            .collect();
        let tracking: Vec<String> = rows
            .iter()
            .map(|(n, c)| format!("{n} {:.0} %", 100.0 * c.stable_fraction))
            .collect();
        self.verdicts.push(format!(
            "<li><b>controllers side by side, {} reference, {} {} runs each:</b> the decisive Theorem 1 test passes for {}; draws meeting the ground truth: {}.</li>",
            esc(&r.reference),
            r.runs,
            esc(&r.plant),
            if passing.is_empty() { "none".to_string() } else { passing.join(", ") },
            tracking.join(", ")
        ));
        let mut t = format!(
            "<h2>Controllers side by side, {} reference</h2><p>{} Monte Carlo draws per controller on the {} plant, the same draws for each; medians with the 95th percentile in brackets. Files: <code>compare-{}/compare.json</code>, <code>timing.json</code>, <code>runs-NAME.csv</code>.</p><table><tr><th>controller</th><th>tip RMS (mm)</th><th>residual (mm)</th><th>settling (s)</th><th>overshoot (%)</th><th>saturated (%)</th><th>ground truth (%)</th><th>Theorem 1</th><th>pass (%)</th><th>diverged</th><th>step time (ns)</th></tr>",
            esc(&r.reference),
            r.runs,
            esc(&r.plant),
            esc(&r.reference)
        );
        let pair = |m: Option<f64>, p: Option<f64>, scale: f64, d: usize| match (m, p) {
            (Some(_), _) => format!("{} [{}]", num(m, scale, d), num(p, scale, d)),
            _ => "&ndash;".to_string(),
        };
        for (n, c) in rows {
            let step = timing["controllers"][n]["step_time_ns"].as_f64();
            t += &format!(
                "<tr><td>{n}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1}</td><td class=\"{}\">{}</td><td>{:.1}</td><td>{}</td><td>{}</td></tr>",
                pair(c.tip_rms_error_m, c.tip_rms_error_m_p95, 1e3, 3),
                pair(c.residual_vibration_m, c.residual_vibration_m_p95, 1e3, 4),
                pair(c.settling_time_s, c.settling_time_s_p95, 1.0, 3),
                pair(c.overshoot_fraction, c.overshoot_fraction_p95, 100.0, 2),
                pair(c.saturated_fraction, c.saturated_fraction_p95, 100.0, 2),
                100.0 * c.stable_fraction,
                if c.theorem1 { "pass" } else { "fail" },
                if c.theorem1 { "pass" } else { "fail" },
                100.0 * c.theorem1_pass_fraction,
                c.diverged,
                num(step, 1.0, 0)
            );
        }
        t += "</table><p>Baselines have no module references of their own: their decisive test judges the tip and cart errors. Step times are each controller's own compute per sample, measured on this machine (they vary between runs).</p>";
        self.tables.push(t);
    }

    /// A sweep's table (one row per point) and its verdict line.
    pub fn sweep(&mut self, sw: &SweepConfig, runs: usize, rows: &[PointResult]) {
        let spec = &sw.spec;
        let passing = rows.iter().filter(|r| r.theorem1).count();
        let ranges = spec
            .params
            .iter()
            .map(|p| match p.n {
                Some(n) => format!("{} from {} to {} ({n} values)", p.path, p.start, p.stop),
                None => format!(
                    "{} in [{}, {}]",
                    p.path,
                    p.start.min(p.stop),
                    p.start.max(p.stop)
                ),
            })
            .map(|r| esc(&r))
            .collect::<Vec<_>>()
            .join(" &times; ");
        let how = match spec.sobol {
            Some(m) => format!("{m} Sobol points"),
            None => format!("{} grid points", rows.len()),
        };
        let reference = format!("{:?}", spec.reference).to_lowercase();
        self.verdicts.push(format!(
            "<li><b>sweep {}</b> ({}, {} plant, {reference} reference, {runs} runs per point): Theorem 1 passes at <b>{passing} of {}</b> points.</li>",
            esc(&sw.name),
            ranges,
            spec.plant.as_str(),
            rows.len()
        ));
        let mut t = format!(
            "<h2>Sweep {}</h2><p>{}: {how}, {runs} Monte Carlo runs each ({} plant, {reference} reference, MMI, Theorem 2 off). Files: <code>sweep-{}/sweep.csv</code>.</p><table><tr>",
            esc(&sw.name),
            ranges,
            spec.plant.as_str(),
            esc(&sw.name)
        );
        for p in &spec.params {
            t += &format!("<th>{}</th>", esc(&p.path));
        }
        t += "<th>Theorem 1</th><th>pass (%)</th><th>paper</th><th>ground truth (%)</th><th>tip RMS median (mm)</th><th>tip RMS p95 (mm)</th><th>saturated median (%)</th><th>diverged</th></tr>";
        for r in rows {
            t += "<tr>";
            for v in &r.values {
                t += &format!("<td>{}</td>", crate::report::stability_figs::num(*v));
            }
            let fin = |x: f64, scale: f64, d: usize| num(x.is_finite().then_some(x), scale, d);
            t += &format!(
                "<td class=\"{}\">{}</td><td>{:.1}</td><td>{}</td><td>{:.1}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                if r.theorem1 { "pass" } else { "fail" },
                if r.theorem1 { "pass" } else { "fail" },
                100.0 * r.theorem1_pass_fraction,
                if r.paper_criteria { "pass" } else { "fail" },
                100.0 * r.ground_truth_fraction,
                fin(r.tip_rms_median_m, 1e3, 3),
                fin(r.tip_rms_p95_m, 1e3, 3),
                fin(r.saturated_fraction_median, 100.0, 2),
                r.diverged
            );
        }
        t += "</table>";
        self.tables.push(t);
    }

    /// The worst plant: a verdict line and the table of its parameters, those on a face of
    /// the box marked.
    pub fn worst(&mut self, r: &crate::montecarlo::worst::WorstReport) {
        let first = |v: Option<usize>| v.map_or("none".to_string(), |i| i.to_string());
        self.verdicts.push(format!(
            "<li>Worst plant (level {}, {} plant, {} reference): rho = {:.4}, <span class=\"{}\">{}</span>; {} of {} simulations, first failure at {}; plain Monte Carlo of {} draws: rho = {:.4}, first failure at {}</li>",
            r.level, r.plant.as_str(), esc(&r.reference), r.score,
            if r.fails { "fail" } else { "pass" }, if r.fails { "a failing plant" } else { "no failing plant found" },
            r.simulations, r.budget, first(r.first_failure_at), r.budget, r.monte_carlo.score,
            first(r.monte_carlo.first_failure_at)
        ));
        let mut t = format!("<h2>Worst plant (rho = {:.4})</h2><table><tr><th>parameter</th><th>value</th><th>nominal</th><th>range</th><th>on a face</th></tr>", r.score);
        for p in &r.table {
            t += &format!(
                "<tr><td>{}</td><td>{:.6e}</td><td>{:.6e}</td><td>{:.6e} .. {:.6e}</td><td>{}</td></tr>",
                esc(&p.name), p.value, p.nominal, p.range.0, p.range.1, p.face.unwrap_or("")
            );
        }
        t += "</table>";
        self.tables.push(t);
    }

    /// The fragility curve's table and the margin.
    pub fn fragility(&mut self, r: &crate::montecarlo::worst::FragilityReport) {
        if let Some(m) = &r.margin {
            self.verdicts.push(format!(
                "<li>Theorem 1 margin ({} plant, {} reference): {}</li>",
                r.plant.as_str(),
                esc(&r.reference),
                esc(&m.text)
            ));
        }
        let mut t = String::from("<h2>Fragility: P(fail) against the uncertainty level</h2><table><tr><th>level</th><th>method</th><th>simulations</th><th>failures</th><th>P(fail)</th><th>95 % interval</th></tr>");
        for l in &r.levels {
            t += &format!(
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}{:.3e}</td><td>{:.3e} .. {:.3e}</td></tr>",
                l.level, l.method, l.runs, l.failures, if l.upper_bound { "&lt; " } else { "" }, l.p_fail, l.p_fail_ci.0, l.p_fail_ci.1
            );
        }
        t += "</table>";
        self.tables.push(t);
    }

    /// A figure (PNG shown, SVG linked), path relative to the page.
    pub fn figure(&mut self, section: Section, png: &str, svg: &str, caption: &str) {
        self.figures
            .push((section, png.into(), svg.into(), caption.into()));
    }

    /// The page.
    pub fn render(&self, seconds: f64) -> String {
        let mut h = format!(
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>body{{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}}table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}}th{{background:#eee}}.pass{{color:#0a5ac8}}.fail{{color:#d21e1e}}img{{max-width:100%;border:1px solid #ddd}}figure{{margin:1.5em 0}}pre{{background:#f6f6f6;padding:1em;overflow:auto;font-size:12px}}</style></head><body>\n<h1>{}</h1>\n",
            esc(&self.title), esc(&self.title)
        );
        h += &format!("<p>mmi-workbench {} &middot; seed {} &middot; experiment hash <code>{}</code> &middot; {:.1} s</p>\n", env!("CARGO_PKG_VERSION"), self.seed, &self.hash[..16.min(self.hash.len())], seconds);
        h += "<h2>Verdicts</h2><ul>\n";
        for v in &self.verdicts {
            h += v;
            h += "\n";
        }
        h += "</ul>\n";
        for t in &self.tables {
            h += t;
            h += "\n";
        }
        for (sec, title) in [
            (Section::Nominal, "Figures: nominal runs"),
            (Section::Check, "Figures: Monte Carlo check"),
            (Section::Compare, "Figures: controllers side by side"),
            (Section::Sweep, "Figures: parameter sweeps"),
            (Section::Worst, "Figures: worst plant and fragility curve"),
        ] {
            if !self.figures.iter().any(|f| f.0 == sec) {
                continue;
            }
            h += &format!("<h2>{title}</h2>\n");
            for (s, png, svg, cap) in &self.figures {
                if *s == sec {
                    h += &format!("<figure><img src=\"{}\" alt=\"{}\"><figcaption>{} (<a href=\"{}\">SVG</a>)</figcaption></figure>\n", esc(png), esc(cap), esc(cap), esc(svg));
                }
            }
        }
        h += &format!(
            "<h2>Experiment</h2><pre>{}</pre>\n</body></html>\n",
            esc(&self.echo)
        );
        h
    }
}
