//! The stiffness tensor of a body's springs, from which density scaling builds its mass.

use crate::dem::geometry::segment::V2;

/// A symmetric 2×2 stiffness tensor per unit depth, N/m²: Σ k d dᵀ over the springs acting on a
/// body, each of stiffness k along its unit direction d.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sym2 {
    pub xx: f64,
    pub xy: f64,
    pub yy: f64,
}

impl Sym2 {
    /// Add a spring of stiffness `k` along the unit vector `d`.
    #[inline]
    pub fn add(&mut self, k: f64, d: V2) {
        self.xx += k * d.x * d.x;
        self.xy += k * d.x * d.y;
        self.yy += k * d.y * d.y;
    }

    /// Add an isotropic stiffness `k`.
    #[inline]
    pub fn add_iso(&mut self, k: f64) {
        self.xx += k;
        self.yy += k;
    }

    #[inline]
    pub fn plus(self, o: Sym2) -> Sym2 {
        Sym2 {
            xx: self.xx + o.xx,
            xy: self.xy + o.xy,
            yy: self.yy + o.yy,
        }
    }

    /// self·v.
    #[inline]
    pub fn times(self, v: V2) -> V2 {
        V2::new(self.xx * v.x + self.xy * v.y, self.xy * v.x + self.yy * v.y)
    }

    /// The two eigenvalues, larger first.
    #[inline]
    pub fn eigenvalues(self) -> (f64, f64) {
        let mean = 0.5 * (self.xx + self.yy);
        let r = (0.25 * (self.xx - self.yy).powi(2) + self.xy * self.xy).sqrt();
        (mean + r, mean - r)
    }

    /// self⁻¹·v, for a positive definite self.
    #[inline]
    pub fn solve(self, v: V2) -> V2 {
        let det = self.xx * self.yy - self.xy * self.xy;
        V2::new(self.yy * v.x - self.xy * v.y, self.xx * v.y - self.xy * v.x) / det
    }
}
