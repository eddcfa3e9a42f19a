//! The weight ψ(ξ) of a segment's face along its axis for the conservative strip rule: 1 on the
//! face, falling linearly to 0 over the last length ℓ before a free end of the plate, and from 1
//! to 0 across a joint (over ℓ centred on it) so that two joined segments' weights sum to one.
//! No ray starts past a free end: there it would cross the plate the end rests on. Each free
//! end's ramp loses ℓ/2 of the plate's length, so ψ stands at L/(L − ℓ) on the flat part of a
//! plate of length L with two free ends: the weights integrate to L, and two parallel plates
//! face to face push each other with P·L, as the ray rule and physics.md §5 have it.
//!
//! With sharp face ends the strip energy ½W·(covered length) has a kink wherever a neighbour's
//! face end passes one of this face's ends (at a free end or at a joint): the sideways cover
//! force ½W switches off at once. Weighing the covered length by ψ makes that force ½W·ψ(ξ_end),
//! continuous, at the price of a stiffness ½W/ℓ along the axis while an end is in a ramp.

/// ψ of one segment in its own axis coordinate ξ (m): [`Fringe::height`] between the ramps,
/// 0 outside [`Fringe::lo`, `Fringe::hi`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Fringe {
    /// Where ψ reaches 0 below and above, m.
    pub(super) lo: f64,
    pub(super) hi: f64,
    /// Length of each ramp, m (0: a sharp face on [lo, hi]).
    pub(super) ell: f64,
    /// ψ on the flat part: L/(L − ℓ) for a plate of length L (1 for a sharp face).
    pub(super) height: f64,
}

impl Fringe {
    /// The weight of a face of half length `a` whose ends are free or joints (`joint_lo`,
    /// `joint_hi`), with ramps of length `ell` (at most `a`, so the two never overlap), on a
    /// plate of length `plate_len` (m) with two free ends.
    pub(super) fn new(a: f64, ell: f64, joint_lo: bool, joint_hi: bool, plate_len: f64) -> Fringe {
        let ell = ell.clamp(0.0, a);
        let reach = |joint: bool| if joint { 0.5 * ell } else { 0.0 };
        Fringe {
            lo: -a - reach(joint_lo),
            hi: a + reach(joint_hi),
            ell,
            height: if ell > 0.0 {
                plate_len / (plate_len - ell)
            } else {
                1.0
            },
        }
    }

    /// ψ(ξ).
    pub(super) fn at(&self, x: f64) -> f64 {
        if x <= self.lo || x >= self.hi {
            return 0.0;
        }
        if self.ell == 0.0 {
            return self.height;
        }
        self.height
            * ((self.hi - x) / self.ell)
                .min((x - self.lo) / self.ell)
                .min(1.0)
    }

    /// |dψ/dξ| at ξ, 1/m.
    pub(super) fn slope(&self, x: f64) -> f64 {
        let psi = self.at(x);
        if psi > 0.0 && psi < self.height {
            self.height / self.ell
        } else {
            0.0
        }
    }
}

/// The hat φ of one strip centre c for the conservative rule: the strip energy density is
/// interpolated linearly between strip centres (spacing Δs), so the energy a face end moves is
/// continuous as that end crosses from one strip to the next. The first and last hats stay at
/// 1 outwards, so the hats sum to one everywhere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Hat {
    pub(super) c: f64,
    pub(super) ds: f64,
    pub(super) first: bool,
    pub(super) last: bool,
}

impl Hat {
    /// φ(ξ).
    pub(super) fn at(&self, x: f64) -> f64 {
        if (self.first && x <= self.c) || (self.last && x >= self.c) {
            return 1.0;
        }
        (1.0 - (x - self.c).abs() / self.ds).max(0.0)
    }

    /// |dφ/dξ| at ξ, 1/m.
    pub(super) fn slope(&self, x: f64) -> f64 {
        if (self.first && x <= self.c) || (self.last && x >= self.c) || self.at(x) == 0.0 {
            0.0
        } else {
            1.0 / self.ds
        }
    }

    /// Where φ > 0.
    fn support(&self) -> (f64, f64) {
        (
            if self.first {
                f64::NEG_INFINITY
            } else {
                self.c - self.ds
            },
            if self.last {
                f64::INFINITY
            } else {
                self.c + self.ds
            },
        )
    }
}

impl Fringe {
    /// ∫ ψ φ over [x0, x1] for the hat φ, m: exact (Simpson's rule on the pieces between the
    /// kinks of the two piecewise-linear factors).
    pub(super) fn weighted(&self, x0: f64, x1: f64, hat: &Hat) -> f64 {
        let (s0, s1) = hat.support();
        // The common case: a whole inner hat on the flat part of ψ.
        if x0 <= s0 && x1 >= s1 && s0 >= self.lo + self.ell && s1 <= self.hi - self.ell {
            return self.height * hat.ds;
        }
        let (x0, x1) = (x0.max(self.lo).max(s0), x1.min(self.hi).min(s1));
        if x1 <= x0 {
            return 0.0;
        }
        let mut cuts = [
            x0,
            hat.c - hat.ds,
            hat.c,
            hat.c + hat.ds,
            self.lo + self.ell,
            self.hi - self.ell,
            x1,
        ];
        cuts.sort_by(f64::total_cmp);
        let f = |x: f64| self.at(x) * hat.at(x);
        let mut sum = 0.0;
        let (mut last, mut f_last) = (x0, f(x0));
        for &c in cuts.iter() {
            let c = c.clamp(x0, x1);
            if c > last {
                let m = 0.5 * (last + c);
                // Each piece starts where the last one ended: its value there is reused.
                let f_c = f(c);
                sum += (c - last) / 6.0 * (f_last + 4.0 * f(m) + f_c);
                (last, f_last) = (c, f_c);
            }
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hat that is 1 everywhere, to weigh ψ alone.
    const FLAT: Hat = Hat {
        c: 0.0,
        ds: 1.0,
        first: true,
        last: true,
    };

    /// The exact weight against a midpoint sum, for ψ alone.
    #[test]
    fn the_weight_of_psi_is_its_quadrature() {
        for (jl, jh) in [(false, false), (true, false), (false, true), (true, true)] {
            let f = Fringe::new(25e-9, 4.8e-9, jl, jh, 100e-9);
            for (x0, x1) in [
                (-40e-9, 40e-9),
                (-27e-9, -21e-9),
                (20e-9, 29e-9),
                (-3e-9, 2e-9),
            ] {
                let n = 20_000;
                let h = (x1 - x0) / n as f64;
                let q: f64 = (0..n).map(|s| f.at(x0 + (s as f64 + 0.5) * h) * h).sum();
                let w = f.weighted(x0, x1, &FLAT);
                assert!((w - q).abs() < 1e-6 * (x1 - x0), "{jl} {jh} {x0} {x1}");
            }
        }
    }

    /// The hats sum to one, and ∫ψφ matches a midpoint sum.
    #[test]
    fn hats_partition_unity_and_their_weights_are_exact() {
        let (a, ds) = (25e-9, 2.5e-9);
        let f = Fringe::new(a, 2.0 * ds, true, false, 4.0 * a);
        let k = 21;
        let x_start = -a - ds;
        let hats: Vec<Hat> = (0..k)
            .map(|s| Hat {
                c: x_start + (s as f64 + 0.5) * ds,
                ds,
                first: s == 0,
                last: s == k - 1,
            })
            .collect();
        for q in 0..200 {
            let x = -30e-9 + 60e-9 * q as f64 / 199.0;
            let sum: f64 = hats.iter().map(|h| h.at(x)).sum();
            assert!((sum - 1.0).abs() < 1e-12, "{x}: {sum}");
        }
        let total: f64 = hats.iter().map(|h| f.weighted(-1.0, 1.0, h)).sum();
        assert!((total - f.weighted(-1.0, 1.0, &FLAT)).abs() < 1e-12 * a);
        for h in &hats[..3] {
            let (x0, x1) = (-26.3e-9, -20.1e-9);
            let n = 20_000;
            let step = (x1 - x0) / n as f64;
            let mid: f64 = (0..n)
                .map(|s| {
                    let x = x0 + (s as f64 + 0.5) * step;
                    f.at(x) * h.at(x) * step
                })
                .sum();
            assert!((f.weighted(x0, x1, h) - mid).abs() < 1e-6 * (x1 - x0));
        }
    }

    /// Two joined segments' weights add up across the joint to the height of their flat parts,
    /// and the weights of a plate, rigid or of two segments, integrate to its length.
    #[test]
    fn joints_partition_the_face_and_plates_keep_their_length() {
        let (a, ell) = (25e-9, 4.8e-9);
        let left = Fringe::new(a, ell, false, true, 4.0 * a);
        let right = Fringe::new(a, ell, true, false, 4.0 * a);
        let height = left.at(0.0);
        assert!((height - 4.0 * a / (4.0 * a - ell)).abs() < 1e-15);
        for s in 0..100 {
            let x = -3e-9 + 6e-9 * s as f64 / 99.0;
            let sum = left.at(x + a) + right.at(x - a);
            assert!((sum - height).abs() < 1e-12, "{x}: {sum}");
        }
        let pair = left.weighted(-1.0, 1.0, &FLAT) + right.weighted(-1.0, 1.0, &FLAT);
        assert!((pair - 4.0 * a).abs() < 1e-12 * a, "{pair}");
        let rigid = Fringe::new(a, ell, false, false, 2.0 * a);
        assert!((rigid.weighted(-1.0, 1.0, &FLAT) - 2.0 * a).abs() < 1e-12 * a);
        assert_eq!(left.at(-a), 0.0);
    }
}
