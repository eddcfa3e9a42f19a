//! The interaction loop, YADE-style: geometry (which faces meet, at what gap) → physics (the pair
//! table of the two minerals) → law (forces and torques).
//!
//! * Double layer + van der Waals by the strip rule: each face is cut into strips; each strip
//!   casts a ray along its face normal and interacts with the first face it hits (nearer plates
//!   screen farther ones), with half the strip force from each side so Newton's third law holds.
//!   Platens (and side walls) act as mirror planes: a plate sees its own image at twice the gap.
//! * Mechanical contact between the rounded-end rectangles: normal spring, no tension,
//!   incremental tangential spring with Coulomb slip, history kept only while in contact.
//! * Joint and bending springs of flexible plates.
//!
//! Per-body and per-pair work runs in parallel with rayon into fixed slots; the sums are then
//! taken in slot order, so results do not depend on the thread count or schedule.

use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

use rayon::prelude::*;

use super::bodies::{Bodies, Bond, Cell};
use super::contact::{contact, ContactForces, ContactOut};
use crate::dem::geometry::cells::{CellGrid, Gather};
use crate::dem::geometry::segment::{closest_points, cross, Facing, Segment, V2};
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
}

impl ForceField {
    /// Normal and tangential contact stiffness of a contact whose thinner plate is `t` thick.
    #[inline]
    pub fn contact_stiffness(&self, t: f64) -> (f64, f64) {
        let s = self.t_ref / t;
        (self.k_n * s, self.k_s * s)
    }
}

/// One entry of a body's neighbour list: everything about the pair that the body's pass and
/// its gather read, in one record (one write per entry when the list is built).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Neighbour {
    /// The neighbour and the periodic image of it that this entry meets.
    pub j: u32,
    pub img: i32,
    /// The entry of the same pair in the neighbour's list.
    mirror: u32,
    /// The pair's index in [`Interactions::pairs`].
    pair: u32,
}

/// Neighbour list: candidate pairs within cut-off + skin, per-pair friction history.
///
/// Positions are not wrapped into the periodic box; a pair is (i, j, k) where k is the periodic
/// image of j (shifted by k·width) that meets i. Plates longer than half the box can meet two
/// images of one neighbour: each is its own pair.
#[derive(Debug, Clone, Default)]
pub struct Interactions {
    pub pairs: Vec<(u32, u32, i32)>,
    /// Tangential spring force of each pair (0 while out of contact), N/m.
    pub tangential: Vec<f64>,
    start: Vec<u32>,
    nbr: Vec<Neighbour>,
    ref_pos: Vec<V2>,
    ref_angle: Vec<f64>,
    grid: CellGrid,
    /// Buffers kept between builds (no allocation per build): segments and their heights,
    /// per-chunk pair lists, the previous list and its history, the neighbour fill cursors.
    segs: Vec<Segment>,
    heights: Vec<(f64, f64)>,
    chunks: Vec<Vec<(u32, u32, i32)>>,
    old_pairs: Vec<(u32, u32, i32)>,
    old_t: Vec<f64>,
    fill: Vec<u32>,
    /// How many times the list was built.
    pub builds: u64,
}

impl Interactions {
    /// Rebuild when any segment end moved more than half the skin since the last build.
    pub fn update(&mut self, bodies: &Bodies, cell: &Cell, ff: &ForceField) {
        let n = bodies.len();
        let stale = self.ref_pos.len() != n
            || (0..n).any(|i| {
                let d = (bodies.pos[i] - self.ref_pos[i]).norm()
                    + bodies.half_len[i] * (bodies.angle[i] - self.ref_angle[i]).abs();
                d > 0.5 * ff.skin
            });
        if stale {
            self.build(bodies, cell, ff);
        }
    }

    fn build(&mut self, bodies: &Bodies, cell: &Cell, ff: &ForceField) {
        let n = bodies.len();
        self.segs.clear();
        self.segs.extend((0..n).map(|i| bodies.segment(i)));
        let reach = ff.h_cut + ff.skin;
        let longest = bodies.half_len.iter().cloned().fold(0.0, f64::max) * 2.0;
        let cell_size = (reach + 0.25 * longest).max(reach);
        let width = cell.periodic.then_some(cell.width);
        self.grid.bin(&self.segs, 0.5 * reach, cell_size, width);
        let images: &[i32] = if cell.periodic { &[-1, 0, 1] } else { &[0] };
        // Each chunk of bodies i lists its pairs (i, j > i, image k) in parallel; the chunks are
        // fixed and joined in order, so the list is sorted by (i, j, k) and (with every sum
        // over it) does not depend on the thread count.
        let nchunk = n.div_ceil(BUILD_CHUNK);
        if self.chunks.len() < nchunk {
            self.chunks.resize_with(nchunk, Vec::new);
        }
        // Height and vertical reach (axis extent plus half thickness) of each segment, packed
        // for the first, branch-free cut of the candidates.
        self.heights.clear();
        self.heights.extend(
            self.segs
                .iter()
                .map(|s| (s.center.y, s.axis.y.abs() * s.half_len + 0.5 * s.thick)),
        );
        let (grid, segs, heights) = (&self.grid, &self.segs, &self.heights);
        let y_lim = reach * (1.0 + GAP_SLACK);
        self.chunks[..nchunk]
            .par_iter_mut()
            .enumerate()
            .for_each_init(
                || (Gather::default(), Vec::new()),
                |(g, js), (c, out)| {
                    out.clear();
                    for i in c * BUILD_CHUNK..((c + 1) * BUILD_CHUNK).min(n) {
                        grid.later(i, g, js);
                        // Drop the j whose surface is farther than the reach from i's in y
                        // alone (so closest-points would reject it too; see `pairs_of`),
                        // compacting in place and in order.
                        let (yi, ri) = heights[i];
                        let mut kept = 0;
                        for e in 0..js.len() {
                            let j = js[e];
                            let (yj, rj) = heights[j as usize];
                            js[kept] = j;
                            kept += ((yj - yi).abs() - ri - rj <= y_lim) as usize;
                        }
                        js.truncate(kept);
                        for &j in js.iter() {
                            pairs_of(i, j as usize, bodies, segs, cell, images, reach, out);
                        }
                    }
                },
            );
        std::mem::swap(&mut self.pairs, &mut self.old_pairs);
        std::mem::swap(&mut self.tangential, &mut self.old_t);
        self.pairs.clear();
        for ch in &self.chunks[..nchunk] {
            self.pairs.extend_from_slice(ch);
        }
        // Both lists are sorted: walk them together to carry the friction history over.
        self.tangential.clear();
        let (old, old_t) = (&self.old_pairs, &self.old_t);
        let mut o = 0;
        self.tangential.extend(self.pairs.iter().map(|p| {
            while o < old.len() && old[o] < *p {
                o += 1;
            }
            if o < old.len() && old[o] == *p {
                old_t[o]
            } else {
                0.0
            }
        }));
        let count = &mut self.start;
        count.clear();
        count.resize(n + 1, 0);
        for &(i, j, _) in &self.pairs {
            count[i as usize + 1] += 1;
            count[j as usize + 1] += 1;
        }
        for k in 0..n {
            count[k + 1] += count[k];
        }
        let fill = &mut self.fill;
        fill.clear();
        fill.extend_from_slice(&count[..n]);
        let m = 2 * self.pairs.len();
        self.nbr.clear();
        self.nbr.resize(m, Neighbour::default());
        for (p, &(i, j, k)) in self.pairs.iter().enumerate() {
            let (ei, ej) = (fill[i as usize], fill[j as usize]);
            let pair = p as u32;
            self.nbr[ei as usize] = Neighbour {
                j,
                img: k,
                mirror: ej,
                pair,
            };
            self.nbr[ej as usize] = Neighbour {
                j: i,
                img: -k,
                mirror: ei,
                pair,
            };
            fill[i as usize] += 1;
            fill[j as usize] += 1;
        }
        self.ref_pos.clone_from(&bodies.pos);
        self.ref_angle.clone_from(&bodies.angle);
        self.builds += 1;
    }

    /// Neighbours of body i with the image of each, in increasing index order.
    pub fn neighbours(&self, i: usize) -> &[Neighbour] {
        &self.nbr[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// Bodies per parallel work item of a list build.
const BUILD_CHUNK: usize = 32;

/// Relative margin of the box-gap rejection in [`pairs_of`], far above rounding (~1e-15).
const GAP_SLACK: f64 = 1e-6;

/// Push the images k of body j (> i) whose surface comes within `reach` of body i, in
/// increasing k. Bodies of one plate never pair.
///
/// Before the exact closest-points test, an image is rejected when the gap between the axis
/// boxes of the two segments exceeds the reach: any two points of the axes are at least that
/// far apart, so closest-points would reject it too (the margin covers rounding), and the
/// list is the same as with closest-points alone.
#[allow(clippy::too_many_arguments)]
#[inline]
fn pairs_of(
    i: usize,
    j: usize,
    bodies: &Bodies,
    segs: &[Segment],
    cell: &Cell,
    images: &[i32],
    reach: f64,
    out: &mut Vec<(u32, u32, i32)>,
) {
    let si = &segs[i];
    let sj0 = &segs[j];
    let half_t = 0.5 * (si.thick + sj0.thick);
    let lim = (reach + half_t) * (1.0 + GAP_SLACK);
    let gy = (sj0.center.y - si.center.y).abs()
        - (si.axis.y.abs() * si.half_len + sj0.axis.y.abs() * sj0.half_len);
    if gy > lim || bodies.plate[i] == bodies.plate[j] {
        return;
    }
    let gy2 = gy.max(0.0).powi(2);
    let ex = si.axis.x.abs() * si.half_len + sj0.axis.x.abs() * sj0.half_len;
    let k0 = if cell.periodic {
        ((si.center.x - sj0.center.x) / cell.width).round() as i32
    } else {
        0
    };
    for &dk in images {
        let k = k0 + dk;
        let mut sj = *sj0;
        sj.center = cell.image(sj0.center, k);
        let dx = (sj.center.x - si.center.x).abs();
        // An image farther in x than both half lengths and the reach cannot meet i (its
        // closest points are at least that far apart).
        if dx > si.half_len + sj.half_len + reach + half_t {
            continue;
        }
        let gx = (dx - ex).max(0.0);
        if gx * gx + gy2 > lim * lim {
            continue;
        }
        let (pa, pb, _, _) = closest_points(si, &sj);
        if (pb - pa).norm() - half_t <= reach {
            out.push((i as u32, j as u32, k));
        }
    }
}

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

/// The force that body i's strips apply to one of its neighbours, summed over the strips.
#[derive(Debug, Clone, Copy, Default)]
struct Reaction {
    f: V2,
    torque: f64,
    stiff: f64,
    stiff_t: Sym2,
    /// Sum of the strip forces' magnitudes, N/m.
    scale: f64,
}

/// What one body's own pass produces.
#[derive(Debug, Clone, Default)]
struct BodyOut {
    f: V2,
    torque: f64,
    stiff: f64,
    stiff_t: Sym2,
    rot_stiff: f64,
    scale: f64,
    top_f: f64,
    top_stiff: f64,
    partners: u32,
    overlap: f64,
    /// Smallest surface gap to a wall, m.
    wall_gap: f64,
    /// Smallest surface gap to the top platen, m.
    top_gap: f64,
    /// Reactions on the neighbours its strips reach, in the order first reached (a handful
    /// of the dozens listed); [`Forces::inbox`] says which neighbour entry each belongs to.
    reactions: Vec<Reaction>,
    /// Strip hits on neighbours.
    hits: u32,
    /// Energy of its strips and wall contacts, J/m (when energy is tracked).
    potential: f64,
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

/// Where a strip's ray ends.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    None,
    /// A body, its periodic image and its place in the neighbour list.
    Body(u32, i32, u32),
    /// A wall by index: 0 bottom, 1 top, 2 left, 3 right.
    Wall(u8),
}

/// An empty [`Forces::inbox`] slot.
const NO_REACTION: u32 = u32::MAX;

/// Scratch of one thread's body passes: the two nearest hits of each strip, and where in
/// [`BodyOut::reactions`] the reaction on each neighbour entry is (or [`NO_REACTION`]).
#[derive(Debug, Default)]
struct PassScratch {
    best: Vec<Hit>,
    slot: Vec<u32>,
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
        self.outs.par_iter_mut().enumerate().for_each_init(
            PassScratch::default,
            |scratch, (i, out)| {
                let scene = (bodies, segs, cell, tables, ff, inter_ro);
                body_pass(i, scene, energy, scratch, inbox, out);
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
        self.reduce(bodies, bonds, inter);
    }

    /// Each body gathers what acts on it, in parallel and in a fixed order (its own strips,
    /// then its neighbour entries in list order: their strips' reactions and the contacts), so
    /// the sums do not depend on the thread count; then the joints and the platen totals.
    fn reduce(&mut self, bodies: &Bodies, bonds: &[Bond], inter: &Interactions) {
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
                    s.rot_stiff += r.stiff * a2;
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

/// What one body's pass reads: bodies, their segments, cell, tables, laws, neighbour list.
type SceneRef<'a> = (
    &'a Bodies,
    &'a [Segment],
    &'a Cell,
    &'a PairTables,
    &'a ForceField,
    &'a Interactions,
);

/// What a strip's ray meets: its distance λ, the target, the covered fraction of the strip,
/// the position ξ (along the body's axis) of the centre of the covered part, dλ/dξ, and the
/// ξ-interval [xlo, xhi] whose rays meet the target's face (unbounded for a wall).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Hit {
    lam: f64,
    target: Target,
    cover: f64,
    xi: f64,
    lam1: f64,
    xlo: f64,
    xhi: f64,
    /// The facing's taper (1 unless the ray runs nearly along the target's face) and its
    /// derivative in the target's angle (the negative of that in i's angle).
    taper: f64,
    taper_d: f64,
}

const NO_HIT: Hit = Hit {
    lam: f64::INFINITY,
    target: Target::None,
    cover: 0.0,
    xi: 0.0,
    lam1: 0.0,
    xlo: f64::NEG_INFINITY,
    xhi: f64::INFINITY,
    taper: 1.0,
    taper_d: 0.0,
};

/// The law at one hit: net pressure P (Pa), dP/dh (Pa/m), the energy per unit area W̃ the
/// strip carries (J/m²; cos²·W for a platen's image), W itself, and the table's cut-off (m,
/// in the hit's own λ for a body, in h = 2λ for a wall).
#[derive(Debug, Clone, Copy, Default)]
struct StripLaw {
    p: f64,
    dp: f64,
    w: f64,
    w_raw: f64,
    h_cut: f64,
}

/// Evaluate the law of `hit` (energies only when `with_w`).
fn strip_law(
    hit: &Hit,
    d: V2,
    mi: crate::dem::mineral::MineralKind,
    bodies: &Bodies,
    tables: &PairTables,
    with_w: bool,
) -> StripLaw {
    let (t, h, cos2) = match hit.target {
        Target::None => return StripLaw::default(),
        Target::Body(j, _, _) => (tables.get(mi, bodies.mineral[j as usize]), hit.lam, 1.0),
        Target::Wall(w) => {
            let c = d.dot(&wall_normal(w));
            (tables.wall(mi), 2.0 * hit.lam, c * c)
        }
    };
    let (p, dp) = t.eval(h);
    let w_raw = if with_w { t.energy(h) } else { 0.0 };
    let r = hit.taper;
    StripLaw {
        p: r * p,
        dp: r * dp,
        w: r * cos2 * w_raw,
        w_raw,
        h_cut: t.h_cut,
    }
}

/// Below this |sin| between a ray and the target's axis the facing is dropped
/// ([`Facing::between`]); up to [`TAPER_HI`] its strips fade in smoothly, so the strip energy
/// has no step where a plate turns through the cut.
const TAPER_LO: f64 = 0.05;
const TAPER_HI: f64 = 0.1;

/// Taper r of a facing whose rays run along `d` onto a face of axis `ub`, and ∂r/∂θ_b.
fn taper(d: V2, ub: V2) -> (f64, f64) {
    let den = cross(d, ub);
    let x = den.abs();
    if x >= TAPER_HI {
        return (1.0, 0.0);
    }
    let t = ((x - TAPER_LO) / (TAPER_HI - TAPER_LO)).max(0.0);
    let r = t * t * (3.0 - 2.0 * t);
    // ∂den/∂θ_b = d·u_b.
    let dr = 6.0 * t * (1.0 - t) / (TAPER_HI - TAPER_LO) * den.signum() * d.dot(&ub);
    (r, dr)
}

/// Outward normal of wall `w` (0 bottom, 1 top, 2 left, 3 right).
fn wall_normal(w: u8) -> V2 {
    match w {
        0 => V2::new(0.0, -1.0),
        1 => V2::new(0.0, 1.0),
        2 => V2::new(-1.0, 0.0),
        _ => V2::new(1.0, 0.0),
    }
}

/// The force of a moving cover edge: `g` = ∂E/∂ξ_e, where ξ_e = (e − c_i)·u is the position
/// along i's axis of the ray through j's face corner e (`corner`, relative to i's centre;
/// j's centre at `rel`). On i: g u at its centre and g (e × u); on j the opposite force and
/// −g ((e − c_j) × u). The moments balance, as the energy does not change when the pair turns
/// as one.
fn edge_force(g: f64, u: V2, corner: V2, rel: V2, f: &mut V2, torque: &mut f64, r: &mut Reaction) {
    *f += u * g;
    *torque += g * cross(corner, u);
    r.f -= u * g;
    r.torque -= g * cross(corner - rel, u);
}

/// Keep the two nearest hits of a strip (slot pair), nearest first.
#[inline]
fn offer(slots: &mut [Hit], h: Hit) {
    if h.lam < slots[0].lam {
        slots[1] = slots[0];
        slots[0] = h;
    } else if h.lam < slots[1].lam {
        slots[1] = h;
    }
}

/// Body i's own pass: its strips against neighbours and walls, and its wall contacts.
///
/// A strip partly covered by a neighbour's face takes the covered fraction of its force, so
/// forces change continuously as plates slide past each other's ends; the part a nearer face
/// leaves uncovered goes to the next face behind it.
fn body_pass(
    i: usize,
    (bodies, segs, cell, tables, ff, inter): SceneRef,
    energy: bool,
    PassScratch { best, slot }: &mut PassScratch,
    inbox: &[AtomicU32],
    out: &mut BodyOut,
) {
    out.f = V2::zeros();
    out.torque = 0.0;
    out.stiff = 0.0;
    out.stiff_t = Sym2::default();
    out.rot_stiff = 0.0;
    out.scale = 0.0;
    out.top_f = 0.0;
    out.top_stiff = 0.0;
    out.partners = 0;
    out.overlap = 0.0;
    out.wall_gap = f64::INFINITY;
    out.top_gap = f64::INFINITY;
    out.reactions.clear();
    slot.clear();
    slot.resize(inter.neighbours(i).len(), NO_REACTION);
    out.hits = 0;
    out.potential = 0.0;
    let si = segs[i];
    let (u, nrm) = (si.axis, si.normal());
    let a = si.half_len;
    let k = bodies.strips[i] as usize;
    let ds = 2.0 * a / k as f64;
    best.clear();
    best.resize(4 * k, NO_HIT);
    let mi = bodies.mineral[i];
    let nbrs = inter.neighbours(i);
    for (e, &Neighbour { j, img, .. }) in nbrs.iter().enumerate() {
        let ju = j as usize;
        let rel = cell.image(segs[ju].center, img) - si.center;
        let mut sj = segs[ju];
        sj.center = si.center + rel;
        let floor = -0.5 * si.thick.min(sj.thick);
        for (side_idx, side) in [(0usize, 1.0f64), (1, -1.0)] {
            let Some(f) = Facing::between(&si, &sj, rel, side) else {
                continue;
            };
            let (taper, taper_d) = if ff.conservative {
                taper(nrm * side, sj.axis)
            } else {
                (1.0, 0.0)
            };
            // Strips whose extent [ξ − ds/2, ξ + ds/2] meets [xi_lo, xi_hi].
            let k_lo = ((f.xi_lo + a) / ds).floor().max(0.0) as usize;
            let k_hi = (((f.xi_hi + a) / ds).ceil() as usize).min(k);
            for s in k_lo..k_hi {
                let x0 = -a + s as f64 * ds;
                let lo = x0.max(f.xi_lo);
                let hi = (x0 + ds).min(f.xi_hi);
                if hi <= lo {
                    continue;
                }
                let xi = 0.5 * (lo + hi);
                let lam = f.lambda0 + f.lambda1 * xi;
                if lam > floor {
                    let base = 2 * (side_idx * k + s);
                    offer(
                        &mut best[base..base + 2],
                        Hit {
                            lam,
                            target: Target::Body(j, img, e as u32),
                            cover: (hi - lo) / ds,
                            xi,
                            lam1: f.lambda1,
                            xlo: f.xi_lo,
                            xhi: f.xi_hi,
                            taper,
                            taper_d,
                        },
                    );
                }
            }
        }
    }
    // Walls: bottom (y = 0), top (y = top) and, without periodicity, x = 0 and x = width.
    for (side_idx, side) in [(0usize, 1.0f64), (1, -1.0)] {
        let d = nrm * side;
        let base_pt = si.center + nrm * (side * 0.5 * si.thick);
        for s in 0..k {
            let xi = -a + (s as f64 + 0.5) * ds;
            let p = base_pt + u * xi;
            let base = 2 * (side_idx * k + s);
            let slots = &mut best[base..base + 2];
            let mut consider = |lam: f64, w: u8| {
                if lam > -0.5 * si.thick {
                    offer(
                        slots,
                        Hit {
                            lam,
                            target: Target::Wall(w),
                            cover: 1.0,
                            xi,
                            ..NO_HIT
                        },
                    );
                }
            };
            if d.y < -1e-3 {
                consider(-p.y / d.y, 0);
            } else if d.y > 1e-3 {
                consider((cell.top - p.y) / d.y, 1);
            }
            if !cell.periodic {
                if d.x < -1e-3 {
                    consider(-p.x / d.x, 2);
                } else if d.x > 1e-3 {
                    consider((cell.width - p.x) / d.x, 3);
                }
            }
        }
    }
    let mut last_partner = u32::MAX;
    for (idx, pair) in best.chunks_exact(2).enumerate() {
        let side = if idx < k { 1.0 } else { -1.0 };
        let d = nrm * side;
        let face = nrm * (side * 0.5 * si.thick);
        let x0 = -a + (idx % k) as f64 * ds;
        // The strip's energy is ½Δs [c₀ W₀ + w₁ W₁] with w₁ = min(c₁, 1 − c₀): the part the
        // nearest face leaves uncovered goes to the next one behind it. While it takes all of
        // that part (screened), the nearest face's edges move the farther face's energy too.
        let c0 = pair[0].cover;
        let screened = pair[1].cover > 1.0 - c0;
        // An end of a facing interval inside this strip, where j's face ends (not where i's
        // own face does, at ±a).
        let inside = |end: f64| end > x0 && end < x0 + ds && end.abs() < a;
        let edges_in = |h: &Hit| inside(h.xlo) || inside(h.xhi);
        let cons = ff.conservative;
        let need_w = [
            energy || (cons && (edges_in(&pair[0]) || pair[0].taper_d != 0.0)),
            energy
                || (cons
                    && (edges_in(&pair[1])
                        || (screened && edges_in(&pair[0]))
                        || pair[1].taper_d != 0.0)),
        ];
        let mut law = [StripLaw::default(); 2];
        for (rank, hit) in pair.iter().enumerate() {
            law[rank] = strip_law(hit, d, mi, bodies, tables, need_w[rank]);
        }
        for (rank, hit) in pair.iter().enumerate() {
            let weight = if rank == 0 {
                c0
            } else if screened {
                1.0 - c0
            } else {
                hit.cover
            };
            if weight <= 0.0 || hit.target == Target::None {
                continue;
            }
            let StripLaw { p, dp, w, .. } = law[rank];
            let lam = hit.lam;
            let lever = face + u * hit.xi;
            let dsw = ds * weight;
            if energy {
                out.potential += 0.5 * w * dsw;
            }
            match hit.target {
                Target::None => {}
                Target::Body(j, img, e) => {
                    let ju = j as usize;
                    let rel = cell.image(segs[ju].center, img) - si.center;
                    let e = e as usize;
                    if slot[e] == NO_REACTION {
                        slot[e] = out.reactions.len() as u32;
                        out.reactions.push(Reaction::default());
                        inbox[nbrs[e].mirror as usize].store(slot[e], Relaxed);
                    }
                    let r = &mut out.reactions[slot[e] as usize];
                    // ∂E/∂ξ at each end of the facing interval that lies inside this strip:
                    // the end moves the cover (by ±1/Δs) and the centre of the covered part
                    // (by ½), and so the energy.
                    let own_cover = rank == 0 || !screened;
                    for (end, sign) in [(hit.xlo, -1.0), (hit.xhi, 1.0)] {
                        if !cons || !inside(end) {
                            continue;
                        }
                        let mut dw = if own_cover { w } else { 0.0 };
                        if rank == 0 && screened {
                            dw -= law[1].w;
                        }
                        let g = 0.5 * (dw * sign - 0.5 * dsw * p * hit.lam1);
                        let corner = face + u * end + d * (lam + hit.lam1 * (end - hit.xi));
                        edge_force(g, u, corner, rel, &mut out.f, &mut out.torque, r);
                    }
                    if lam >= law[rank].h_cut {
                        continue;
                    }
                    let fm = 0.5 * p * dsw;
                    let at = lever + d * lam;
                    let f = if cons {
                        // The taper turns both plates (equal and opposite torques).
                        let tq = 0.5 * dsw * law[rank].w_raw * hit.taper_d;
                        out.torque += tq;
                        r.torque -= tq;
                        // The gradient of ½W(λ)Δs: λ is the ray's distance to j's face line,
                        // so the force is normal to that face, P Δs / cos between the
                        // normals, at the hit point.
                        let nj = segs[ju].normal();
                        let f = -nj * (fm / d.dot(&nj));
                        out.torque += cross(at, f);
                        f
                    } else {
                        // physics.md §5: P Δs along the ray.
                        let f = -d * fm;
                        out.torque += cross(lever, f);
                        f
                    };
                    out.f += f;
                    let kk = 0.5 * dp.abs() * dsw;
                    // A strip that covers only part of its length changes its force as the
                    // cover changes, by P per unit length of sliding: a stiffness too.
                    let kc = if weight < 1.0 { 0.5 * p.abs() } else { 0.0 };
                    // The ray's length λ to j's face changes with i's position along n_j/cos θ
                    // (θ between the ray and j's normal), so the strip's stiffness is the
                    // rank-one d ⊗ n_j·kk/cos θ, whose norm kk/cos θ ≤ kk(1 + |tan θ|) exceeds
                    // kk once plates meet at an angle; |tan θ| = |dλ/dξ|. Weighed at kk
                    // alone, a plate meeting another at an angle was too light for the unit
                    // step of density scaling (tests/dem.rs).
                    let kg = kk * hit.lam1.abs();
                    out.stiff += kk;
                    out.stiff_t.add(kk, d);
                    out.stiff_t.add_iso(kc + kg);
                    out.rot_stiff += (kk + kg) * lever.norm_squared();
                    out.scale += fm.abs();
                    r.f -= f;
                    r.torque += cross(at - rel, -f);
                    r.stiff += kk;
                    r.stiff_t.add(kk, d);
                    r.stiff_t.add_iso(kc + kg);
                    r.scale += fm.abs();
                    out.hits += 1;
                    if j != last_partner {
                        out.partners += 1;
                        last_partner = j;
                    }
                }
                Target::Wall(wall) => {
                    let h = 2.0 * lam;
                    if h >= law[rank].h_cut {
                        continue;
                    }
                    let wn = wall_normal(wall);
                    let c = d.dot(&wn);
                    // The image's energy ½cos²·W(h)·Δs (h = 2λ = 2g/cos, g the strip's
                    // distance from the wall): its gradient in g is P Δs cos along the wall
                    // normal; turning the plate changes cos as well, a torque of its own.
                    let f = -wn * (p * dsw * c);
                    out.f += f;
                    out.torque += cross(lever, f);
                    if cons {
                        out.torque -= dsw * cross(d, wn) * c * (law[rank].w_raw + p * lam);
                    }
                    let kk = 2.0 * dp.abs() * dsw * c * c;
                    out.stiff += kk;
                    out.stiff_t.add(kk, wn);
                    out.rot_stiff += kk * lever.norm_squared();
                    out.scale += f.norm();
                    if wall == 1 {
                        out.top_f -= f.y;
                        out.top_stiff += kk;
                    }
                }
            }
        }
    }
    // Mechanical contact of the rounded ends with the walls (frictionless).
    let (e1, e2) = si.ends();
    let half_t = 0.5 * si.thick;
    let (kn, _) = ff.contact_stiffness(si.thick);
    for e in [e1, e2] {
        out.top_gap = out.top_gap.min(cell.top - e.y - half_t);
        let mut push = |delta: f64, wn: V2| {
            out.wall_gap = out.wall_gap.min(-delta);
            if delta > 0.0 {
                if energy {
                    out.potential += 0.5 * kn * delta * delta;
                }
                let f = -wn * (kn * delta);
                let lever = e - si.center;
                out.f += f;
                out.torque += cross(lever, f);
                out.stiff += kn;
                out.stiff_t.add(kn, wn);
                out.rot_stiff += kn * lever.norm_squared();
                out.scale += f.norm();
                out.overlap = out.overlap.max(delta / si.thick);
                if wn.y > 0.5 {
                    out.top_f -= f.y;
                    out.top_stiff += kn;
                }
            }
        };
        push(half_t - e.y, V2::new(0.0, -1.0));
        push(e.y + half_t - cell.top, V2::new(0.0, 1.0));
        if !cell.periodic {
            push(half_t - e.x, V2::new(-1.0, 0.0));
            push(e.x + half_t - cell.width, V2::new(1.0, 0.0));
        }
    }
}
