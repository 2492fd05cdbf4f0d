//! The integration tests, compiled as one binary (as ripgrep does: one link instead of one per
//! file). Each module is one file of this folder; `util` holds what they share. Run one
//! module with `cargo test --release --test tests MODULE::`.
mod util;

mod analyze;
mod baselines;
mod closed_loop;
mod compare;
mod config;
mod controller;
mod criteria_one_pass;
mod determinism;
mod diverged;
mod exit_codes;
mod fe;
mod fe_cli;
mod kde_cli;
mod kde_robust;
mod layers;
mod merge_folders;
mod mpc;
mod out_dir;
mod report;
mod report_closed_loop;
mod report_page;
mod report_stability;
mod robust;
mod robust_paper;
mod robustness;
mod sensitivity;
mod sim_pair;
mod slurm;
mod snapshot;
mod stats;
mod sweep;
mod sweep_merge;
mod tip_track;
mod tune;
mod validation;
mod worst;
