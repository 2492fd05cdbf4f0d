//! The report page: plain HTML with the figures beside it by relative path, no network and no
//! JavaScript. A contents list comes first, then the verdicts (each linking its section), then
//! one section per part of the job: each section opens with its verdict, the figures that
//! support it beside it, then its tables; the experiment echo closes the page. Nothing is shown
//! as raw JSON: margins and worst cases are tables with units and parameter names.
use crate::config::Experiment;
use crate::config::SweepConfig;
use crate::montecarlo::check::CheckResult;
use crate::montecarlo::sweep::PointResult;
use crate::plant::fe::GaugeCalibration;
use crate::plant::PhysicalParams;
use crate::sim::metrics::Metrics;
use crate::stability::robust::{ModuleBound, ModuleMargins, RobustReport};
use crate::stability::search::Margin;

/// Where a figure goes on the page: into the section of that kind added last (figures added
/// before any section of their kind wait for the first one).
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
    /// Global sensitivity (Sobol indices).
    Sensitivity,
    /// The worst plant and the fragility curve (issue 15).
    Worst,
}

/// A figure: PNG shown, SVG linked, caption.
#[derive(Clone, Debug)]
struct Figure {
    png: String,
    svg: String,
    caption: String,
}

/// One section of the page.
#[derive(Clone, Debug)]
struct Block {
    /// The kind of figures it takes (`None`: none).
    section: Option<Section>,
    /// Its `id`, for the contents list.
    anchor: String,
    /// Its heading.
    title: String,
    /// The verdict it opens with (HTML), if any.
    verdict: Option<String>,
    /// Tables and text (HTML).
    body: String,
    /// Its figures.
    figures: Vec<Figure>,
}

/// The page under construction.
#[derive(Clone, Debug)]
pub struct Page {
    title: String,
    echo: String,
    seed: u64,
    hash: String,
    nominal_params: PhysicalParams,
    verdicts: Vec<String>,
    blocks: Vec<Block>,
    /// Figures waiting for the first section of their kind.
    pending: Vec<(Section, Figure)>,
}

/// A parameter's unit (as in `PhysicalParams`), `"-"` for ratios.
pub fn param_unit(name: &str) -> &'static str {
    match name {
        "cart_mass" | "beam_mass" | "tip_mass" => "kg",
        "length" | "diameter" | "x_v" => "m",
        "youngs_modulus" => "Pa",
        "k1" => "N/m",
        "k3" | "k_e3" => "N/m³",
        "c1" => "N s/m",
        "c2" => "N s²/m²",
        "c3" => "N s/m³",
        "d0" | "u_max" | "f_max" => "N",
        "d3" => "N s³/m³",
        "act_omega" => "rad/s",
        _ => "-",
    }
}

/// An `id` made of lowercase letters, digits and dashes.
fn anchor(s: &str) -> String {
    let mut a = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() {
            a.push(c.to_ascii_lowercase());
        } else if !a.ends_with('-') {
            a.push('-');
        }
    }
    a.trim_matches('-').to_string()
}

/// `x` with about four significant digits (exponent for very large or small values).
fn sig(x: f64) -> String {
    crate::report::stability_figs::num(x)
}

/// The table of Theorem 2's level B on the draws failing the decisive verdict (empty without
/// Theorem 2).
fn failing_draws_table(r: &CheckResult) -> String {
    let Some(f) = &r.level_b_failing_draws else {
        return String::new();
    };
    let mut t = format!(
        "<h4 id=\"level-b-failing-{}\">Level B on the draws that fail the decisive verdict</h4>",
        anchor(&r.reference)
    );
    if f.failing == 0 {
        t += "<p>No draw fails the decisive verdict.</p>";
        return t;
    }
    t += &format!(
        "<p>{} draw(s) fail the decisive verdict; level B, on each draw's own states (the rigid design plant replayed with the draw's parameters, initial conditions and reference: level B needs to set the plant state, which the FE beam's modal state does not allow), fails {} of them and passes {}{}. A pass here means Theorem 2 does not see that failure.</p><table><tr><th>run</th><th>seed</th><th>fails by</th><th>ground truth</th><th>instants</th><th>base &alpha;_B [min, max]</th><th>actuator &alpha;_B [min, max]</th><th>t of base max (s)</th><th>level B</th></tr>",
        f.failing,
        f.level_b_fails,
        f.level_b_passes,
        if f.failing > f.level_b_fails + f.level_b_passes {
            format!(
                " ({} not evaluated: the replay ended before the first instant)",
                f.failing - f.level_b_fails - f.level_b_passes
            )
        } else {
            String::new()
        }
    );
    for d in &f.draws {
        let (inst, ax, af, tx) = match &d.level_b {
            Some(b) => (
                b.instants.to_string(),
                format!("[{:.4}, {:.4}]", b.alpha_x.0, b.alpha_x.1),
                format!("[{:.4}, {:.4}]", b.alpha_f.0, b.alpha_f.1),
                format!("{:.3}", b.t_alpha_x_max),
            ),
            None => (
                "0".into(),
                "&ndash;".into(),
                "&ndash;".into(),
                "&ndash;".into(),
            ),
        };
        let (cls, v) = match d.level_b_pass {
            Some(true) => ("pass", "pass (misses it)"),
            Some(false) => ("fail", "fail (sees it)"),
            None => ("", "not evaluated"),
        };
        t += &format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{inst}</td><td>{ax}</td><td>{af}</td><td>{tx}</td><td class=\"{cls}\">{v}</td></tr>",
            d.index,
            d.seed,
            esc(&d.reasons.join(", ")),
            if d.ground_truth { "met" } else { "not met" }
        );
    }
    t += "</table>";
    t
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
            nominal_params: exp.plant.clone(),
            verdicts: Vec::new(),
            blocks: Vec::new(),
            pending: Vec::new(),
        }
    }

    /// Open a section (its pending figures move into it).
    fn block(&mut self, section: Option<Section>, id: &str, title: &str, body: String) {
        let mut a = anchor(id);
        let base = a.clone();
        let mut k = 2;
        while a.is_empty() || self.blocks.iter().any(|b| b.anchor == a) {
            a = format!("{base}-{k}");
            k += 1;
        }
        let mut figures = Vec::new();
        if let Some(sec) = section {
            let (mine, rest) = std::mem::take(&mut self.pending)
                .into_iter()
                .partition(|(s, _)| *s == sec);
            self.pending = rest;
            figures = mine.into_iter().map(|(_, f)| f).collect();
        }
        self.blocks.push(Block {
            section,
            anchor: a,
            title: title.to_string(),
            verdict: None,
            body,
            figures,
        });
    }

    /// The last verdict line added becomes the verdict of the last section opened, and links
    /// to it from the list of verdicts.
    fn verdict_to_last_block(&mut self) {
        let (Some(v), Some(b)) = (self.verdicts.last_mut(), self.blocks.last_mut()) else {
            return;
        };
        let inner = v
            .trim()
            .trim_start_matches("<li>")
            .trim_end_matches("</li>")
            .to_string();
        b.verdict = Some(inner.clone());
        *v = format!("<li>{inner} <a href=\"#{}\">details</a></li>", b.anchor);
    }

    /// The modes table.
    pub fn modes(&mut self, fe: &[f64], exact: &[f64], rigid: f64, kept: usize) {
        let mut t = String::from(
            "<table><tr><th>mode</th><th>FE (Hz)</th><th>exact (Hz)</th><th>difference</th></tr>",
        );
        for (i, (a, b)) in fe.iter().zip(exact).enumerate() {
            t += &format!(
                "<tr><td>{}</td><td>{a:.4}</td><td>{b:.4}</td><td>{:+.2e}</td></tr>",
                i + 1,
                (a - b) / b
            );
        }
        let rel = fe.first().map_or("&ndash;".to_string(), |f1| {
            format!("{:+.2}", 100.0 * (rigid / f1 - 1.0))
        });
        t += &format!("</table><p>Rigid equivalent sqrt(k_e/m_e)/2&pi; = {rigid:.4} Hz ({rel} % of FE mode 1). Modes kept in the modal model: {kept} (by convergence).</p>");
        self.block(None, "modes", "Natural frequencies", t);
    }

    /// The nominal runs' table.
    pub fn nominal(&mut self, rows: &[(&str, &str, &str, Metrics)]) {
        let mut t = String::from("<table><tr><th>plant</th><th>controller</th><th>reference</th><th>tip RMS error (mm)</th><th>residual vibration (mm)</th><th>settling (s)</th><th>overshoot (%)</th><th>peak |u| (N)</th><th>saturated (%)</th><th>stop</th></tr>");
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
        t += "</table><p>Tip RMS error over the metric window against the prescribed reference (for the rectangle it includes every jump, so it is large by construction; settling and overshoot are the rectangle's measures).</p>";
        self.block(Some(Section::Nominal), "nominal", "Nominal runs", t);
    }

    /// The gauge calibration.
    pub fn gauges(&mut self, g: &GaugeCalibration) {
        let t = format!(
            "<p>w_tip &asymp; {:.3e} + {:.4} &epsilon;<sub>1</sub> + {:.4} &epsilon;<sub>2</sub> (least squares, {} modes). Validation run: R<sup>2</sup> = {:.7}, bias {:.2e} m, RMS error {:.2e} m (RMS tip deflection {:.2e} m).</p>",
            g.coeffs[0], g.coeffs[1], g.coeffs[2], g.modes, g.validation.r2, g.validation.bias, g.validation.rms_error, g.validation.rms_tip
        );
        self.block(None, "gauges", "Strain-gauge tip estimate (P21)", t);
    }

    /// A check result (one reference).
    pub fn check(&mut self, reference: &str, r: &CheckResult) {
        self.verdicts.push(format!(
            "<li><b>{reference} reference, {} FE runs:</b> Theorem 1 (decisive) <b class=\"{}\">{}</b> {}; Theorem 2 <b class=\"{}\">{}</b>; the paper's pooled criteria {}; ground truth met by {:.1} % of runs ({} % CI {:.1}-{:.1} %); {} diverged. {}</li>",
            r.runs,
            r.theorem1_decision.as_str(),
            r.theorem1_decision.upper(),
            esc(crate::montecarlo::check::theorem1_sentence(r).split_once(' ').map_or("", |(_, rest)| rest)),
            if r.theorem2 == Some(true) { "pass" } else { "fail" },
            match r.theorem2 { Some(true) => "PASS", Some(false) => "FAIL", None => "not computed" },
            if r.paper_criteria { "pass" } else { "fail" },
            100.0 * r.ground_truth_fraction,
            crate::stats::binomial::percent(100.0 * r.confidence),
            100.0 * r.ground_truth_ci[0],
            100.0 * r.ground_truth_ci[1],
            r.diverged,
            esc(&r.agreement_note)
        ));
        if let (Some(f), Some(v)) = (&r.level_b_failing_draws, self.verdicts.last_mut()) {
            if let Some(cut) = v.rfind("</li>") {
                v.insert_str(
                    cut,
                    &format!(
                        " Theorem 2's level B on the own states of the {} draw(s) failing the decisive verdict: fails {}, passes {}.",
                        f.failing, f.level_b_fails, f.level_b_passes
                    ),
                );
            }
        }
        let mut t = format!("<h3>Theorem 1, {reference} reference</h3><p>{}</p><table><tr><th>module</th><th>r_cross</th><th>S_e</th><th>S_de</th><th>area II+IV</th><th>area I+III</th><th>mass I, II, III, IV</th><th>paper</th><th>max decay ratio</th><th>decay pass (%)</th></tr>", esc(&r.paper_criteria_note));
        for (name, m) in &r.modules {
            let c = &m.criteria;
            t += &format!(
                "<tr><td>{name}</td><td>{:.3e}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3e}</td><td>{:.3e}</td><td>{:.3}, {:.3}, {:.3}, {:.3}</td><td>{}</td><td>{:.2e}</td><td>{:.1}</td></tr>",
                c.r_cross, c.spread_ratio_e, c.spread_ratio_rate, c.area_stable, c.area_unstable,
                c.quadrant_mass[0], c.quadrant_mass[1], c.quadrant_mass[2], c.quadrant_mass[3],
                if c.pass { "pass" } else { "fail" }, m.decay_ratio_max, 100.0 * m.decay_pass_fraction
            );
        }
        t += "</table><h3>Confusion against the truths</h3><table><tr><th>criterion</th><th>truth</th><th>shared terms</th><th>pass / truth pass</th><th>pass / truth fail</th><th>fail / truth pass</th><th>fail / truth fail</th><th>agreement</th><th>interval</th></tr>";
        for c in r.confusion.values() {
            t += &format!(
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1} %</td><td>{:.1}-{:.1} %</td></tr>",
                esc(&c.criterion),
                esc(&c.truth),
                if c.shared_terms.is_empty() { "none".to_string() } else { esc(&c.shared_terms.join(", ")) },
                c.pass_pass,
                c.pass_fail,
                c.fail_pass,
                c.fail_fail,
                100.0 * c.agreement,
                100.0 * c.agreement_ci[0],
                100.0 * c.agreement_ci[1]
            );
        }
        t += "</table>";
        if let Some(rb) = &r.robust {
            t += &format!("<h3>Theorem 2, {reference} reference</h3>");
            match serde_json::from_value::<RobustReport>(rb.clone()) {
                Ok(rb) => t += &self.robust_tables(&rb),
                Err(e) => {
                    t += &format!(
                        "<p>The Theorem 2 report could not be read ({}); see <code>check.json</code>.</p>",
                        esc(&e.to_string())
                    )
                }
            }
        }
        t += &failing_draws_table(r);
        self.block(
            Some(Section::Check),
            &format!("check-{reference}"),
            &format!("Monte Carlo check, {reference} reference"),
            t,
        );
        self.verdict_to_last_block();
    }

    /// Theorem 2's tables: the bounds per level and module, the robustness margins, the worst
    /// cases with the parameters' names, units and nominal values.
    fn robust_tables(&self, rb: &RobustReport) -> String {
        let f = |v: f64| {
            if v.is_finite() {
                format!("{v:.4}")
            } else {
                "&ndash;".to_string()
            }
        };
        let o = |v: Option<f64>| v.map_or("&ndash;".to_string(), f);
        let mut t = String::from("<table><tr><th>level</th><th>module</th><th>inf &alpha;</th><th>sup &alpha;</th><th>sup |&beta;|</th><th>bound r_ult</th><th>empirical max</th><th>verdict</th></tr>");
        let rows: [(&str, &str, &ModuleBound); 4] = [
            ("A (each module alone)", "base", &rb.level_a.base),
            ("A (each module alone)", "actuator", &rb.level_a.actuator),
            ("B (closed loop)", "base", &rb.level_b.base),
            ("B (closed loop)", "actuator", &rb.level_b.actuator),
        ];
        for (level, module, m) in rows {
            t += &format!(
                "<tr><td>{level}</td><td>{module}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"{}\">{}</td></tr>",
                f(m.alpha_inf), f(m.alpha_sup), f(m.beta_sup), o(m.bound), o(m.empirical_max),
                if m.pass { "pass" } else { "fail" }, if m.pass { "pass" } else { "fail" }
            );
        }
        t += "</table><p>The verdict of each row is &minus;1 &lt; inf &alpha; &le; sup &alpha; &lt; 1 over the uncertainty box; r_ult = sup |&beta;| / (1 &minus; sup |&alpha;|) in the units of the module's sliding variable (base: m/s, actuator: N/s).</p>";
        // margins
        t += "<h4>Robustness margin</h4><p>The largest scaling of the uncertainty box (1 = the box of the experiment, 2 = twice its half-widths about the nominal values) for which the module's verdict still holds.</p><table><tr><th>level</th><th>module</th><th>box scaling</th><th>box searches</th></tr>";
        let margin = |m: &Margin| {
            if m.capped {
                format!("&ge; {:.3} (held at the largest scaling tried)", m.factor)
            } else if m.evaluations == 0 {
                format!(
                    "{:.3} (the verdict fails at the nominal plant, so for every box about it)",
                    m.factor
                )
            } else {
                format!("{:.3}", m.factor)
            }
        };
        let mrows = |t: &mut String, level: &str, mm: &ModuleMargins| {
            for (module, m) in [("base", &mm.base), ("actuator", &mm.actuator)] {
                *t += &format!(
                    "<tr><td>{level}</td><td>{module}</td><td>{}</td><td>{}</td></tr>",
                    margin(m),
                    m.evaluations
                );
            }
        };
        mrows(&mut t, "A", &rb.margin.level_a);
        match &rb.margin.level_b {
            Some(mb) => mrows(&mut t, "B", mb),
            None => {
                t += "<tr><td>B</td><td>base, actuator</td><td colspan=\"2\">not computed (each step of the bisection is a full level-B search over the box; set <code>level_b_margin = true</code> in the experiment's <code>[check]</code> section to compute it)</td></tr>";
            }
        }
        t += "</table>";
        // worst cases
        let cases: [(&str, &ModuleBound); 4] = [
            ("A base", &rb.level_a.base),
            ("A actuator", &rb.level_a.actuator),
            ("B base", &rb.level_b.base),
            ("B actuator", &rb.level_b.actuator),
        ];
        let overall = format!(
            "{} {}",
            if rb.worst_case.level == "level_b" {
                "B"
            } else {
                "A"
            },
            match rb.worst_case.module {
                crate::stability::robust::Module::Base => "base",
                crate::stability::robust::Module::Actuator => "actuator",
            }
        );
        t += &format!(
            "<h4>Worst cases</h4><p>Where |&alpha;| comes closest to 1 in the box, per level and module; overall: level {} with &alpha; = {:.4} (marked). Values with their change from nominal.</p><table><tr><th>parameter</th><th>unit</th><th>nominal</th>",
            esc(&overall),
            rb.worst_case.alpha
        );
        for (name, _) in &cases {
            let mark = if *name == overall { " (overall)" } else { "" };
            t += &format!("<th>level {name}{mark}</th>");
        }
        t += "</tr><tr><td>&alpha; there</td><td>-</td><td>&ndash;</td>";
        for (_, m) in &cases {
            t += &format!("<td>{}</td>", f(m.worst_alpha));
        }
        t += "</tr>";
        let mut names: Vec<&String> = Vec::new();
        for (_, m) in &cases {
            for k in m.worst_case.keys() {
                if !names.contains(&k) {
                    names.push(k);
                }
            }
        }
        for name in names {
            let nominal = self.nominal_params.get(name);
            t += &format!(
                "<tr><td>{}</td><td>{}</td><td>{}</td>",
                esc(name),
                param_unit(name),
                nominal.map_or("&ndash;".to_string(), sig)
            );
            for (_, m) in &cases {
                t += &match (m.worst_case.get(name), nominal) {
                    (Some(&v), Some(n)) if n != 0.0 => {
                        format!("<td>{} ({:+.1} %)</td>", sig(v), 100.0 * (v / n - 1.0))
                    }
                    (Some(&v), _) => format!("<td>{}</td>", sig(v)),
                    (None, _) => "<td>&ndash;</td>".to_string(),
                };
            }
            t += "</tr>";
        }
        t += "</table>";
        t
    }

    /// The comparison of controllers on one reference: its verdict line and table (medians
    /// with 95th percentiles, the share meeting the ground truth, the decisive verdict, the
    /// measured compute per sample from `timing`, `timing.json`'s content).
    pub fn compare(
        &mut self,
        r: &crate::montecarlo::compare::CompareResult,
        order: &[crate::config::ControllerKind],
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
        let undecided: Vec<&str> = rows
            .iter()
            .filter(|(_, c)| c.theorem1_decision == crate::stats::binomial::Decision::Undecided)
            .map(|(n, _)| *n)
            .collect();
        let tracking: Vec<String> = rows
            .iter()
            .map(|(n, c)| {
                format!(
                    "{n} {:.0} % [{:.0}-{:.0} %]",
                    100.0 * c.stable_fraction,
                    100.0 * c.ground_truth_ci[0],
                    100.0 * c.ground_truth_ci[1]
                )
            })
            .collect();
        self.verdicts.push(format!(
            "<li><b>controllers side by side, {} reference, {} {} runs each:</b> the decisive Theorem 1 test passes for {} (one-sided {} % lower bound at least {:.0} %){}; draws meeting the ground truth ({} % intervals): {}.</li>",
            esc(&r.reference),
            r.runs,
            esc(&r.plant),
            if passing.is_empty() { "none".to_string() } else { passing.join(", ") },
            crate::stats::binomial::percent(100.0 * r.confidence),
            100.0 * r.pass_level,
            if undecided.is_empty() { String::new() } else { format!(", is undecided for {}", undecided.join(", ")) },
            crate::stats::binomial::percent(100.0 * r.confidence),
            tracking.join(", ")
        ));
        let mut t = format!(
            "<p>{} Monte Carlo draws per controller on the {} plant, the same draws for each; medians with the 95th percentile in brackets. Files: <code>compare-{}/compare.json</code>, <code>timing.json</code>, <code>runs-NAME.csv</code>.</p><table><tr><th>controller</th><th>tip RMS (mm)</th><th>residual (mm)</th><th>settling (s)</th><th>overshoot (%)</th><th>saturated (%)</th><th>ground truth (%)</th><th>Theorem 1</th><th>pass (%) [interval]</th><th>diverged</th><th>step time (ns)</th></tr>",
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
                "<tr><td>{n}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1}</td><td class=\"{}\">{}</td><td>{:.1} [{:.1}, {:.1}]</td><td>{}</td><td>{}</td></tr>",
                pair(c.tip_rms_error_m, c.tip_rms_error_m_p95, 1e3, 3),
                pair(c.residual_vibration_m, c.residual_vibration_m_p95, 1e3, 4),
                pair(c.settling_time_s, c.settling_time_s_p95, 1.0, 3),
                pair(c.overshoot_fraction, c.overshoot_fraction_p95, 100.0, 2),
                pair(c.saturated_fraction, c.saturated_fraction_p95, 100.0, 2),
                100.0 * c.stable_fraction,
                c.theorem1_decision.as_str(),
                c.theorem1_decision.as_str(),
                100.0 * c.theorem1_pass_fraction,
                100.0 * c.theorem1_pass_ci[0],
                100.0 * c.theorem1_pass_ci[1],
                c.diverged,
                num(step, 1.0, 0)
            );
        }
        t += "</table><p>Baselines have no module references of their own: their decisive test judges the tip and cart errors. Step times are each controller's own compute per sample, measured on this machine (they vary between runs).</p>";
        self.block(
            Some(Section::Compare),
            &format!("compare-{}", r.reference),
            &format!("Controllers side by side, {} reference", r.reference),
            t,
        );
        self.verdict_to_last_block();
    }

    /// A sweep's table (one row per point) and its verdict line.
    pub fn sweep(&mut self, sw: &SweepConfig, runs: usize, rows: &[PointResult]) {
        let spec = &sw.spec;
        let passing = rows.iter().filter(|r| r.theorem1).count();
        let undecided = rows
            .iter()
            .filter(|r| r.theorem1_decision == crate::stats::binomial::Decision::Undecided)
            .count();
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
            "<li><b>sweep {}</b> ({}, {} plant, {reference} reference, {runs} runs per point): Theorem 1 passes at <b>{passing} of {}</b> points, is undecided at {undecided} (the interval straddles the level).</li>",
            esc(&sw.name),
            ranges,
            spec.plant.as_str(),
            rows.len()
        ));
        let mut t = format!(
            "<p>{}: {how}, {runs} Monte Carlo runs each ({} plant, {reference} reference, MMI, Theorem 2 off). Files: <code>sweep-{}/sweep.csv</code>.</p><table><tr>",
            ranges,
            spec.plant.as_str(),
            esc(&sw.name)
        );
        for p in &spec.params {
            t += &format!("<th>{}</th>", esc(&p.path));
        }
        t += "<th>Theorem 1</th><th>pass (%) [interval]</th><th>paper</th><th>ground truth (%)</th><th>tip RMS median (mm)</th><th>tip RMS p95 (mm)</th><th>saturated median (%)</th><th>diverged</th></tr>";
        for r in rows {
            t += "<tr>";
            for v in &r.values {
                t += &format!("<td>{}</td>", crate::report::stability_figs::num(*v));
            }
            let fin = |x: f64, scale: f64, d: usize| num(x.is_finite().then_some(x), scale, d);
            t += &format!(
                "<td class=\"{}\">{}</td><td>{:.1} [{:.1}, {:.1}]</td><td>{}</td><td>{:.1}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                r.theorem1_decision.as_str(),
                r.theorem1_decision.as_str(),
                100.0 * r.theorem1_pass_fraction,
                100.0 * r.theorem1_pass_ci[0],
                100.0 * r.theorem1_pass_ci[1],
                if r.paper_criteria { "pass" } else { "fail" },
                100.0 * r.ground_truth_fraction,
                fin(r.tip_rms_median_m, 1e3, 3),
                fin(r.tip_rms_p95_m, 1e3, 3),
                fin(r.saturated_fraction_median, 100.0, 2),
                r.diverged
            );
        }
        t += "</table>";
        self.block(
            Some(Section::Sweep),
            &format!("sweep-{}", sw.name),
            &format!("Sweep {}", sw.name),
            t,
        );
        self.verdict_to_last_block();
    }

    /// The global sensitivity: a verdict line and a table naming, per output, the parameters
    /// whose total Sobol index exceeds [`crate::montecarlo::sensitivity::INFLUENTIAL`].
    pub fn sensitivity(&mut self, r: &crate::montecarlo::sensitivity::SensitivityResult) {
        use crate::montecarlo::sensitivity::INFLUENTIAL;
        let list = |o: &crate::montecarlo::sensitivity::OutputResult| {
            if o.params_missing() {
                return format!(
                    "no indices ({})",
                    esc(o.note.as_deref().unwrap_or("undefined"))
                );
            }
            let v = o.influential(INFLUENTIAL);
            if v.is_empty() {
                format!("none above {INFLUENTIAL}")
            } else {
                v.iter()
                    .map(|(n, s)| format!("{} ({s:.2})", esc(n)))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        };
        let first = r
            .output_order
            .first()
            .and_then(|n| r.outputs.get(n).map(|o| (n, o)));
        self.verdicts.push(format!(
            "<li><b>global sensitivity</b> ({} plant, {} reference, N = {}, {} simulations): {}.</li>",
            esc(&r.plant),
            esc(&r.reference),
            r.samples,
            r.simulations,
            first.map_or("no output".to_string(), |(n, o)| format!(
                "{} depends mostly on {}",
                esc(n),
                list(o)
            ))
        ));
        let mut t = format!(
            "<p>First-order (S1) and total (ST) Sobol indices of each output with respect to the {} uncertain parameters: Saltelli design on a scrambled Sobol sequence, N = {} base samples, {} simulations on the {} plant ({} reference; {} diverged, {} failing the decisive test or the ground truth), Saltelli (2010) and Jansen estimators, 95 % bootstrap intervals ({} resamples of the base rows). ST is the share of the output's variance a parameter is involved in, alone or with others; S1 its share alone. Files: <code>sensitivity/sensitivity.json</code>.</p><table><tr><th>output</th><th>variance</th><th>rows used / excluded</th><th>parameters with ST &gt; {INFLUENTIAL} (ST)</th></tr>",
            r.params.len(),
            r.samples,
            r.simulations,
            esc(&r.plant),
            esc(&r.reference),
            r.diverged,
            r.failures,
            crate::montecarlo::sobol_indices::BOOTSTRAP_RESAMPLES
        );
        for name in &r.output_order {
            if let Some(o) = r.outputs.get(name) {
                t += &format!(
                    "<tr><td>{}</td><td>{:.3e}</td><td>{} / {}</td><td style=\"text-align:left\">{}</td></tr>",
                    esc(name),
                    o.variance,
                    o.rows,
                    o.excluded_rows,
                    list(o)
                );
            }
        }
        t += "</table>";
        self.block(
            Some(Section::Sensitivity),
            "sensitivity",
            "Global sensitivity",
            t,
        );
        self.verdict_to_last_block();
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
        let title = format!("Worst plant (rho = {:.4})", r.score);
        let mut t = String::from("<table><tr><th>parameter</th><th>value</th><th>nominal</th><th>range</th><th>on a face</th></tr>");
        for p in &r.table {
            t += &format!(
                "<tr><td>{}</td><td>{:.6e}</td><td>{:.6e}</td><td>{:.6e} .. {:.6e}</td><td>{}</td></tr>",
                esc(&p.name), p.value, p.nominal, p.range.0, p.range.1, p.face.unwrap_or("")
            );
        }
        t += "</table>";
        self.block(Some(Section::Worst), "worst", &title, t);
        self.verdict_to_last_block();
    }

    /// The fragility curve's table and the margin.
    pub fn fragility(&mut self, r: &crate::montecarlo::fragility::FragilityReport) {
        if let Some(m) = &r.margin {
            self.verdicts.push(format!(
                "<li>Theorem 1 margin ({} plant, {} reference): {}</li>",
                r.plant.as_str(),
                esc(&r.reference),
                esc(&m.text)
            ));
        }
        let mut t = String::from("<table><tr><th>level</th><th>method</th><th>simulations</th><th>failures</th><th>P(fail)</th><th>95 % interval</th></tr>");
        let mut notes = String::new();
        for l in &r.levels {
            let p = match l.p_fail {
                Some(p) => format!("{}{p:.3e}", if l.upper_bound { "&lt; " } else { "" }),
                None => "<span class=\"undecided\">undecided</span>".to_string(),
            };
            t += &format!(
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{p}</td><td>{:.3e} .. {:.3e}</td></tr>",
                l.level, l.method, l.runs, l.failures, l.p_fail_ci.0, l.p_fail_ci.1
            );
            if let Some(n) = &l.note {
                notes += &format!("<li>level {}: {}</li>", l.level, esc(n));
            }
        }
        t += "</table>";
        if !notes.is_empty() {
            t += &format!("<ul>{notes}</ul>");
        }
        self.block(
            Some(Section::Worst),
            "fragility",
            "Fragility: P(fail) against the uncertainty level",
            t,
        );
        if r.margin.is_some() {
            self.verdict_to_last_block();
        }
    }

    /// A figure (PNG shown, SVG linked), path relative to the page: into the section of
    /// kind `section` opened last, or, before any, into the first one opened later.
    pub fn figure(&mut self, section: Section, png: &str, svg: &str, caption: &str) {
        let f = Figure {
            png: png.into(),
            svg: svg.into(),
            caption: caption.into(),
        };
        match self
            .blocks
            .iter_mut()
            .rev()
            .find(|b| b.section == Some(section))
        {
            Some(b) => b.figures.push(f),
            None => self.pending.push((section, f)),
        }
    }

    /// The page.
    pub fn render(&self, seconds: f64) -> String {
        let mut h = format!(
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>body{{font-family:sans-serif;max-width:1320px;margin:2em auto;padding:0 1em;color:#222}}table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}}td:first-child,th:first-child{{text-align:left}}th{{background:#eee}}.pass{{color:#0a5ac8}}.fail{{color:#d21e1e}}.undecided{{color:#b06f00}}img{{width:100%;height:auto;border:1px solid #ddd}}figure{{margin:0}}figcaption{{font-size:13px;color:#444}}.figs{{display:grid;grid-template-columns:repeat(auto-fill,minmax(600px,1fr));gap:1em;margin:1em 0}}.verdict{{background:#f3f6fb;border-left:4px solid #0a5ac8;padding:.6em 1em;margin:1em 0}}section{{border-top:1px solid #ccc;margin-top:2em}}nav ol{{columns:2}}pre{{background:#f6f6f6;padding:1em;overflow:auto;font-size:12px}}</style></head><body>\n<h1>{}</h1>\n",
            esc(&self.title), esc(&self.title)
        );
        h += &format!("<p>mmi-workbench {} &middot; seed {} &middot; experiment hash <code>{}</code> &middot; {:.1} s</p>\n", env!("CARGO_PKG_VERSION"), self.seed, &self.hash[..16.min(self.hash.len())], seconds);
        // leftover figures (no section of their kind was opened) get a section of their own
        let mut blocks = self.blocks.clone();
        for (sec, title) in [
            (Section::Nominal, "Figures: nominal runs"),
            (Section::Check, "Figures: Monte Carlo check"),
            (Section::Compare, "Figures: controllers side by side"),
            (Section::Sweep, "Figures: parameter sweeps"),
            (Section::Sensitivity, "Figures: global sensitivity"),
            (Section::Worst, "Figures: worst plant and fragility curve"),
        ] {
            let figures: Vec<Figure> = self
                .pending
                .iter()
                .filter(|(s, _)| *s == sec)
                .map(|(_, f)| f.clone())
                .collect();
            if !figures.is_empty() {
                blocks.push(Block {
                    section: Some(sec),
                    anchor: anchor(title),
                    title: title.to_string(),
                    verdict: None,
                    body: String::new(),
                    figures,
                });
            }
        }
        h += "<nav><h2>Contents</h2><ol>\n<li><a href=\"#verdicts\">Verdicts</a></li>\n";
        for b in &blocks {
            h += &format!("<li><a href=\"#{}\">{}</a></li>\n", b.anchor, esc(&b.title));
        }
        h += "<li><a href=\"#experiment\">Experiment</a></li>\n</ol></nav>\n";
        h += "<section id=\"verdicts\"><h2>Verdicts</h2><ul>\n";
        for v in &self.verdicts {
            h += v;
            h += "\n";
        }
        h += "</ul></section>\n";
        for b in &blocks {
            h += &format!("<section id=\"{}\"><h2>{}</h2>\n", b.anchor, esc(&b.title));
            if let Some(v) = &b.verdict {
                h += &format!("<div class=\"verdict\">{v}</div>\n");
            }
            if !b.figures.is_empty() {
                h += "<div class=\"figs\">\n";
                for f in &b.figures {
                    h += &format!("<figure><img src=\"{}\" alt=\"{}\"><figcaption>{} (<a href=\"{}\">SVG</a>)</figcaption></figure>\n", esc(&f.png), esc(&f.caption), esc(&f.caption), esc(&f.svg));
                }
                h += "</div>\n";
            }
            h += &b.body;
            h += "\n</section>\n";
        }
        h += &format!(
            "<section id=\"experiment\"><h2>Experiment</h2><pre>{}</pre></section>\n</body></html>\n",
            esc(&self.echo)
        );
        h
    }
}
