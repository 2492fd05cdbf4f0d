//! The summaries a batch reports (check, sweep and compare alike): a proportion with its
//! Clopper-Pearson interval and decision, the spread of a metric (median and p95 with their
//! order-statistic intervals), and the confusion of a criterion against a truth with the terms
//! the two share (an agreement on a shared term is partly true by construction).
//!
//! The tracking metrics of a batch are one list, [`Metric`], summarized once into a
//! [`MetricSummary`] (a [`Spread`] and a missing count per metric). `check.json`'s `tracking`
//! and `saturation`, `compare.json`'s per-controller medians, 95th percentiles, `quantile_ci`
//! and `missing`, and `sweep.csv`'s medians are read from it, each under its file's keys; which
//! values count is one of two named rules, [`Counted`].
use super::runner::RunRecord;
use crate::stats::binomial::{self, Decision};
use serde::{Deserialize, Serialize};

/// Counts of a criterion's verdicts against a truth (the ground truth, or the tracking-only
/// truth), with the terms the two share.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Confusion {
    /// Criterion passes, truth passes.
    pub pass_pass: usize,
    /// Criterion passes, truth fails.
    pub pass_fail: usize,
    /// Criterion fails, truth passes.
    pub fail_pass: usize,
    /// Criterion fails, truth fails.
    pub fail_fail: usize,
    /// Share of runs where the criterion agrees with the truth.
    pub agreement: f64,
    /// Clopper-Pearson interval of `agreement` at the check's confidence.
    pub agreement_ci: [f64; 2],
    /// The criterion judged (a key of [`CRITERION_TERMS`]).
    pub criterion: String,
    /// The truth it is judged against (`ground_truth` or `tracking_truth`).
    pub truth: String,
    /// The terms the criterion and the truth share (agreement on a shared term is partly true
    /// by construction); empty for an independent pair.
    pub shared_terms: Vec<String>,
}

/// The terms of each per-run criterion. A diverged run fails every criterion and both truths:
/// divergence is an outcome each of them observes, not a term of a definition.
pub const CRITERION_TERMS: [(&str, &[&str]); 4] = [
    ("paper_criteria", &["pooled_kde"]),
    ("decay", &["pulse_decay"]),
    ("saturation", &["saturation"]),
    ("theorem1", &["pulse_decay", "saturation"]),
];

/// The terms of each truth: `tracking` is the tracking bounds (tip RMS error, or settling and
/// overshoot with jumps, and the residual vibration).
pub const TRUTH_TERMS: [(&str, &[&str]); 2] = [
    ("ground_truth", &["tracking", "saturation"]),
    ("tracking_truth", &["tracking"]),
];

fn terms<'a>(table: &[(&str, &'a [&'a str])], key: &str) -> &'a [&'a str] {
    table
        .iter()
        .find(|(k, _)| *k == key)
        .map_or(&[], |(_, t)| *t)
}

/// The terms `criterion` and `truth` share (names of [`CRITERION_TERMS`], [`TRUTH_TERMS`]).
pub fn shared_terms(criterion: &str, truth: &str) -> Vec<String> {
    let t = terms(&TRUTH_TERMS, truth);
    terms(&CRITERION_TERMS, criterion)
        .iter()
        .filter(|c| t.contains(c))
        .map(|c| c.to_string())
        .collect()
}

pub(crate) fn confusion(
    records: &[RunRecord],
    criterion: &str,
    truth: &str,
    confidence: f64,
    f: impl Fn(&RunRecord) -> bool,
) -> Confusion {
    let mut c = Confusion::default();
    let is_true = |r: &RunRecord| {
        if truth == "tracking_truth" {
            r.tracking_truth
        } else {
            r.ground_truth
        }
    };
    for r in records {
        match (f(r), is_true(r)) {
            (true, true) => c.pass_pass += 1,
            (true, false) => c.pass_fail += 1,
            (false, true) => c.fail_pass += 1,
            (false, false) => c.fail_fail += 1,
        }
    }
    let agree = (c.pass_pass + c.fail_fail) as u64;
    let n = records.len() as u64;
    c.agreement = agree as f64 / n.max(1) as f64;
    let (lo, hi) = binomial::clopper_pearson(agree, n, confidence);
    c.agreement_ci = [lo, hi];
    c.criterion = criterion.into();
    c.truth = truth.into();
    c.shared_terms = shared_terms(criterion, truth);
    c
}

/// A pass fraction with its Clopper-Pearson bounds and three-way decision.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Proportion {
    /// Passing runs.
    pub k: u64,
    /// Runs.
    pub n: u64,
    /// `k / n` (0 when `n = 0`).
    pub fraction: f64,
    /// Two-sided interval.
    pub ci: [f64; 2],
    /// One-sided lower bound.
    pub lower: f64,
    /// One-sided upper bound.
    pub upper: f64,
    /// Pass when `lower >= level`, fail when `upper < level`.
    pub decision: Decision,
    /// When undecided: the runs at which the observed fraction, if it held, would decide.
    pub runs_needed: Option<u64>,
}

/// The [`Proportion`] of `k` of `n` against `level` at `confidence`.
pub fn proportion(k: u64, n: u64, level: f64, confidence: f64) -> Proportion {
    let (lo, hi) = binomial::clopper_pearson(k, n, confidence);
    let decision = binomial::decide(k, n, level, confidence);
    Proportion {
        k,
        n,
        fraction: k as f64 / n.max(1) as f64,
        ci: [lo, hi],
        lower: binomial::clopper_pearson_lower(k, n, confidence),
        upper: binomial::clopper_pearson_upper(k, n, confidence),
        decision,
        runs_needed: if decision == Decision::Undecided {
            binomial::runs_needed(k, n, level, confidence)
        } else {
            None
        },
    }
}

/// Distribution summary of a per-run quantity: quantiles by [`crate::stats::quantile`]'s
/// one definition (linear interpolation, numpy's default), with distribution-free
/// order-statistic intervals of the median and the 95th percentile.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Minimum.
    pub min: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Maximum.
    pub max: f64,
    /// Values counted (finite).
    pub n: usize,
    /// Interval of the median (order statistics; an end `null` when too few values).
    #[serde(default)]
    pub median_ci: [Option<f64>; 2],
    /// Interval of the 95th percentile.
    #[serde(default)]
    pub p95_ci: [Option<f64>; 2],
}

impl Spread {
    /// The median, `None` when no value counted.
    pub fn median_opt(&self) -> Option<f64> {
        (self.n > 0).then_some(self.median)
    }

    /// The 95th percentile, `None` when no value counted.
    pub fn p95_opt(&self) -> Option<f64> {
        (self.n > 0).then_some(self.p95)
    }
}

/// Summary of finite values, intervals at 95 % confidence.
pub fn spread(values: impl IntoIterator<Item = f64>) -> Spread {
    spread_at(values, 0.95)
}

/// Summary of finite values, intervals at `confidence`.
pub fn spread_at(values: impl IntoIterator<Item = f64>, confidence: f64) -> Spread {
    spread_counted(values, confidence, Counted::Finite)
}

/// Which values of a metric a summary counts: today's two rules, kept apart by name (the
/// statistics issue is the one that unifies them). They differ only on an infinite value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Counted {
    /// Finite values only: `check.json` (`tracking`, `saturation`) and `sweep.csv`.
    Finite,
    /// Every value but NaN (an infinite one counts), the rule of
    /// [`crate::stats::quantile::quantile`]: `compare.json`.
    NotNan,
}

impl Counted {
    fn counts(self, x: f64) -> bool {
        match self {
            Counted::Finite => x.is_finite(),
            Counted::NotNan => !x.is_nan(),
        }
    }
}

/// Summary of the values `rule` counts, intervals at `confidence`.
pub fn spread_counted(
    values: impl IntoIterator<Item = f64>,
    confidence: f64,
    rule: Counted,
) -> Spread {
    use crate::stats::quantile::{quantile_ci_sorted, quantile_sorted};
    let mut v: Vec<f64> = values.into_iter().filter(|&x| rule.counts(x)).collect();
    if v.is_empty() {
        return Spread {
            min: f64::NAN,
            median: f64::NAN,
            p95: f64::NAN,
            max: f64::NAN,
            n: 0,
            median_ci: [None, None],
            p95_ci: [None, None],
        };
    }
    v.sort_by(f64::total_cmp);
    Spread {
        min: v[0],
        median: quantile_sorted(&v, 0.5),
        p95: quantile_sorted(&v, 0.95),
        max: v[v.len() - 1],
        n: v.len(),
        median_ci: quantile_ci_sorted(&v, 0.5, confidence),
        p95_ci: quantile_ci_sorted(&v, 0.95, confidence),
    }
}

/// A per-run tracking metric the batch summaries report: the one list of them, each with its
/// one name (the key of `check.json`'s `tracking` and `saturation`, of `compare.json`'s
/// `quantile_ci` and `missing`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Metric {
    /// RMS tip error after `t_start` ([`RunRecord::tip_rms_error_m`]).
    TipRmsError,
    /// Residual vibration ([`RunRecord::residual_vibration_m`]).
    ResidualVibration,
    /// Worst settling time ([`RunRecord::settling_time_s`]).
    SettlingTime,
    /// Worst overshoot ([`RunRecord::overshoot_fraction`]).
    Overshoot,
    /// Saturated fraction after the start-up ([`RunRecord::saturated_fraction`]).
    SaturatedFraction,
    /// Peak command ([`RunRecord::peak_command_n`]).
    PeakCommand,
    /// Dominant chatter frequency ([`RunRecord::chatter_hz`]).
    ChatterHz,
    /// Chatter amplitude ([`RunRecord::chatter_amplitude_n`]).
    ChatterAmplitude,
}

impl Metric {
    /// Every metric, in [`MetricSummary`]'s order.
    pub const ALL: [Metric; 8] = [
        Metric::TipRmsError,
        Metric::ResidualVibration,
        Metric::SettlingTime,
        Metric::Overshoot,
        Metric::SaturatedFraction,
        Metric::PeakCommand,
        Metric::ChatterHz,
        Metric::ChatterAmplitude,
    ];
    /// `check.json`'s `tracking` metrics.
    pub const TRACKING: [Metric; 5] = [
        Metric::TipRmsError,
        Metric::ResidualVibration,
        Metric::SettlingTime,
        Metric::Overshoot,
        Metric::PeakCommand,
    ];
    /// `check.json`'s `saturation` metrics.
    pub const SATURATION: [Metric; 3] = [
        Metric::SaturatedFraction,
        Metric::ChatterHz,
        Metric::ChatterAmplitude,
    ];
    /// The metrics of `compare.json` (and of `sweep.csv`'s medians).
    pub const COMPARED: [Metric; 5] = [
        Metric::TipRmsError,
        Metric::ResidualVibration,
        Metric::SettlingTime,
        Metric::Overshoot,
        Metric::SaturatedFraction,
    ];

    /// The metric's name: its [`RunRecord`] field.
    pub fn key(self) -> &'static str {
        match self {
            Metric::TipRmsError => "tip_rms_error_m",
            Metric::ResidualVibration => "residual_vibration_m",
            Metric::SettlingTime => "settling_time_s",
            Metric::Overshoot => "overshoot_fraction",
            Metric::SaturatedFraction => "saturated_fraction",
            Metric::PeakCommand => "peak_command_n",
            Metric::ChatterHz => "chatter_hz",
            Metric::ChatterAmplitude => "chatter_amplitude_n",
        }
    }

    /// The metric's value in run `r` (`None`: the run does not have it).
    pub fn of(self, r: &RunRecord) -> Option<f64> {
        match self {
            Metric::TipRmsError => r.tip_rms_error_m,
            Metric::ResidualVibration => r.residual_vibration_m,
            Metric::SettlingTime => r.settling_time_s,
            Metric::Overshoot => r.overshoot_fraction,
            Metric::SaturatedFraction => Some(r.saturated_fraction),
            Metric::PeakCommand => r.peak_command_n,
            Metric::ChatterHz => r.chatter_hz,
            Metric::ChatterAmplitude => r.chatter_amplitude_n,
        }
    }
}

/// One metric over a batch: the spread of the values counted and the runs without a value.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MetricStat {
    /// The spread of the values counted (see [`Counted`]).
    pub spread: Spread,
    /// Runs without the metric (`None` in the record, e.g. settling never reached).
    pub missing: usize,
}

/// The summary of every [`Metric`] over a batch's runs, shared by `mmi check`, `mmi sweep`
/// and `mmi compare`. It serializes as `{metric key: spread}` ([`MetricSummary::select`]
/// for a subset, as `check.json` writes them).
#[derive(Clone, Debug, PartialEq)]
pub struct MetricSummary {
    stats: [MetricStat; 8],
}

impl MetricSummary {
    /// Summarize `records` under `rule`, intervals at `confidence`; the metrics of
    /// `left_out` are treated as missing in every run (compare's tip RMS error under a
    /// reference with jumps).
    pub fn of(records: &[RunRecord], rule: Counted, confidence: f64, left_out: &[Metric]) -> Self {
        let stats = Metric::ALL.map(|m| {
            let v: Vec<f64> = if left_out.contains(&m) {
                Vec::new()
            } else {
                records.iter().filter_map(|r| m.of(r)).collect()
            };
            MetricStat {
                missing: records.len() - v.len(),
                spread: spread_counted(v, confidence, rule),
            }
        });
        Self { stats }
    }

    /// The summary of metric `m`.
    pub fn get(&self, m: Metric) -> &MetricStat {
        &self.stats[m as usize]
    }

    /// The spread of metric `m`.
    pub fn spread(&self, m: Metric) -> &Spread {
        &self.get(m).spread
    }

    /// `{key: spread}` of the metrics `ms` (serializes in key order).
    pub fn select(&self, ms: &[Metric]) -> std::collections::BTreeMap<&'static str, Spread> {
        ms.iter().map(|&m| (m.key(), *self.spread(m))).collect()
    }
}

impl Serialize for MetricSummary {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.select(&Metric::ALL).serialize(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_two_rules_differ_on_an_infinite_value_only() {
        let v = [3.0, f64::NAN, 1.0, f64::INFINITY, 2.0];
        let fin = spread_counted(v, 0.95, Counted::Finite);
        let not_nan = spread_counted(v, 0.95, Counted::NotNan);
        assert_eq!((fin.n, fin.median, fin.max), (3, 2.0, 3.0));
        assert_eq!(
            (not_nan.n, not_nan.median, not_nan.max),
            (4, 2.5, f64::INFINITY)
        );
        assert_eq!(fin, spread_at(v, 0.95));
        // the NotNan rule is stats::quantile's
        let q = crate::stats::quantile::quantile(&v, 0.95).unwrap();
        assert_eq!(not_nan.p95.to_bits(), q.to_bits());
        let empty = spread_counted([f64::NAN], 0.95, Counted::NotNan);
        assert_eq!((empty.median_opt(), empty.p95_opt()), (None, None));
        assert_eq!(not_nan.median_opt(), Some(2.5));
    }

    #[test]
    fn metric_summary_reads_each_field_and_counts_the_missing() {
        let recs: Vec<RunRecord> = (1..=4)
            .map(|i| RunRecord {
                tip_rms_error_m: Some(i as f64),
                settling_time_s: (i % 2 == 0).then_some(10.0 * i as f64),
                saturated_fraction: 0.1 * i as f64,
                chatter_hz: Some(100.0 + i as f64),
                ..RunRecord::fixture()
            })
            .collect();
        let m = MetricSummary::of(&recs, Counted::Finite, 0.95, &[]);
        assert_eq!(m.spread(Metric::TipRmsError).median, 2.5);
        assert_eq!(m.get(Metric::SettlingTime).missing, 2);
        assert_eq!(m.spread(Metric::SettlingTime).median, 30.0);
        assert_eq!(m.spread(Metric::SaturatedFraction).max, 0.1 * 4.0);
        assert_eq!(m.spread(Metric::ChatterHz).min, 101.0);
        assert_eq!(m.get(Metric::PeakCommand).missing, 4);
        assert_eq!(m.spread(Metric::PeakCommand).n, 0);
        // a metric left out is missing in every run
        let l = MetricSummary::of(&recs, Counted::NotNan, 0.95, &[Metric::TipRmsError]);
        assert_eq!(l.get(Metric::TipRmsError).missing, 4);
        assert_eq!(l.spread(Metric::TipRmsError).median_opt(), None);
        // every key once, and the subsets within the list
        let keys: std::collections::BTreeSet<_> = Metric::ALL.iter().map(|m| m.key()).collect();
        assert_eq!(keys.len(), Metric::ALL.len());
        for k in Metric::TRACKING
            .iter()
            .chain(&Metric::SATURATION)
            .chain(&Metric::COMPARED)
        {
            assert!(Metric::ALL.contains(k));
        }
        let v = serde_json::to_value(&m).unwrap();
        assert_eq!(v["tip_rms_error_m"]["median"], 2.5);
        assert_eq!(v.as_object().unwrap().len(), 8);
    }
}
