//! The interaction loop, YADE-style: geometry (which faces meet, at what gap) → physics (the pair
//! table of the two minerals) → law (forces and torques).
//!
//! * Double layer + van der Waals by the strip rule ([`super::strip`]): each face is cut into
//!   strips; each strip casts a ray along its face normal and interacts with the first face it
//!   hits (nearer plates screen farther ones), with half the strip force from each side so
//!   Newton's third law holds. Platens (and side walls) act as mirror planes: a plate sees its
//!   own image at twice the gap.
//! * Mechanical contact between the rounded-end rectangles ([`super::contact`]): normal spring,
//!   no tension, incremental tangential spring with Coulomb slip, history kept only while in
//!   contact.
//! * Joint and bending springs of flexible plates (here).
//!
//! Pairs come from the neighbour list of [`super::neighbours`]. Per-body and per-pair work runs
//! in parallel with rayon into fixed slots; the sums are then taken in slot order, so results do
//! not depend on the thread count or schedule.

use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

use rayon::prelude::*;

use super::bodies::{Bodies, Bond, Cell};
use super::contact::{contact, ContactForces, ContactOut};
use super::layout::Layouts;
use super::neighbours::Interactions;
use super::stiffness::Sym2;
use super::strip::{body_pass, BodyOut, PassScratch, NO_REACTION};
use crate::dem::geometry::segment::{cross, Segment, V2};
use crate::dem::pairs::PairTables;

/// Material and law parameters of the interaction loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceField {
    /// Contact normal stiffness per unit depth of a contact whose thinner plate is `t_ref`
    /// thick, N/m²; a contact of thicker plates is softer in proportion, so every contact
    /// overlaps the same fraction of its thinner plate under the same force.
    pub k_n: f64,
    /// Contact tangential stiffness (same scaling), N/m².
    pub k_s: f64,
    /// Reference thickness of `k_n`, m.
    pub t_ref: f64,
    /// Largest admissible overlap / thinner thickness (physics.md §6: 2 %).
    pub overlap_ratio: f64,
    /// Coulomb friction coefficient.
    pub mu: f64,
    /// Largest interaction cut-off over the pair tables, m.
    pub h_cut: f64,
    /// Neighbour-list skin, m.
    pub skin: f64,
    /// Time step of the (scaled) integration, for the tangential spring increment.
    pub dt: f64,
    /// Strip forces as the exact gradient of the strip energy
    /// ([`crate::dem::spec::StripRule::Conservative`])
    /// instead of along each strip's ray.
    pub conservative: bool,
    /// Length of the conservative rule's fringe ramps, in strips ([`super::fringe`]).
    pub fringe_strips: f64,
}

impl ForceField {
    /// Normal and tangential contact stiffness of a contact whose thinner plate is `t` thick.
    #[inline]
    pub fn contact_stiffness(&self, t: f64) -> (f64, f64) {
        let s = self.t_ref / t;
        (self.k_n * s, self.k_s * s)
    }
}

/// Everything that acts on one body, gathered by [`Forces::reduce`].
#[derive(Debug, Clone, Copy, Default)]
struct BodySum {
    f: V2,
    torque: f64,
    stiff: f64,
    stiff_t: Sym2,
    rot_stiff: f64,
    scale: f64,
    partners: u32,
    min_gap: f64,
}

/// Forces, torques and stiffnesses of one evaluation; scratch kept between steps.
#[derive(Debug, Default)]
pub struct Forces {
    pub force: Vec<V2>,
    pub torque: Vec<f64>,
    /// Translational stiffness acting on each body from outside its plate, N/m² (for mass
    /// scaling; the integrator adds the joints of flexible plates itself).
    pub stiff: Vec<f64>,
    /// The same as a tensor, Σ k d dᵀ over the springs' directions, N/m².
    pub stiff_t: Vec<Sym2>,
    /// Rotational stiffness, N·m/m.
    pub rot_stiff: Vec<f64>,
    /// Sum of the magnitudes of the interaction forces on each body (unbalanced-force ratio).
    pub scale: Vec<f64>,
    /// Upward force of the plates on the top platen, N/m.
    pub top_force: f64,
    pub top_stiff: f64,
    /// Force of the plates on the bottom platen, N/m.
    pub bottom_force: f64,
    /// Largest contact overlap / thinner thickness.
    pub max_overlap_ratio: f64,
    /// Interacting partners (bodies with a strip hit or a contact) per body.
    pub partners: Vec<u32>,
    /// Smallest surface gap of each body to any neighbour or wall, m (for the step cap).
    pub min_gap: Vec<f64>,
    /// Smallest gap between the top platen and any plate end, m (for the platen's step cap).
    pub top_gap: f64,
    /// Per bond: the joint force on its first segment, at its joint end (N/m; the second
    /// segment gets the opposite), and the bending moment on the first segment (N·m/m).
    pub bond_force: Vec<(V2, f64)>,
    /// Strip-ray evaluations and pair checks of this evaluation.
    pub pair_evaluations: u64,
    /// Evaluate the potential energy too (for the energy-conservation check; off in runs, where
    /// nothing reads it and the strips' energy costs a table lookup each).
    pub track_energy: bool,
    /// Potential energy of the assembly per unit depth, J/m, when `track_energy` is set: ½W(h)Δs
    /// of every strip from each side, the platens' images, the contact springs and the joints.
    pub potential: f64,
    outs: Vec<BodyOut>,
    /// One slot per neighbour entry (of body b, on neighbour i): where in i's
    /// [`BodyOut::reactions`] the reaction of i's strips on b is. Body i's pass fills the slots
    /// of its reactions (each slot has one writer, so the order of the passes does not
    /// matter); b's gather reads its own entries in order and clears them, so every slot is
    /// [`NO_REACTION`] between evaluations. The gather thus reads the few reactions that exist,
    /// not one (zero) record per listed neighbour: most listed neighbours are out of reach.
    inbox: Vec<AtomicU32>,
    contacts: Vec<ContactOut>,
    /// The forces of each pair in contact, by pair (the others' entries are stale and unread).
    contact_forces: Vec<ContactForces>,
    sums: Vec<BodySum>,
    /// The conservative rule's strips of every body, kept while the bodies stay the same.
    layouts: Layouts,
    /// Pose of every segment this evaluation (axis vectors computed once per step).
    segs: Vec<Segment>,
}

impl Forces {
    /// Evaluate every force on the assembly. Updates the friction history in `inter`.
    pub fn compute(
        &mut self,
        bodies: &Bodies,
        bonds: &[Bond],
        cell: &Cell,
        tables: &PairTables,
        ff: &ForceField,
        inter: &mut Interactions,
    ) {
        let n = bodies.len();
        self.outs.resize_with(n, BodyOut::default);
        self.segs.clear();
        self.segs.extend((0..n).map(|i| bodies.segment(i)));
        let segs: &[Segment] = &self.segs;
        let inter_ro: &Interactions = inter;
        let energy = self.track_energy;
        let m = inter.nbr.len();
        if self.inbox.len() != m {
            self.inbox.clear();
            self.inbox.resize_with(m, || AtomicU32::new(NO_REACTION));
        }
        let inbox: &[AtomicU32] = &self.inbox;
        if ff.conservative {
            self.layouts.update(bodies, ff.fringe_strips);
        }
        let layouts = &self.layouts;
        self.outs.par_iter_mut().enumerate().for_each_init(
            PassScratch::default,
            |scratch, (i, out)| {
                let scene = (bodies, layouts, segs, cell, tables, ff, inter_ro);
                if ff.conservative {
                    body_pass::<true>(i, scene, energy, scratch, inbox, out);
                } else {
                    body_pass::<false>(i, scene, energy, scratch, inbox, out);
                }
            },
        );
        let np = inter.pairs.len();
        self.contacts.resize(np, ContactOut::default());
        // Only grown, never shrunk: a record is written when its pair touches, not before.
        if self.contact_forces.len() < np {
            self.contact_forces.resize(np, ContactForces::default());
        }
        self.contacts
            .par_iter_mut()
            .zip(self.contact_forces[..np].par_iter_mut())
            .zip(inter.tangential.par_iter_mut())
            .zip(inter.pairs.par_iter())
            .for_each(|(((out, cf), tang), &(i, j, k))| {
                let pair = (i as usize, j as usize, k);
                contact(pair, bodies, segs, cell, tables, ff, tang, out, cf);
            });
        self.reduce(bodies, bonds, inter, ff.conservative);
    }

    /// Each body gathers what acts on it, in parallel and in a fixed order (its own strips,
    /// then its neighbour entries in list order: their strips' reactions and the contacts), so
    /// the sums do not depend on the thread count; then the joints and the platen totals.
    fn reduce(
        &mut self,
        bodies: &Bodies,
        bonds: &[Bond],
        inter: &Interactions,
        conservative: bool,
    ) {
        let n = bodies.len();
        let (outs, inbox) = (&self.outs, &self.inbox);
        let (contacts, contact_forces) = (&self.contacts, &self.contact_forces);
        self.sums.resize(n, BodySum::default());
        self.sums.par_iter_mut().enumerate().for_each(|(b, s)| {
            let o = &outs[b];
            *s = BodySum {
                f: o.f,
                torque: o.torque,
                stiff: o.stiff,
                stiff_t: o.stiff_t,
                rot_stiff: o.rot_stiff,
                scale: o.scale,
                partners: o.partners,
                min_gap: o.wall_gap,
            };
            let a2 = bodies.half_len[b].powi(2) / 3.0;
            let (lo, hi) = (inter.start[b] as usize, inter.start[b + 1] as usize);
            for e in lo..hi {
                // A neighbour whose strips do not reach b leaves its slot empty: its reaction
                // would be +0 in every field, and adding +0 to these sums (which start at +0
                // and so are never −0) changes no bit.
                let ix = inbox[e].load(Relaxed);
                if ix != NO_REACTION {
                    inbox[e].store(NO_REACTION, Relaxed);
                    let r = &outs[inter.nbr[e].j as usize].reactions[ix as usize];
                    s.f += r.f;
                    s.torque += r.torque;
                    s.stiff += r.stiff;
                    s.stiff_t = s.stiff_t.plus(r.stiff_t);
                    // The ray rule weighs the reactions' turn at the plate's mean lever; the
                    // conservative rule reports each hit's own lever.
                    s.rot_stiff += if conservative {
                        r.rot_stiff
                    } else {
                        r.stiff * a2
                    };
                    s.scale += r.scale;
                }
                let p = inter.nbr[e].pair as usize;
                let c = &contacts[p];
                s.min_gap = s.min_gap.min(c.gap);
                if c.n == 0 {
                    continue;
                }
                let first = inter.pairs[p].0 as usize == b;
                for part in &contact_forces[p].parts[..c.n as usize] {
                    let (f, lever) = if first {
                        (-part.f, part.lever_i)
                    } else {
                        (part.f, part.lever_j)
                    };
                    s.f += f;
                    s.torque += cross(lever, f);
                    s.scale += f.norm();
                    s.stiff += part.k;
                    s.stiff_t.add(part.k, part.dir);
                    s.rot_stiff += part.k * lever.norm_squared();
                }
                s.partners += 1;
            }
        });
        self.force.clear();
        self.torque.clear();
        self.stiff.clear();
        self.stiff_t.clear();
        self.rot_stiff.clear();
        self.scale.clear();
        self.partners.clear();
        self.min_gap.clear();
        for s in &self.sums {
            self.force.push(s.f);
            self.torque.push(s.torque);
            self.stiff.push(s.stiff);
            self.stiff_t.push(s.stiff_t);
            self.rot_stiff.push(s.rot_stiff);
            self.scale.push(s.scale);
            self.partners.push(s.partners);
            self.min_gap.push(s.min_gap);
        }
        self.top_force = 0.0;
        self.top_stiff = 0.0;
        self.bottom_force = 0.0;
        self.max_overlap_ratio = 0.0;
        self.top_gap = f64::INFINITY;
        let mut evals = 0u64;
        self.potential = 0.0;
        for o in &self.outs {
            self.potential += o.potential;
            self.top_gap = self.top_gap.min(o.top_gap);
            self.top_force += o.top_f;
            self.top_stiff += o.top_stiff;
            self.max_overlap_ratio = self.max_overlap_ratio.max(o.overlap);
            evals += o.hits as u64;
        }
        for (c, cf) in self.contacts.iter().zip(&self.contact_forces) {
            if c.n == 0 {
                continue;
            }
            self.max_overlap_ratio = self.max_overlap_ratio.max(cf.overlap_ratio);
            if self.track_energy {
                self.potential += cf.energy;
            }
        }
        self.bond_force.clear();
        for b in bonds {
            let (a, c) = (b.a as usize, b.b as usize);
            let (sa, sc) = (self.segs[a], self.segs[c]);
            let lever_a = sa.axis * sa.half_len;
            let lever_c = -sc.axis * sc.half_len;
            let pa = sa.center + lever_a;
            let pc = sc.center + lever_c;
            let f = (pc - pa) * b.k_axial;
            let bend = wrap_angle(bodies.angle[c] - bodies.angle[a]);
            let m = b.k_bend * bend;
            if self.track_energy {
                self.potential +=
                    0.5 * (b.k_axial * (pc - pa).norm_squared() + b.k_bend * bend * bend);
            }
            self.bond_force.push((f, m));
            self.force[a] += f;
            self.force[c] -= f;
            self.torque[a] += cross(lever_a, f);
            self.torque[c] -= cross(lever_c, f);
            self.torque[a] += m;
            self.torque[c] -= m;
        }
        self.pair_evaluations = evals + inter.pairs.len() as u64;
    }
}

/// Angle difference wrapped into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    let mut x = a % (2.0 * PI);
    if x > PI {
        x -= 2.0 * PI;
    } else if x <= -PI {
        x += 2.0 * PI;
    }
    x
}
