//! Figures (plotters, generic over the drawing backend, PNG and SVG), the HTML index and the
//! JSON summaries. The report layer only reads result types.

pub mod timeseries {
    //! placeholder
    /// placeholder
    pub fn write_timeseries(_p: &std::path::Path, _t: &crate::sim::Trace) -> anyhow::Result<()> {
        Ok(())
    }
}

/// placeholder
pub fn single_run_figures(
    _out: &std::path::Path,
    _t: &crate::sim::Trace,
    _e: &crate::config::Experiment,
    _g: Option<&crate::plant::fe::GaugeCalibration>,
) -> anyhow::Result<()> {
    Ok(())
}
