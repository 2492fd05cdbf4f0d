//! Stability analysis of the closed loop. This module owns the robust-stability bounds of
//! Theorem 2 (P19-P20): the uncertainty box, the bounded sup/inf search, the sliding modules'
//! one-step maps at level A (each module alone, closed forms) and level B (the whole closed
//! loop, finite differences), the ultimate bound, the robustness margin and the worst case.
//! `docs/theorem2.md` derives every closed form used here.
pub mod falsify;
pub mod level_a;
pub mod level_b;
pub mod robust;
pub mod search;
pub mod theorem1;

pub use robust::{ModuleBound, ModuleBounds, ParamBox, RobustError, RobustReport};
