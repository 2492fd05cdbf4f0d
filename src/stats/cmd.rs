//! `mmi kde`.

/// `mmi kde` (placeholder until the engine lands).
pub fn run_kde(_args: &crate::cli::KdeArgs) -> anyhow::Result<()> {
    anyhow::bail!("mmi kde: the statistics engine is not built yet")
}
