//! Quasi-static relaxation: explicit leapfrog with per-body density scaling, Cundall local
//! damping or FIRE, and a displacement cap.
//!
//! Static equilibria do not depend on masses, so each body's mass is set every step from the
//! stiffness acting on it, M_i = (K_i + k_floor I)(Δt / 2f)², putting every body at the same
//! fraction f of its own stability limit with Δt = 1 (scaled time). Thin montmorillonite layers
//! next to thick kaolinite then cost nothing extra. Under Cundall damping K_i is the 2×2 tensor
//! Σ k d dᵀ of the springs on body i, so the mass differs by direction: a plate held across its
//! faces by the double layer but free along its length moves along it at the pace of what holds
//! it there; and the segments of a flexible plate share one block-tridiagonal mass matrix in
//! which the joints weigh only on the motions that open or bend them (see [`super::chain`]).
//! FIRE uses the scalar Σ k, joints included. The rotational inertia comes from the scalar
//! Σ k |lever|².

use serde::{Deserialize, Serialize};

use super::bodies::{add_joint_stiffness, Bodies, Bond, Cell};
use super::chain::{BlockTri, M3, V3};
use super::damping::AdaptiveDamping;
use super::forces::Forces;
use super::stiffness::Sym2;
use crate::dem::geometry::segment::V2;
use crate::dem::pairs::H_MIN;
use crate::dem::spec::Scheme;

/// Integrator settings and the FIRE state.
#[derive(Debug, Clone, PartialEq)]
pub struct Integrator {
    pub scheme: Scheme,
    /// The Cundall damping coefficient α (`damping.alpha`) and the coefficient of the current
    /// step: α, or under [`Scheme::Adaptive`] one that follows the bodies' power.
    damping: AdaptiveDamping,
    /// Fraction f of the critical step.
    pub factor: f64,
    /// Largest displacement of any point of a body (or the platen) per step, m: a quarter of
    /// the neighbour-list skin, so no pair can come into range unseen within one step. Within
    /// that bound a body moves at most [`GAP_CAP`] of its smallest surface gap per step (but at
    /// least [`cap_floor`]): it can never tunnel through a neighbour, it slows down before it
    /// meets a stiff contact, it can slide and roll along the contacts it has, while a plate far
    /// from everything moves freely.
    pub cap: f64,
    /// Thickness of the thinnest plate, m (the platen's caps are fractions of it).
    pub t_min: f64,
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
    /// Each body's stiffness with the joints of its plate added (the scalar masses).
    k_all: Vec<f64>,
    kr_all: Vec<f64>,
    /// Flexible plates as (first body, segments, first bond), and the mass matrix of each from
    /// the last step (Cundall damping).
    chains: Vec<(usize, usize, usize)>,
    in_chain: Vec<bool>,
    chain_mass: Vec<BlockTri>,
    next_mass: BlockTri,
    chain_v: Vec<V3>,
    chain_r: Vec<V3>,
}

/// What [`Integrator::memory`] carries between stages: each body's translational stiffness
/// memory (scalar, N/m², and tensor xx, xy, yy), its rotational one (N·m/m), the platen's
/// (N/m²) and the damping coefficient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Memory {
    pub kt: Vec<f64>,
    pub ktt: Vec<[f64; 3]>,
    pub kr: Vec<f64>,
    pub ktop: f64,
    pub damping: f64,
}

/// What [`Integrator::motion`] carries across a checkpoint taken in the middle of a stage, beside
/// its [`Memory`]: the FIRE state (time step, mixing factor, steps of positive power) and the
/// mass matrix of each flexible plate from the last step (its diagonal and upper blocks,
/// column-major), which the next step uses to keep the plate's momentum. The velocities are
/// the bodies'.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Motion {
    pub fire_dt: f64,
    pub fire_a: f64,
    pub fire_pos: u32,
    pub chain_mass: Vec<(Blocks, Blocks)>,
}

/// 3×3 blocks of a flexible plate's mass matrix, each column-major.
pub type Blocks = Vec<[f64; 9]>;

/// Fraction of a body's smallest surface gap it may move in one step: one half, the most at which
/// two bodies moving towards each other still cannot pass through each other in one step.
const GAP_CAP: f64 = 0.5;
/// Smallest per-step displacement cap of a body in contact, as a fraction of its thickness
/// (physics.md §6: less than a tenth of a plate per step).
const MIN_CAP: f64 = 0.1;
/// The floor of a body's per-step cap, m, when its smallest surface gap is `gap`: a tenth of its
/// thickness ([`MIN_CAP`]) once it touches something, so it can slide and roll along its
/// contacts; while it touches nothing, no more than the floor gap h_min of physics.md §5, where
/// contact takes over from the double layer, so a body that closes its last gap in one step
/// overshoots into the contact by at most h_min. With a tenth of the thickness there too, thick
/// kaolinite plates (51 nm) of a loose first stage flew into each other at 5 nm a step and
/// overlapped by 11 % of their thickness within four steps. Plates thinner than 4 nm (single
/// montmorillonite layers) are not affected.
#[inline]
fn cap_floor(gap: f64, thick: f64) -> f64 {
    let floor = MIN_CAP * thick;
    if gap > 0.0 {
        floor.min(H_MIN)
    } else {
        floor
    }
}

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
    let (hi, lo) = d.eigenvalues();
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
            damping: AdaptiveDamping::new(alpha, scheme == Scheme::Adaptive),
            factor,
            cap,
            t_min,
            stiff_floor,
            damped: true,
            fire_dt: 1.0,
            fire_a: FIRE_A0,
            fire_pos: 0,
            kt: Vec::new(),
            ktt: Vec::new(),
            kr: Vec::new(),
            ktop: 0.0,
            k_all: Vec::new(),
            kr_all: Vec::new(),
            chains: Vec::new(),
            in_chain: Vec::new(),
            chain_mass: Vec::new(),
            next_mass: BlockTri::default(),
            chain_v: Vec::new(),
            chain_r: Vec::new(),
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

    /// What the integrator carries from one stage into the next: the stiffness memories of
    /// density scaling and the adaptive damping coefficient (a stage's start resets the rest).
    pub fn memory(&self) -> Memory {
        Memory {
            kt: self.kt.clone(),
            ktt: self.ktt.iter().map(|k| [k.xx, k.xy, k.yy]).collect(),
            kr: self.kr.clone(),
            ktop: self.ktop,
            damping: self.damping.now(),
        }
    }

    /// Take up a [`Memory`] of `n` bodies; false (and nothing changed) if it does not fit them.
    pub fn restore(&mut self, m: &Memory, n: usize) -> bool {
        if m.kt.len() != n || m.ktt.len() != n || m.kr.len() != n {
            return false;
        }
        self.kt.clone_from(&m.kt);
        self.ktt = m
            .ktt
            .iter()
            .map(|k| Sym2 {
                xx: k[0],
                xy: k[1],
                yy: k[2],
            })
            .collect();
        self.kr.clone_from(&m.kr);
        self.ktop = m.ktop;
        self.damping.resume(m.damping);
        true
    }

    /// What the integrator carries within a stage, beside its [`Memory`] (see [`Motion`]).
    pub fn motion(&self) -> Motion {
        let blocks = |m: &[M3]| m.iter().map(|b| b.as_slice().try_into().unwrap()).collect();
        Motion {
            fire_dt: self.fire_dt,
            fire_a: self.fire_a,
            fire_pos: self.fire_pos,
            chain_mass: self
                .chain_mass
                .iter()
                .map(|m| (blocks(&m.diag), blocks(&m.off)))
                .collect(),
        }
    }

    /// Take up a [`Motion`] of `n` bodies joined by `bonds`; false (and the FIRE state
    /// unchanged) if its flexible plates are not theirs.
    pub fn restore_motion(&mut self, m: &Motion, n: usize, bonds: &[Bond]) -> bool {
        self.find_chains(n, bonds);
        let fits = m.chain_mass.len() == self.chains.len()
            && m.chain_mass.iter().zip(&self.chains).all(|((d, o), c)| {
                d.is_empty() && o.is_empty() || d.len() == c.1 && o.len() + 1 == c.1
            });
        if !fits {
            return false;
        }
        let block = |b: &[f64; 9]| M3::from_column_slice(b);
        for (mass, (d, o)) in self.chain_mass.iter_mut().zip(&m.chain_mass) {
            *mass = BlockTri::from_blocks(d.iter().map(block), o.iter().map(block));
        }
        self.fire_dt = m.fire_dt;
        self.fire_a = m.fire_a;
        self.fire_pos = m.fire_pos;
        true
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
            Scheme::Cundall | Scheme::Adaptive => 1.0,
        }
    }

    /// Force component `f` on a degree of freedom moving at `v`, locally damped at the step's
    /// coefficient.
    fn damp(&self, f: f64, v: f64) -> f64 {
        self.damp_at(self.damping.now(), f, v)
    }

    /// Force component `f` locally damped at coefficient `alpha`.
    fn damp_at(&self, alpha: f64, f: f64, v: f64) -> f64 {
        if self.damped && self.scheme.is_local_damping() {
            f - alpha * f.abs() * v.signum() * (v != 0.0) as i32 as f64
        } else {
            f
        }
    }

    /// Find the flexible plates: runs of bodies joined by consecutive bonds.
    fn find_chains(&mut self, n: usize, bonds: &[Bond]) {
        self.chains.clear();
        self.in_chain.clear();
        self.in_chain.resize(n, false);
        let mut q = 0;
        while q < bonds.len() {
            let (first, b0) = (bonds[q].a as usize, q);
            while q + 1 < bonds.len() && bonds[q + 1].a == bonds[q].b {
                q += 1;
            }
            let len = bonds[q].b as usize - first + 1;
            self.chains.push((first, len, b0));
            self.in_chain[first..first + len].fill(true);
            q += 1;
        }
        self.chain_mass.clear();
        self.chain_mass
            .resize(self.chains.len(), BlockTri::default());
    }

    /// Advance one step. `top_load` is the downward force on the top platen (σ·width, N/m),
    /// or None to hold the platen fixed.
    pub fn step(
        &mut self,
        bodies: &mut Bodies,
        cell: &mut Cell,
        forces: &Forces,
        bonds: &[Bond],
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
        if self.damping.adaptive {
            let power: f64 = (0..n)
                .map(|i| forces.force[i].dot(&bodies.vel[i]) + forces.torque[i] * bodies.omega[i])
                .sum();
            self.damping.update(power);
        }
        if self.in_chain.len() != n {
            self.find_chains(n, bonds);
        }
        self.ktt.resize(n, Sym2::default());
        self.kt.resize(n, 0.0);
        self.kr.resize(n, 0.0);
        let cundall = self.scheme.is_local_damping();
        self.k_all.clear();
        self.kr_all.clear();
        if !cundall {
            self.k_all.extend_from_slice(&forces.stiff);
            self.kr_all.extend_from_slice(&forces.rot_stiff);
            add_joint_stiffness(bonds, &bodies.half_len, &mut self.k_all, &mut self.kr_all);
        }
        for i in 0..n {
            // A body whose mass rises keeps its momentum, not its velocity: mass scaling must
            // not inject kinetic energy. Under Cundall damping the stiffness memories hold what
            // acts on a segment from outside its plate (the joints enter each plate's mass
            // matrix in `chain_step`); under FIRE the joints enter the scalar masses.
            let (k_now, kr_now) = if cundall {
                (forces.stiff[i], forces.rot_stiff[i])
            } else {
                (self.k_all[i], self.kr_all[i])
            };
            let (kt0, kr0) = (self.kt[i], self.kr[i]);
            self.kt[i] = k_now.max(STIFF_DECAY * kt0);
            self.kr[i] = kr_now.max(STIFF_DECAY * kr0);
            if cundall && self.in_chain[i] {
                continue;
            }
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
            if cundall {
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
            let w = bodies.omega[i] + self.damp(forces.torque[i], bodies.omega[i]) / inertia * dt;
            self.advance(i, v, w, bodies, forces, dt);
        }
        if cundall {
            for c in 0..self.chains.len() {
                self.chain_step(c, bodies, forces, bonds, dt);
            }
        }
        if let Some(f) = top_net {
            let k0 = self.ktop;
            self.ktop = forces.top_stiff.max(STIFF_DECAY * k0);
            if self.ktop > k0 && k0 > 0.0 {
                cell.top_vel *= k0 / self.ktop;
            }
            let m = self.mass(self.ktop);
            // The platen keeps the constant α under the adaptive scheme too: its force is the
            // servo's error, and that is the variant measured (damping.rs).
            let mut v = cell.top_vel + self.damp_at(self.damping.alpha, f, cell.top_vel) / m * dt;
            let cap = self
                .cap
                .min((GAP_CAP * forces.top_gap).max(cap_floor(forces.top_gap, self.t_min)));
            v = v.clamp(-cap / dt, cap / dt);
            cell.top_vel = v;
            cell.top += v * dt;
        }
    }

    /// Cap a body's move at what its surroundings allow, then move it.
    fn advance(&self, i: usize, v: V2, w: f64, bodies: &mut Bodies, forces: &Forces, dt: f64) {
        let s = self.cap_scale(i, v, w, bodies, forces, dt);
        self.move_body(i, v * s, w * s, bodies, dt);
    }

    /// The factor (≤ 1) that brings body i's move within its cap.
    fn cap_scale(&self, i: usize, v: V2, w: f64, bodies: &Bodies, forces: &Forces, dt: f64) -> f64 {
        let reach = v.norm() * dt + w.abs() * bodies.half_len[i] * dt;
        let cap = self
            .cap
            .min((GAP_CAP * forces.min_gap[i]).max(cap_floor(forces.min_gap[i], bodies.thick[i])));
        if reach > cap {
            cap / reach
        } else {
            1.0
        }
    }

    fn move_body(&self, i: usize, v: V2, w: f64, bodies: &mut Bodies, dt: f64) {
        bodies.vel[i] = v;
        bodies.omega[i] = w;
        bodies.pos[i] += v * dt;
        bodies.angle[i] += w * dt;
    }

    /// One Cundall-damped step of flexible plate `c`: its segments' mass matrix is the
    /// outside stiffness of each (tensor and rotation, with their memories) plus the joints'
    /// stiffness as a matrix, all times (Δt/2f)².
    fn chain_step(
        &mut self,
        c: usize,
        bodies: &mut Bodies,
        forces: &Forces,
        bonds: &[Bond],
        dt: f64,
    ) {
        let (first, len, b0) = self.chains[c];
        let c2 = (0.5 / self.factor).powi(2);
        let fl = self.stiff_floor;
        let ell = bodies.half_len[first];
        let seg = first..first + len;
        for i in seg.clone() {
            self.ktt[i] = decayed(self.ktt[i], forces.stiff_t[i]);
        }
        let mut m = std::mem::take(&mut self.next_mass);
        m.reset(seg.clone().map(|i| {
            let k = self.ktt[i];
            let a2 = bodies.half_len[i].powi(2) / 3.0;
            let rot = self.kr[i].max(self.kt[i].max(fl) * a2) / (ell * ell);
            M3::new(k.xx + fl, k.xy, 0.0, k.xy, k.yy + fl, 0.0, 0.0, 0.0, rot) * c2
        }));
        let axis = |i: usize| V2::new(bodies.angle[i].cos(), bodies.angle[i].sin());
        for (q, b) in bonds[b0..b0 + len - 1].iter().enumerate() {
            let (a, e) = (b.a as usize, b.b as usize);
            let la = axis(a) * bodies.half_len[a];
            let lc = -axis(e) * bodies.half_len[e];
            m.add_joint(q, b.k_axial * c2, la, lc, b.k_bend * c2, ell);
        }
        if m.factor() {
            let (mut v, mut r) = (
                std::mem::take(&mut self.chain_v),
                std::mem::take(&mut self.chain_r),
            );
            v.clear();
            v.extend(
                seg.clone()
                    .map(|i| V3::new(bodies.vel[i].x, bodies.vel[i].y, ell * bodies.omega[i])),
            );
            r.clear();
            r.resize(2 * len, V3::zeros());
            let (p, x) = r.split_at_mut(len);
            // Keep the momentum or the velocity, whichever carries less kinetic energy.
            let old = &self.chain_mass[c];
            if old.len() == len {
                old.times(&v, p);
                x.copy_from_slice(p);
                m.solve(x);
                let ke_p: f64 = p.iter().zip(x.iter()).map(|(a, b)| a.dot(b)).sum();
                m.times(&v, p);
                let ke_v: f64 = p.iter().zip(v.iter()).map(|(a, b)| a.dot(b)).sum();
                if ke_p < ke_v {
                    v.copy_from_slice(x);
                }
            }
            // Cundall damping in the coordinates where the mass is the identity (M = L Lᵀ:
            // velocities Lᵀv, forces L⁻¹F), per component as for a lone body. There it always
            // removes energy, and it is no larger than the force each component feels, so it
            // cannot drive the plate as a whole, which the joints' stiffness does not weigh
            // down. (Per segment on F itself it would not sum to zero over the plate as the
            // joint forces do.)
            for (k, i) in seg.clone().enumerate() {
                let f = forces.force[i];
                p[k] = V3::new(f.x, f.y, forces.torque[i] / ell);
            }
            m.lower_solve(p);
            m.upper_times(&mut v);
            for (vk, fk) in v.iter_mut().zip(p.iter()) {
                *vk += V3::new(
                    self.damp(fk.x, vk.x),
                    self.damp(fk.y, vk.y),
                    self.damp(fk.z, vk.z),
                ) * dt;
            }
            m.upper_solve(&mut v);
            // One cap for the whole plate, the tightest of its segments': capping one segment
            // alone would open its joints.
            let mut scale: f64 = 1.0;
            for (k, i) in seg.clone().enumerate() {
                let vk = v[k];
                scale = scale.min(self.cap_scale(
                    i,
                    V2::new(vk.x, vk.y),
                    vk.z / ell,
                    bodies,
                    forces,
                    dt,
                ));
            }
            for (k, i) in seg.enumerate() {
                let vk = v[k] * scale;
                self.move_body(i, V2::new(vk.x, vk.y), vk.z / ell, bodies, dt);
            }
            self.chain_v = v;
            self.chain_r = r;
        }
        self.next_mass = std::mem::replace(&mut self.chain_mass[c], m);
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
