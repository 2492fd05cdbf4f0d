//! # mmi-workbench
//!
//! Statistical stability analysis of the multimodule imitative (MMI) tracking controller of a
//! flexible cantilever beam on a moving support driven by a saturated second-order actuator.
//!
//! The data path, in a few lines:
//!
//! ```text
//! experiment (config) -> plant (rigid | fe) + controller (mmi | pd | ...) -> sim (one run)
//!     -> montecarlo (many runs) -> stats (histograms, KDEs) -> stability (Theorems 1, 2)
//!     -> report (figures, HTML, JSON)
//! ```
//!
//! Every module opens with what it owns; `docs/reconstruction.md` lists the paper's equations
//! (P1)-(P21) as implemented here.
#![deny(missing_docs)]

pub mod cli;
pub mod commands;
pub mod config;
pub mod controller;
pub mod error;
pub mod io;
pub mod montecarlo;
pub mod plant;
pub mod report;
pub mod sim;
pub mod stability;
pub mod stats;
