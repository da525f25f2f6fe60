//! Uniform cell grid for all-pairs-within-a-cutoff searches (contacts, RDF) in O(N).
//!
//! Particles are sorted into cells by a counting sort (compressed rows, no hashing, so the
//! visiting order is deterministic). The grid spans the bounding box of the finite points
//! rather than the simulation box, so particles that left the box (or a wrong box size)
//! cannot index out of range; indices are clamped to the grid, which keeps every pair
//! within the cutoff in the same or adjacent cells (clamping never increases an index
//! difference). Points with a non-finite coordinate are left out: they have no neighbours.

use crate::physics::Vec3;

/// Upper bound on the number of cells, per point, so a sparse cloud in a huge box (or one
/// stray particle far away) cannot allocate an enormous empty grid.
const MAX_CELLS_PER_POINT: usize = 4;

pub(crate) struct CellGrid {
    dims: [usize; 3],
    /// Neighbour-cell offsets to visit from each cell (see [`half_stencil`]).
    stencil: Vec<[isize; 3]>,
    /// `start[c]..start[c+1]` indexes `order`/`pos` for cell `c`.
    start: Vec<usize>,
    /// Original particle index of each sorted slot.
    order: Vec<usize>,
    /// Positions in sorted order, contiguous for cache locality.
    pos: Vec<[f64; 3]>,
    cutoff: f64,
}

impl CellGrid {
    /// Grid for pairs closer than `cutoff`, with cells of side about `cutoff / reach`
    /// (smaller cells and a wider stencil test fewer far-away candidates).
    pub(crate) fn new(points: &[Vec3], cutoff: f64, reach: usize) -> Self {
        let finite: Vec<usize> = (0..points.len())
            .filter(|&i| points[i].iter().all(|c| c.is_finite()))
            .collect();
        if !(cutoff.is_finite() && cutoff > 0.0) || finite.is_empty() {
            return Self::fill(points, &[], [0.0; 3], [0.0; 3], [1; 3], [0; 3], 0.0);
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for &i in &finite {
            for k in 0..3 {
                lo[k] = lo[k].min(points[i][k]);
                hi[k] = hi[k].max(points[i][k]);
            }
        }
        let extent: [f64; 3] = std::array::from_fn(|k| hi[k] - lo[k]);
        let max_cells = MAX_CELLS_PER_POINT * finite.len() + 64;
        let mut cell = cutoff / reach.max(1) as f64;
        let dims = loop {
            // Whole number of cells per axis, each at least `cell` wide (saturating cast).
            let dims: [usize; 3] =
                std::array::from_fn(|k| ((extent[k] / cell).floor() as usize).max(1));
            let total = dims.iter().fold(1usize, |a, &d| a.saturating_mul(d));
            if total <= max_cells {
                break dims;
            }
            cell *= (total as f64 / max_cells as f64).cbrt() * 1.01;
        };
        // Axes with one cell (a flat or thin cloud) need no stencil reach at all.
        let inv: [f64; 3] = std::array::from_fn(|k| {
            if dims[k] > 1 {
                dims[k] as f64 / extent[k]
            } else {
                0.0
            }
        });
        let reach: [usize; 3] = std::array::from_fn(|k| {
            if dims[k] > 1 {
                // Actual width extent/dims >= cell, so this is at most the requested reach.
                ((cutoff * inv[k]).ceil() as usize).clamp(1, dims[k] - 1)
            } else {
                0
            }
        });
        Self::fill(points, &finite, lo, inv, dims, reach, cutoff)
    }

    fn fill(
        points: &[Vec3],
        members: &[usize],
        lo: [f64; 3],
        inv: [f64; 3],
        dims: [usize; 3],
        reach: [usize; 3],
        cutoff: f64,
    ) -> Self {
        let ncell = dims[0] * dims[1] * dims[2];
        let width = inv.map(|i| if i > 0.0 { 1.0 / i } else { 0.0 });
        let stencil = half_stencil(reach, width, cutoff);
        let cell_of = |p: &Vec3| -> usize {
            let idx: [usize; 3] = std::array::from_fn(|k| {
                let f = ((p[k] - lo[k]) * inv[k]).floor();
                // Saturating float->int cast, then clamp to the grid.
                (f.max(0.0) as usize).min(dims[k] - 1)
            });
            (idx[2] * dims[1] + idx[1]) * dims[0] + idx[0]
        };
        let cells: Vec<usize> = members.iter().map(|&i| cell_of(&points[i])).collect();
        let mut start = vec![0usize; ncell + 1];
        for &c in &cells {
            start[c + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut next = start.clone();
        let mut order = vec![0usize; members.len()];
        for (m, &c) in cells.iter().enumerate() {
            order[next[c]] = members[m];
            next[c] += 1;
        }
        let pos = order
            .iter()
            .map(|&i| [points[i].x, points[i].y, points[i].z])
            .collect();
        CellGrid {
            dims,
            stencil,
            start,
            order,
            pos,
            cutoff,
        }
    }

    /// Calls `f(i, j, d²)` once for every unordered pair of original indices `i != j`
    /// whose squared distance is below `cutoff²`.
    pub(crate) fn for_each_pair<F: FnMut(usize, usize, f64)>(&self, mut f: F) {
        if self.order.len() < 2 {
            return;
        }
        let c2 = self.cutoff * self.cutoff;
        let [nx, ny, nz] = self.dims.map(|d| d as isize);
        for cz in 0..nz {
            for cy in 0..ny {
                for cx in 0..nx {
                    let c = ((cz * ny + cy) * nx + cx) as usize;
                    let (s0, s1) = (self.start[c], self.start[c + 1]);
                    if s0 == s1 {
                        continue;
                    }
                    for &[dx, dy, dz] in &self.stencil {
                        let (x, y, z) = (cx + dx, cy + dy, cz + dz);
                        if x < 0 || x >= nx || y < 0 || y >= ny || z < 0 || z >= nz {
                            continue;
                        }
                        let o = ((z * ny + y) * nx + x) as usize;
                        let (t0, t1) = (self.start[o], self.start[o + 1]);
                        for a in s0..s1 {
                            let pa = self.pos[a];
                            // Within the own cell (offset 0) only pairs b > a.
                            let b0 = if o == c { a + 1 } else { t0 };
                            for b in b0..t1 {
                                let pb = self.pos[b];
                                let d = [pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]];
                                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                                if d2 < c2 {
                                    f(self.order[a], self.order[b], d2);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Half stencil: the offset 0 and the offsets within `reach` (per axis) that are
/// lexicographically positive in (dz, dy, dx), so each unordered pair of cells is visited
/// once, keeping only cells that can hold a point within `cutoff` of some point of the own
/// cell (closest approach `(|d| - 1)⁺ · width` per axis below the cutoff).
fn half_stencil(reach: [usize; 3], width: [f64; 3], cutoff: f64) -> Vec<[isize; 3]> {
    let r = reach.map(|x| x as isize);
    let mut out = Vec::new();
    for dz in -r[2]..=r[2] {
        for dy in -r[1]..=r[1] {
            for dx in -r[0]..=r[0] {
                let positive = dz > 0 || (dz == 0 && (dy > 0 || (dy == 0 && dx >= 0)));
                if !positive {
                    continue;
                }
                let gap2: f64 = [dx, dy, dz]
                    .iter()
                    .zip(width)
                    .map(|(&d, w)| ((d.abs() - 1).max(0) as f64 * w).powi(2))
                    .sum();
                if gap2 < cutoff * cutoff {
                    out.push([dx, dy, dz]);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::test_util::Rng;

    fn brute_pairs(p: &[Vec3], cut: f64) -> Vec<(usize, usize)> {
        let mut v = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                if (p[i] - p[j]).norm_squared() < cut * cut {
                    v.push((i, j));
                }
            }
        }
        v
    }

    #[test]
    fn grid_finds_exactly_the_brute_force_pairs() {
        let mut rng = Rng::new(7);
        // Include points outside any nominal box and a far outlier (clamping and the
        // cell cap), and a NaN point (must be ignored).
        let mut p: Vec<Vec3> = (0..600)
            .map(|_| Vec3::new(rng.uniform(), rng.uniform(), 2.0 * rng.uniform()))
            .collect();
        p.push(Vec3::new(-0.3, 0.5, 0.5));
        p.push(Vec3::new(50.0, 0.5, 0.5));
        p.push(Vec3::new(f64::NAN, 0.5, 0.5));
        for &(cut, reach) in &[(0.08, 1), (0.13, 2), (0.3, 3), (5.0, 1)] {
            let g = CellGrid::new(&p, cut, reach);
            let mut got = Vec::new();
            g.for_each_pair(|i, j, d2| {
                assert!((d2 - (p[i] - p[j]).norm_squared()).abs() < 1e-12);
                got.push((i.min(j), i.max(j)));
            });
            got.sort_unstable();
            let want = brute_pairs(&p, cut);
            assert_eq!(got, want, "cutoff {cut} reach {reach}");
        }
    }

    #[test]
    fn grid_handles_empty_and_degenerate_input() {
        let g = CellGrid::new(&[], 1.0, 1);
        g.for_each_pair(|_, _, _| panic!("no pairs expected"));
        let p = vec![Vec3::zeros(); 3];
        let mut n = 0;
        CellGrid::new(&p, 1.0, 1).for_each_pair(|_, _, _| n += 1);
        assert_eq!(n, 3);
        CellGrid::new(&p, 0.0, 1).for_each_pair(|_, _, _| panic!("zero cutoff"));
        // A flat layer (z extent ~1e-16) must not make a huge stencil: cells are 0.3 wide
        // in x and y, one cell in z.
        let layer: Vec<Vec3> = (0..100)
            .map(|i| {
                Vec3::new(
                    (i % 10) as f64 * 0.3,
                    (i / 10) as f64 * 0.3,
                    1.0 + 1e-16 * i as f64,
                )
            })
            .collect();
        let g = CellGrid::new(&layer, 0.31, 1);
        assert!(g.stencil.len() <= 14, "{}", g.stencil.len());
        let mut n = 0;
        g.for_each_pair(|_, _, _| n += 1);
        assert_eq!(n, 2 * 10 * 9);
    }
}
