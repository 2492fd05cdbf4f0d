//! The multimodule imitative (MMI) controller (P2-P17).
use super::GParams;
use serde::{Deserialize, Serialize};

/// A discrete sliding-mode module: `s = e' + slope e`, target `s(k+1) = proximity s(k)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlidingParams {
    /// Slope `L` of the sliding function, 1/s.
    pub slope: f64,
    /// Proximity coefficient `rho` in [0, 1) (P12).
    pub proximity: f64,
}

/// The MMI parameter set (P18).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MmiParams {
    /// Number of cascaded linear imitative pre-filter stages before the output filter.
    pub prefilter_stages: usize,
    /// Pre-filter stage `G`.
    pub prefilter: GParams,
    /// Output (tip) desired-trajectory filter `G` (P4-P5).
    pub output_filter: GParams,
    /// Tip law `G_C`: the tip acceleration asked of the beam.
    pub tip_law: GParams,
    /// Base sliding mode (P8-P13).
    pub base: SlidingParams,
    /// Actuator force desired-trajectory filter `G` (P14-P15).
    pub force_filter: GParams,
    /// Actuator sliding mode (P16-P17).
    pub actuator: SlidingParams,
    /// Low-pass derivative constant (P6) of the first derivatives of `x_d`, `F_d`, s.
    pub derivative_tau: f64,
    /// Low-pass derivative constant of the second derivatives, s.
    pub second_derivative_tau: f64,
    /// The reference feed-forward is blended in over this time at the start, s.
    pub feedforward_ramp: f64,
    /// What of `F_d`'s derivatives the force filter feeds forward: `none` (a plain low-pass),
    /// `rate`, or `full` (rate and acceleration: the filter then imitates `F_d` exactly and
    /// filters nothing).
    #[serde(default)]
    pub force_feedforward: Feedforward,
}

/// Feed-forward of an imitative filter's input derivatives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Feedforward {
    /// None: `z'' = -G(z - v, z')`.
    None,
    /// The rate: `z'' = -G(z - v, z' - v')`.
    Rate,
    /// Rate and acceleration: `z'' = v'' - G(z - v, z' - v')`.
    #[default]
    Full,
}

use super::generalized::{ab2, LowPassDerivative};
use super::lanes::{Lane, L2};
use super::reference::ReferenceMemo;
use super::{Controller, Measurement, Reference, Signals};
use crate::plant::PhysicalParams;
use std::sync::{Arc, Mutex};

/// An imitative second-order component (value and rate), integrated by AB2 (P3):
/// `z'' = a`, with `a` supplied each sample by the module's generalized-error law.
#[derive(Clone, Copy, Debug, Default)]
struct Imitative<V = f64> {
    z: V,
    zd: V,
    zd_prev: V,
    a_prev: V,
    started: bool,
}

impl Imitative {
    fn at(z: f64) -> Self {
        Self {
            z,
            ..Self::default()
        }
    }
}

impl Imitative<L2> {
    /// Two filters side by side, when both or neither have started.
    #[inline]
    fn pair(a: &Imitative, b: &Imitative) -> Option<Self> {
        (a.started == b.started).then_some(Self {
            z: L2::new(a.z, b.z),
            zd: L2::new(a.zd, b.zd),
            zd_prev: L2::new(a.zd_prev, b.zd_prev),
            a_prev: L2::new(a.a_prev, b.a_prev),
            started: a.started,
        })
    }

    /// Lane `l`'s filter.
    #[inline]
    fn lane(&self, l: usize) -> Imitative {
        Imitative {
            z: self.z.0[l],
            zd: self.zd.0[l],
            zd_prev: self.zd_prev.0[l],
            a_prev: self.a_prev.0[l],
            started: self.started,
        }
    }
}

impl<V: Lane> Imitative<V> {
    /// `f`'s state in every lane.
    #[inline]
    fn splat(f: &Imitative) -> Self {
        Self {
            z: V::splat(f.z),
            zd: V::splat(f.zd),
            zd_prev: V::splat(f.zd_prev),
            a_prev: V::splat(f.a_prev),
            started: f.started,
        }
    }

    /// Advance one sample with the current acceleration `a`.
    #[inline]
    fn advance(&mut self, a: V, t: f64) {
        if !self.started {
            self.zd_prev = self.zd;
            self.a_prev = a;
            self.started = true;
        }
        let z_next = ab2(self.z, self.zd, self.zd_prev, t);
        let zd_next = ab2(self.zd, a, self.a_prev, t);
        self.zd_prev = self.zd;
        self.a_prev = a;
        self.z = z_next;
        self.zd = zd_next;
    }
}

/// Nominal model constants the controller uses (never the plant's actual values).
#[derive(Clone, Copy, Debug)]
struct Nominal {
    k_e: f64,
    k_e3: f64,
    m_e: f64,
    c_e: f64,
    wa: f64,
    za: f64,
    u_max: f64,
    f_max: f64,
    p: (f64, f64, f64, f64, f64, f64), // k1, k3, c1, c2, c3, x_v
    /// The step's constant divisors as multipliers, each computed once: `1 / m_b`, `1 / k_e`,
    /// `m_b / (1.5 T)` (the base law's `1 / b`) and `1 / (1.5 T w_a^2)` (the actuator law's).
    /// A division is the longest operation of the step's serial chain; the multiply by the
    /// reciprocal is one rounding more.
    inv_m_b: f64,
    inv_k_e: f64,
    inv_b: f64,
    inv_u: f64,
}

impl Nominal {
    fn new(p: &PhysicalParams, t: f64) -> Self {
        let (m_b, wa) = (p.m_b(), p.act_omega);
        Self {
            inv_m_b: 1.0 / m_b,
            inv_k_e: 1.0 / p.k_e(),
            inv_b: m_b / (1.5 * t),
            inv_u: 1.0 / (1.5 * t * (wa * wa)),
            k_e: p.k_e(),
            k_e3: p.k_e3,
            m_e: p.m_e(),
            c_e: p.c_e(),
            wa: p.act_omega,
            za: p.act_zeta,
            u_max: p.u_max,
            f_max: p.f_max,
            p: (p.k1, p.k3, p.c1, p.c2, p.c3, p.x_v),
        }
    }
    #[inline]
    fn foundation<V: Lane>(&self, x: V, xd: V) -> V {
        let (k1, k3, c1, c2, c3, xv) = self.p;
        let s = V::splat;
        s(k1) * x
            + s(k3) * x * x * x
            + s(c1) * xd
            + s(c2) * xd * xd.map(f64::abs)
            + s(c3) * (x * x - s(xv * xv)) * xd
    }
    /// Beam force on the base, `k_e d + c_e d' + k_e3 d^3`, `d = y - x`.
    #[inline]
    fn beam<V: Lane>(&self, d: V, dd: V) -> V {
        V::splat(self.k_e) * d + V::splat(self.c_e) * dd + V::splat(self.k_e3) * d * d * d
    }
    /// The deflection `delta = x_d - y` solving `k_e delta + k_e3 delta^3 = rhs` (monotone
    /// cubic: one real root; Newton from the linear solution).
    fn invert(&self, rhs: f64) -> f64 {
        let mut d = rhs * self.inv_k_e;
        if self.k_e3 != 0.0 {
            for _ in 0..30 {
                let g = self.k_e * d + self.k_e3 * d * d * d - rhs;
                let dg = self.k_e + 3.0 * self.k_e3 * d * d;
                let step = g / dg;
                d -= step;
                if step.abs() <= 1e-15 * d.abs().max(1e-12) {
                    break;
                }
            }
        }
        d
    }
}

/// Pre-filter stages kept inline (the configuration allows at most 10; more go to a vector),
/// so that a copy of the controller allocates nothing (level B copies it at every finite
/// difference).
const INLINE_STAGES: usize = 10;

/// The MMI controller: pre-filters and output filter on the tip reference, the tip law and the
/// inversion of the output dynamics into a base trajectory, the base discrete sliding mode
/// giving the desired force, the force filter and the actuator discrete sliding mode giving
/// the command.
#[derive(Clone, Debug)]
pub struct MmiController {
    par: MmiParams,
    nominal: PhysicalParams,
    nom: Nominal,
    t: f64,
    /// The first `min(prefilter_stages, INLINE_STAGES)` stages.
    stages: [Imitative; INLINE_STAGES],
    n_inline: usize,
    /// The stages beyond [`INLINE_STAGES`] (empty for any valid configuration).
    more_stages: Vec<Imitative>,
    out: Imitative,
    xd_rate: LowPassDerivative,
    xd_acc: LowPassDerivative,
    fd_rate: LowPassDerivative,
    fd_acc: LowPassDerivative,
    force: Imitative,
    // previous-sample values for the AB2 predictions
    prev: Option<Prev>,
    sig: Signals,
    /// The reference's last values (one sine per sample instead of three).
    memo: ReferenceMemo,
    /// `(t, y_d(t))` of the last step, for [`Controller::reference_value`].
    last_ref: (f64, f64),
    /// Where this controller finds (or records) the tip reference of its runs, if anywhere.
    tips: Option<Arc<TipTracks>>,
    /// The track this run replays step 1 from (chosen at sample 0).
    replay: Option<Arc<TipTrack>>,
    /// Step 1's rows at samples `k` and `k + 1` of a copy for two steps
    /// ([`MmiController::copy_for_two_steps`]).
    pinned: Option<(usize, [TipRow; 2])>,
    /// Which construction this controller's laws (`par`, `nominal`, `t`, never changed
    /// after it) come from: kept by its clones, copies and resets, so two controllers with
    /// one id have the same laws without comparing them ([`MmiController::step_two`]).
    laws_id: u64,
}

/// The next [`MmiController::laws_id`].
static NEXT_LAWS_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

#[derive(Clone, Copy, Debug)]
struct Prev<V = f64> {
    xd: V,
    ax: V,
    x_d_rate: V,
    x_d_acc: V,
    fd: V,
    fdd: V,
}

impl<V: Lane> Prev<V> {
    /// `p` in every lane.
    #[inline]
    fn splat(p: &Prev) -> Self {
        Self {
            xd: V::splat(p.xd),
            ax: V::splat(p.ax),
            x_d_rate: V::splat(p.x_d_rate),
            x_d_acc: V::splat(p.x_d_acc),
            fd: V::splat(p.fd),
            fdd: V::splat(p.fdd),
        }
    }
}

impl Prev<L2> {
    fn pair(a: &Prev, b: &Prev) -> Self {
        Self {
            xd: L2::new(a.xd, b.xd),
            ax: L2::new(a.ax, b.ax),
            x_d_rate: L2::new(a.x_d_rate, b.x_d_rate),
            x_d_acc: L2::new(a.x_d_acc, b.x_d_acc),
            fd: L2::new(a.fd, b.fd),
            fdd: L2::new(a.fdd, b.fdd),
        }
    }

    fn lane(&self, l: usize) -> Prev {
        Prev {
            xd: self.xd.0[l],
            ax: self.ax.0[l],
            x_d_rate: self.x_d_rate.0[l],
            x_d_acc: self.x_d_acc.0[l],
            fd: self.fd.0[l],
            fdd: self.fdd.0[l],
        }
    }
}

/// Step 1's results at one sample: `y_d`, and the output filter's `y_f`, `y_f'` and `y_f''`.
#[derive(Clone, Copy, Debug)]
struct TipRow {
    v_ref: f64,
    y_f: f64,
    y_f_rate: f64,
    y_f_acc: f64,
}

impl TipRow {
    /// Whether the two rows have the same bits, compared value by value: compared as two
    /// `[u64; 4]` arrays, the rows went through the stack in 8-byte stores that the
    /// comparison's 16-byte loads could not forward from (a stall in every paired step).
    #[inline(always)]
    fn same_bits(&self, o: &TipRow) -> bool {
        self.v_ref.to_bits() == o.v_ref.to_bits()
            && self.y_f.to_bits() == o.y_f.to_bits()
            && self.y_f_rate.to_bits() == o.y_f_rate.to_bits()
            && self.y_f_acc.to_bits() == o.y_f_acc.to_bits()
    }
}

/// The state step 1 carries between samples.
#[derive(Clone, Debug)]
struct TipFilters {
    stages: [Imitative; INLINE_STAGES],
    more_stages: Vec<Imitative>,
    out: Imitative,
    memo: ReferenceMemo,
}

/// What step 1's rows depend on: the tip at sample 0, the sample period, the pre-filter and
/// output-filter parameters, the feed-forward ramp and the reference, each to the bit.
#[derive(Clone, Debug)]
struct TipKey {
    y0: u64,
    t: u64,
    stages: usize,
    gains: [u64; 11],
    reference: Reference,
}

impl TipKey {
    fn of(c: &MmiController, y0: f64, r: &Reference) -> Self {
        let g = |p: &super::GParams| [p.lam, p.gam, p.mu, p.nu, p.h];
        let (a, b) = (g(&c.par.prefilter), g(&c.par.output_filter));
        let mut gains = [0u64; 11];
        for (slot, v) in gains
            .iter_mut()
            .zip(a.iter().chain(&b).chain([&c.par.feedforward_ramp]))
        {
            *slot = v.to_bits();
        }
        Self {
            y0: y0.to_bits(),
            t: c.t.to_bits(),
            stages: c.par.prefilter_stages,
            gains,
            reference: r.clone(),
        }
    }

    fn same(&self, o: &TipKey) -> bool {
        self.y0 == o.y0
            && self.t == o.t
            && self.stages == o.stages
            && self.gains == o.gains
            && self.reference.same_bits(&o.reference)
    }
}

/// Step 1 of MMI's step (the tip reference through the pre-filter stages and the output
/// filter) recorded over a run: it reads nothing of the loop, only its key ([`TipKey`]), so a
/// run with the same key may replay the rows instead of computing them, bit for bit (the same
/// code computed them from the same state). Past the last row the filters continue from
/// their recorded end state.
#[derive(Debug)]
pub struct TipTrack {
    key: TipKey,
    rows: Vec<TipRow>,
    end: TipFilters,
}

impl TipTrack {
    /// Record `samples` rows of `c`'s step 1 from the tip position `y0` with the reference `r`
    /// (`key` is theirs).
    fn record(key: TipKey, c: &MmiController, y0: f64, r: &Reference, samples: usize) -> Self {
        let mut fresh = MmiController::new(c.par.clone(), &c.nominal, c.t);
        fresh.start_tip_filters(y0);
        let rows = (0..samples)
            .map(|k| fresh.tip_reference::<true>(k, r))
            .collect();
        Self {
            key,
            rows,
            end: fresh.tip_filters(),
        }
    }
}

/// The tip-reference tracks of a Monte Carlo batch, shared by its runs and threads: one per
/// key met, recorded by the first run that needs it (the most recent few are kept). Which
/// thread records a track does not matter: every recording of a key has the same bits.
#[derive(Debug)]
pub struct TipTracks {
    samples: usize,
    tracks: Mutex<Vec<Arc<TipTrack>>>,
}

impl TipTracks {
    /// Tracks of `samples` rows (the runs' sample count; a longer run computes on past them).
    pub fn new(samples: usize) -> Self {
        Self {
            samples,
            tracks: Mutex::new(Vec::new()),
        }
    }

    /// Tracks held now.
    pub fn len(&self) -> usize {
        self.tracks.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// No track recorded yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Tracks kept at most (a batch whose draws change the reference or the start records
    /// one per run, each replayed by that run's pulsed continuation).
    const KEPT: usize = 8;

    /// The track of `c`'s step 1 from the tip `y0` with the reference `r`, recorded if new.
    fn find_or_record(&self, c: &MmiController, y0: f64, r: &Reference) -> Arc<TipTrack> {
        let key = TipKey::of(c, y0, r);
        let found = |tracks: &[Arc<TipTrack>], key: &TipKey| {
            tracks.iter().find(|t| t.key.same(key)).cloned()
        };
        // a poisoned lock only means another run panicked: the tracks are still whole
        if let Some(t) = found(&self.tracks.lock().unwrap_or_else(|e| e.into_inner()), &key) {
            return t;
        }
        let track = Arc::new(TipTrack::record(key, c, y0, r, self.samples));
        let mut tracks = self.tracks.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = found(&tracks, &track.key) {
            return t;
        }
        if tracks.len() >= Self::KEPT {
            tracks.remove(0);
        }
        tracks.push(Arc::clone(&track));
        track
    }
}

impl MmiController {
    /// An MMI controller with parameter set `par`, the nominal plant `nominal`, sample period `t`.
    pub fn new(par: MmiParams, nominal: &PhysicalParams, t: f64) -> Self {
        let n_inline = par.prefilter_stages.min(INLINE_STAGES);
        let more_stages = vec![Imitative::default(); par.prefilter_stages - n_inline];
        Self {
            xd_rate: LowPassDerivative::new(par.derivative_tau, t),
            xd_acc: LowPassDerivative::new(par.second_derivative_tau, t),
            fd_rate: LowPassDerivative::new(par.derivative_tau, t),
            fd_acc: LowPassDerivative::new(par.second_derivative_tau, t),
            nom: Nominal::new(nominal, t),
            nominal: nominal.clone(),
            par,
            t,
            stages: [Imitative::default(); INLINE_STAGES],
            n_inline,
            more_stages,
            out: Imitative::default(),
            force: Imitative::default(),
            prev: None,
            sig: Signals::default(),
            memo: ReferenceMemo::default(),
            last_ref: (f64::NAN, f64::NAN),
            tips: None,
            replay: None,
            pinned: None,
            laws_id: NEXT_LAWS_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        }
    }

    /// Find the tip reference of every later run in `tips` (recording it there at the first
    /// run that needs it) instead of computing it: for the many runs of a Monte Carlo batch,
    /// which share the reference and the start, so the same rows (see [`TipTracks`]).
    pub fn set_tip_tracks(&mut self, tips: Arc<TipTracks>) {
        self.tips = Some(tips);
    }

    /// A copy of the controller before step `k` for the steps at `k` and `k + 1` only (level
    /// B's finite differences step such copies millions of times): the same bits as a clone
    /// there, without the shared track's reference counts (a clone of a replaying controller
    /// copies its `Arc`, and both threads counting the same one cost more than the track
    /// saved). A replaying controller's copy holds step 1's two rows it needs instead of the
    /// track (its own filters were not advanced while it replayed); past those two samples the
    /// copy is not to be stepped. Without a track, or where the track ends before `k + 2`, the
    /// copy is a plain clone of what the steps read.
    pub fn copy_for_two_steps(&self, k: usize) -> Self {
        let rows = self
            .replay
            .as_ref()
            .and_then(|tr| Some([*tr.rows.get(k)?, *tr.rows.get(k + 1)?]));
        // a track too short for the two samples: the copy keeps it (its end-state path)
        let replay = match rows {
            None => self.replay.clone(),
            Some(_) => None,
        };
        // every field named, so that a field added later is a compile error here, not a
        // field the copy forgets
        let Self {
            par,
            nominal,
            nom,
            t,
            stages,
            n_inline,
            more_stages,
            out,
            xd_rate,
            xd_acc,
            fd_rate,
            fd_acc,
            force,
            prev,
            sig,
            memo,
            last_ref,
            tips: _,
            replay: _,
            pinned,
            laws_id,
        } = self;
        Self {
            par: par.clone(),
            nominal: nominal.clone(),
            nom: *nom,
            t: *t,
            stages: *stages,
            n_inline: *n_inline,
            more_stages: more_stages.clone(),
            out: *out,
            xd_rate: *xd_rate,
            xd_acc: *xd_acc,
            fd_rate: *fd_rate,
            fd_acc: *fd_acc,
            force: *force,
            prev: *prev,
            sig: *sig,
            memo: *memo,
            last_ref: *last_ref,
            tips: None,
            replay,
            pinned: rows.map(|r| (k, r)).or(*pinned),
            laws_id: *laws_id,
        }
    }

    /// Whether the current run replays a recorded tip reference (chosen at sample 0).
    pub fn replays_tip_track(&self) -> bool {
        self.replay.is_some()
    }

    /// The parameter set.
    pub fn params(&self) -> &MmiParams {
        &self.par
    }

    /// The sliding variables `(s_x, s_F)` that [`Controller::step`] at sample `k` records in
    /// its signals, bit for bit, computed without the rest of the step (no filter advance but
    /// the base reference's rate estimate, no command): for a copy that is dropped after, as
    /// level B's finite differences do with their second step. The controller's state is
    /// left partly advanced and must not be stepped on.
    pub fn sliding_variables(&mut self, k: usize, m: &Measurement, r: &Reference) -> (f64, f64) {
        let f = self.front::<false>(k, m, r);
        (f.s_x, f.s_f)
    }

    /// The pre-filter stages and the output filter at rest at the tip position `y` (sample 0).
    fn start_tip_filters(&mut self, y: f64) {
        for s in self.stages[..self.n_inline]
            .iter_mut()
            .chain(self.more_stages.iter_mut())
        {
            *s = Imitative::at(y);
        }
        self.out = Imitative::at(y);
    }

    /// The state of the pre-filter stages, the output filter and the reference memo.
    fn tip_filters(&self) -> TipFilters {
        TipFilters {
            stages: self.stages,
            more_stages: self.more_stages.clone(),
            out: self.out,
            memo: self.memo,
        }
    }

    /// Put the pre-filter stages, the output filter and the reference memo in state `f`.
    fn restore_tip_filters(&mut self, f: &TipFilters) {
        self.stages = f.stages;
        self.more_stages.clone_from(&f.more_stages);
        self.out = f.out;
        self.memo = f.memo;
    }

    /// Past the replayed track's end: the filters take its end state and step 1 is computed
    /// on from there.
    #[cold]
    #[inline(never)]
    fn leave_track<const ADVANCE: bool>(&mut self, k: usize, r: &Reference) -> TipRow {
        if let Some(tr) = self.replay.take() {
            self.restore_tip_filters(&tr.end);
        }
        self.tip_reference::<ADVANCE>(k, r)
    }

    /// Step 1 of the step at sample `k`: the reference, its feed-forward blend, the pre-filter
    /// stages and the output filter (advanced with `ADVANCE`, only read without). It reads
    /// nothing of the loop: the same rows for every run from the same start, reference and
    /// parameters (what [`TipTrack`] records).
    #[inline(always)]
    fn tip_reference<const ADVANCE: bool>(&mut self, k: usize, r: &Reference) -> TipRow {
        let t_s = self.t;
        let tk = k as f64 * t_s;
        let par = &self.par;
        // smoothstep blend: the feed-forward enters with zero slope, so no filter stage is
        // kicked at start (a linear ramp kicks every stage's rate term at once)
        let ramp = feedforward_blend(tk, par.feedforward_ramp);
        let (v_ref, yd_ref, ydd_ref) = r.value_and_smooth_derivatives_memo(tk, t_s, &mut self.memo);
        let (rate_ff, acc_ff) = (ramp * yd_ref, ramp * ydd_ref);
        // Every stage, the output filter included, takes the previous stage's value and the
        // raw reference rate and acceleration (with the previous stage's rate and acceleration
        // instead, the cascade has zeros and overshoots 10-18 %, and the output filter with
        // full feed-forward of its input would imitate it exactly and filter nothing).
        // The output filter's input is the last stage's value before its advance.
        let v = if ADVANCE {
            let mut v = v_ref;
            for st in self.stages[..self.n_inline]
                .iter_mut()
                .chain(self.more_stages.iter_mut())
            {
                let e = st.z - v;
                let ed = st.zd - rate_ff;
                let a = acc_ff - par.prefilter.eval_predictive(e, ed, st.a_prev - acc_ff);
                v = st.z;
                st.advance(a, t_s);
            }
            v
        } else {
            let last = self
                .more_stages
                .last()
                .or(self.stages[..self.n_inline].last());
            last.map_or(v_ref, |st| st.z)
        };
        let (y_f, y_f_rate) = (self.out.z, self.out.zd);
        let e_f = y_f - v;
        let ed_f = y_f_rate - rate_ff;
        let y_f_acc = acc_ff
            - par
                .output_filter
                .eval_predictive(e_f, ed_f, self.out.a_prev - acc_ff);
        if ADVANCE {
            self.out.advance(y_f_acc, t_s);
        }
        TipRow {
            v_ref,
            y_f,
            y_f_rate,
            y_f_acc,
        }
    }

    /// The front of [`Controller::step`] at sample `k`: the filters' start at `k = 0`, the
    /// tip reference through the pre-filter stages and the output filter, the tip law and its
    /// inversion into the base trajectory and its rate estimate, and the sliding variables
    /// `s_x`, `s_F`. With `ADVANCE` the pre-filter stages and the output filter advance (the
    /// step); without, they are only read ([`MmiController::sliding_variables`]): the same
    /// expressions either way, so the two give the same bits.
    #[inline(always)]
    fn front<const ADVANCE: bool>(&mut self, k: usize, m: &Measurement, r: &Reference) -> Front {
        let tk = k as f64 * self.t;
        if k == 0 {
            // filters start at rest at the measured tip position
            self.start_tip_filters(m.x + m.w);
            self.force = Imitative::at(m.f);
            if let Some(tips) = self.tips.clone() {
                self.replay = Some(tips.find_or_record(self, m.x + m.w, r));
            }
        }

        // 1. tip reference: pre-filter stages and the output filter (P4-P5), replayed from a
        // recorded track when one was found for this run at sample 0
        let row = match self.ready_row(k) {
            Some(row) => row,
            None if self.replay.is_some() => self.leave_track::<ADVANCE>(k, r),
            None => self.tip_reference::<ADVANCE>(k, r),
        };
        self.last_ref = (tk, row.v_ref);
        lanes_front(
            &self.par,
            &self.nom,
            &row,
            &Meas::of(m),
            &mut self.xd_rate,
            &self.force,
        )
    }

    /// Two controllers' steps at sample `k` side by side, `a` with the measurement `ma` and
    /// `b` with `mb`: the commands (and every state and signal) of `a.step(k, ma, r)` and
    /// `b.step(k, mb, r)`, bit for bit. Where the two share step 1 (they replay one tip track,
    /// as a run and its copy at the first pulse do) and their laws, steps 2-5 run in the two
    /// lanes of an [`L2`]: the same generic code as the single step ([`lanes_front`],
    /// [`lanes_back`]), so each lane does the single step's operations, and the two serial
    /// chains of divisions and filter recursions overlap instead of following each other.
    /// Otherwise (sample 0, a copy for two steps, different laws, past the track's end) the
    /// two step one after the other.
    pub fn step_two(
        a: &mut MmiController,
        b: &mut MmiController,
        k: usize,
        ma: &Measurement,
        mb: &Measurement,
        r: &Reference,
    ) -> [f64; 2] {
        let Some(lanes) = Self::lanes_of(a, b, k) else {
            return [a.step(k, ma, r), b.step(k, mb, r)];
        };
        let Lanes {
            row,
            mut xd_rate,
            mut xd_acc,
            mut fd_rate,
            mut fd_acc,
            mut force,
            prev,
        } = lanes;
        let tk = k as f64 * a.t;
        a.last_ref = (tk, row.v_ref);
        b.last_ref = (tk, row.v_ref);
        let m = Meas::pair(ma, mb);
        let mut prev = Some(prev);
        let f = lanes_front(&a.par, &a.nom, &row, &m, &mut xd_rate, &force);
        let (u, sig) = lanes_back(
            &a.par,
            &a.nom,
            a.t,
            &m,
            &f,
            [&mut xd_acc, &mut fd_rate, &mut fd_acc],
            &mut force,
            &mut prev,
        );
        for (l, c) in [(0, &mut *a), (1, &mut *b)] {
            c.xd_rate = xd_rate.lane(l);
            c.xd_acc = xd_acc.lane(l);
            c.fd_rate = fd_rate.lane(l);
            c.fd_acc = fd_acc.lane(l);
            c.force = force.lane(l);
            c.prev = prev.map(|p| p.lane(l));
            c.sig = sig.lane(l);
        }
        u.0
    }

    /// The two controllers' states in lanes, when [`MmiController::step_two`] can step them
    /// side by side at sample `k`: past sample 0, both reading step 1's row `k` with the same
    /// bits (from a replayed track or pinned rows: [`MmiController::ready_row`]), the same laws
    /// and nominal model (copies of one constructed controller: [`MmiController::laws_id`]),
    /// their filters in the same phase.
    #[inline]
    fn lanes_of(a: &MmiController, b: &MmiController, k: usize) -> Option<Lanes> {
        if k == 0 || a.laws_id != b.laws_id {
            return None;
        }
        let row = a.ready_row(k)?;
        if !b.ready_row(k)?.same_bits(&row) {
            return None;
        }
        Some(Lanes {
            row,
            xd_rate: LowPassDerivative::pair(&a.xd_rate, &b.xd_rate)?,
            xd_acc: LowPassDerivative::pair(&a.xd_acc, &b.xd_acc)?,
            fd_rate: LowPassDerivative::pair(&a.fd_rate, &b.fd_rate)?,
            fd_acc: LowPassDerivative::pair(&a.fd_acc, &b.fd_acc)?,
            force: Imitative::pair(&a.force, &b.force)?,
            prev: Prev::pair(a.prev.as_ref()?, b.prev.as_ref()?),
        })
    }

    /// The sliding variables `[s_x(k), s_F(k), s_x(k+1), s_F(k+1)]` of a copy of this
    /// controller stepped at sample `k` with the measurement `m0`, the plant advanced by `next`
    /// under its command, and only the sliding variables read at `k + 1` with the measurement
    /// `next` returns: the numbers of `c = self.clone()`, `c.step(k, m0, r)`, `c.signals()`,
    /// `c.sliding_variables(k + 1, m1, r)` (Theorem 2's level B finite differences), bit for
    /// bit, without the copy: the step's state is copied into lanes ([`lanes_front`],
    /// [`lanes_back`], the step's own code). With `V = L2` two copies with two measurements
    /// side by side (each lane a copy). `None` (nothing done) where step 1's rows at `k` and
    /// `k + 1` are not ready ([`MmiController::ready_row`]) or at sample 0: the caller copies.
    pub fn two_steps_sliding<V: Lane, M: SplitMeasurement<V>>(
        &self,
        k: usize,
        m0: &M,
        next: impl FnOnce(V) -> M,
    ) -> Option<[V; 4]> {
        if k == 0 {
            return None;
        }
        let (row0, row1) = (self.ready_row(k)?, self.ready_row(k + 1)?);
        let lpd = |d: &LowPassDerivative| d.splat_lanes::<V>();
        let (mut xd_rate, mut xd_acc, mut fd_rate, mut fd_acc) = (
            lpd(&self.xd_rate),
            lpd(&self.xd_acc),
            lpd(&self.fd_rate),
            lpd(&self.fd_acc),
        );
        let mut force = Imitative::<V>::splat(&self.force);
        let mut prev = self.prev.as_ref().map(Prev::<V>::splat);
        let m = m0.lanes();
        let f = lanes_front(&self.par, &self.nom, &row0, &m, &mut xd_rate, &force);
        let (u, _) = lanes_back(
            &self.par,
            &self.nom,
            self.t,
            &m,
            &f,
            [&mut xd_acc, &mut fd_rate, &mut fd_acc],
            &mut force,
            &mut prev,
        );
        let m1 = next(u).lanes();
        let f1 = lanes_front(&self.par, &self.nom, &row1, &m1, &mut xd_rate, &force);
        Some([f.s_x, f.s_f, f1.s_x, f1.s_f])
    }

    /// Step 1's row at sample `k` when the step reads it without computing it: a pinned row of
    /// a copy for two steps, or a replayed track's row (`None` where the step computes step 1
    /// or leaves its track); [`MmiController::front`] takes it from here.
    #[inline]
    fn ready_row(&self, k: usize) -> Option<TipRow> {
        match (&self.pinned, &self.replay) {
            (Some((k0, rows)), _) if k == *k0 || k == k0 + 1 => Some(rows[k - k0]),
            (_, Some(tr)) => tr.rows.get(k).copied(),
            (_, None) => None,
        }
    }
}

/// Two controllers' lane states for [`MmiController::step_two`], and their shared row of step 1.
struct Lanes {
    row: TipRow,
    xd_rate: LowPassDerivative<L2>,
    xd_acc: LowPassDerivative<L2>,
    fd_rate: LowPassDerivative<L2>,
    fd_acc: LowPassDerivative<L2>,
    force: Imitative<L2>,
    prev: Prev<L2>,
}

/// A measurement's signals, in lanes.
#[derive(Clone, Copy, Debug)]
pub struct Meas<V> {
    x: V,
    xd: V,
    w: V,
    wd: V,
    f: V,
    fd: V,
}

impl Meas<f64> {
    #[inline(always)]
    fn of(m: &Measurement) -> Self {
        Self {
            x: m.x,
            xd: m.xd,
            w: m.w,
            wd: m.wd,
            f: m.f,
            fd: m.fd,
        }
    }
}

impl Meas<L2> {
    #[inline(always)]
    fn pair(a: &Measurement, b: &Measurement) -> Self {
        Self {
            x: L2::new(a.x, b.x),
            xd: L2::new(a.xd, b.xd),
            w: L2::new(a.w, b.w),
            wd: L2::new(a.wd, b.wd),
            f: L2::new(a.f, b.f),
            fd: L2::new(a.fd, b.fd),
        }
    }
}

/// Measurements in lanes: one [`Measurement`] for `f64`, two for [`L2`]
/// ([`MmiController::two_steps_sliding`]).
pub trait SplitMeasurement<V> {
    /// The signals of the step, lane by lane.
    #[doc(hidden)]
    fn lanes(&self) -> Meas<V>;
}

impl SplitMeasurement<f64> for Measurement {
    #[inline(always)]
    fn lanes(&self) -> Meas<f64> {
        Meas::of(self)
    }
}

impl SplitMeasurement<L2> for [Measurement; 2] {
    #[inline(always)]
    fn lanes(&self) -> Meas<L2> {
        Meas::pair(&self[0], &self[1])
    }
}

/// Step 2 of the step and the sliding variables, after step 1's `row`: the tip law and its
/// inversion into the base trajectory and its rate estimate (advanced), `s_x` and `s_F` (the
/// force filter `force` only read).
#[inline(always)]
fn lanes_front<V: Lane>(
    par: &MmiParams,
    nom: &Nominal,
    row: &TipRow,
    m: &Meas<V>,
    xd_rate: &mut LowPassDerivative<V>,
    force: &Imitative<V>,
) -> Front<V> {
    let s = V::splat;
    let y = m.x + m.w;
    let yd = m.xd + m.wd;
    // 2. tip law and the inversion of the output dynamics into the base trajectory
    let e_y = y - s(row.y_f);
    let r_y = yd - s(row.y_f_rate);
    let a_star = s(row.y_f_acc) - par.tip_law.eval_predictive(e_y, r_y, s(0.0));
    let delta = (s(nom.m_e) * a_star - s(nom.c_e) * (m.xd - yd)).map(|v| nom.invert(v));
    let x_d = y + delta;
    let x_d_rate = xd_rate.update(x_d);
    let s_x = (m.xd - x_d_rate) + s(par.base.slope) * (m.x - x_d);
    // the force filter's values before its advance (step 4 of the step)
    let (f_f, f_f_rate) = (force.z, force.zd);
    let s_f = (m.fd - f_f_rate) + s(par.actuator.slope) * (m.f - f_f);
    Front {
        y,
        yd,
        y_f: row.y_f,
        y_f_rate: row.y_f_rate,
        x_d,
        x_d_rate,
        f_f,
        f_f_rate,
        s_x,
        s_f,
    }
}

/// Steps 3-5 of the step after [`lanes_front`]: the base discrete sliding mode giving `F_d`,
/// the force filter (advanced, clamped), the actuator discrete sliding mode giving the command
/// (returned, saturated, with the step's signals). `lpd` are the base reference's
/// acceleration estimate and the force reference's rate and acceleration estimates.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn lanes_back<V: Lane>(
    par: &MmiParams,
    nom: &Nominal,
    t_s: f64,
    m: &Meas<V>,
    f: &Front<V>,
    lpd: [&mut LowPassDerivative<V>; 3],
    force: &mut Imitative<V>,
    prev_slot: &mut Option<Prev<V>>,
) -> (V, Sig<V>) {
    let s = V::splat;
    let [xd_acc, fd_rate, fd_acc] = lpd;
    let x_d_acc = xd_acc.update(f.x_d_rate);

    // 3. base discrete sliding mode (P8-P13)
    let d = f.y - m.x;
    let dd = f.yd - m.xd;
    let rest = (nom.beam(d, dd) - nom.foundation(m.x, m.xd)) * s(nom.inv_m_b);
    let prev = prev_slot.unwrap_or(Prev {
        xd: m.xd,
        ax: rest + m.f * s(nom.inv_m_b),
        x_d_rate: f.x_d_rate,
        x_d_acc,
        fd: m.fd,
        fdd: s(0.0),
    });
    let x_next = ab2(m.x, m.xd, prev.xd, t_s);
    let x_d_next = ab2(f.x_d, f.x_d_rate, prev.x_d_rate, t_s);
    let x_d_rate_next = ab2(f.x_d_rate, x_d_acc, prev.x_d_acc, t_s);
    // s_x(k+1) = a + b F_d, the force entering through the nominal base model (P9)
    let a = m.xd + s(t_s) * (s(1.5) * rest - s(0.5) * prev.ax) - x_d_rate_next
        + s(par.base.slope) * (x_next - x_d_next);
    let f_d = (s(par.base.proximity) * f.s_x - a) * s(nom.inv_b);

    // 4. force reference through the actuator's imitative filter, clamped (P14-P15)
    let (f_d_rate, f_d_acc) = {
        let r = fd_rate.update(f_d);
        let a = fd_acc.update(r);
        match par.force_feedforward {
            Feedforward::None => (s(0.0), s(0.0)),
            Feedforward::Rate => (r, s(0.0)),
            Feedforward::Full => (r, a),
        }
    };
    let ef = f.f_f - f_d;
    let edf = f.f_f_rate - f_d_rate;
    let f_f_acc = f_d_acc
        - par
            .force_filter
            .eval_predictive(ef, edf, force.a_prev - f_d_acc);
    force.advance(f_f_acc, t_s);
    let f_max = nom.f_max;
    (force.z, force.zd) = V::map2(force.z, force.zd, |z, zd| {
        if z.abs() > f_max {
            let z = z.clamp(-f_max, f_max);
            (z, if zd * z > 0.0 { 0.0 } else { zd })
        } else {
            (z, zd)
        }
    });
    let (f_f_next, f_f_rate_next) = (force.z, force.zd);

    // 5. actuator discrete sliding mode (P16-P17)
    let wa2 = nom.wa * nom.wa;
    let f_next = ab2(m.f, m.fd, prev.fd, t_s);
    let fdd_free = s(-wa2) * m.f - s(2.0 * nom.za * nom.wa) * m.fd;
    let a_f = m.fd + s(t_s) * (s(1.5) * fdd_free - s(0.5) * prev.fdd) - f_f_rate_next
        + s(par.actuator.slope) * (f_next - f_f_next);
    let u_raw = (s(par.actuator.proximity) * f.s_f - a_f) * s(nom.inv_u);
    let u = u_raw.map(|v| v.clamp(-nom.u_max, nom.u_max));

    *prev_slot = Some(Prev {
        xd: m.xd,
        ax: rest + m.f * s(nom.inv_m_b),
        x_d_rate: f.x_d_rate,
        x_d_acc,
        fd: m.fd,
        fdd: fdd_free + s(wa2) * u,
    });
    let sig = Sig {
        y_f: f.y_f,
        y_f_rate: f.y_f_rate,
        x_d: f.x_d,
        x_d_rate: f.x_d_rate,
        f_d,
        f_f: f.f_f,
        f_f_rate: f.f_f_rate,
        s_x: f.s_x,
        s_f: f.s_f,
        u_raw,
    };
    (u, sig)
}

/// [`Signals`] in lanes (the tip reference is step 1's, one for both lanes).
#[derive(Clone, Copy, Debug)]
struct Sig<V> {
    y_f: f64,
    y_f_rate: f64,
    x_d: V,
    x_d_rate: V,
    f_d: V,
    f_f: V,
    f_f_rate: V,
    s_x: V,
    s_f: V,
    u_raw: V,
}

impl Sig<f64> {
    #[inline(always)]
    fn signals(&self) -> Signals {
        self.lanes_signals(|v| v)
    }
}

impl Sig<L2> {
    fn lane(&self, l: usize) -> Signals {
        self.lanes_signals(|v| v.0[l])
    }
}

impl<V: Copy> Sig<V> {
    #[inline(always)]
    fn lanes_signals(&self, at: impl Fn(V) -> f64) -> Signals {
        Signals {
            y_f: self.y_f,
            y_f_rate: self.y_f_rate,
            x_d: at(self.x_d),
            x_d_rate: at(self.x_d_rate),
            f_d: at(self.f_d),
            f_f: at(self.f_f),
            f_f_rate: at(self.f_f_rate),
            s_x: at(self.s_x),
            s_f: at(self.s_f),
            u_raw: at(self.u_raw),
        }
    }
}

/// The smoothstep blend of the reference feed-forward at time `tk` over `ramp` seconds:
/// `s^2 (3 - 2 s)`, `s = min(tk / ramp, 1)`; 1 without a ramp. From `tk >= ramp` on it is 1
/// without the division: `tk / ramp >= 1` there (the division is monotone and `ramp / ramp` is
/// 1), so `s = 1` and `1 * 1 * (3 - 2) = 1` exactly, the bits of the formula.
#[inline]
fn feedforward_blend(tk: f64, ramp: f64) -> f64 {
    if ramp > 0.0 && tk < ramp {
        let s = (tk / ramp).min(1.0);
        s * s * (3.0 - 2.0 * s)
    } else {
        1.0
    }
}

/// What [`MmiController::front`] computes and the rest of the step reads.
#[derive(Clone, Copy, Debug)]
struct Front<V = f64> {
    y: V,
    yd: V,
    y_f: f64,
    y_f_rate: f64,
    x_d: V,
    x_d_rate: V,
    f_f: V,
    f_f_rate: V,
    s_x: V,
    s_f: V,
}

impl Controller for MmiController {
    fn name(&self) -> &'static str {
        "mmi"
    }
    fn box_clone(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }

    fn reset(&mut self) {
        let (tips, laws_id) = (self.tips.take(), self.laws_id);
        *self = Self::new(self.par.clone(), &self.nominal.clone(), self.t);
        self.tips = tips;
        self.laws_id = laws_id;
    }

    fn step(&mut self, k: usize, m: &Measurement, r: &Reference) -> f64 {
        let f = self.front::<true>(k, m, r);
        let (u, sig) = lanes_back(
            &self.par,
            &self.nom,
            self.t,
            &Meas::of(m),
            &f,
            [&mut self.xd_acc, &mut self.fd_rate, &mut self.fd_acc],
            &mut self.force,
            &mut self.prev,
        );
        self.sig = sig.signals();
        u
    }

    fn signals(&self) -> Signals {
        self.sig
    }

    fn reference_value(&self, t: f64) -> Option<f64> {
        (self.last_ref.0.to_bits() == t.to_bits()).then_some(self.last_ref.1)
    }

    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(self)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Two rows are the same only when every value has the same bits: in each of the four
    /// values, a NaN matches the same NaN, and a different value, the other zero or another
    /// NaN payload makes the rows differ.
    #[test]
    fn rows_are_the_same_only_bit_for_bit() {
        let set: [fn(&mut TipRow, f64); 4] = [
            |r, v| r.v_ref = v,
            |r, v| r.y_f = v,
            |r, v| r.y_f_rate = v,
            |r, v| r.y_f_acc = v,
        ];
        let base = TipRow {
            v_ref: 0.01,
            y_f: 0.02,
            y_f_rate: -1.5,
            y_f_acc: 3.5,
        };
        let nan2 = f64::from_bits(f64::NAN.to_bits() ^ 1);
        for (k, put) in set.iter().enumerate() {
            for (a, b, same) in [
                (f64::NAN, f64::NAN, true),
                (0.0, 0.0, true),
                (0.0, -0.0, false),
                (f64::NAN, nan2, false),
                (1.0, 1.0f64.next_up(), false),
            ] {
                let (mut x, mut y) = (base, base);
                put(&mut x, a);
                put(&mut y, b);
                assert_eq!(x.same_bits(&y), same, "value {k}: {a} {b}");
                assert_eq!(y.same_bits(&x), same, "value {k}: {b} {a}");
            }
        }
    }

    /// `experiments/paper.toml` and its rectangular reference (the tests' closed loops).
    pub(crate) fn paper_and_rectangle() -> (crate::config::Experiment, Reference) {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let r = exp
            .reference(crate::config::ReferenceKind::Rectangular)
            .unwrap();
        (exp, r)
    }

    /// The blend with its shortcut past the ramp gives the formula's bits at every sample
    /// time of a 10 s run at 1 ms and at the times next to the ramp's end, for several ramps.
    #[test]
    fn the_blends_shortcut_gives_the_formulas_bits() {
        let formula = |tk: f64, ramp: f64| {
            if ramp > 0.0 {
                let s = (tk / ramp).min(1.0);
                s * s * (3.0 - 2.0 * s)
            } else {
                1.0
            }
        };
        let mut short = 0;
        for ramp in [0.0, -1.0, 1e-3, 0.2, 0.2 + 1e-17, 0.1234567, 3.0, f64::NAN] {
            let mut times: Vec<f64> = (0..10_000).map(|k| k as f64 * 1e-3).collect();
            let mut r = ramp;
            for _ in 0..4 {
                r = f64::from_bits(r.to_bits().wrapping_sub(1));
            }
            for _ in 0..9 {
                times.push(r);
                r = f64::from_bits(r.to_bits() + 1);
            }
            for tk in times {
                assert_eq!(
                    feedforward_blend(tk, ramp).to_bits(),
                    formula(tk, ramp).to_bits(),
                    "tk {tk:e}, ramp {ramp:e}"
                );
                short += usize::from(ramp > 0.0 && tk >= ramp);
            }
        }
        assert!(short > 10_000, "{short}");
    }
    use crate::controller::Measurement;
    use crate::plant::rigid::RigidPlant;
    use crate::plant::Plant;

    fn signal_bits(s: &Signals) -> [u64; 10] {
        [
            s.y_f, s.y_f_rate, s.x_d, s.x_d_rate, s.f_d, s.f_f, s.f_f_rate, s.s_x, s.s_f, s.u_raw,
        ]
        .map(f64::to_bits)
    }

    /// `step_two` on a controller and its copy, fed two different plants' measurements, gives
    /// the commands and signals of each stepped alone, at every sample of a closed loop whose
    /// force filter clamps; it takes the lanes (`lanes_of`) wherever the two replay one track,
    /// and not for controllers of two constructions or without a track.
    #[test]
    fn step_two_gives_each_single_steps_bits() {
        let (exp, r) = paper_and_rectangle();
        let t = exp.sim.sample_period;
        let mut nominal = exp.plant.clone();
        nominal.f_max = 40.0;
        let tips = Arc::new(TipTracks::new(3000));
        let mut a = MmiController::new(exp.controller.mmi.clone(), &nominal, t);
        a.set_tip_tracks(Arc::clone(&tips));
        // the same laws and the same track, another construction
        let mut other = MmiController::new(exp.controller.mmi.clone(), &nominal, t);
        other.set_tip_tracks(Arc::clone(&tips));
        let mut plants = [0.0, 0.3].map(|dk| {
            let mut p = exp.plant.clone();
            p.k1 += dk;
            let mut pl = RigidPlant::new(p, t, 2);
            pl.reset(&exp.sim.initial);
            pl
        });
        let mut b = None;
        let (mut paired, mut clamped) = (0, 0);
        for k in 0..3000 {
            let m = plants
                .each_ref()
                .map(|p| Measurement::exact(k as f64 * t, &p.outputs()));
            let u = match b.as_mut() {
                None => {
                    let u = a.step(k, &m[0], &r);
                    other.step(k, &m[0], &r);
                    // the copy starts at sample 500, as a pulsed run's does
                    if k == 499 {
                        b = Some(a.clone());
                    }
                    [u, u]
                }
                Some(b) => {
                    assert!(MmiController::lanes_of(&a, &other, k).is_none());
                    let (mut a1, mut b1) = (a.clone(), b.clone());
                    let single = [a1.step(k, &m[0], &r), b1.step(k, &m[1], &r)];
                    paired += usize::from(MmiController::lanes_of(&a, b, k).is_some());
                    let two = MmiController::step_two(&mut a, b, k, &m[0], &m[1], &r);
                    assert_eq!(two.map(f64::to_bits), single.map(f64::to_bits), "k {k}");
                    for (c, c1) in [(&a, &a1), (&*b, &b1)] {
                        assert_eq!(signal_bits(&c.sig), signal_bits(&c1.sig), "k {k}");
                        assert_eq!(c.force.z.to_bits(), c1.force.z.to_bits(), "k {k}");
                        assert_eq!(c.force.zd.to_bits(), c1.force.zd.to_bits(), "k {k}");
                        clamped += usize::from(c.force.z.abs() == 40.0);
                    }
                    two
                }
            };
            plants[0].advance(u[0], 0.0);
            plants[1].advance(u[1], 0.0);
        }
        assert_eq!(paired, 2500, "every sample after the copy in lanes");
        assert!(Arc::ptr_eq(
            a.replay.as_ref().unwrap(),
            other.replay.as_ref().unwrap()
        ));
        assert!(clamped > 10, "the force filter clamps: {clamped}");
        assert_ne!(plants[0].outputs().x, plants[1].outputs().x);
    }

    /// `sliding_variables` on a copy gives the bits `step` records, at every sample of a
    /// closed-loop run, with no stage, the paper's three, and more stages than kept inline;
    /// and the copies allocate nothing for a valid configuration.
    #[test]
    fn sliding_variables_are_the_steps_bits() {
        let (exp, r) = paper_and_rectangle();
        let t = exp.sim.sample_period;
        for stages in [0, 3, INLINE_STAGES + 2] {
            let mut par = exp.controller.mmi.clone();
            par.prefilter_stages = stages;
            let mut c = MmiController::new(par, &exp.plant, t);
            assert_eq!(c.more_stages.len(), stages.saturating_sub(INLINE_STAGES));
            let mut plant = RigidPlant::new(exp.plant.clone(), t, 2);
            plant.reset(&exp.sim.initial);
            let mut moved = 0;
            for k in 0..3000 {
                let m = Measurement::exact(k as f64 * t, &plant.outputs());
                let (sx, sf) = c.clone().sliding_variables(k, &m, &r);
                let u = c.step(k, &m, &r);
                let sig = c.signals();
                assert_eq!(
                    (sx.to_bits(), sf.to_bits()),
                    (sig.s_x.to_bits(), sig.s_f.to_bits()),
                    "{stages} stages, sample {k}"
                );
                assert_eq!(c.reference_value(k as f64 * t), Some(r.value(k as f64 * t)));
                moved += usize::from(sig.s_x != 0.0 && sig.s_f != 0.0);
                plant.advance(u, 0.0);
            }
            assert!(moved > 2000, "{moved}");
        }
    }
}
