//! Mechanical contact between two plate segments (rounded rectangles): normal penalty springs,
//! no tension, one incremental tangential spring with Coulomb slip.
//!
//! Two plates lying face to face touch along a line, not at a point. A single closest-point
//! contact there sits in the middle of the overlap and lets the plates rock on it (van der
//! Waals pulls the faces together all along), so the contact flips from end to end and never
//! settles. Near-parallel pairs therefore get a two-point manifold: one normal spring at each
//! end of the overlap of their projections, each with its own depth, as box–box contacts in
//! rigid-body engines do. The tangential spring acts once per pair, at the point where the
//! normal forces are centred.

use super::bodies::{Bodies, Cell};
use super::forces::ForceField;
use crate::dem::geometry::segment::{closest_points, cross, Segment, V2};
use crate::dem::pairs::PairTables;

/// Below this |sin| of the angle between two axes a contact gets the two-point manifold.
const PARALLEL_SIN: f64 = 0.26;

/// One force of a contact: `f` acts on j (−f on i) at the given levers, along `dir` with
/// tangent stiffness `k` (N/m²).
#[derive(Debug, Clone, Copy, Default)]
pub struct Part {
    pub f: V2,
    pub lever_i: V2,
    pub lever_j: V2,
    pub dir: V2,
    pub k: f64,
}

/// The forces of one contact: up to two normal springs and the tangential spring.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactOut {
    pub parts: [Part; 3],
    pub n: usize,
    /// Deepest overlap / thinner thickness.
    pub overlap_ratio: f64,
    /// Surface gap of the rounded rectangles (negative when overlapping), m.
    pub gap: f64,
}

impl ContactOut {
    pub fn parts(&self) -> &[Part] {
        &self.parts[..self.n]
    }
}

/// Closest point of the axis of `s` to the point p.
fn closest_on_axis(s: &Segment, p: V2) -> V2 {
    let t = (p - s.center).dot(&s.axis).clamp(-s.half_len, s.half_len);
    s.center + s.axis * t
}

/// Pairs of points (on i's axis, on j's axis) where the contact pushes: the ends of the overlap
/// for near-parallel axes, else `closest`, the closest points of the two axes.
fn manifold(si: &Segment, sj: &Segment, half_t: f64, closest: (V2, V2)) -> ([(V2, V2); 2], usize) {
    let mut pts = [(V2::zeros(), V2::zeros()); 2];
    let mut n = 0;
    if cross(si.axis, sj.axis).abs() < PARALLEL_SIN {
        let (e1, e2) = sj.ends();
        let (r1, r2) = (
            (e1 - si.center).dot(&si.axis),
            (e2 - si.center).dot(&si.axis),
        );
        let lo = (-si.half_len).max(r1.min(r2));
        let hi = si.half_len.min(r1.max(r2));
        if hi > lo {
            for xi in [lo, hi] {
                let p = si.center + si.axis * xi;
                let q = closest_on_axis(sj, p);
                let d = (q - p).norm();
                if d < half_t && d > 0.0 {
                    pts[n] = (p, q);
                    n += 1;
                }
            }
        }
    }
    if n == 0 {
        let (pa, pb) = closest;
        let d = (pb - pa).norm();
        if d < half_t && d > 0.0 {
            pts[0] = (pa, pb);
            n = 1;
        }
    }
    (pts, n)
}

/// Mechanical contact of pair (i, j) with Coulomb friction; updates the tangential history.
pub fn contact(
    (i, j, img): (usize, usize, i32),
    bodies: &Bodies,
    segs: &[Segment],
    cell: &Cell,
    tables: &PairTables,
    ff: &ForceField,
    tang: &mut f64,
) -> ContactOut {
    let si = segs[i];
    let mut sj = segs[j];
    sj.center = cell.image(bodies.pos[j], img);
    let half_t = 0.5 * (si.thick + sj.thick);
    let (pa, pb, _, _) = closest_points(&si, &sj);
    let gap = (pb - pa).norm() - half_t;
    let mut out = ContactOut {
        gap,
        ..ContactOut::default()
    };
    if gap >= 0.0 {
        *tang = 0.0;
        return out;
    }
    let (pts, np) = manifold(&si, &sj, half_t, (pa, pb));
    let t_thin = si.thick.min(sj.thick);
    let (mut kn, mut ks) = ff.contact_stiffness(t_thin);
    if np == 2 {
        // Faces in the primary minimum pull together with up to the law's strongest attraction
        // over their whole overlap; the two springs stiffen so that pull still overlaps them at
        // most the admissible fraction of the thinner plate (k_n is set from the stage stress,
        // which can be a thousand times weaker than the van der Waals pull at contact).
        let p_att = tables
            .get(bodies.mineral[i], bodies.mineral[j])
            .max_attraction;
        let l_ov = (pts[1].0 - pts[0].0).norm();
        let k_att = p_att * l_ov / (2.0 * ff.overlap_ratio * t_thin);
        if k_att > kn {
            ks *= k_att / kn;
            kn = k_att;
        }
    }
    let vel_at =
        |b: usize, r: V2| bodies.vel[b] + V2::new(-bodies.omega[b] * r.y, bodies.omega[b] * r.x);
    let mut fn_sum = 0.0;
    let mut centre = V2::zeros();
    let mut normal = V2::zeros();
    for &(p, q) in &pts[..np] {
        let d = (q - p).norm();
        let nhat = (q - p) / d;
        let delta = half_t - d;
        let point = 0.5 * (p + q);
        let fn_ = kn * delta;
        out.parts[out.n] = Part {
            f: nhat * fn_,
            lever_i: point - si.center,
            lever_j: point - sj.center,
            dir: nhat,
            k: kn,
        };
        out.n += 1;
        out.overlap_ratio = out.overlap_ratio.max(delta / t_thin);
        fn_sum += fn_;
        centre += point * fn_;
        normal += nhat * fn_;
    }
    if fn_sum <= 0.0 || normal.norm() == 0.0 {
        *tang = 0.0;
        return out;
    }
    let point = centre / fn_sum;
    let nbar = normal / normal.norm();
    let that = V2::new(-nbar.y, nbar.x);
    let (lever_i, lever_j) = (point - si.center, point - sj.center);
    let vrel = vel_at(j, lever_j) - vel_at(i, lever_i);
    let mut fs = *tang - ks * vrel.dot(&that) * ff.dt;
    let cap = ff.mu * fn_sum;
    let stick = fs.abs() <= cap;
    if !stick {
        fs = cap.copysign(fs);
    }
    *tang = fs;
    out.parts[out.n] = Part {
        f: that * fs,
        lever_i,
        lever_j,
        dir: that,
        k: if stick { ks } else { 0.0 },
    };
    out.n += 1;
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cp(a: &Segment, b: &Segment) -> (V2, V2) {
        let (pa, pb, _, _) = closest_points(a, b);
        (pa, pb)
    }

    fn seg(x: f64, y: f64, angle: f64) -> Segment {
        Segment::new(V2::new(x, y), angle, 100e-9, 1e-9)
    }

    #[test]
    fn parallel_faces_touch_at_both_ends_of_their_overlap() {
        let a = seg(0.0, 0.0, 0.0);
        let b = seg(50e-9, 0.9e-9, 0.0);
        let (pts, n) = manifold(&a, &b, 1e-9, cp(&a, &b));
        assert_eq!(n, 2);
        assert!((pts[0].0.x + 50e-9).abs() < 1e-15 && (pts[1].0.x - 100e-9).abs() < 1e-15);
    }

    #[test]
    fn a_slightly_tilted_pair_touches_only_where_it_overlaps() {
        let a = seg(0.0, 0.0, 0.0);
        // Tilted by −0.05°: the right end sits 0.17 nm deeper than the left one.
        let b = seg(0.0, 0.9e-9, -0.05f64.to_radians());
        let (pts, n) = manifold(&a, &b, 1e-9, cp(&a, &b));
        assert_eq!(n, 2);
        let d0 = (pts[0].1 - pts[0].0).norm();
        let d1 = (pts[1].1 - pts[1].0).norm();
        assert!((d0 - d1 - 0.1745e-9).abs() < 1e-12, "{d0} {d1}");
        // Tilted by −0.2°, the left end (1.25 nm apart) no longer touches.
        let c = seg(0.0, 0.9e-9, -0.2f64.to_radians());
        assert_eq!(manifold(&a, &c, 1e-9, cp(&a, &c)).1, 1);
    }

    #[test]
    fn crossing_axes_use_the_closest_points() {
        let a = seg(0.0, 0.0, 0.0);
        let b = seg(0.0, 100.5e-9, std::f64::consts::FRAC_PI_2);
        let (pts, n) = manifold(&a, &b, 1e-9, cp(&a, &b));
        assert_eq!(n, 1);
        assert!((pts[0].1.y - 0.5e-9).abs() < 1e-15);
    }
}
