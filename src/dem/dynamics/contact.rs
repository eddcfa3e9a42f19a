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

/// One force of a contact: `f` acts on j (−f on i) at the given levers, with stiffness `k`
/// (N/m²) along the unit direction `dir`. For the tangential spring `k` is k_s even while it
/// slips: density scaling sets the masses from it, and the spring takes hold again as soon as
/// the slip reverses (a body made light by a slip of stiffness 0 overshot and slid back and
/// forth at the Coulomb limit for as long as it was loaded).
#[derive(Debug, Clone, Copy, Default)]
pub struct Part {
    pub f: V2,
    pub lever_i: V2,
    pub lever_j: V2,
    pub k: f64,
    pub dir: V2,
}

/// What every listed pair reports each step: its surface gap (negative when overlapping, m;
/// beyond half the neighbour skin only a lower bound of it) and how many forces it carries.
/// Most listed pairs are not in contact; their forces live apart, in [`ContactForces`], so the
/// record that every pair writes, and the reduction reads for every pair, is 16 bytes, not 248.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactOut {
    pub gap: f64,
    /// Forces in the pair's [`ContactForces`] (0: none, and those are stale).
    pub n: u32,
}

/// The forces of one contact: up to two normal springs and the tangential spring. Written
/// only while the pair is in contact; read only where its [`ContactOut::n`] is above 0.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactForces {
    pub parts: [Part; 3],
    /// Deepest overlap / thinner thickness.
    pub overlap_ratio: f64,
    /// Energy stored in the springs, J/m: ½k_n δ² per normal spring, ½F_s²/k_s tangential.
    pub energy: f64,
}

/// Closest point of the axis of `s` to the point p.
fn closest_on_axis(s: &Segment, p: V2) -> V2 {
    let t = (p - s.center).dot(&s.axis).clamp(-s.half_len, s.half_len);
    s.center + s.axis * t
}

/// Where a contact pushes: up to two pairs of points (on i's axis, on j's axis), and for
/// near-parallel axes the length of the overlap of their projections whose surfaces lie within
/// `h_close` of each other.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Manifold {
    pts: [(V2, V2); 2],
    n: usize,
    /// Length of the overlap closer than `h_close`, m (0 off the near-parallel branch).
    close: f64,
}

/// The ends of the overlap for near-parallel axes, else `closest`, the closest points of the
/// two axes. The surface gap varies linearly along the overlap, from its value at one end to
/// its value at the other, so the close length is the part of that line below `h_close`: it
/// changes continuously as the plates move, also when one end comes into contact.
fn manifold(si: &Segment, sj: &Segment, half_t: f64, h_close: f64, closest: (V2, V2)) -> Manifold {
    let mut m = Manifold {
        pts: [(V2::zeros(), V2::zeros()); 2],
        n: 0,
        close: 0.0,
    };
    if cross(si.axis, sj.axis).abs() < PARALLEL_SIN {
        let (e1, e2) = sj.ends();
        let (r1, r2) = (
            (e1 - si.center).dot(&si.axis),
            (e2 - si.center).dot(&si.axis),
        );
        let lo = (-si.half_len).max(r1.min(r2));
        let hi = si.half_len.min(r1.max(r2));
        if hi > lo {
            let mut gaps = [0.0; 2];
            for (k, xi) in [lo, hi].into_iter().enumerate() {
                let p = si.center + si.axis * xi;
                let q = closest_on_axis(sj, p);
                let d = (q - p).norm();
                gaps[k] = d - half_t;
                if d < half_t && d > 0.0 {
                    m.pts[m.n] = (p, q);
                    m.n += 1;
                }
            }
            let (g0, g1) = (gaps[0].min(gaps[1]), gaps[0].max(gaps[1]));
            let frac = if g1 <= h_close {
                1.0
            } else if g0 >= h_close {
                0.0
            } else {
                (h_close - g0) / (g1 - g0)
            };
            m.close = frac * (hi - lo);
        }
    }
    if m.n == 0 {
        let (pa, pb) = closest;
        let d = (pb - pa).norm();
        if d < half_t && d > 0.0 {
            m.pts[0] = (pa, pb);
            m.n = 1;
        }
    }
    m
}

/// Mechanical contact of pair (i, j) with Coulomb friction, into `out` and, while in contact,
/// `cf` (its parts beyond `out.n` are left as they were); updates the tangential history.
#[allow(clippy::too_many_arguments)]
pub fn contact(
    (i, j, img): (usize, usize, i32),
    bodies: &Bodies,
    segs: &[Segment],
    cell: &Cell,
    tables: &PairTables,
    ff: &ForceField,
    tang: &mut f64,
    out: &mut ContactOut,
    cf: &mut ContactForces,
) {
    out.n = 0;
    let si = segs[i];
    let mut sj = segs[j];
    sj.center = cell.image(sj.center, img);
    let half_t = 0.5 * (si.thick + sj.thick);
    // Most listed pairs are far from touching, and their gap only bounds the step cap, which
    // never exceeds a quarter of the skin: a lower bound beyond half the skin serves as well
    // as the exact gap and saves the closest-point search.
    let bound = (sj.center - si.center).norm() - si.half_len - sj.half_len - half_t;
    if bound > 0.5 * ff.skin {
        *tang = 0.0;
        out.gap = bound;
        return;
    }
    let (pa, pb, _, _) = closest_points(&si, &sj);
    let gap = (pb - pa).norm() - half_t;
    out.gap = gap;
    if gap >= 0.0 {
        *tang = 0.0;
        return;
    }
    cf.overlap_ratio = 0.0;
    cf.energy = 0.0;
    let table = tables.get(bodies.mineral[i], bodies.mineral[j]);
    let m = manifold(&si, &sj, half_t, table.h_min, (pa, pb));
    let (pts, np) = (m.pts, m.n);
    let t_thin = si.thick.min(sj.thick);
    let (mut kn, mut ks) = ff.contact_stiffness(t_thin);
    // Faces in the primary minimum pull together with up to the law's strongest attraction
    // over the length where they are that close; the springs stiffen so that pull still
    // overlaps them at most the admissible fraction of the thinner plate (k_n is set from the
    // stage stress, which can be a thousand times weaker than the van der Waals pull at
    // contact). The close length, not whether the second end touches, sets the stiffness: a
    // stiffness that jumped when that end came into contact made the pair chatter.
    let k_att = table.max_attraction * m.close / (2.0 * ff.overlap_ratio * t_thin);
    if k_att > kn {
        ks *= k_att / kn;
        kn = k_att;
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
        cf.energy += 0.5 * kn * delta * delta;
        cf.parts[out.n as usize] = Part {
            f: nhat * fn_,
            lever_i: point - si.center,
            lever_j: point - sj.center,
            k: kn,
            dir: nhat,
        };
        out.n += 1;
        cf.overlap_ratio = cf.overlap_ratio.max(delta / t_thin);
        fn_sum += fn_;
        centre += point * fn_;
        normal += nhat * fn_;
    }
    if fn_sum <= 0.0 || normal.norm() == 0.0 {
        *tang = 0.0;
        return;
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
    if ks > 0.0 {
        cf.energy += 0.5 * fs * fs / ks;
    }
    cf.parts[out.n as usize] = Part {
        f: that * fs,
        lever_i,
        lever_j,
        k: ks,
        dir: that,
    };
    out.n += 1;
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
        let Manifold { pts, n, .. } = manifold(&a, &b, 1e-9, 0.4e-9, cp(&a, &b));
        assert_eq!(n, 2);
        assert!((pts[0].0.x + 50e-9).abs() < 1e-15 && (pts[1].0.x - 100e-9).abs() < 1e-15);
    }

    #[test]
    fn a_slightly_tilted_pair_touches_only_where_it_overlaps() {
        let a = seg(0.0, 0.0, 0.0);
        // Tilted by −0.05°: the right end sits 0.17 nm deeper than the left one.
        let b = seg(0.0, 0.9e-9, -0.05f64.to_radians());
        let Manifold { pts, n, .. } = manifold(&a, &b, 1e-9, 0.4e-9, cp(&a, &b));
        assert_eq!(n, 2);
        let d0 = (pts[0].1 - pts[0].0).norm();
        let d1 = (pts[1].1 - pts[1].0).norm();
        assert!((d0 - d1 - 0.1745e-9).abs() < 1e-12, "{d0} {d1}");
        // Tilted by −0.2°, the left end (1.25 nm apart) no longer touches.
        let c = seg(0.0, 0.9e-9, -0.2f64.to_radians());
        assert_eq!(manifold(&a, &c, 1e-9, 0.4e-9, cp(&a, &c)).n, 1);
    }

    /// A pair tilted by θ, b's centre placed so that b's left end has surface gap `g_left`. The
    /// distance from a's axis at ξ = ∓a cos θ (b's ends projected) to b's axis is
    /// cos θ (y0 ± a sin θ).
    fn tilted(g_left: f64, theta: f64) -> (Segment, Segment) {
        let a = seg(0.0, 0.0, 0.0);
        let y0 = (1e-9 + g_left) / theta.cos() - 100e-9 * theta.sin();
        (a, seg(0.0, y0, -theta))
    }

    #[test]
    fn the_close_length_is_continuous_when_the_second_end_touches() {
        let th = 0.1f64.to_radians();
        let h_c = 0.4e-9;
        let (a, b) = tilted(-1e-13, th);
        let m_in = manifold(&a, &b, 1e-9, h_c, cp(&a, &b));
        let (a, b) = tilted(1e-13, th);
        let m_out = manifold(&a, &b, 1e-9, h_c, cp(&a, &b));
        assert_eq!((m_in.n, m_out.n), (2, 1));
        // Both ends are within h_c: the whole overlap (2a cos θ) is close on either side.
        let l_ov = 200e-9 * th.cos();
        assert!((m_in.close - l_ov).abs() < 1e-15 && (m_out.close - l_ov).abs() < 1e-15);
        // Tilted by 0.3°, left end 1.5 h_c open, right end in contact: the close part is
        // where the linear gap profile lies below h_c.
        let th = 0.3f64.to_radians();
        let l_ov = 200e-9 * th.cos();
        let (a, b) = tilted(1.5 * h_c, th);
        let m = manifold(&a, &b, 1e-9, h_c, cp(&a, &b));
        let y0 = b.center.y;
        let g_l = th.cos() * (y0 + 100e-9 * th.sin()) - 1e-9;
        let g_r = th.cos() * (y0 - 100e-9 * th.sin()) - 1e-9;
        assert!(g_r < 0.0 && m.n == 1);
        let want = l_ov * (h_c - g_r) / (g_l - g_r);
        // (1e-5: the manifold measures to b's end point, which lies 3 pm beyond the foot of
        // the perpendicular at this tilt.)
        assert!((m.close - want).abs() < 1e-5 * want, "{} {want}", m.close);
        // Farther apart than h_c everywhere: nothing is close.
        let (a, b) = tilted(10.0 * h_c, 0.0);
        assert_eq!(manifold(&a, &b, 1e-9, h_c, cp(&a, &b)).close, 0.0);
    }

    #[test]
    fn crossing_axes_use_the_closest_points() {
        let a = seg(0.0, 0.0, 0.0);
        let b = seg(0.0, 100.5e-9, std::f64::consts::FRAC_PI_2);
        let Manifold { pts, n, .. } = manifold(&a, &b, 1e-9, 0.4e-9, cp(&a, &b));
        assert_eq!(n, 1);
        assert!((pts[0].1.y - 0.5e-9).abs() < 1e-15);
    }
}
