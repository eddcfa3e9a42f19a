//! The coefficient of local (Cundall) damping: constant, or adaptive to the assembly's power.
//!
//! Local damping removes α|F| from each force component against the velocity. At the constant
//! α = 0.7 of physics.md §6 it also brakes coherent slow motions, which are what a stage's
//! steps go to: a stack of 20 parallel plates relaxes about twice as fast at α = 0.3 (1 250
//! steps a stage against 2 000–2 500), but random fabrics at α = 0.3 rattle and converge 5 of
//! 13 stages where α = 0.7 converges 12 (docs/measurements.md, sessions 31 and 32). The
//! adaptive coefficient keeps both: α on every step where the bodies' total power Σ F·v + τω is
//! negative (they move against their forces: a rattle, an overshoot), easing geometrically
//! toward [`FLOOR`] while it stays non-negative. The coefficient carries over from one stage
//! to the next (a stage's first step, its velocities zeroed, eases it): over twenty 20-plate
//! fabrics at 10 000 steps a stage, 215 of 260 stages converged in 7.5e7 segment-steps, 204 in
//! 8.6e7 when each stage started again at α, and 196 in 9.6e7 under plain Cundall damping.

/// The coefficient the adaptive scheme eases toward while the bodies move with their forces
/// (never above the spec's α): the α at which a parallel stack relaxes fastest of 0.15, 0.3,
/// 0.5 and 0.7, and which, adaptive, converged more stages of twelve 20-plate fabrics than 0.15
/// (session 32).
pub const FLOOR: f64 = 0.3;
/// Factor on the coefficient's excess over the floor per step of non-negative power: the
/// coefficient halves its way to the floor in about 70 steps.
pub const EASE: f64 = 0.99;

/// The current damping coefficient of a stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveDamping {
    /// The spec's α (`solver.damping`): the coefficient after a step of negative power.
    pub alpha: f64,
    /// Whether the coefficient adapts at all (plain Cundall damping keeps α).
    pub adaptive: bool,
    now: f64,
}

impl AdaptiveDamping {
    pub fn new(alpha: f64, adaptive: bool) -> Self {
        Self {
            alpha,
            adaptive,
            now: alpha,
        }
    }

    /// The coefficient of the current step.
    #[inline]
    pub fn now(&self) -> f64 {
        self.now
    }

    /// Continue at the coefficient `now` a checkpoint recorded.
    pub fn resume(&mut self, now: f64) {
        self.now = now;
    }

    /// Take the bodies' power Σ F·v + τω of this step (W/m in scaled time; only its sign
    /// counts): α if negative, otherwise one step closer to the floor.
    pub fn update(&mut self, power: f64) {
        if !self.adaptive {
            return;
        }
        let floor = FLOOR.min(self.alpha);
        self.now = if power < 0.0 {
            self.alpha
        } else {
            floor + (self.now - floor) * EASE
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_coefficient_eases_to_the_floor_and_jumps_back_on_negative_power() {
        let mut d = AdaptiveDamping::new(0.7, true);
        assert_eq!(d.now(), 0.7);
        for k in 1..=100 {
            d.update(1.0);
            let want = FLOOR + (0.7 - FLOOR) * EASE.powi(k);
            assert!((d.now() - want).abs() < 1e-12, "step {k}: {}", d.now());
        }
        // Zero power (a stage's first step, every velocity zero) eases too.
        let before = d.now();
        d.update(0.0);
        assert!(d.now() < before);
        d.update(-1e-30);
        assert_eq!(d.now(), 0.7);
    }

    #[test]
    fn plain_cundall_damping_keeps_alpha_and_a_low_alpha_is_its_own_floor() {
        let mut plain = AdaptiveDamping::new(0.7, false);
        for _ in 0..50 {
            plain.update(1.0);
        }
        assert_eq!(plain.now(), 0.7);
        let mut low = AdaptiveDamping::new(0.2, true);
        for _ in 0..50 {
            low.update(1.0);
        }
        assert_eq!(low.now(), 0.2);
    }
}
