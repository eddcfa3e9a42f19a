//! Where a body's strips lie along its face, and each strip's capacity under the conservative
//! rule. Both follow from the plate's geometry alone (segment lengths, joints, strips per face),
//! which a run never changes, so the conservative rule's capacities (an integral of ψ over each
//! hat, [`Fringe::weighted`]) are computed once per run instead of once per strip and step.

use super::bodies::Bodies;
use super::fringe::{Fringe, Hat};

/// The strips of one body: its face weight ψ and `k` strips of width `ds` (m) from `x_start`
/// (m, along the axis from the centre), which lies before the face's own end where strips run
/// on past it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Layout {
    pub(super) fringe: Fringe,
    pub(super) k: usize,
    pub(super) ds: f64,
    pub(super) x_start: f64,
}

impl Layout {
    /// Body i's strips under the ray rule: the sharp face, its own strips only.
    pub(super) fn sharp(i: usize, bodies: &Bodies) -> Layout {
        let a = bodies.half_len[i];
        let k = bodies.strips[i] as usize;
        Layout {
            fringe: Fringe::new(a, 0.0, false, false, 2.0 * a),
            k,
            ds: 2.0 * a / k as f64,
            x_start: -a,
        }
    }

    /// Body i's strips under the conservative rule: a face weighed by ψ with ramps of
    /// `fringe_strips` strips at free ends and its strips running on past a joint over half the
    /// ramp, the whole raised so that the plate's ψ integrates to its length.
    pub(super) fn conservative(i: usize, bodies: &Bodies, fringe_strips: f64) -> Layout {
        let a = bodies.half_len[i];
        let k_face = bodies.strips[i] as usize;
        let ds = 2.0 * a / k_face as f64;
        let plate = bodies.plate[i];
        let joint_lo = i > 0 && bodies.plate[i - 1] == plate;
        let joint_hi = i + 1 < bodies.len() && bodies.plate[i + 1] == plate;
        // The plate's segments are consecutive bodies.
        let first = (0..i)
            .rev()
            .take_while(|&s| bodies.plate[s] == plate)
            .last()
            .unwrap_or(i);
        let plate_len = (first..bodies.len())
            .take_while(|&s| bodies.plate[s] == plate)
            .map(|s| 2.0 * bodies.half_len[s])
            .sum();
        let fringe = Fringe::new(a, fringe_strips * ds, joint_lo, joint_hi, plate_len);
        let n_lo = ((-a - fringe.lo) / ds - 1e-9).ceil().max(0.0) as usize;
        let n_hi = ((fringe.hi - a) / ds - 1e-9).ceil().max(0.0) as usize;
        Layout {
            fringe,
            k: n_lo + k_face + n_hi,
            ds,
            x_start: -a - n_lo as f64 * ds,
        }
    }

    /// The hat of strip s: under the conservative rule strip s stands for the hat φ_s around
    /// its centre (the energy density interpolated between centres) weighed by ψ.
    pub(super) fn hat(&self, s: usize) -> Hat {
        Hat {
            c: self.x_start + (s as f64 + 0.5) * self.ds,
            ds: self.ds,
            first: s == 0,
            last: s + 1 == self.k,
        }
    }
}

/// Every body's conservative-rule [`Layout`] and its strips' capacities (each strip's share of
/// the face, ∫ψφ_s / Δs), kept for the bodies they were computed for.
#[derive(Debug, Default)]
pub(super) struct Layouts {
    /// What the layouts were computed from: each body's half length, strips and plate, and the
    /// ramp length in strips.
    key: Vec<(f64, u32, u32)>,
    fringe_strips: f64,
    layouts: Vec<Layout>,
    /// The capacities of body i's strips: `caps[start[i]..start[i + 1]]`.
    start: Vec<usize>,
    caps: Vec<f64>,
}

impl Layouts {
    /// Recompute the layouts if the bodies (or the ramp length) are not those of the last call.
    pub(super) fn update(&mut self, bodies: &Bodies, fringe_strips: f64) {
        let n = bodies.len();
        let same = self.fringe_strips == fringe_strips
            && self.key.len() == n
            && self.key.iter().enumerate().all(|(i, &(a, k, p))| {
                a == bodies.half_len[i] && k == bodies.strips[i] && p == bodies.plate[i]
            });
        if same {
            return;
        }
        self.fringe_strips = fringe_strips;
        self.key.clear();
        self.key
            .extend((0..n).map(|i| (bodies.half_len[i], bodies.strips[i], bodies.plate[i])));
        self.layouts.clear();
        self.start.clear();
        self.caps.clear();
        for i in 0..n {
            let l = Layout::conservative(i, bodies, fringe_strips);
            self.start.push(self.caps.len());
            self.caps.extend((0..l.k).map(|s| {
                l.fringe
                    .weighted(f64::NEG_INFINITY, f64::INFINITY, &l.hat(s))
                    / l.ds
            }));
            self.layouts.push(l);
        }
        self.start.push(self.caps.len());
    }

    /// Body i's layout and its strips' capacities.
    pub(super) fn get(&self, i: usize) -> (&Layout, &[f64]) {
        (
            &self.layouts[i],
            &self.caps[self.start[i]..self.start[i + 1]],
        )
    }
}
