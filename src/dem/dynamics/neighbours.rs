//! The neighbour list: candidate pairs within cut-off + skin from cell lists, rebuilt when two
//! segments may together have closed the skin, and the friction history of each pair.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::bodies::{Bodies, Cell};
use super::forces::ForceField;
use crate::dem::geometry::cells::{CellGrid, Gather};
use crate::dem::geometry::segment::{closest_points, Segment, V2};

/// One entry of a body's neighbour list: everything about the pair that the body's pass and
/// its gather read, in one record (one write per entry when the list is built).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Neighbour {
    /// The neighbour and the periodic image of it that this entry meets.
    pub j: u32,
    pub img: i32,
    /// The entry of the same pair in the neighbour's list.
    pub(super) mirror: u32,
    /// The pair's index in [`Interactions::pairs`].
    pub(super) pair: u32,
}

/// Neighbour list: candidate pairs within cut-off + skin, per-pair friction history.
///
/// Positions are not wrapped into the periodic box; a pair is (i, j, k) where k is the periodic
/// image of j (shifted by k·width) that meets i. Plates longer than half the box can meet two
/// images of one neighbour: each is its own pair.
#[derive(Debug, Clone, Default)]
pub struct Interactions {
    pub pairs: Vec<(u32, u32, i32)>,
    /// Tangential spring force of each pair (0 while out of contact), N/m.
    pub tangential: Vec<f64>,
    pub(super) start: Vec<u32>,
    pub(super) nbr: Vec<Neighbour>,
    ref_pos: Vec<V2>,
    ref_angle: Vec<f64>,
    grid: CellGrid,
    /// Buffers kept between builds (no allocation per build): segments and their heights,
    /// per-chunk pair lists, the previous list and its history, the neighbour fill cursors.
    segs: Vec<Segment>,
    heights: Vec<(f64, f64)>,
    chunks: Vec<Vec<(u32, u32, i32)>>,
    old_pairs: Vec<(u32, u32, i32)>,
    old_t: Vec<f64>,
    fill: Vec<u32>,
    /// How many times the list was built, and the wall time those builds took, s (for the
    /// throughput bench; it never enters a result).
    pub builds: u64,
    pub build_seconds: f64,
}

impl Interactions {
    /// Rebuild when two segment ends together may have closed the skin since the last build:
    /// when the two largest displacements (of any point of a segment, m) add up to more than
    /// the skin. A pair left out of the list was farther apart than cut-off + skin, so it is
    /// still beyond the cut-off until then. One rattler that has moved half the skin no longer
    /// rebuilds the list of the whole sample while everything else stands.
    pub fn update(&mut self, bodies: &Bodies, cell: &Cell, ff: &ForceField) {
        let n = bodies.len();
        let stale = self.ref_pos.len() != n || {
            let (mut first, mut second) = (0.0f64, 0.0f64);
            for i in 0..n {
                let d = (bodies.pos[i] - self.ref_pos[i]).norm()
                    + bodies.half_len[i] * (bodies.angle[i] - self.ref_angle[i]).abs();
                if d > second {
                    second = d.min(first);
                    first = d.max(first);
                }
            }
            first + second > ff.skin
        };
        if stale {
            let start = std::time::Instant::now();
            self.build(bodies, cell, ff);
            self.build_seconds += start.elapsed().as_secs_f64();
        }
    }

    fn build(&mut self, bodies: &Bodies, cell: &Cell, ff: &ForceField) {
        let n = bodies.len();
        self.segs.clear();
        self.segs.extend((0..n).map(|i| bodies.segment(i)));
        let reach = ff.h_cut + ff.skin;
        let longest = bodies.half_len.iter().cloned().fold(0.0, f64::max) * 2.0;
        let cell_size = (reach + 0.25 * longest).max(reach);
        let width = cell.periodic.then_some(cell.width);
        self.grid.bin(&self.segs, 0.5 * reach, cell_size, width);
        let images: &[i32] = if cell.periodic { &[-1, 0, 1] } else { &[0] };
        // Each chunk of bodies i lists its pairs (i, j > i, image k) in parallel; the chunks are
        // fixed and joined in order, so the list is sorted by (i, j, k) and (with every sum
        // over it) does not depend on the thread count.
        let nchunk = n.div_ceil(BUILD_CHUNK);
        if self.chunks.len() < nchunk {
            self.chunks.resize_with(nchunk, Vec::new);
        }
        // Height and vertical reach (axis extent plus half thickness) of each segment, packed
        // for the first, branch-free cut of the candidates.
        self.heights.clear();
        self.heights.extend(
            self.segs
                .iter()
                .map(|s| (s.center.y, s.axis.y.abs() * s.half_len + 0.5 * s.thick)),
        );
        let (grid, segs, heights) = (&self.grid, &self.segs, &self.heights);
        let y_lim = reach * (1.0 + GAP_SLACK);
        self.chunks[..nchunk]
            .par_iter_mut()
            .enumerate()
            .for_each_init(
                || (Gather::default(), Vec::new()),
                |(g, js), (c, out)| {
                    out.clear();
                    for i in c * BUILD_CHUNK..((c + 1) * BUILD_CHUNK).min(n) {
                        grid.later(i, g, js);
                        // Drop the j whose surface is farther than the reach from i's in y
                        // alone (so closest-points would reject it too; see `pairs_of`),
                        // compacting in place and in order.
                        let (yi, ri) = heights[i];
                        let mut kept = 0;
                        for e in 0..js.len() {
                            let j = js[e];
                            let (yj, rj) = heights[j as usize];
                            js[kept] = j;
                            kept += ((yj - yi).abs() - ri - rj <= y_lim) as usize;
                        }
                        js.truncate(kept);
                        for &j in js.iter() {
                            pairs_of(i, j as usize, bodies, segs, cell, images, reach, out);
                        }
                    }
                },
            );
        std::mem::swap(&mut self.pairs, &mut self.old_pairs);
        std::mem::swap(&mut self.tangential, &mut self.old_t);
        self.pairs.clear();
        for ch in &self.chunks[..nchunk] {
            self.pairs.extend_from_slice(ch);
        }
        // Both lists are sorted: walk them together to carry the friction history over.
        self.tangential.clear();
        let (old, old_t) = (&self.old_pairs, &self.old_t);
        let mut o = 0;
        self.tangential.extend(self.pairs.iter().map(|p| {
            while o < old.len() && old[o] < *p {
                o += 1;
            }
            if o < old.len() && old[o] == *p {
                old_t[o]
            } else {
                0.0
            }
        }));
        self.index(n);
        self.ref_pos.clone_from(&bodies.pos);
        self.ref_angle.clone_from(&bodies.angle);
        self.builds += 1;
    }

    /// Each body's entries of the pair list, both ways round, in increasing pair order.
    fn index(&mut self, n: usize) {
        let count = &mut self.start;
        count.clear();
        count.resize(n + 1, 0);
        for &(i, j, _) in &self.pairs {
            count[i as usize + 1] += 1;
            count[j as usize + 1] += 1;
        }
        for k in 0..n {
            count[k + 1] += count[k];
        }
        let fill = &mut self.fill;
        fill.clear();
        fill.extend_from_slice(&count[..n]);
        let m = 2 * self.pairs.len();
        self.nbr.clear();
        self.nbr.resize(m, Neighbour::default());
        for (p, &(i, j, k)) in self.pairs.iter().enumerate() {
            let (ei, ej) = (fill[i as usize], fill[j as usize]);
            let pair = p as u32;
            self.nbr[ei as usize] = Neighbour {
                j,
                img: k,
                mirror: ej,
                pair,
            };
            self.nbr[ej as usize] = Neighbour {
                j: i,
                img: -k,
                mirror: ei,
                pair,
            };
            fill[i as usize] += 1;
            fill[j as usize] += 1;
        }
    }

    /// The list as it stands: its pairs with their friction history and the poses it was built
    /// at, from which [`Interactions::restore`] rebuilds the same list.
    pub fn snapshot(&self) -> ListSnapshot {
        ListSnapshot {
            pairs: self.pairs.clone(),
            tangential: self.tangential.clone(),
            ref_pos: self.ref_pos.iter().map(|p| [p.x, p.y]).collect(),
            ref_angle: self.ref_angle.clone(),
            builds: self.builds,
        }
    }

    /// The list of a [`ListSnapshot`] of `n` bodies; None if it does not fit them.
    pub fn restore(snap: &ListSnapshot, n: usize) -> Option<Interactions> {
        let fits = snap.ref_pos.len() == n
            && snap.ref_angle.len() == n
            && snap.tangential.len() == snap.pairs.len()
            && snap
                .pairs
                .iter()
                .all(|&(i, j, _)| (i as usize) < n && (j as usize) < n);
        if !fits {
            return None;
        }
        let mut list = Interactions {
            pairs: snap.pairs.clone(),
            tangential: snap.tangential.clone(),
            ref_pos: snap.ref_pos.iter().map(|p| V2::new(p[0], p[1])).collect(),
            ref_angle: snap.ref_angle.clone(),
            builds: snap.builds,
            ..Interactions::default()
        };
        list.index(n);
        Some(list)
    }

    /// Neighbours of body i with the image of each, in increasing index order.
    pub fn neighbours(&self, i: usize) -> &[Neighbour] {
        &self.nbr[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// A neighbour list as data (a checkpoint's): its pairs (i, j, image), the friction history of
/// each (N/m), the pose of every body when it was built (m, rad) and how often it was built.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ListSnapshot {
    pub pairs: Vec<(u32, u32, i32)>,
    pub tangential: Vec<f64>,
    pub ref_pos: Vec<[f64; 2]>,
    pub ref_angle: Vec<f64>,
    pub builds: u64,
}

/// Bodies per parallel work item of a list build.
const BUILD_CHUNK: usize = 32;

/// Relative margin of the box-gap rejection in [`pairs_of`], far above rounding (~1e-15).
const GAP_SLACK: f64 = 1e-6;

/// Push the images k of body j (> i) whose surface comes within `reach` of body i, in
/// increasing k. Bodies of one plate never pair.
///
/// Before the exact closest-points test, an image is rejected when the gap between the axis
/// boxes of the two segments exceeds the reach: any two points of the axes are at least that
/// far apart, so closest-points would reject it too (the margin covers rounding), and the
/// list is the same as with closest-points alone.
#[allow(clippy::too_many_arguments)]
#[inline]
fn pairs_of(
    i: usize,
    j: usize,
    bodies: &Bodies,
    segs: &[Segment],
    cell: &Cell,
    images: &[i32],
    reach: f64,
    out: &mut Vec<(u32, u32, i32)>,
) {
    let si = &segs[i];
    let sj0 = &segs[j];
    let half_t = 0.5 * (si.thick + sj0.thick);
    let lim = (reach + half_t) * (1.0 + GAP_SLACK);
    let gy = (sj0.center.y - si.center.y).abs()
        - (si.axis.y.abs() * si.half_len + sj0.axis.y.abs() * sj0.half_len);
    if gy > lim || bodies.plate[i] == bodies.plate[j] {
        return;
    }
    let gy2 = gy.max(0.0).powi(2);
    let ex = si.axis.x.abs() * si.half_len + sj0.axis.x.abs() * sj0.half_len;
    let k0 = if cell.periodic {
        ((si.center.x - sj0.center.x) / cell.width).round() as i32
    } else {
        0
    };
    for &dk in images {
        let k = k0 + dk;
        let mut sj = *sj0;
        sj.center = cell.image(sj0.center, k);
        let dx = (sj.center.x - si.center.x).abs();
        // An image farther in x than both half lengths and the reach cannot meet i (its
        // closest points are at least that far apart).
        if dx > si.half_len + sj.half_len + reach + half_t {
            continue;
        }
        let gx = (dx - ex).max(0.0);
        if gx * gx + gy2 > lim * lim {
            continue;
        }
        let (pa, pb, _, _) = closest_points(si, &sj);
        if (pb - pa).norm() - half_t <= reach {
            out.push((i as u32, j as u32, k));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::mineral::MineralKind;

    /// Three plates 100 nm long in a row along x, 30 nm apart end to end, with a cut-off of
    /// 10 nm and a skin of 2 nm: no pair is listed.
    fn row() -> (Bodies, Cell, ForceField) {
        let mut b = Bodies::default();
        for p in 0..3 {
            let x = 65e-9 + 130e-9 * p as f64;
            b.push(
                V2::new(x, 50e-9),
                0.0,
                50e-9,
                1e-9,
                MineralKind::Montmorillonite,
                p,
                4,
            );
        }
        let cell = Cell {
            width: 1e-6,
            periodic: false,
            top: 100e-9,
            top_vel: 0.0,
        };
        let ff = ForceField {
            k_n: 1.0,
            k_s: 0.5,
            t_ref: 1e-9,
            overlap_ratio: 0.02,
            mu: 0.3,
            h_cut: 10e-9,
            skin: 2e-9,
            dt: 1.0,
            conservative: false,
            fringe_strips: 2.0,
        };
        (b, cell, ff)
    }

    /// One plate that has moved more than half the skin does not rebuild the list; once a
    /// second has moved so far that the two together may have closed the skin, it does, and
    /// a pair that came within the cut-off is then listed.
    #[test]
    fn the_list_is_rebuilt_once_two_displacements_add_up_to_the_skin() {
        let (mut b, cell, ff) = row();
        let mut inter = Interactions::default();
        inter.update(&b, &cell, &ff);
        assert_eq!((inter.builds, inter.pairs.len()), (1, 0));
        // Plate 1 rattles 1.5 nm (three quarters of the skin) toward plate 0.
        b.pos[1].x -= 1.5e-9;
        inter.update(&b, &cell, &ff);
        assert_eq!(inter.builds, 1);
        // Plate 0 turns so that its right end moves 1 nm (the sum now exceeds the skin).
        b.angle[0] = 1e-9 / 50e-9;
        inter.update(&b, &cell, &ff);
        assert_eq!(inter.builds, 2);
        // Plate 2 comes 19 nm closer to plate 1 (within cut-off + skin): listed at the rebuild.
        b.pos[2].x -= 19e-9;
        inter.update(&b, &cell, &ff);
        assert_eq!(inter.builds, 3);
        assert_eq!(inter.pairs, vec![(1, 2, 0)]);
    }
}
