//! A plate segment as a rectangle: axis from c − a·u to c + a·u, thickness t. Contact uses the
//! rounded-end (capsule) approximation; the double layer uses rays cast along the face normals.

use nalgebra::Vector2;

pub type V2 = Vector2<f64>;

/// 2-D cross product a × b (z component).
#[inline]
pub fn cross(a: V2, b: V2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// A segment's pose and size, all in m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub center: V2,
    /// Unit vector along the axis.
    pub axis: V2,
    /// Half length a.
    pub half_len: f64,
    /// Thickness t.
    pub thick: f64,
}

impl Segment {
    pub fn new(center: V2, angle: f64, half_len: f64, thick: f64) -> Segment {
        Segment {
            center,
            axis: V2::new(angle.cos(), angle.sin()),
            half_len,
            thick,
        }
    }

    /// Unit normal (axis rotated by +90°).
    #[inline]
    pub fn normal(&self) -> V2 {
        V2::new(-self.axis.y, self.axis.x)
    }

    /// Half extents in x and y of the box around the rounded rectangle: the axis's own
    /// extent plus the end caps' radius (half the thickness) in every direction, m.
    pub fn half_extents(&self) -> (f64, f64) {
        let r = 0.5 * self.thick;
        (
            self.axis.x.abs() * self.half_len + r,
            self.axis.y.abs() * self.half_len + r,
        )
    }

    pub fn ends(&self) -> (V2, V2) {
        let d = self.axis * self.half_len;
        (self.center - d, self.center + d)
    }
}

/// Closest points between the axes of two segments: (point on a, point on b, parameter on a in
/// [−a_a, a_a], parameter on b).
pub fn closest_points(a: &Segment, b: &Segment) -> (V2, V2, f64, f64) {
    let r = b.center - a.center;
    let (ua, ub) = (a.axis, b.axis);
    let c = ua.dot(&ub);
    let (ra, rb) = (r.dot(&ua), r.dot(&ub));
    let denom = 1.0 - c * c;
    let clamp_a = |s: f64| s.clamp(-a.half_len, a.half_len);
    let clamp_b = |s: f64| s.clamp(-b.half_len, b.half_len);
    let mut s = if denom > 1e-12 {
        clamp_a((ra - c * rb) / denom)
    } else {
        // Parallel axes: the middle of the overlap of their projections.
        let lo = (-a.half_len).max(ra - b.half_len);
        let hi = a.half_len.min(ra + b.half_len);
        clamp_a(0.5 * (lo + hi))
    };
    let mut t = clamp_b(c * s - rb);
    s = clamp_a(c * t + ra);
    t = clamp_b(c * s - rb);
    (a.center + ua * s, b.center + ub * t, s, t)
}

/// The strips of one face of `a` whose normal rays hit the facing face of `b`.
///
/// Strip centres are at ξ along a's axis; each casts a ray from a's face along `side`·n_a. The
/// hit distance is linear in ξ: λ(ξ) = lambda0 + lambda1·ξ, over ξ in [xi_lo, xi_hi].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Facing {
    pub xi_lo: f64,
    pub xi_hi: f64,
    pub lambda0: f64,
    pub lambda1: f64,
    /// Hit position along b's axis is eta0 + eta1·ξ.
    pub eta0: f64,
    pub eta1: f64,
    /// +1 or −1: which face of a (along +n_a or −n_a).
    pub side: f64,
}

impl Facing {
    /// Where the rays from `a` (face `side` = ±1) meet b's near face, or None when they miss or
    /// run (almost) parallel to b. `rel` is b's centre relative to a's (minimum image).
    pub fn between(a: &Segment, b: &Segment, rel: V2, side: f64) -> Option<Facing> {
        Facing::between_over(a, b, rel, side, -a.half_len, a.half_len)
    }

    /// [`Facing::between`] for rays cast from a's axis over ξ in [lo, hi], which may reach past
    /// a's own ends (the fringe of the conservative strip rule).
    pub fn between_over(
        a: &Segment,
        b: &Segment,
        rel: V2,
        side: f64,
        lo: f64,
        hi: f64,
    ) -> Option<Facing> {
        let na = a.normal();
        let d = na * side;
        let ub = b.axis;
        let den = cross(d, ub);
        if den.abs() < 0.05 {
            return None;
        }
        let nb = b.normal();
        // b's face nearer to a's face: the one whose normal points back against the ray.
        let sb = if nb.dot(&d) < 0.0 { 1.0 } else { -1.0 };
        let q0 = rel + nb * (sb * 0.5 * b.thick);
        // Ray origin p(ξ) = (side·t_a/2) n_a + ξ u_a (relative to a's centre).
        let p0 = na * (side * 0.5 * a.thick);
        let r0 = q0 - p0;
        let ua = a.axis;
        // λ = (r × u_b)/(d × u_b), η = (r × d)/(d × u_b), with r = r0 − ξ u_a.
        let lambda0 = cross(r0, ub) / den;
        let lambda1 = -cross(ua, ub) / den;
        let eta0 = cross(r0, d) / den;
        let eta1 = -cross(ua, d) / den;
        // ξ range where |η| ≤ a_b, intersected with the extent of the rays.
        let (mut lo, mut hi) = (lo, hi);
        if eta1.abs() < 1e-15 {
            if eta0.abs() > b.half_len {
                return None;
            }
        } else {
            let x1 = (-b.half_len - eta0) / eta1;
            let x2 = (b.half_len - eta0) / eta1;
            lo = lo.max(x1.min(x2));
            hi = hi.min(x1.max(x2));
        }
        if lo >= hi {
            return None;
        }
        Some(Facing {
            xi_lo: lo,
            xi_hi: hi,
            lambda0,
            lambda1,
            eta0,
            eta1,
            side,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parallel_plates_face_each_other() {
        let a = Segment::new(V2::zeros(), 0.0, 100e-9, 1e-9);
        let b = Segment::new(V2::new(0.0, 6e-9), 0.0, 100e-9, 1e-9);
        let f = Facing::between(&a, &b, b.center - a.center, 1.0).unwrap();
        assert!((f.xi_lo + 100e-9).abs() < 1e-18 && (f.xi_hi - 100e-9).abs() < 1e-18);
        assert!((f.lambda0 - 5e-9).abs() < 1e-18 && f.lambda1.abs() < 1e-18);
        assert!(Facing::between(&a, &b, b.center - a.center, -1.0).is_none_or(|f| f.lambda0 < 0.0));
    }

    #[test]
    fn closest_points_crossing_and_parallel() {
        let a = Segment::new(V2::zeros(), 0.0, 1.0, 0.1);
        let b = Segment::new(V2::new(0.5, 1.0), std::f64::consts::FRAC_PI_2, 0.5, 0.1);
        let (pa, pb, _, _) = closest_points(&a, &b);
        assert!((pa - V2::new(0.5, 0.0)).norm() < 1e-12);
        assert!((pb - V2::new(0.5, 0.5)).norm() < 1e-12);
        let c = Segment::new(V2::new(1.5, 0.2), 0.0, 1.0, 0.1);
        let (pa, pc, _, _) = closest_points(&a, &c);
        assert!(((pa - pc).norm() - 0.2).abs() < 1e-12);
        assert!((pa.x - 0.75).abs() < 1e-12);
    }
}
