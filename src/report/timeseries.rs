//! `timeseries.csv` of one run: one row per controller sample, the references, the plant, the
//! forces and command, the tip deflection and its estimates, and every module's error and rate
//! (SPEC section 3), written atomically.
use super::ReportError;
use crate::sim::Trace;
use std::io::Write;
use std::path::Path;

/// The columns, in order.
pub const COLUMNS: [&str; 29] = [
    "t",
    "y_d",
    "y_f",
    "y_f_rate",
    "x_d",
    "x_d_rate",
    "y",
    "yd",
    "x",
    "xd",
    "f",
    "fd",
    "f_d",
    "f_f",
    "f_f_rate",
    "u",
    "u_raw",
    "w",
    "w_meas",
    "w_gauge",
    "e_output",
    "de_output",
    "e_base",
    "de_base",
    "e_actuator",
    "de_actuator",
    "s_x",
    "s_f",
    "f_ext",
];

/// Write the CSV of `trace` to any writer (tests render into memory). Non-finite values are
/// written as `NaN`, `inf` or `-inf`.
pub fn write_timeseries<W: Write>(out: W, trace: &Trace) -> Result<(), ReportError> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(COLUMNS)?;
    let mut row: Vec<String> = Vec::with_capacity(COLUMNS.len());
    for s in &trace.samples {
        let [(ey, dey), (ex, dex), (ef, def)] = s.module_errors();
        let vals = [
            s.t, s.y_d, s.y_f, s.y_f_rate, s.x_d, s.x_d_rate, s.y, s.yd, s.x, s.xd, s.f, s.fd,
            s.f_d, s.f_f, s.f_f_rate, s.u, s.u_raw, s.w, s.w_meas, s.w_gauge, ey, dey, ex, dex, ef,
            def, s.s_x, s.s_f, s.f_ext,
        ];
        row.clear();
        // `{}` of an f64 is the shortest string that reads back to the same value
        row.extend(vals.iter().map(|v| v.to_string()));
        w.write_record(&row)?;
    }
    w.flush().map_err(csv::Error::from)?;
    Ok(())
}

/// Write `path` (usually `DIR/timeseries.csv`) atomically.
pub fn write_timeseries_csv(path: &Path, trace: &Trace) -> Result<(), ReportError> {
    let mut buf = Vec::with_capacity(trace.samples.len() * COLUMNS.len() * 12);
    write_timeseries(&mut buf, trace)?;
    crate::io::write_atomic(path, &buf).map_err(|cause| ReportError::Io {
        path: path.to_path_buf(),
        cause,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Sample, StopReason};

    #[test]
    fn header_rows_and_round_trip() {
        let samples: Vec<Sample> = (0..3)
            .map(|k| Sample {
                t: k as f64 * 1e-3,
                y: 0.1 + k as f64,
                y_f: 0.05,
                yd: 2.0,
                y_f_rate: 0.5,
                w_gauge: f64::NAN,
                ..Default::default()
            })
            .collect();
        let tr = Trace {
            sample_period: 1e-3,
            samples,
            stations: vec![],
            stations_w: vec![],
            stop: StopReason::Horizon,
        };
        let mut buf = Vec::new();
        write_timeseries(&mut buf, &tr).unwrap();
        let mut r = csv::Reader::from_reader(buf.as_slice());
        let head: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(head, COLUMNS);
        let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
        assert_eq!(rows.len(), 3);
        let col = |name: &str| COLUMNS.iter().position(|c| *c == name).unwrap();
        let v = |row: &csv::StringRecord, name: &str| row[col(name)].parse::<f64>().unwrap();
        assert_eq!(v(&rows[2], "y"), 2.1);
        assert!((v(&rows[1], "e_output") - (1.1 - 0.05)).abs() < 1e-15);
        assert_eq!(v(&rows[0], "de_output"), 1.5);
        assert!(v(&rows[0], "w_gauge").is_nan());
    }
}
