//! `mmi simulate`: one run from an experiment file to a folder of results.

/// `mmi simulate`.
pub fn run_simulate(_args: &crate::cli::SimulateArgs, _quiet: bool) -> anyhow::Result<()> {
    anyhow::bail!("not yet")
}
