//! Zero-padded linear convolution by FFT (realfft for the real axis, rustfft for the other),
//! returning the full extended output so that boundary reflection can fold it back.
use rayon::prelude::*;
use realfft::RealFftPlanner;
use rustfft::num_complex::Complex;
use rustfft::FftPlanner;

/// Smallest even `m >= n` whose only prime factors are 2, 3 and 5 (fast mixed-radix sizes).
pub(crate) fn good_size(n: usize) -> usize {
    let mut m = n.max(2);
    loop {
        if m % 2 == 0 {
            let mut k = m;
            for p in [2, 3, 5] {
                while k % p == 0 {
                    k /= p;
                }
            }
            if k == 1 {
                return m;
            }
        }
        m += 1;
    }
}

/// `y[p + r] = sum_m c[m] k[p - m + r]` for `p` in `-r..m + r`: the convolution of `c`
/// (length `m`) with the kernel `k` (length `2 r + 1`, centred), including the `r` nodes
/// beyond each end.
pub(crate) fn convolve1(c: &[f64], k: &[f64], r: usize) -> Vec<f64> {
    let m = c.len();
    debug_assert_eq!(k.len(), 2 * r + 1);
    let l = good_size(m + 2 * r + 1);
    let mut planner = RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(l);
    let inv = planner.plan_fft_inverse(l);
    let mut a = vec![0.0; l];
    a[..m].copy_from_slice(c);
    let mut b = vec![0.0; l];
    for (d, &v) in k.iter().enumerate() {
        let off = d as isize - r as isize;
        b[off.rem_euclid(l as isize) as usize] = v;
    }
    let mut sa = fwd.make_output_vec();
    let mut sb = fwd.make_output_vec();
    // Lengths match the plan, so these cannot fail.
    fwd.process(&mut a, &mut sa).expect("fft length");
    fwd.process(&mut b, &mut sb).expect("fft length");
    let scale = 1.0 / l as f64;
    for (x, y) in sa.iter_mut().zip(&sb) {
        *x *= *y * scale;
    }
    sa[0].im = 0.0;
    let last = sa.len() - 1;
    sa[last].im = 0.0;
    inv.process(&mut sa, &mut a).expect("fft length");
    (0..m + 2 * r)
        .map(|q| a[(q as isize - r as isize).rem_euclid(l as isize) as usize])
        .collect()
}

/// 2-D version of [`convolve1`]: `c` is `mx x my` row-major (x slow), `k` is
/// `(2 rx + 1) x (2 ry + 1)`; the result is `(mx + 2 rx) x (my + 2 ry)`.
pub(crate) fn convolve2(
    c: &[f64],
    mx: usize,
    my: usize,
    k: &[f64],
    rx: usize,
    ry: usize,
) -> Vec<f64> {
    let lx = good_size(mx + 2 * rx + 1);
    let ly = good_size(my + 2 * ry + 1);
    let mut a = vec![0.0; lx * ly];
    for i in 0..mx {
        a[i * ly..i * ly + my].copy_from_slice(&c[i * my..(i + 1) * my]);
    }
    let kx = 2 * rx + 1;
    let ky = 2 * ry + 1;
    let mut b = vec![0.0; lx * ly];
    for dx in 0..kx {
        let ix = (dx as isize - rx as isize).rem_euclid(lx as isize) as usize;
        for dy in 0..ky {
            let iy = (dy as isize - ry as isize).rem_euclid(ly as isize) as usize;
            b[ix * ly + iy] = k[dx * ky + dy];
        }
    }
    let plan = Plan2::new(lx, ly);
    let sa = plan.forward(a);
    let sb = plan.forward(b);
    let scale = 1.0 / (lx * ly) as f64;
    let prod: Vec<Complex<f64>> = sa.par_iter().zip(&sb).map(|(x, y)| x * y * scale).collect();
    let out = plan.inverse(prod);
    let (ox, oy) = (mx + 2 * rx, my + 2 * ry);
    let mut y = vec![0.0; ox * oy];
    y.par_chunks_mut(oy).enumerate().for_each(|(p, row)| {
        let ix = (p as isize - rx as isize).rem_euclid(lx as isize) as usize;
        for (q, v) in row.iter_mut().enumerate() {
            let iy = (q as isize - ry as isize).rem_euclid(ly as isize) as usize;
            *v = out[ix * ly + iy];
        }
    });
    y
}

struct Plan2 {
    lx: usize,
    ly: usize,
    cy: usize,
    r2c: std::sync::Arc<dyn realfft::RealToComplex<f64>>,
    c2r: std::sync::Arc<dyn realfft::ComplexToReal<f64>>,
    fx: std::sync::Arc<dyn rustfft::Fft<f64>>,
    ix: std::sync::Arc<dyn rustfft::Fft<f64>>,
}

impl Plan2 {
    fn new(lx: usize, ly: usize) -> Self {
        let mut rp = RealFftPlanner::<f64>::new();
        let mut cp = FftPlanner::<f64>::new();
        Plan2 {
            lx,
            ly,
            cy: ly / 2 + 1,
            r2c: rp.plan_fft_forward(ly),
            c2r: rp.plan_fft_inverse(ly),
            fx: cp.plan_fft_forward(lx),
            ix: cp.plan_fft_inverse(lx),
        }
    }

    /// Real `lx x ly` (x slow) to its spectrum, stored transposed: `cy` rows of `lx`.
    fn forward(&self, mut a: Vec<f64>) -> Vec<Complex<f64>> {
        let (lx, ly, cy) = (self.lx, self.ly, self.cy);
        let mut rows = vec![Complex::new(0.0, 0.0); lx * cy];
        a.par_chunks_mut(ly)
            .zip(rows.par_chunks_mut(cy))
            .for_each_init(
                || self.r2c.make_scratch_vec(),
                |s, (inp, out)| {
                    self.r2c
                        .process_with_scratch(inp, out, s)
                        .expect("fft length");
                },
            );
        let mut t = transpose(&rows, lx, cy);
        t.par_chunks_mut(lx).for_each_init(
            || vec![Complex::new(0.0, 0.0); self.fx.get_inplace_scratch_len()],
            |s, row| self.fx.process_with_scratch(row, s),
        );
        t
    }

    fn inverse(&self, mut t: Vec<Complex<f64>>) -> Vec<f64> {
        let (lx, ly, cy) = (self.lx, self.ly, self.cy);
        t.par_chunks_mut(lx).for_each_init(
            || vec![Complex::new(0.0, 0.0); self.ix.get_inplace_scratch_len()],
            |s, row| self.ix.process_with_scratch(row, s),
        );
        let mut rows = transpose(&t, cy, lx);
        let mut a = vec![0.0; lx * ly];
        rows.par_chunks_mut(cy)
            .zip(a.par_chunks_mut(ly))
            .for_each_init(
                || self.c2r.make_scratch_vec(),
                |s, (inp, out)| {
                    // The input is the spectrum of a real array up to rounding; the real
                    // transform wants exactly zero imaginary parts at DC and Nyquist.
                    inp[0].im = 0.0;
                    inp[cy - 1].im = 0.0;
                    self.c2r
                        .process_with_scratch(inp, out, s)
                        .expect("fft length");
                },
            );
        a
    }
}

/// Transpose an `r x c` row-major matrix, in blocks for cache locality.
fn transpose<T: Copy + Send + Sync>(m: &[T], r: usize, c: usize) -> Vec<T> {
    const B: usize = 32;
    let Some(&first) = m.first() else {
        return Vec::new();
    };
    let mut out = vec![first; r * c];
    for i0 in (0..r).step_by(B) {
        for j0 in (0..c).step_by(B) {
            for i in i0..(i0 + B).min(r) {
                for j in j0..(j0 + B).min(c) {
                    out[j * r + i] = m[i * c + j];
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convolve1_matches_direct() {
        let c = [1.0, 2.0, 0.0, -1.0, 3.0];
        let k = [0.5, 1.0, 0.25];
        let y = convolve1(&c, &k, 1);
        for p in -1..6isize {
            let mut s = 0.0;
            for (m, cm) in c.iter().enumerate() {
                let d = p - m as isize + 1;
                if (0..3).contains(&d) {
                    s += cm * k[d as usize];
                }
            }
            assert!((y[(p + 1) as usize] - s).abs() < 1e-12, "{p}");
        }
    }

    #[test]
    fn convolve2_matches_direct() {
        let (mx, my, rx, ry) = (4, 3, 1, 2);
        let c: Vec<f64> = (0..mx * my).map(|i| (i as f64 * 0.7).sin()).collect();
        let k: Vec<f64> = (0..(2 * rx + 1) * (2 * ry + 1))
            .map(|i| (i as f64 * 1.3).cos())
            .collect();
        let y = convolve2(&c, mx, my, &k, rx, ry);
        let (ox, oy) = (mx + 2 * rx, my + 2 * ry);
        for p in 0..ox {
            for q in 0..oy {
                let mut s = 0.0;
                for i in 0..mx {
                    for j in 0..my {
                        let dx = p as isize - i as isize;
                        let dy = q as isize - j as isize;
                        if (0..=2 * rx as isize).contains(&dx)
                            && (0..=2 * ry as isize).contains(&dy)
                        {
                            s += c[i * my + j] * k[dx as usize * (2 * ry + 1) + dy as usize];
                        }
                    }
                }
                assert!((y[p * oy + q] - s).abs() < 1e-12);
            }
        }
    }
}
