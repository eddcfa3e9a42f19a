//! Quasi-static relaxation: explicit leapfrog with per-body density scaling, Cundall local
//! damping or FIRE, and a displacement cap.
//!
//! Static equilibria do not depend on masses, so each body's mass is set every step from the
//! stiffness acting on it, M_i = (K_i + k_floor I)(Δt / 2f)², putting every body at the same
//! fraction f of its own stability limit with Δt = 1 (scaled time). Thin montmorillonite layers
//! next to thick kaolinite then cost nothing extra. Under Cundall damping K_i is the 2×2 tensor
//! Σ k d dᵀ of the springs on body i, so the mass differs by direction: a plate held across its
//! faces by the double layer but free along its length moves along it at the pace of what holds
//! it there. FIRE uses the scalar Σ k. The rotational inertia comes from the scalar
//! Σ k |lever|².

use super::bodies::{Bodies, Cell};
use super::forces::{Forces, Sym2};
use crate::dem::geometry::segment::V2;
use crate::dem::spec::Scheme;

/// Integrator settings and the FIRE state.
#[derive(Debug, Clone, PartialEq)]
pub struct Integrator {
    pub scheme: Scheme,
    /// Cundall damping coefficient α.
    pub alpha: f64,
    /// Fraction f of the critical step.
    pub factor: f64,
    /// Largest displacement of any point of a body (or the platen) per step, m: a quarter of
    /// the neighbour-list skin, so no pair can come into range unseen within one step. Within
    /// that bound a body moves at most [`GAP_CAP`] of its smallest surface gap per step (but at
    /// least [`MIN_CAP`] of its thickness): it can never tunnel through a neighbour, and it
    /// slows down before it meets a stiff contact, while a plate far from everything moves
    /// freely.
    pub cap: f64,
    /// Smallest per-step move of the platen, m: [`MIN_CAP`] of the thinnest plate.
    pub platen_min_cap: f64,
    /// Stiffness floor for bodies with no interaction, N/m².
    pub stiff_floor: f64,
    /// Apply damping at all (off for the energy-conservation check).
    pub damped: bool,
    fire_dt: f64,
    fire_a: f64,
    fire_pos: u32,
    /// Effective translational / rotational stiffness per body and of the platen: the current
    /// stiffness, or the previous value decayed by [`STIFF_DECAY`] per step if that is larger,
    /// so masses rise at once when a contact forms but fall only slowly.
    kt: Vec<f64>,
    ktt: Vec<Sym2>,
    kr: Vec<f64>,
    ktop: f64,
}

/// Fraction of a body's smallest surface gap it may move in one step: one half, the most at which
/// two bodies moving towards each other still cannot pass through each other in one step.
const GAP_CAP: f64 = 0.5;
/// Smallest per-step displacement cap, as a fraction of the body's thickness.
const MIN_CAP: f64 = 0.1;

/// Per-step decay of the effective stiffness.
const STIFF_DECAY: f64 = 0.99;

/// FIRE constants (Bitzek et al. 2006).
const FIRE_A0: f64 = 0.1;
const FIRE_NMIN: u32 = 5;
const FIRE_DT_MAX: f64 = 2.0;
/// FIRE halves its step on every reset, down to this floor. Density scaling already makes the
/// unit step stable for every body, so a smaller step buys nothing; with the floor of the
/// original scheme (0.02) a chattering contact anywhere drove the whole assembly down to a
/// step of 0.02, 2500 times slower in displacement per step, and stages stalled there.
const FIRE_DT_MIN: f64 = 1.0;

/// The effective stiffness tensor: the current one plus the positive part of the previous one
/// decayed by [`STIFF_DECAY`] minus it, so stiffness rises at once and falls slowly in every
/// direction.
fn decayed(prev: Sym2, now: Sym2) -> Sym2 {
    let d = Sym2 {
        xx: STIFF_DECAY * prev.xx - now.xx,
        xy: STIFF_DECAY * prev.xy - now.xy,
        yy: STIFF_DECAY * prev.yy - now.yy,
    };
    let mean = 0.5 * (d.xx + d.yy);
    let r = (0.25 * (d.xx - d.yy).powi(2) + d.xy * d.xy).sqrt();
    let (hi, lo) = (mean + r, mean - r);
    if lo >= 0.0 {
        return now.plus(d);
    }
    if hi <= 0.0 {
        return now;
    }
    // One positive eigenvalue: add hi·e eᵀ.
    let e1 = V2::new(d.xy, hi - d.xx);
    let e2 = V2::new(hi - d.yy, d.xy);
    let e = if e1.norm_squared() > e2.norm_squared() {
        e1
    } else {
        e2
    };
    let n2 = e.norm_squared();
    if n2 == 0.0 {
        return now;
    }
    let mut out = now;
    out.add(hi / n2, e);
    out
}

impl Integrator {
    /// `t_min` is the thinnest plate, m.
    pub fn new(
        scheme: Scheme,
        alpha: f64,
        factor: f64,
        cap: f64,
        stiff_floor: f64,
        t_min: f64,
    ) -> Self {
        Integrator {
            scheme,
            alpha,
            factor,
            cap,
            platen_min_cap: MIN_CAP * t_min,
            stiff_floor,
            damped: true,
            fire_dt: 1.0,
            fire_a: FIRE_A0,
            fire_pos: 0,
            kt: Vec::new(),
            ktt: Vec::new(),
            kr: Vec::new(),
            ktop: 0.0,
        }
    }

    /// Mass of a body with stiffness k.
    #[inline]
    pub fn mass(&self, k: f64) -> f64 {
        let c = 0.5 / self.factor;
        k.max(self.stiff_floor) * c * c
    }

    /// Mass tensor of a body with stiffness tensor k.
    fn mass_tensor(&self, k: Sym2) -> Sym2 {
        let c = 0.5 / self.factor;
        let c2 = c * c;
        Sym2 {
            xx: (k.xx + self.stiff_floor) * c2,
            xy: k.xy * c2,
            yy: (k.yy + self.stiff_floor) * c2,
        }
    }

    /// Reset the FIRE state and all velocities (start of a stage).
    pub fn reset(&mut self, bodies: &mut Bodies, cell: &mut Cell) {
        self.fire_dt = 1.0;
        self.fire_a = FIRE_A0;
        self.fire_pos = 0;
        bodies.vel.iter_mut().for_each(|v| *v = V2::zeros());
        bodies.omega.iter_mut().for_each(|w| *w = 0.0);
        cell.top_vel = 0.0;
    }

    /// Current time step in scaled units.
    pub fn dt(&self) -> f64 {
        match self.scheme {
            Scheme::Fire => self.fire_dt,
            Scheme::Cundall => 1.0,
        }
    }

    fn damp(&self, f: f64, v: f64) -> f64 {
        if self.damped && self.scheme == Scheme::Cundall {
            f - self.alpha * f.abs() * v.signum() * (v != 0.0) as i32 as f64
        } else {
            f
        }
    }

    /// Advance one step. `top_load` is the downward force on the top platen (σ·width, N/m),
    /// or None to hold the platen fixed.
    pub fn step(
        &mut self,
        bodies: &mut Bodies,
        cell: &mut Cell,
        forces: &Forces,
        top_load: Option<f64>,
    ) {
        let n = bodies.len();
        let top_net = top_load.map(|l| forces.top_force - l);
        if self.scheme == Scheme::Fire && self.damped {
            let mut power = 0.0;
            for i in 0..n {
                power += forces.force[i].dot(&bodies.vel[i]) + forces.torque[i] * bodies.omega[i];
            }
            if let Some(f) = top_net {
                power += f * cell.top_vel;
            }
            // FIRE's velocity reset is global for the bodies, so coherent modes (a column
            // compressing under the platen) keep their momentum; a body's rotation also stops
            // on its own when it turns against its torque, so one plate spinning past its
            // equilibrium cannot ride on the others' power. The platen is left out of the
            // reset: it follows its own net force, and resets caused by chattering contacts
            // would otherwise stall it (on unloading above all).
            let a = self.fire_a;
            if power <= 0.0 {
                bodies.vel.iter_mut().for_each(|v| *v = V2::zeros());
                bodies.omega.iter_mut().for_each(|w| *w = 0.0);
            }
            for i in 0..n {
                let f = forces.force[i];
                let fnorm = f.norm();
                if fnorm > 0.0 {
                    bodies.vel[i] =
                        bodies.vel[i] * (1.0 - a) + f * (a * bodies.vel[i].norm() / fnorm);
                }
                if forces.torque[i] * bodies.omega[i] < 0.0 {
                    bodies.omega[i] = 0.0;
                }
            }
            if let Some(f) = top_net {
                if f * cell.top_vel < 0.0 {
                    cell.top_vel = 0.0;
                }
            }
            if power > 0.0 {
                self.fire_pos += 1;
                if self.fire_pos > FIRE_NMIN {
                    self.fire_dt = (self.fire_dt * 1.1).min(FIRE_DT_MAX);
                    self.fire_a *= 0.99;
                }
            } else {
                self.fire_dt = (self.fire_dt * 0.5).max(FIRE_DT_MIN);
                self.fire_a = FIRE_A0;
                self.fire_pos = 0;
            }
        }
        let dt = self.dt();
        self.ktt.resize(n, Sym2::default());
        self.kt.resize(n, 0.0);
        self.kr.resize(n, 0.0);
        for i in 0..n {
            // A body whose mass rises keeps its momentum, not its velocity: mass scaling must
            // not inject kinetic energy.
            let (kt0, kr0) = (self.kt[i], self.kr[i]);
            self.kt[i] = forces.stiff[i].max(STIFF_DECAY * kt0);
            self.kr[i] = forces.rot_stiff[i].max(STIFF_DECAY * kr0);
            if self.kr[i] > kr0 && kr0 > 0.0 {
                bodies.omega[i] *= kr0 / self.kr[i];
            }
            // The rotational stiffness floor is the translational one times a²/3 (N·m/m),
            // not the translational floor itself: units matter here.
            let a2 = bodies.half_len[i].powi(2) / 3.0;
            let c = 0.5 / self.factor;
            let inertia =
                (self.kr[i].max(self.stiff_floor * a2) * c * c).max(self.mass(self.kt[i]) * a2);
            // Translation under Cundall damping: a mass tensor from the stiffness tensor, so a
            // plate between two parallel neighbours, stiff across its faces and free along its
            // length, slides at the pace of what holds it along its length, not across. FIRE
            // keeps the scalar mass (the tensor was measured with Cundall damping only).
            let mut v = bodies.vel[i];
            let f = forces.force[i];
            if self.scheme == Scheme::Cundall {
                let old = self.mass_tensor(self.ktt[i]);
                self.ktt[i] = decayed(self.ktt[i], forces.stiff_t[i]);
                let m = self.mass_tensor(self.ktt[i]);
                let p = old.times(v);
                let v_p = m.solve(p);
                if p.dot(&v_p) < v.dot(&m.times(v)) {
                    v = v_p;
                }
                v += m.solve(V2::new(self.damp(f.x, v.x), self.damp(f.y, v.y))) * dt;
            } else {
                if self.kt[i] > kt0 && kt0 > 0.0 {
                    v *= kt0.max(self.stiff_floor) / self.kt[i].max(self.stiff_floor);
                }
                v += f / self.mass(self.kt[i]) * dt;
            }
            let mut w =
                bodies.omega[i] + self.damp(forces.torque[i], bodies.omega[i]) / inertia * dt;
            let reach = v.norm() * dt + w.abs() * bodies.half_len[i] * dt;
            let cap = self
                .cap
                .min((GAP_CAP * forces.min_gap[i]).max(MIN_CAP * bodies.thick[i]));
            if reach > cap {
                let s = cap / reach;
                v *= s;
                w *= s;
            }
            bodies.vel[i] = v;
            bodies.omega[i] = w;
            bodies.pos[i] += v * dt;
            bodies.angle[i] += w * dt;
        }
        if let Some(f) = top_net {
            let k0 = self.ktop;
            self.ktop = forces.top_stiff.max(STIFF_DECAY * k0);
            if self.ktop > k0 && k0 > 0.0 {
                cell.top_vel *= k0 / self.ktop;
            }
            let m = self.mass(self.ktop);
            let mut v = cell.top_vel + self.damp(f, cell.top_vel) / m * dt;
            let cap = self
                .cap
                .min((GAP_CAP * forces.top_gap).max(self.platen_min_cap));
            v = v.clamp(-cap / dt, cap / dt);
            cell.top_vel = v;
            cell.top += v * dt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Sym2, b: Sym2) -> bool {
        (a.xx - b.xx).abs() < 1e-12 && (a.xy - b.xy).abs() < 1e-12 && (a.yy - b.yy).abs() < 1e-12
    }

    #[test]
    fn stiffness_rises_at_once_and_falls_slowly_in_each_direction() {
        let sym = |xx, xy, yy| Sym2 { xx, xy, yy };
        // Stiffer now in every direction: the current tensor.
        assert!(close(
            decayed(sym(1.0, 0.0, 1.0), sym(2.0, 0.5, 3.0)),
            sym(2.0, 0.5, 3.0)
        ));
        // Stiff along x before, along y now: x keeps 0.99 of its old value, y the new one.
        assert!(close(
            decayed(sym(10.0, 0.0, 0.0), sym(0.0, 0.0, 5.0)),
            sym(9.9, 0.0, 5.0)
        ));
        // A spring along 30° that let go: 0.99 of it, along the same direction.
        let d = V2::new(30f64.to_radians().cos(), 30f64.to_radians().sin());
        let mut prev = Sym2::default();
        prev.add(4.0, d);
        let mut want = Sym2::default();
        want.add(0.99 * 4.0, d);
        assert!(close(decayed(prev, Sym2::default()), want));
    }

    #[test]
    fn the_mass_tensor_inverts() {
        let m = Sym2 {
            xx: 3.0,
            xy: 1.0,
            yy: 2.0,
        };
        let v = V2::new(0.7, -1.3);
        assert!((m.solve(m.times(v)) - v).norm() < 1e-14);
    }
}
