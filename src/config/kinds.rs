//! The names of the things an experiment chooses between: plants, controllers, references.
//! They live here, at the bottom of the crate, so that config, the domain modules and the
//! command line share one spelling. The `clap::ValueEnum` derive lets flags parse straight into
//! them; it is the only contact with clap below the command layer.
use serde::{Deserialize, Serialize};

/// Which plant to simulate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlantKind {
    /// The rigid three-module equivalent the controller is designed on.
    Rigid,
    /// The finite-element beam on its moving support (the virtual experiment).
    Fe,
}

impl PlantKind {
    /// The name as on the command line.
    pub fn as_str(&self) -> &'static str {
        match self {
            PlantKind::Rigid => "rigid",
            PlantKind::Fe => "fe",
        }
    }
}

/// Which controller to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// The multimodule imitative controller.
    Mmi,
    /// The PD baseline (cart from the tip reference).
    Pd,
    /// Zero-vibration input shaping of the tip reference, then PD.
    Zv,
    /// Zero-vibration-and-derivative input shaping, then PD.
    Zvd,
    /// LQR on the linearized rigid model with reference feed-forward.
    Lqr,
    /// Linear MPC with the command and force bounds as constraints.
    Mpc,
}

impl ControllerKind {
    /// The name as on the command line.
    pub fn as_str(&self) -> &'static str {
        match self {
            ControllerKind::Mmi => "mmi",
            ControllerKind::Pd => "pd",
            ControllerKind::Zv => "zv",
            ControllerKind::Zvd => "zvd",
            ControllerKind::Lqr => "lqr",
            ControllerKind::Mpc => "mpc",
        }
    }

    /// Every controller, MMI first.
    pub const ALL: [ControllerKind; 6] = [
        ControllerKind::Mmi,
        ControllerKind::Pd,
        ControllerKind::Zv,
        ControllerKind::Zvd,
        ControllerKind::Lqr,
        ControllerKind::Mpc,
    ];

    /// Does the controller have MMI's three modules (else its decisive verdict judges the tip
    /// and cart errors only)?
    pub fn has_modules(&self) -> bool {
        *self == ControllerKind::Mmi
    }
}

/// Which built-in reference to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceKind {
    /// `W0 sin(omega t)`.
    Harmonic,
    /// `W0 sgn(sin(omega t))`.
    Rectangular,
    /// The CSV table of `reference.file`.
    File,
}
