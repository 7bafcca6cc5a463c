//! Spatial search. [`find_pairs`]: the neighbour search of the step, a dense uniform cell grid
//! of side ≥ 2 r_max + skin (counting sort, periodic axes wrapped), giving every pair of
//! particles closer than r_i + r_j + skin (a Verlet list). O(n) per rebuild; the list is
//! rebuilt when the largest displacement since the last build exceeds half the skin. Pairs come
//! out sorted by (i, j), so the list, and the results, do not depend on thread timing.
//! [`CellHash`]: a sparse hash of cubic cells for the searches off the hot path (particle–face
//! candidates, the scene builder's nearest particle). The neighbour search keeps its own dense
//! grid: it runs at every rebuild, needs an integer number of cells across periodic axes with
//! wrap-around neighbours, and its sorted output does not depend on the grid, so moving it onto
//! the hash would change its cost, not its results.

use nalgebra::Vector3;
use std::collections::BTreeMap;

/// Items in cubic cells of side `h`, keyed by the integer cell coordinates ⌊x/h⌋. The map is
/// ordered and each cell keeps its items in insertion order, so every search over it is
/// reproducible.
#[derive(Clone, Debug)]
pub struct CellHash<T> {
    h: f64,
    cells: BTreeMap<[i64; 3], Vec<T>>,
}

impl<T: Copy> CellHash<T> {
    /// An empty hash of cells of side `h` (m).
    pub fn new(h: f64) -> Self {
        CellHash {
            h,
            cells: BTreeMap::new(),
        }
    }

    /// The cell holding `p`.
    pub fn key(&self, p: &Vector3<f64>) -> [i64; 3] {
        [
            (p.x / self.h).floor() as i64,
            (p.y / self.h).floor() as i64,
            (p.z / self.h).floor() as i64,
        ]
    }

    /// Adds `item` to the cell holding `p`.
    pub fn insert(&mut self, p: &Vector3<f64>, item: T) {
        let k = self.key(p);
        self.cells.entry(k).or_default().push(item);
    }

    /// Adds `item` to every cell the box [lo, hi] touches.
    pub fn insert_box(&mut self, lo: &Vector3<f64>, hi: &Vector3<f64>, item: T) {
        let (a, b) = (self.key(lo), self.key(hi));
        for z in a[2]..=b[2] {
            for y in a[1]..=b[1] {
                for x in a[0]..=b[0] {
                    self.cells.entry([x, y, z]).or_default().push(item);
                }
            }
        }
    }

    /// The items of cell `k`, in insertion order (empty if none).
    pub fn cell(&self, k: [i64; 3]) -> &[T] {
        self.cells.get(&k).map_or(&[], Vec::as_slice)
    }
}

/// Periodic wrap of a branch vector: components along periodic axes (length > 0) are brought
/// to the minimum image.
#[inline]
pub fn min_image(mut d: Vector3<f64>, period: &Vector3<f64>) -> Vector3<f64> {
    for k in 0..3 {
        let l = period[k];
        // Within half a period already: round(d/l) = 0 (and skipping keeps −0.0 as it was).
        if l > 0.0 && d[k].abs() >= 0.5 * l {
            d[k] -= l * (d[k] / l).round();
        }
    }
    d
}

/// All pairs (i < j) with |x_j − x_i| < r_i + r_j + skin, excluding those for which
/// `exclude(i, j)` holds, sorted by (i, j). `period` has the box lengths of periodic axes
/// (0 for free ones), the box starting at `origin`.
#[allow(clippy::too_many_arguments)]
pub fn find_pairs(
    x: &[Vector3<f64>],
    r: &[f64],
    active: &[bool],
    skin: f64,
    dim: usize,
    period: &Vector3<f64>,
    origin: &Vector3<f64>,
    exclude: impl Fn(usize, usize) -> bool,
) -> Vec<(u32, u32)> {
    let n = x.len();
    let idx: Vec<usize> = (0..n).filter(|&i| active[i]).collect();
    if idx.len() < 2 {
        return Vec::new();
    }
    let r_max = idx.iter().map(|&i| r[i]).fold(0.0, f64::max);
    let mut cell = (2.0 * r_max + skin).max(1e-300);
    // Wrapped positions and bounds.
    let wrap = |p: Vector3<f64>| {
        let mut q = p;
        for k in 0..3 {
            let l = period[k];
            if l > 0.0 {
                q[k] = origin[k] + (p[k] - origin[k]).rem_euclid(l);
            }
        }
        q
    };
    let pos: Vec<Vector3<f64>> = idx.iter().map(|&i| wrap(x[i])).collect();
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in &pos {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    for k in 0..3 {
        if period[k] > 0.0 {
            lo[k] = origin[k];
            hi[k] = origin[k] + period[k];
        }
    }
    // Cell counts; periodic axes need an integer number of cells of side ≥ `cell`.
    let mut dims = [1usize; 3];
    loop {
        let mut total = 1usize;
        for k in 0..dim {
            let span = (hi[k] - lo[k]).max(0.0);
            dims[k] = if period[k] > 0.0 {
                ((period[k] / cell).floor() as usize).max(1)
            } else {
                ((span / cell).floor() as usize + 1).max(1)
            };
            total = total.saturating_mul(dims[k]);
        }
        if total <= 4 * idx.len() + 64 {
            break;
        }
        cell *= 1.5;
    }
    let side: Vec<f64> = (0..3)
        .map(|k| {
            if period[k] > 0.0 {
                period[k] / dims[k] as f64
            } else {
                cell
            }
        })
        .collect();
    let cell_of = |p: &Vector3<f64>| -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..dim {
            let f = ((p[k] - lo[k]) / side[k]).floor();
            c[k] = (f.max(0.0) as usize).min(dims[k] - 1);
        }
        c
    };
    let lin = |c: [usize; 3]| c[0] + dims[0] * (c[1] + dims[1] * c[2]);
    let ncell = dims[0] * dims[1] * dims[2];
    // Counting sort of particles into cells.
    let mut start = vec![0usize; ncell + 1];
    let cells: Vec<usize> = pos.iter().map(|p| lin(cell_of(p))).collect();
    for &c in &cells {
        start[c + 1] += 1;
    }
    for c in 0..ncell {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut order = vec![0usize; idx.len()];
    for (k, &c) in cells.iter().enumerate() {
        order[fill[c]] = k;
        fill[c] += 1;
    }
    let mut pairs = Vec::new();
    let range: [Vec<isize>; 3] = [0, 1, 2].map(|k| {
        if k < dim {
            if period[k] > 0.0 && dims[k] < 3 {
                // Fewer than three cells across a periodic axis: visit each once.
                (0..dims[k] as isize).collect()
            } else {
                vec![-1, 0, 1]
            }
        } else {
            vec![0]
        }
    });
    let mut seen: Vec<usize> = Vec::new();
    for (a, &ia) in idx.iter().enumerate() {
        let ca = cell_of(&pos[a]);
        seen.clear();
        for &dz in &range[2] {
            for &dy in &range[1] {
                for &dx in &range[0] {
                    let off = [dx, dy, dz];
                    let mut cb = [0usize; 3];
                    let mut ok = true;
                    for k in 0..3 {
                        let absolute = period[k] > 0.0 && k < dim && dims[k] < 3;
                        let raw = if absolute {
                            off[k]
                        } else {
                            ca[k] as isize + off[k]
                        };
                        let d = dims[k] as isize;
                        if period[k] > 0.0 {
                            cb[k] = raw.rem_euclid(d) as usize;
                        } else if raw < 0 || raw >= d {
                            ok = false;
                        } else {
                            cb[k] = raw as usize;
                        }
                    }
                    if !ok {
                        continue;
                    }
                    let c = lin(cb);
                    if seen.contains(&c) {
                        continue;
                    }
                    seen.push(c);
                    for &b in &order[start[c]..start[c + 1]] {
                        let ib = idx[b];
                        if ib <= ia {
                            continue;
                        }
                        let d = min_image(pos[b] - pos[a], period);
                        let reach = r[ia] + r[ib] + skin;
                        if d.norm_squared() < reach * reach && !exclude(ia, ib) {
                            pairs.push((ia as u32, ib as u32));
                        }
                    }
                }
            }
        }
    }
    pairs.sort_unstable();
    pairs
}
