//! The summaries a batch reports (check, sweep and compare alike): a proportion with its
//! Clopper-Pearson interval and decision, the spread of a metric (median and p95 with their
//! order-statistic intervals), and the confusion of a criterion against a truth with the terms
//! the two share (an agreement on a shared term is partly true by construction).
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

/// Summary of finite values, intervals at 95 % confidence.
pub fn spread(values: impl IntoIterator<Item = f64>) -> Spread {
    spread_at(values, 0.95)
}

/// Summary of finite values, intervals at `confidence`.
pub fn spread_at(values: impl IntoIterator<Item = f64>, confidence: f64) -> Spread {
    use crate::stats::quantile::{quantile_ci_sorted, quantile_sorted};
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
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
