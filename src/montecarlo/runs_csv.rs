//! `runs.csv`: one row per run (index, seed, the drawn parameters, then
//! [`RUNS_CSV_COLUMNS`]), written by check, compare and sensitivity alike.
use super::runner::RunRecord;
pub use crate::config::sensitivity::RUNS_CSV_COLUMNS;
use crate::io::FsContext as _;
use crate::montecarlo::{McError, McResult};
use crate::sim::run::RunContext;
use std::path::Path;

/// Write `runs.csv`, row by row through a buffered file beside it, renamed into place at the
/// end (the table is never held in memory whole).
pub fn write_runs_csv(path: &Path, ctx: &RunContext, records: &[RunRecord]) -> McResult<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(d) = dir {
        std::fs::create_dir_all(d).fs_context(|| format!("creating {}", d.display()))?;
    }
    let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let file = std::fs::File::create(&tmp).fs_context(|| format!("creating {}", tmp.display()))?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(file));
    let mut head: Vec<String> = vec!["index".into(), "seed".into()];
    head.extend(ctx.exp.uncertainty.items.iter().map(|i| i.name.clone()));
    for h in RUNS_CSV_COLUMNS {
        head.push(h.to_string());
    }
    w.write_record(&head)?;
    let o = |v: Option<f64>| v.map_or(String::new(), |x| x.to_string());
    for r in records {
        let mut row: Vec<String> = vec![r.index.to_string(), r.seed.to_string()];
        row.extend(r.values.iter().map(|v| v.to_string()));
        row.extend([
            r.stop.clone(),
            o(r.diverged_at_s),
            o(r.tip_rms_error_m),
            o(r.tip_max_error_m),
            o(r.residual_vibration_m),
            o(r.settling_time_s),
            o(r.overshoot_fraction),
            o(r.peak_command_n),
            r.saturated_fraction.to_string(),
            o(r.chatter_hz),
            o(r.chatter_amplitude_n),
            r.decay_ratio_max[0].to_string(),
            r.decay_ratio_max[1].to_string(),
            r.decay_ratio_max[2].to_string(),
            r.decay_pass[0].to_string(),
            r.decay_pass[1].to_string(),
            r.decay_pass[2].to_string(),
            r.saturation_pass.to_string(),
            r.paper_pass.to_string(),
            r.theorem1.to_string(),
            r.ground_truth.to_string(),
            r.robustness.to_string(),
        ]);
        w.write_record(&row)?;
    }
    let buf = w
        .into_inner()
        .map_err(|e| McError::Failed(format!("{}: {e}", tmp.display())))?;
    let file = buf
        .into_inner()
        .map_err(|e| McError::Failed(format!("{}: {e}", tmp.display())))?;
    file.sync_all()
        .fs_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).fs_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
