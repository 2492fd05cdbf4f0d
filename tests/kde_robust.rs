//! The robust KDE defaults against known answers: contaminated samples (a Gaussian bulk plus
//! 0.05 % of far outliers at 1000 sigma) whose bulk density at its centre must come out within
//! a few percent of the truth, scipy's Scott and Silverman still matching an independent direct
//! sum on clean data, `auto`'s visible fallback, and a pooled Figure 9 region with a chattering
//! draw that stays resolved.
use mmi_workbench::stability::theorem1::{criteria, ModuleAccum, ModuleLimits, CUT};
use mmi_workbench::stats::kde1::GridSpec1;
use mmi_workbench::stats::kde2::GridSpec2;
use mmi_workbench::stats::{kde1, kde2, BandwidthRule, Kde1Options, Kde2Options};
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;
use std::f64::consts::PI;

fn normal(n: usize, seed: u64) -> Vec<f64> {
    let mut r = Pcg64::seed_from_u64(seed);
    (0..n).map(|_| r.sample::<f64, _>(StandardNormal)).collect()
}

/// N(0, 1) with every 2000th sample (0.05 %) replaced by one near +-1000.
fn contaminated(n: usize, seed: u64, sign: f64) -> Vec<f64> {
    let mut v = normal(n, seed);
    for (i, x) in v.iter_mut().enumerate().step_by(2000) {
        *x = sign * (1000.0 + (i % 7) as f64);
    }
    v
}

#[test]
fn contaminated_1d_bulk_density_with_default_rule() {
    let xs = contaminated(400_000, 1, 1.0);
    let k = kde1(&xs, None, &Kde1Options::default(), &GridSpec1::default()).unwrap();
    let f0 = k.eval(0.0);
    let truth = 1.0 / (2.0 * PI).sqrt();
    assert!((f0 / truth - 1.0).abs() < 0.03, "f(0) = {f0}");
    let b = k.bandwidth();
    assert_eq!(b.rule, BandwidthRule::Auto);
    assert_eq!(b.rule_used, BandwidthRule::Isj);
    assert!(b.h > 0.03 && b.h < 0.15, "h = {}", b.h);
    // the output grid is the bulk's, and the outliers are counted out
    assert!(
        k.grid().lo() > -6.0 && k.grid().hi() < 6.0,
        "{:?}",
        k.grid()
    );
    assert!(k.outside() >= 200, "{}", k.outside());
    assert!(k.outside_fraction() < 1e-3);
    // scipy's Scott keeps its definition (moments over every sample): a wide kernel
    let scott = Kde1Options {
        rule: BandwidthRule::Scott,
        ..Default::default()
    };
    let ks = kde1(&xs, None, &scott, &GridSpec1::default()).unwrap();
    assert!(ks.bandwidth().h > 1.0, "{}", ks.bandwidth().h);
    // robust-silverman by name
    let rs = Kde1Options {
        rule: BandwidthRule::RobustSilverman,
        ..Default::default()
    };
    let kr = kde1(&xs, None, &rs, &GridSpec1::default()).unwrap();
    assert!((kr.eval(0.0) / truth - 1.0).abs() < 0.03);
    assert_eq!(kr.bandwidth().rule_used, BandwidthRule::RobustSilverman);
}

#[test]
fn contaminated_2d_bulk_density_with_default_rule() {
    let xs = contaminated(200_000, 2, 1.0);
    let ys = contaminated(200_000, 3, -1.0);
    let k = kde2(
        &xs,
        &ys,
        None,
        &Kde2Options::default(),
        &GridSpec2::default(),
    )
    .unwrap();
    let f0 = k.eval(0.0, 0.0);
    let truth = 1.0 / (2.0 * PI);
    assert!((f0 / truth - 1.0).abs() < 0.04, "f(0, 0) = {f0}");
    let b = k.bandwidth();
    assert_eq!(b.rule_used, BandwidthRule::RobustSilverman);
    // the robust scatter ignores the outliers' correlation (they lie on x = -y)
    assert!(b.cov[0][1].abs() < 0.05 * b.cov[0][0], "{:?}", b.cov);
    let g = k.grid();
    assert!(g.x.lo() > -6.0 && g.x.hi() < 6.0 && g.y.lo() > -6.0 && g.y.hi() < 6.0);
    assert!(k.outside() >= 100);
}

/// scipy's `gaussian_kde` written out: `h = factor * sd` (ddof 1), direct sum per point.
fn scipy_direct(xs: &[f64], factor: f64, at: &[f64]) -> Vec<f64> {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    let h = factor * var.sqrt();
    at.iter()
        .map(|&x| {
            xs.iter()
                .map(|&xi| (-0.5 * ((x - xi) / h).powi(2)).exp())
                .sum::<f64>()
                / (n * h * (2.0 * PI).sqrt())
        })
        .collect()
}

#[test]
fn scott_and_silverman_match_a_direct_sum_on_clean_data() {
    let xs = normal(20_000, 4);
    let n = xs.len() as f64;
    for (rule, factor) in [
        (BandwidthRule::Scott, n.powf(-0.2)),
        (BandwidthRule::Silverman, (n * 3.0 / 4.0).powf(-0.2)),
    ] {
        let opts = Kde1Options {
            rule,
            ..Default::default()
        };
        let k = kde1(&xs, None, &opts, &GridSpec1::default()).unwrap();
        assert!((k.bandwidth().factor / factor - 1.0).abs() < 1e-12);
        let pts = k.grid().points();
        let want = scipy_direct(&xs, factor, &pts);
        let peak = want.iter().cloned().fold(0.0, f64::max);
        let err = k
            .values()
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-4 * peak, "{rule:?}: {err:e} of peak {peak}");
    }
}

#[test]
fn auto_falls_back_visibly_when_isj_has_no_root() {
    // ten distinct values, one each: the ISJ fixed point has no root
    let xs: Vec<f64> = (1..=10).map(f64::from).collect();
    let isj = Kde1Options {
        rule: BandwidthRule::Isj,
        ..Default::default()
    };
    assert!(kde1(&xs, None, &isj, &GridSpec1::default()).is_err());
    let k = kde1(&xs, None, &Kde1Options::default(), &GridSpec1::default()).unwrap();
    assert_eq!(k.bandwidth().rule, BandwidthRule::Auto);
    assert_eq!(k.bandwidth().rule_used, BandwidthRule::RobustSilverman);
    // bw.nrd0: 0.9 min(sd, IQR / 1.349) n^(-1/5); sd = sqrt(55 / 6), IQR = 7.75 - 3.25
    let sd = (55.0f64 / 6.0).sqrt();
    let want = 0.9 * sd.min(4.5 / 1.349) * 10f64.powf(-0.2);
    assert!(
        (k.bandwidth().h / want - 1.0).abs() < 1e-9,
        "{}",
        k.bandwidth().h
    );
}

#[test]
fn pooled_region_with_a_chattering_draw_stays_resolved() {
    // the bulk: a stable spiral's samples, r = -u e with u in (0.5, 1.5), so quadrants I and
    // III (e r > 0) hold no sample
    let mut r = Pcg64::seed_from_u64(5);
    let bulk: Vec<(f64, f64)> = (0..100_000)
        .map(|_| {
            let e: f64 = 1e-3 * r.sample::<f64, _>(StandardNormal);
            let u: f64 = 0.5 + r.random::<f64>();
            (e, -u * 10.0 * e)
        })
        .collect();
    // the pilot: the first draws' samples (bulk only)
    let (pe, pr): (Vec<f64>, Vec<f64>) = bulk[..5000].iter().copied().unzip();
    let limits = ModuleLimits::robust(&pe, &pr, CUT);
    let mut acc = ModuleAccum::new(limits).unwrap();
    for &(e, rr) in &bulk {
        acc.add(e, rr).unwrap();
    }
    // one chattering draw: 500 samples at 3 kN-like amplitudes in every quadrant
    for i in 0..500 {
        let s = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)][i % 4];
        acc.add(s.0 * 3.2e3, s.1 * 5e4).unwrap();
    }
    let c = criteria(&acc, 0.95).unwrap();
    assert!(c.hdr_resolved, "{:?}", c.hdr_reason);
    let a = c.area_quadrants.expect("resolved");
    let total: f64 = a.iter().sum();
    assert!(a[0] < 0.05 * total && a[2] < 0.05 * total, "{a:?}");
    assert!(a[1] > 0.3 * total && a[3] > 0.3 * total, "{a:?}");
    assert!(c.area_test);
    assert_eq!(c.outside, 500);
    let j = c.kde.joint.as_ref().unwrap();
    assert_eq!(j.rule_used, "robust-silverman");
    assert_eq!(c.kde.e_stable.as_ref().unwrap().rule, "auto");
    // the figure's data carry the count outside the drawn box
    assert!(c.fig9.as_ref().unwrap().outside >= 500);
}

// Two classes with the same error samples, added in the same order (each e once with a rate
// of the opposite sign, stable, and once with one of its own sign, unstable): the two error
// KDEs are the same function, so Theorem 1's per-class answers are ties, known exactly. Every
// sample counts once in its class; the crossover radius (the smallest r with f_s(e) >= f_u(e)
// for all |e| >= r) is 0, as equality is no violation; the error spread ratio is exactly 1,
// which is not Property 1's "> 1".
#[test]
fn identical_error_classes_tie_exactly() {
    let mut r = Pcg64::seed_from_u64(11);
    let n = 20_000;
    let mut acc = ModuleAccum::new(ModuleLimits::symmetric(5e-3, 5e-2)).unwrap();
    for _ in 0..n {
        let e: f64 = 1e-3 * r.sample::<f64, _>(StandardNormal);
        let rate: f64 = 1e-2 * (0.1 + r.random::<f64>());
        if e == 0.0 {
            continue;
        }
        acc.add(e, -e.signum() * rate).unwrap();
        acc.add(e, e.signum() * rate).unwrap();
    }
    let c = criteria(&acc, 0.95).unwrap();
    assert_eq!(c.samples[0], c.samples[1]);
    assert!(c.samples[0] >= n as u64 - 1, "{:?}", c.samples);
    assert_eq!(
        c.r_cross, 0.0,
        "r_cross {} for identical classes",
        c.r_cross
    );
    assert_eq!(c.spread_ratio_e, 1.0);
    assert!(!c.property1);
    assert!(!c.pass);
    // the figure's two error densities are the same numbers
    let f = c.fig3.as_ref().expect("both classes have a KDE");
    assert_eq!(f.f_e[0], f.f_e[1]);
}
