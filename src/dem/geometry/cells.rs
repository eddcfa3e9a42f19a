//! Cell (bin) lists for the neighbour search: each segment goes into every cell its inflated
//! bounding box touches, so long kaolinite plates and short montmorillonite segments share one
//! grid; candidate pairs are the pairs that share a cell. Cost O(N) for bounded cell occupancy.

use super::segment::Segment;

/// Reusable cell grid.
#[derive(Debug, Default, Clone)]
pub struct CellGrid {
    cells: Vec<Vec<u32>>,
    pairs: Vec<(u32, u32)>,
}

impl CellGrid {
    /// Candidate pairs (i < j, sorted) whose boxes, each inflated by `margin` (m), overlap.
    /// `width` is the periodic box width in x (None: no wrapping).
    pub fn candidates(
        &mut self,
        segs: &[Segment],
        margin: f64,
        cell: f64,
        width: Option<f64>,
    ) -> &[(u32, u32)] {
        self.pairs.clear();
        if segs.len() < 2 {
            return &self.pairs;
        }
        let boxes: Vec<(f64, f64, f64, f64)> = segs
            .iter()
            .map(|s| {
                let n = s.normal();
                let ex = s.axis.x.abs() * s.half_len + n.x.abs() * 0.5 * s.thick + margin;
                let ey = s.axis.y.abs() * s.half_len + n.y.abs() * 0.5 * s.thick + margin;
                (
                    s.center.x - ex,
                    s.center.x + ex,
                    s.center.y - ey,
                    s.center.y + ey,
                )
            })
            .collect();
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
        if self.cells.len() < ncell {
            self.cells.resize_with(ncell, Vec::new);
        }
        for c in &mut self.cells[..ncell] {
            c.clear();
        }
        for (i, b) in boxes.iter().enumerate() {
            let ix0 = ((b.0 - x0) / cx).floor() as i64;
            let ix1 = ((b.1 - x0) / cx).floor() as i64;
            let iy0 = (((b.2 - ymin) / cell).floor() as i64).clamp(0, ny as i64 - 1);
            let iy1 = (((b.3 - ymin) / cell).floor() as i64).clamp(0, ny as i64 - 1);
            // A box wider than the periodic box touches every column once.
            let (ix0, ix1) = if width.is_some() && ix1 - ix0 + 1 >= nx as i64 {
                (0, nx as i64 - 1)
            } else {
                (ix0, ix1)
            };
            for ix in ix0..=ix1 {
                let col = match width {
                    Some(_) => ix.rem_euclid(nx as i64) as usize,
                    None => ix.clamp(0, nx as i64 - 1) as usize,
                };
                for iy in iy0..=iy1 {
                    self.cells[iy as usize * nx + col].push(i as u32);
                }
            }
        }
        for c in &self.cells[..ncell] {
            for (k, &i) in c.iter().enumerate() {
                for &j in &c[k + 1..] {
                    if i != j {
                        self.pairs.push((i.min(j), i.max(j)));
                    }
                }
            }
        }
        self.pairs.sort_unstable();
        self.pairs.dedup();
        &self.pairs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::geometry::segment::V2;

    #[test]
    fn finds_neighbours_across_the_periodic_edge() {
        let segs = vec![
            Segment::new(V2::new(0.05, 0.5), 0.0, 0.02, 0.01),
            Segment::new(V2::new(0.95, 0.5), 0.0, 0.02, 0.01),
            Segment::new(V2::new(0.5, 0.5), 0.0, 0.02, 0.01),
        ];
        let mut g = CellGrid::default();
        let p = g.candidates(&segs, 0.03, 0.1, Some(1.0)).to_vec();
        assert_eq!(p, vec![(0, 1)]);
        let p = g.candidates(&segs, 0.03, 0.1, None).to_vec();
        assert!(p.is_empty());
    }
}
