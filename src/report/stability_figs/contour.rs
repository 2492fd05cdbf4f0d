//! Marching squares: the iso-line of a gridded density that Figure 9 needs (plotters has
//! none), and the shoelace area of a polygon.
use super::*;

/// The iso-lines `z = level` of a grid by marching squares with linear interpolation along the
/// cell edges, joined into polylines. `z` is row-major `[ix][iy]` (index `ix * y.len() + iy`);
/// a node is inside when `z >= level`, and a non-finite node is outside. A closed loop repeats
/// its first point at the end; a line that leaves the grid stays open. A saddle cell is split by
/// the mean of its corners.
pub fn contour(
    x: &[f64],
    y: &[f64],
    z: &[f64],
    level: f64,
) -> Result<Vec<Vec<(f64, f64)>>, ReportError> {
    check_axis("contour x grid", x, 2)?;
    check_axis("contour y grid", y, 2)?;
    let (nx, ny) = (x.len(), y.len());
    if z.len() != nx * ny {
        return Err(invalid(
            "contour z length",
            format!("{} for {nx} x {ny}", z.len()),
            "must be x.len() * y.len()",
        ));
    }
    if !level.is_finite() {
        return Err(invalid(
            "contour level",
            level.to_string(),
            "must be finite",
        ));
    }
    let at = |ix: usize, iy: usize| z[ix * ny + iy];
    let inside = |v: f64| v.is_finite() && v >= level;
    // a crossing point is named by its grid edge, which two neighbouring cells share
    let v_edge = |ix: usize, iy: usize| 2 * (ix * ny + iy);
    let h_edge = |ix: usize, iy: usize| 2 * (ix * ny + iy) + 1;
    let cross = |p0: (f64, f64), z0: f64, p1: (f64, f64), z1: f64| {
        let t = if z0.is_finite() && z1.is_finite() && z1 != z0 {
            ((level - z0) / (z1 - z0)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        (p0.0 + t * (p1.0 - p0.0), p0.1 + t * (p1.1 - p0.1))
    };
    let mut points: HashMap<usize, (f64, f64)> = HashMap::new();
    let mut segments: Vec<(usize, usize)> = Vec::new();
    for ix in 0..nx - 1 {
        for iy in 0..ny - 1 {
            let (za, zb, zc, zd) = (
                at(ix, iy),
                at(ix + 1, iy),
                at(ix + 1, iy + 1),
                at(ix, iy + 1),
            );
            let code = usize::from(inside(za))
                | usize::from(inside(zb)) << 1
                | usize::from(inside(zc)) << 2
                | usize::from(inside(zd)) << 3;
            if code == 0 || code == 15 {
                continue;
            }
            let (pa, pb, pc, pd) = (
                (x[ix], y[iy]),
                (x[ix + 1], y[iy]),
                (x[ix + 1], y[iy + 1]),
                (x[ix], y[iy + 1]),
            );
            // edges 0: a-b, 1: b-c, 2: d-c, 3: a-d
            let ids = [
                h_edge(ix, iy),
                v_edge(ix + 1, iy),
                h_edge(ix, iy + 1),
                v_edge(ix, iy),
            ];
            let ends = [
                (pa, za, pb, zb),
                (pb, zb, pc, zc),
                (pd, zd, pc, zc),
                (pa, za, pd, zd),
            ];
            let crossed: Vec<usize> = (0..4)
                .filter(|&e| inside(ends[e].1) != inside(ends[e].3))
                .collect();
            for &e in &crossed {
                let (p0, z0, p1, z1) = ends[e];
                points
                    .entry(ids[e])
                    .or_insert_with(|| cross(p0, z0, p1, z1));
            }
            let pairs: Vec<(usize, usize)> = if crossed.len() == 2 {
                vec![(crossed[0], crossed[1])]
            } else {
                let centre_in = inside(0.25 * (za + zb + zc + zd));
                // code 5: a and c inside; code 10: b and d inside
                if (code == 5) == centre_in {
                    vec![(0, 1), (2, 3)]
                } else {
                    vec![(3, 0), (1, 2)]
                }
            };
            segments.extend(pairs.into_iter().map(|(p, q)| (ids[p], ids[q])));
        }
    }
    let mut adjacent: HashMap<usize, Vec<usize>> = HashMap::new();
    for (s, &(p, q)) in segments.iter().enumerate() {
        adjacent.entry(p).or_default().push(s);
        adjacent.entry(q).or_default().push(s);
    }
    let mut used = vec![false; segments.len()];
    let mut lines = Vec::new();
    let walk = |start: usize, used: &mut Vec<bool>| -> Vec<(f64, f64)> {
        let mut node = start;
        let mut out = vec![points[&node]];
        while let Some(&s) = adjacent[&node].iter().find(|&&s| !used[s]) {
            used[s] = true;
            let (p, q) = segments[s];
            node = if p == node { q } else { p };
            out.push(points[&node]);
        }
        out
    };
    // open lines first, from their ends, so that none is cut in two
    let mut ends: Vec<usize> = adjacent
        .iter()
        .filter(|(_, v)| v.len() == 1)
        .map(|(&k, _)| k)
        .collect();
    ends.sort_unstable();
    for e in ends {
        if adjacent[&e].iter().any(|&s| !used[s]) {
            lines.push(walk(e, &mut used));
        }
    }
    for s in 0..segments.len() {
        if !used[s] {
            lines.push(walk(segments[s].0, &mut used));
        }
    }
    Ok(lines)
}

/// The area enclosed by a polygon (shoelace formula, absolute value; the closing edge is implied).
pub fn polygon_area(p: &[(f64, f64)]) -> f64 {
    if p.len() < 3 {
        return 0.0;
    }
    let n = p.len();
    let twice: f64 = (0..n)
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % n]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum();
    0.5 * twice.abs()
}

// ---------------------------------------------------------------------------------------------
// Figure 9
