//! Neighbour search: a uniform cell grid builds the Verlet list of sphere pairs closer than
//! `r1 + r2 + skin`. The list is rebuilt only when some sphere has moved more than `skin/2`
//! since the last build (see [`super::world::World`]), so between rebuilds no contact can be missed.
//!
//! The output is sorted by `(i, j)` with `i < j`, independent of the number of threads: each thread
//! handles a contiguous range of `i` and the ranges are concatenated in order.

use super::Vec3;
use rayon::prelude::*;

/// Pairs `(i, j)`, `i < j`, of spheres of different bodies with `|xi − xj| < ri + rj + skin`.
pub fn build_pairs(pos: &[Vec3], radius: &[f64], body: &[u32], skin: f64) -> Vec<(u32, u32)> {
    let n = pos.len();
    if n < 2 {
        return Vec::new();
    }
    let mut lo = pos[0];
    let mut hi = pos[0];
    let mut rmax: f64 = 0.0;
    for (p, &r) in pos.iter().zip(radius) {
        lo = lo.inf(p);
        hi = hi.sup(p);
        rmax = rmax.max(r);
    }
    let extent = hi - lo;
    let mut cell = (2.0 * rmax + skin).max(f64::MIN_POSITIVE);
    // Cap the number of cells (a stray sphere far away must not allocate a huge grid).
    let max_cells = (8 * n).max(4096) as f64;
    let dims_for =
        |c: f64| -> [usize; 3] { [0, 1, 2].map(|k| ((extent[k] / c).floor() as usize + 1).max(1)) };
    let mut dims = dims_for(cell);
    while (dims[0] as f64) * (dims[1] as f64) * (dims[2] as f64) > max_cells {
        cell *= 1.5;
        dims = dims_for(cell);
    }
    let inv = 1.0 / cell;
    let cell_of = |p: &Vec3| -> [usize; 3] {
        [0, 1, 2].map(|k| (((p[k] - lo[k]) * inv) as usize).min(dims[k] - 1))
    };
    let ncell = dims[0] * dims[1] * dims[2];
    let flat = |c: [usize; 3]| (c[2] * dims[1] + c[1]) * dims[0] + c[0];
    // Counting sort of spheres into cells.
    let cells: Vec<[usize; 3]> = pos.iter().map(cell_of).collect();
    let mut start = vec![0u32; ncell + 1];
    for c in &cells {
        start[flat(*c) + 1] += 1;
    }
    for k in 0..ncell {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut sorted = vec![0u32; n];
    for (i, c) in cells.iter().enumerate() {
        let f = flat(*c);
        sorted[fill[f] as usize] = i as u32;
        fill[f] += 1;
    }
    let chunk = 1024;
    let per_chunk: Vec<Vec<(u32, u32)>> = (0..n.div_ceil(chunk))
        .into_par_iter()
        .map(|ci| {
            let mut out = Vec::new();
            let mut js: Vec<u32> = Vec::new();
            for i in ci * chunk..((ci + 1) * chunk).min(n) {
                js.clear();
                let c = cells[i];
                let (xi, ri, bi) = (pos[i], radius[i], body[i]);
                for dz in -1i64..=1 {
                    let z = c[2] as i64 + dz;
                    if z < 0 || z >= dims[2] as i64 {
                        continue;
                    }
                    for dy in -1i64..=1 {
                        let y = c[1] as i64 + dy;
                        if y < 0 || y >= dims[1] as i64 {
                            continue;
                        }
                        for dx in -1i64..=1 {
                            let x = c[0] as i64 + dx;
                            if x < 0 || x >= dims[0] as i64 {
                                continue;
                            }
                            let f = flat([x as usize, y as usize, z as usize]);
                            for &j in &sorted[start[f] as usize..start[f + 1] as usize] {
                                if j as usize <= i || body[j as usize] == bi {
                                    continue;
                                }
                                let cut = ri + radius[j as usize] + skin;
                                if (pos[j as usize] - xi).norm_squared() < cut * cut {
                                    js.push(j);
                                }
                            }
                        }
                    }
                }
                js.sort_unstable();
                out.extend(js.iter().map(|&j| (i as u32, j)));
            }
            out
        })
        .collect();
    let total = per_chunk.iter().map(Vec::len).sum();
    let mut pairs = Vec::with_capacity(total);
    for v in per_chunk {
        pairs.extend(v);
    }
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn matches_brute_force() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let n = 600;
        let pos: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.gen::<f64>(), rng.gen::<f64>(), rng.gen::<f64>() * 0.3))
            .collect();
        let radius: Vec<f64> = (0..n).map(|_| 0.01 + 0.03 * rng.gen::<f64>()).collect();
        let body: Vec<u32> = (0..n as u32).map(|i| i / 3).collect();
        let skin = 0.01;
        let got = build_pairs(&pos, &radius, &body, skin);
        let mut want = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let cut = radius[i] + radius[j] + skin;
                if body[i] != body[j] && (pos[i] - pos[j]).norm_squared() < cut * cut {
                    want.push((i as u32, j as u32));
                }
            }
        }
        assert_eq!(got, want);
    }
}
