//! From an experiment to runs: the [`RunContext`] builds plants (rigid, or FE with the mode
//! count chosen once on the nominal beam) and controllers, calibrates the gauges when asked.
use crate::config::{ControllerKind, Experiment, PlantKind, TipSource};
use crate::controller::lqr::LqrController;
use crate::controller::mmi::MmiController;
use crate::controller::mpc::MpcController;
use crate::controller::pd::PdController;
use crate::controller::shaper::{ShapedPd, ShaperKind};
use crate::controller::{Controller, Reference};
use crate::plant::fe::{calibrate_gauges_with, FeModel, FePlant, GaugeCalibration};
use crate::plant::rigid::RigidPlant;
use crate::plant::{PhysicalParams, Plant};
use crate::sim::metrics::{self, Metrics};
use crate::sim::SimError;
use crate::sim::{simulate, Pulse, SimSetup, Trace};

/// Stations recorded along the beam by default (m from the clamp, as fractions of the length).
pub const STATION_FRACTIONS: [f64; 5] = [0.2, 0.4, 0.6, 0.8, 1.0];

/// What every run of an experiment shares: the nominal FE model, the mode count, the gauge
/// calibration.
#[derive(Clone, Debug)]
pub struct RunContext {
    /// The experiment.
    pub exp: Experiment,
    /// The FE model of the nominal beam.
    pub fe_model: FeModel,
    /// Modes kept (chosen by convergence when `fe.modes = 0`).
    pub modes: usize,
    /// First natural frequency of the nominal FE beam, Hz.
    pub first_mode_hz: f64,
    /// Gauge calibration on the nominal FE beam (when the tip is estimated from the gauges, or
    /// asked for).
    pub gauges: Option<GaugeCalibration>,
    /// The baselines designed once on the nominal model (cloned for every run).
    pub baselines: Baselines,
}

/// The baseline controllers whose design costs something (Riccati, QP set-up), designed once
/// per experiment on the nominal model and cloned for each run.
#[derive(Clone, Debug)]
pub struct Baselines {
    /// ZV-shaped PD.
    pub zv: ShapedPd,
    /// ZVD-shaped PD.
    pub zvd: ShapedPd,
    /// LQR.
    pub lqr: LqrController,
    /// MPC.
    pub mpc: MpcController,
}

impl Baselines {
    /// Design every baseline on the experiment's nominal plant.
    pub fn design(exp: &Experiment) -> Result<Self, SimError> {
        let (c, p, t) = (&exp.controller, &exp.plant, exp.sim.sample_period);
        // `[controller.zv]` / `[controller.zvd]` replace `pd` and `shaper` for that shaper
        let shaped = |own: Option<crate::controller::shaper::ShapedParams>| {
            own.map_or((c.shaper, c.pd), |s| s.split())
        };
        let (zv_shaper, zv_pd) = shaped(c.zv);
        let (zvd_shaper, zvd_pd) = shaped(c.zvd);
        Ok(Self {
            zv: ShapedPd::new(ShaperKind::Zv, &zv_shaper, zv_pd, p, t).map_err(|source| {
                SimError::Controller {
                    step: "designing the ZV shaper",
                    source,
                }
            })?,
            zvd: ShapedPd::new(ShaperKind::Zvd, &zvd_shaper, zvd_pd, p, t).map_err(|source| {
                SimError::Controller {
                    step: "designing the ZVD shaper",
                    source,
                }
            })?,
            lqr: LqrController::new(&c.lqr, p, t).map_err(|source| SimError::Controller {
                step: "designing the LQR",
                source,
            })?,
            mpc: MpcController::new(&c.mpc, p, t).map_err(|source| SimError::Controller {
                step: "setting up the MPC",
                source,
            })?,
        })
    }
}

impl RunContext {
    /// Build the context; `calibrate` forces the gauge calibration even when the controller is
    /// fed the true tip deflection.
    pub fn new(exp: &Experiment, calibrate: bool) -> Result<Self, SimError> {
        let fe_model = FeModel::build(&exp.plant, &exp.fe).map_err(|source| SimError::Fe {
            step: "building the FE beam",
            source,
        })?;
        let modes = if exp.fe.modes == 0 {
            crate::plant::fe::choose_modes(
                &fe_model,
                exp.fe.mode_tolerance,
                exp.sim.sample_period,
                exp.sim.substeps,
            )
            .map_err(|source| SimError::Fe {
                step: "choosing the FE mode count",
                source,
            })?
            .chosen
        } else {
            exp.fe.modes
        };
        let first_mode_hz = fe_model.frequencies_hz()[0];
        let gauges = if calibrate || exp.sensors.tip == TipSource::Gauges {
            Some(
                calibrate_gauges_with(
                    &fe_model,
                    modes,
                    exp.sim.sample_period,
                    exp.sim.substeps,
                    exp.seed,
                )
                .map_err(|source| SimError::Fe {
                    step: "calibrating the strain gauges",
                    source,
                })?,
            )
        } else {
            None
        };
        Ok(Self {
            exp: exp.clone(),
            fe_model,
            modes,
            first_mode_hz,
            gauges,
            baselines: Baselines::design(exp)?,
        })
    }

    /// A plant of `kind` with the actual parameters `actual` (the nominal FE model is reused
    /// when `actual` is the nominal set; any other set builds its kept modes by
    /// [`FeModel::build_lowest_near`] from the nominal model).
    pub fn plant(
        &self,
        kind: PlantKind,
        actual: &PhysicalParams,
    ) -> Result<Box<dyn Plant>, SimError> {
        let e = &self.exp;
        let mut plant: Box<dyn Plant> = match kind {
            PlantKind::Rigid => Box::new(RigidPlant::new(
                actual.clone(),
                e.sim.sample_period,
                e.sim.rigid_substeps.unwrap_or(e.sim.substeps),
            )),
            PlantKind::Fe => {
                let built;
                let model = if actual == &e.plant {
                    &self.fe_model
                } else {
                    // the kept modes only, by subspace iteration started from the nominal
                    // beam's modes (a few iterations instead of the dense eigenproblem)
                    built = FeModel::build_lowest_near(actual, &e.fe, self.modes, &self.fe_model)
                        .map_err(|source| SimError::Fe {
                        step: "building the FE beam of a draw",
                        source,
                    })?;
                    &built
                };
                Box::new(FePlant::from_model(
                    model,
                    self.modes,
                    e.sim.sample_period,
                    e.sim.substeps,
                )?)
            }
        };
        plant.reset(&e.sim.initial);
        Ok(plant)
    }

    /// A controller of `kind` on the nominal model, reset.
    pub fn controller(&self, kind: ControllerKind) -> Box<dyn Controller> {
        let e = &self.exp;
        let mut c: Box<dyn Controller> = match kind {
            ControllerKind::Mmi => Box::new(MmiController::new(
                e.controller.mmi.clone(),
                &e.plant,
                e.sim.sample_period,
            )),
            ControllerKind::Pd => Box::new(PdController::new(
                e.controller.pd,
                e.plant.u_max,
                e.sim.sample_period,
            )),
            ControllerKind::Zv => Box::new(self.baselines.zv.clone()),
            ControllerKind::Zvd => Box::new(self.baselines.zvd.clone()),
            ControllerKind::Lqr => Box::new(self.baselines.lqr.clone()),
            ControllerKind::Mpc => Box::new(self.baselines.mpc.clone()),
        };
        c.reset();
        c
    }

    /// The simulation setup of a run.
    pub fn setup(&self, reference: Reference, pulses: Vec<Pulse>, noise_seed: u64) -> SimSetup {
        let e = &self.exp;
        SimSetup {
            sample_period: e.sim.sample_period,
            n_samples: e.n_samples(),
            reference,
            sensors: e.sensors,
            gauge_coeffs: self.gauges.as_ref().map(|g| g.coeffs),
            stations: STATION_FRACTIONS
                .iter()
                .map(|f| f * e.plant.length)
                .collect(),
            pulses,
            divergence_bound: e.sim.divergence_bound_m,
            noise_seed,
        }
    }

    /// Run one closed loop and compute its metrics.
    pub fn run(
        &self,
        plant: PlantKind,
        controller: ControllerKind,
        actual: &PhysicalParams,
        setup: &SimSetup,
    ) -> Result<(Trace, Metrics), SimError> {
        let mut p = self.plant(plant, actual)?;
        let mut c = self.controller(controller);
        let trace = simulate(p.as_mut(), c.as_mut(), setup);
        let m = metrics::compute(
            &trace,
            &setup.reference,
            &self.exp.metrics,
            self.first_mode_hz,
            self.exp.plant.u_max,
        );
        Ok((trace, m))
    }
}
