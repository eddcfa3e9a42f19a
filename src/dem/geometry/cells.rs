//! Cell (bin) lists for the neighbour search: each segment goes into every cell its inflated
//! bounding box touches, so long kaolinite plates and short montmorillonite segments share one
//! grid; candidate pairs are the pairs that share a cell. Cost O(N) for bounded cell occupancy.
//!
//! Candidates are gathered per segment ([`CellGrid::later`]): the cells hold their segments in
//! increasing index order, so the later partners of one segment are a merge of a few sorted
//! lists, with no sort of the (heavily duplicated) list of all pairs.

use super::segment::Segment;

/// Reusable cell grid.
#[derive(Debug, Default, Clone)]
pub struct CellGrid {
    boxes: Vec<(f64, f64, f64, f64)>,
    /// Cells each segment touches: columns ix0..=ix1 (unwrapped) and rows iy0..=iy1.
    spans: Vec<(i64, i64, usize, usize)>,
    /// Segments of each cell, increasing; only the first `ncell` are in use.
    cells: Vec<Vec<u32>>,
    ncell: usize,
    nx: usize,
    periodic: bool,
}

/// Scratch of [`CellGrid::later`].
#[derive(Debug, Default, Clone)]
pub struct Gather {
    tmp: Vec<u32>,
}

/// Merge the increasing lists `a` and `b` into `out`, an index in both once; branch-free in
/// the loop, as which list holds the next index is unpredictable.
fn merge(a: &[u32], b: &[u32], out: &mut Vec<u32>) {
    out.clear();
    out.reserve(a.len() + b.len());
    let (mut x, mut y) = (0, 0);
    while x < a.len() && y < b.len() {
        let (p, q) = (a[x], b[y]);
        out.push(p.min(q));
        x += (p <= q) as usize;
        y += (q <= p) as usize;
    }
    out.extend_from_slice(&a[x..]);
    out.extend_from_slice(&b[y..]);
}

impl CellGrid {
    /// Bin `segs`, each box inflated by `margin` (m), into cells of size `cell`. `width` is the
    /// periodic box width in x (None: no wrapping).
    pub fn bin(&mut self, segs: &[Segment], margin: f64, cell: f64, width: Option<f64>) {
        self.spans.clear();
        self.ncell = 0;
        self.periodic = width.is_some();
        if segs.len() < 2 {
            return;
        }
        self.boxes.clear();
        self.boxes.extend(segs.iter().map(|s| {
            let (hx, hy) = s.half_extents();
            let (ex, ey) = (hx + margin, hy + margin);
            (
                s.center.x - ex,
                s.center.x + ex,
                s.center.y - ey,
                s.center.y + ey,
            )
        }));
        let boxes = &self.boxes;
        let ymin = boxes.iter().map(|b| b.2).fold(f64::INFINITY, f64::min);
        let ymax = boxes.iter().map(|b| b.3).fold(f64::NEG_INFINITY, f64::max);
        let (x0, nx) = match width {
            Some(w) => (0.0, ((w / cell).floor() as usize).max(1)),
            None => {
                let xmin = boxes.iter().map(|b| b.0).fold(f64::INFINITY, f64::min);
                let xmax = boxes.iter().map(|b| b.1).fold(f64::NEG_INFINITY, f64::max);
                (xmin, (((xmax - xmin) / cell).ceil() as usize).max(1))
            }
        };
        let cx = match width {
            Some(w) => w / nx as f64,
            None => cell,
        };
        let ny = (((ymax - ymin) / cell).ceil() as usize).max(1);
        let ncell = nx * ny;
        self.nx = nx;
        self.ncell = ncell;
        if self.cells.len() < ncell {
            self.cells.resize_with(ncell, Vec::new);
        }
        for c in &mut self.cells[..ncell] {
            c.clear();
        }
        for (i, b) in boxes.iter().enumerate() {
            let ix0 = ((b.0 - x0) / cx).floor() as i64;
            let ix1 = ((b.1 - x0) / cx).floor() as i64;
            let iy0 = (((b.2 - ymin) / cell).floor() as i64).clamp(0, ny as i64 - 1) as usize;
            let iy1 = (((b.3 - ymin) / cell).floor() as i64).clamp(0, ny as i64 - 1) as usize;
            // A box wider than the periodic box touches every column once.
            let (ix0, ix1) = if width.is_some() && ix1 - ix0 + 1 >= nx as i64 {
                (0, nx as i64 - 1)
            } else {
                (ix0, ix1)
            };
            self.spans.push((ix0, ix1, iy0, iy1));
            for ix in ix0..=ix1 {
                let col = self.column(ix);
                for iy in iy0..=iy1 {
                    self.cells[iy * nx + col].push(i as u32);
                }
            }
        }
    }

    /// The grid column of the unwrapped column index `ix`.
    #[inline]
    fn column(&self, ix: i64) -> usize {
        if self.periodic {
            ix.rem_euclid(self.nx as i64) as usize
        } else {
            ix.clamp(0, self.nx as i64 - 1) as usize
        }
    }

    /// The segments j > i that share a cell with segment i, increasing, into `out`, after
    /// [`CellGrid::bin`]. Segments are binned in index order, so each cell's list is sorted and
    /// the result is a merge of the tails (after i) of i's cells.
    pub fn later(&self, i: usize, g: &mut Gather, out: &mut Vec<u32>) {
        out.clear();
        let Some(&(ix0, ix1, iy0, iy1)) = self.spans.get(i) else {
            return;
        };
        let mut first = true;
        for ix in ix0..=ix1 {
            let col = self.column(ix);
            for iy in iy0..=iy1 {
                let list = &self.cells[iy * self.nx + col];
                let tail = &list[list.partition_point(|&x| x as usize <= i)..];
                if first {
                    out.extend_from_slice(tail);
                    first = false;
                } else if !tail.is_empty() {
                    merge(out, tail, &mut g.tmp);
                    std::mem::swap(out, &mut g.tmp);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Candidate pairs (i < j, sorted) that share a cell, each box inflated by `margin` (m);
    /// `width` is the periodic box width in x (None: no wrapping).
    fn candidates(
        g: &mut CellGrid,
        segs: &[Segment],
        margin: f64,
        cell: f64,
        width: Option<f64>,
    ) -> Vec<(u32, u32)> {
        g.bin(segs, margin, cell, width);
        let mut pairs = Vec::new();
        let (mut gather, mut js) = (Gather::default(), Vec::new());
        for i in 0..segs.len() {
            g.later(i, &mut gather, &mut js);
            pairs.extend(js.iter().map(|&j| (i as u32, j)));
        }
        pairs
    }
    use crate::dem::geometry::segment::{closest_points, V2};
    use crate::dem::rng::Rng;

    #[test]
    fn finds_neighbours_across_the_periodic_edge() {
        let segs = vec![
            Segment::new(V2::new(0.05, 0.5), 0.0, 0.02, 0.01),
            Segment::new(V2::new(0.95, 0.5), 0.0, 0.02, 0.01),
            Segment::new(V2::new(0.5, 0.5), 0.0, 0.02, 0.01),
        ];
        let mut g = CellGrid::default();
        let p = candidates(&mut g, &segs, 0.03, 0.1, Some(1.0));
        assert_eq!(p, vec![(0, 1)]);
        let p = candidates(&mut g, &segs, 0.03, 0.1, None);
        assert!(p.is_empty());
    }

    /// The former global method: every pair sharing a cell, sorted, duplicates removed.
    fn shared_cell_pairs(g: &CellGrid, n: usize) -> Vec<(u32, u32)> {
        let mut pairs = Vec::new();
        for c in &g.cells[..g.ncell] {
            for (k, &i) in c.iter().enumerate() {
                for &j in &c[k + 1..] {
                    pairs.push((i.min(j), i.max(j)));
                }
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        assert!(pairs.iter().all(|&(i, j)| i < j && (j as usize) < n));
        pairs
    }

    /// Pairs whose inflated boxes overlap (in periodic x: for some image), by brute force.
    fn box_overlaps(segs: &[Segment], margin: f64, width: Option<f64>) -> Vec<(u32, u32)> {
        let b: Vec<_> = segs
            .iter()
            .map(|s| {
                let (hx, hy) = s.half_extents();
                let (ex, ey) = (hx + margin, hy + margin);
                (s.center, ex, ey)
            })
            .collect();
        let mut out = Vec::new();
        for i in 0..b.len() {
            for j in i + 1..b.len() {
                let (ci, exi, eyi) = b[i];
                let (cj, exj, eyj) = b[j];
                let mut dx = (cj.x - ci.x).abs();
                if let Some(w) = width {
                    dx = (0..4)
                        .map(|k| (dx - k as f64 * w).abs())
                        .fold(f64::INFINITY, f64::min);
                }
                if dx <= exi + exj && (cj.y - ci.y).abs() <= eyi + eyj {
                    out.push((i as u32, j as u32));
                }
            }
        }
        out
    }

    #[test]
    fn candidates_match_brute_force_on_random_segments() {
        let mut rng = Rng::new(7);
        let mut g = CellGrid::default();
        for round in 0..40 {
            let n = 2 + rng.below(300) as usize;
            let w = 1.0 + 3.0 * rng.uniform();
            let longest = 0.05 + 0.5 * rng.uniform();
            let segs: Vec<Segment> = (0..n)
                .map(|_| {
                    let c = V2::new(w * rng.uniform(), 2.0 * rng.uniform());
                    let half = 0.5 * longest * (0.05 + 0.95 * rng.uniform());
                    let angle = std::f64::consts::PI * (2.0 * rng.uniform() - 1.0);
                    Segment::new(c, angle, half, 0.01 + 0.02 * rng.uniform())
                })
                .collect();
            let margin = 0.02 + 0.05 * rng.uniform();
            let cell = 2.0 * margin + 0.25 * longest;
            let width = (round % 2 == 0).then_some(w);
            let got = candidates(&mut g, &segs, margin, cell, width);
            assert_eq!(got, shared_cell_pairs(&g, n), "round {round}");
            let overlaps = box_overlaps(&segs, margin, width);
            assert!(
                overlaps.iter().all(|p| got.binary_search(p).is_ok()),
                "round {round}: an overlapping pair is missing"
            );
            // Every pair whose rounded rectangles come within the reach (2 × margin, as the
            // neighbour list uses them) is a candidate, end caps included.
            let images: &[f64] = if width.is_some() {
                &[-1.0, 0.0, 1.0]
            } else {
                &[0.0]
            };
            for i in 0..n {
                for j in i + 1..n {
                    let near = images.iter().any(|&k| {
                        let mut sj = segs[j];
                        sj.center.x += k * w;
                        let (pa, pb, _, _) = closest_points(&segs[i], &sj);
                        (pb - pa).norm() - 0.5 * (segs[i].thick + sj.thick) <= 2.0 * margin
                    });
                    assert!(
                        !near || got.binary_search(&(i as u32, j as u32)).is_ok(),
                        "round {round}: pair ({i}, {j}) within reach is no candidate"
                    );
                }
            }
        }
    }
}
