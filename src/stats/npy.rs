//! A reader for NumPy `.npy` files of float64 (little-endian), shape `(n,)` or `(n, k)`, C or
//! Fortran order. Written here because it is forty lines for the one dtype the workbench
//! reads, against a dependency tree for every dtype.
use std::path::Path;

/// A float64 array read from `.npy`: `rows x cols`, stored column by column.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyF64 {
    /// Number of rows (`n`).
    pub rows: usize,
    /// Number of columns (1 for shape `(n,)`).
    pub cols: usize,
    columns: Vec<Vec<f64>>,
}

impl NpyF64 {
    /// Column `j`.
    pub fn column(&self, j: usize) -> Option<&[f64]> {
        self.columns.get(j).map(|c| c.as_slice())
    }
}

/// Read `path`; the error says what is wrong with the file.
pub fn read_npy(path: &Path) -> Result<NpyF64, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    parse_npy(&bytes)
}

/// Parse the bytes of an `.npy` file.
pub fn parse_npy(b: &[u8]) -> Result<NpyF64, String> {
    if b.len() < 10 || &b[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (bad magic)".into());
    }
    let (hlen, start) = match b[6] {
        1 => (u16::from_le_bytes([b[8], b[9]]) as usize, 10),
        2 | 3 if b.len() >= 12 => (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12),
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let header = b
        .get(start..start + hlen)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or("truncated or non-text .npy header")?;
    let descr = dict_value(header, "descr").ok_or("no 'descr' in .npy header")?;
    let descr = quoted(descr).ok_or("bad 'descr' in .npy header")?;
    if !matches!(descr, "<f8" | "=f8") {
        return Err(format!(
            "dtype {descr} unsupported: need float64 little-endian ('<f8')"
        ));
    }
    let fortran = dict_value(header, "fortran_order").ok_or("no 'fortran_order' in .npy header")?;
    let fortran = fortran.starts_with("True");
    let shape = dict_value(header, "shape").ok_or("no 'shape' in .npy header")?;
    let inner = shape.trim().trim_start_matches('(');
    let inner = &inner[..inner.find(')').ok_or("bad shape in .npy header")?];
    let dims: Vec<usize> = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("bad shape ({inner})"))
        })
        .collect::<Result<_, _>>()?;
    let (rows, cols) = match dims.as_slice() {
        [n] => (*n, 1),
        [n, k] => (*n, *k),
        _ => return Err(format!("shape ({inner}) unsupported: need (n,) or (n, k)")),
    };
    let data = &b[start + hlen..];
    let count = rows.checked_mul(cols).ok_or("shape too large")?;
    let bytes = count.checked_mul(8).ok_or("shape too large")?;
    if data.len() < bytes {
        return Err(format!(
            "truncated data: {} bytes for {count} float64 values",
            data.len()
        ));
    }
    let at = |i: usize| f64::from_le_bytes(data[8 * i..8 * i + 8].try_into().expect("8 bytes"));
    let columns = (0..cols)
        .map(|j| {
            (0..rows)
                .map(|r| {
                    if fortran {
                        at(j * rows + r)
                    } else {
                        at(r * cols + j)
                    }
                })
                .collect()
        })
        .collect();
    Ok(NpyF64 {
        rows,
        cols,
        columns,
    })
}

/// The text after `'key':` in a Python dict literal, up to the end of the header.
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let i = header
        .find(&format!("'{key}'"))
        .or_else(|| header.find(&format!("\"{key}\"")))?;
    let rest = &header[i + key.len() + 2..];
    let c = rest.find(':')?;
    Some(rest[c + 1..].trim_start())
}

/// The leading quoted string of `s`, without its quotes.
fn quoted(s: &str) -> Option<&str> {
    let q = s.chars().next().filter(|c| *c == '\'' || *c == '"')?;
    let rest = &s[1..];
    Some(&rest[..rest.find(q)?])
}

/// Encode `rows x cols` values (row-major) as a version 1.0 `.npy` (for tests and tools).
pub fn encode_npy(values: &[f64], rows: usize, cols: Option<usize>) -> Vec<u8> {
    let shape = match cols {
        None => format!("({rows},)"),
        Some(k) => format!("({rows}, {k})"),
    };
    let mut h = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(h.as_bytes());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roundtrip_2d_and_1d() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let a = parse_npy(&encode_npy(&v, 3, Some(2))).unwrap();
        assert_eq!((a.rows, a.cols), (3, 2));
        assert_eq!(a.column(1).unwrap(), &[2.0, 4.0, 6.0]);
        let b = parse_npy(&encode_npy(&v, 6, None)).unwrap();
        assert_eq!(b.column(0).unwrap(), &v);
    }

    #[test]
    fn rejects_other_dtypes_and_truncation() {
        let mut f = encode_npy(&[1.0, 2.0], 2, None);
        let mut g = f.clone();
        let i = g.windows(3).position(|w| w == b"<f8").unwrap();
        g[i + 2] = b'4';
        assert!(parse_npy(&g).unwrap_err().contains("<f4"));
        f.truncate(f.len() - 3);
        assert!(parse_npy(&f).unwrap_err().contains("truncated"));
        assert!(parse_npy(b"hello world").is_err());
    }
}
