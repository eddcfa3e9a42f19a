//! Body i's own pass of the interaction loop: the strip rule of physics.md §5 (each strip casts
//! a ray along its face normal and takes half the force of the first face it hits) against its
//! neighbours and the platens or walls (mirror planes), and its contacts with the walls.

use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

use super::bodies::{Bodies, Cell};
use super::forces::ForceField;
use super::layout::{Layout, Layouts};
use super::neighbours::{Interactions, Neighbour};
use super::stiffness::Sym2;
use crate::dem::geometry::segment::{cross, Facing, Segment, V2};
use crate::dem::pairs::PairTables;

/// The force that body i's strips apply to one of its neighbours, summed over the strips.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Reaction {
    pub(super) f: V2,
    pub(super) torque: f64,
    pub(super) stiff: f64,
    pub(super) stiff_t: Sym2,
    /// Rotational stiffness on the neighbour, N·m/m (the conservative rule only: the ray
    /// rule's reduction weighs `stiff` at the neighbour's mean lever instead).
    pub(super) rot_stiff: f64,
    /// Sum of the strip forces' magnitudes, N/m.
    pub(super) scale: f64,
}

/// What one body's own pass produces.
#[derive(Debug, Clone, Default)]
pub(super) struct BodyOut {
    pub(super) f: V2,
    pub(super) torque: f64,
    pub(super) stiff: f64,
    pub(super) stiff_t: Sym2,
    pub(super) rot_stiff: f64,
    pub(super) scale: f64,
    pub(super) top_f: f64,
    pub(super) top_stiff: f64,
    pub(super) partners: u32,
    pub(super) overlap: f64,
    /// Smallest surface gap to a wall, m.
    pub(super) wall_gap: f64,
    /// Smallest surface gap to the top platen, m.
    pub(super) top_gap: f64,
    /// Reactions on the neighbours its strips reach, in the order first reached (a handful
    /// of the dozens listed); `Forces::inbox` says which neighbour entry each belongs to.
    pub(super) reactions: Vec<Reaction>,
    /// Strip hits on neighbours.
    pub(super) hits: u32,
    /// Energy of its strips and wall contacts, J/m (when energy is tracked).
    pub(super) potential: f64,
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

/// An empty `Forces::inbox` slot.
pub(super) const NO_REACTION: u32 = u32::MAX;

/// Scratch of one thread's body passes: the facings of the body being passed, the [`SLOTS`]
/// nearest hits of each strip (as [`Offer`]s into those facings), each strip's capacity under
/// the ray rule (1), and
/// where in [`BodyOut::reactions`] the reaction on each neighbour entry is (or
/// [`NO_REACTION`]).
#[derive(Debug, Default)]
pub(super) struct PassScratch {
    facings: Vec<FacingRec>,
    best: Vec<Offer>,
    ray_caps: Vec<f64>,
    slot: Vec<u32>,
}

/// What all the hits of one facing (a neighbour's face, or a wall) share: the target, dλ/dξ,
/// the ξ-interval [xlo, xhi] whose rays meet the target's face (unbounded for a wall), and the
/// facing's taper (1 unless the rays run nearly along the target's face) with its derivative in
/// the target's angle (the negative of that in i's angle).
#[derive(Debug, Clone, Copy, PartialEq)]
struct FacingRec {
    target: Target,
    lam1: f64,
    xlo: f64,
    xhi: f64,
    taper: f64,
    taper_d: f64,
}

/// The record of no facing: no target, an unbounded interval, no taper. Walls take its
/// interval and taper.
const NO_FACING_REC: FacingRec = FacingRec {
    target: Target::None,
    lam1: 0.0,
    xlo: f64::NEG_INFINITY,
    xhi: f64::INFINITY,
    taper: 1.0,
    taper_d: 0.0,
};

/// One strip's hit while the nearest [`SLOTS`] are sought: what varies along the facing, and the
/// facing's index in [`PassScratch::facings`] ([`NO_FACING`] for none). 32 bytes to a
/// [`Hit`]'s 80, so the search over the dozens of facings moves little memory.
#[derive(Debug, Clone, Copy)]
struct Offer {
    lam: f64,
    cover: f64,
    xi: f64,
    facing: u32,
}

const NO_FACING: u32 = u32::MAX;

const NO_OFFER: Offer = Offer {
    lam: f64::INFINITY,
    cover: 0.0,
    xi: 0.0,
    facing: NO_FACING,
};

impl Offer {
    /// The full hit, with its facing's shared data.
    #[inline]
    fn expand(&self, facings: &[FacingRec]) -> Hit {
        facings.get(self.facing as usize).map_or(NO_HIT, |&on| Hit {
            lam: self.lam,
            cover: self.cover,
            xi: self.xi,
            on,
        })
    }
}

/// What one body's pass reads: bodies, their conservative-rule strip layouts, their segments,
/// cell, tables, laws, neighbour list.
type SceneRef<'a> = (
    &'a Bodies,
    &'a Layouts,
    &'a [Segment],
    &'a Cell,
    &'a PairTables,
    &'a ForceField,
    &'a Interactions,
);

/// What a strip's ray meets: its distance λ, the covered fraction of the strip, the position
/// ξ (along the body's axis) of the centre of the covered part, and the facing it belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Hit {
    lam: f64,
    cover: f64,
    xi: f64,
    on: FacingRec,
}

const NO_HIT: Hit = Hit {
    lam: f64::INFINITY,
    cover: 0.0,
    xi: 0.0,
    on: NO_FACING_REC,
};

/// The law at one hit: net pressure P (Pa), dP/dh (Pa/m), the energy per unit area W̃ the
/// strip carries (J/m²; cos²·W for a platen's image), W itself, the table's cut-off (m, in
/// the hit's own λ for a body, in h = 2λ for a wall), and the hit's [`fade`] q with the extra
/// stiffness (N/m² per unit of Δs·cover) that its change with λ brings.
#[derive(Debug, Clone, Copy, Default)]
struct StripLaw {
    p: f64,
    dp: f64,
    w: f64,
    w_raw: f64,
    h_cut: f64,
    fade: f64,
    fade_k: f64,
    /// q′/q, 1/m.
    fade_rate: f64,
}

/// The conservative rule's fade q(λ) of a hit on a face that overlaps the strip's own plate
/// (λ < 0, the ray starting inside the other plate), and dq/dλ: 1 for λ ≥ 0, falling smoothly
/// (smoothstep) to 0 at the floor λ = −t/2 (t the thinner plate), past which hits are dropped.
/// The hit's cover is multiplied by q, so its force and energy, and the share of the strip it
/// screens from the face behind it, vanish continuously instead of jumping by P(h_min)·Δs
/// where λ crosses the floor: plates that cross at a steep angle near a contact have strips
/// whose λ runs through the floor within a fraction of a picometre of travel. The ray rule
/// still drops such hits at the floor. Walls (an infinite `floor`) do not fade.
#[inline]
fn fade(lam: f64, floor: f64) -> (f64, f64) {
    if lam >= 0.0 || !floor.is_finite() {
        return (1.0, 0.0);
    }
    let t = ((lam - floor) / -floor).clamp(0.0, 1.0);
    (t * t * (3.0 - 2.0 * t), 6.0 * t * (1.0 - t) / -floor)
}

/// Evaluate the law of `hit` from a strip of body `i` (energies only when `with_w`, or for a
/// hit that fades under the `conservative` rule).
fn strip_law(
    hit: &Hit,
    d: V2,
    i: usize,
    (bodies, tables, conservative): (&Bodies, &PairTables, bool),
    with_w: bool,
) -> StripLaw {
    let (t, h, cos2, floor) = match hit.on.target {
        Target::None => return StripLaw::default(),
        Target::Body(j, _, _) => {
            let ju = j as usize;
            let floor = -0.5 * bodies.thick[i].min(bodies.thick[ju]);
            let t = tables.get(bodies.mineral[i], bodies.mineral[ju]);
            (t, hit.lam, 1.0, floor)
        }
        Target::Wall(w) => {
            let c = d.dot(&wall_normal(w));
            (
                tables.wall(bodies.mineral[i]),
                2.0 * hit.lam,
                c * c,
                f64::NEG_INFINITY,
            )
        }
    };
    let (q, dq) = if conservative {
        fade(hit.lam, floor)
    } else {
        (1.0, 0.0)
    };
    let (p, dp) = t.eval(h);
    let fading = q < 1.0;
    let w_raw = if with_w || fading { t.energy(h) } else { 0.0 };
    let r = hit.on.taper;
    // The cover carries q, so the energy is ½Δs·cover·q·W: its λ-gradient adds −q′W to qP,
    // that is −(q′/q)W to P on the faded cover. Both change with λ at the rate q′P + q″W: a
    // stiffness.
    let (p_eff, fade_k) = if fading {
        (
            p - dq / q * w_raw,
            dq * p.abs() + 6.0 / (floor * floor) * w_raw.abs(),
        )
    } else {
        (p, 0.0)
    };
    StripLaw {
        p: r * p_eff,
        dp: r * dp,
        w: r * cos2 * w_raw,
        w_raw,
        h_cut: t.h_cut,
        fade: q,
        fade_k: r * fade_k,
        fade_rate: if fading { dq / q } else { 0.0 },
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

/// Hits kept per strip and side. The ray rule ranks the nearest two; the conservative rule
/// screens along all three, so that where a strip sees one face and, behind it, the two joined
/// segments of another plate meeting over the strip, the share left behind the nearest goes to
/// both segments (ranked as one face, [`body_pass`]) and does not swap from one to the other
/// where their distances cross (a jump in the energy of ½Δs·W·|c₁ − c₂|).
const SLOTS: usize = 3;

/// Width in λ, m, over which the conservative rule blends the two orders of a strip's two
/// nearest faces of different plates (or a face and a wall) where their distances cross.
const BLEND_WIDTH: f64 = 0.25e-9;

/// Half width, in units of a strip's cover, of the band over which the conservative rule
/// smooths the share of a face of several joined segments where its cover c meets the rest
/// R it is left. The share min(c, R) has a kink there, and a force jump of
/// ½Δs·(W̃ − W̃_behind)·∂c/∂x where a cover changes with position: the joined segments of a
/// plate lying over a strip sit right at it (their covers add up to the strip's capacity,
/// give or take the joint's opening, which shows the face behind through the gap), and the
/// joint chattered across the jump. The band is scaled by how evenly the members share the
/// cover ([`band_of`]), so it closes as one member's cover vanishes and the face's share
/// meets a lone face's exact min: a lone face's cover never exceeds the capacity, and one that
/// filled it exactly (a plate over the whole strip) would otherwise sit in the band's middle
/// and lose a quarter of its width to the faces behind.
const SCREEN_BAND: f64 = 0.05;

/// A face of a strip under the conservative rule (a body's joined segments ranked as one, or
/// a wall): its members' total cover c, its share G of the rest R it is left, ∂G/∂c, ∂G/∂R,
/// and whether it has several members.
#[derive(Debug, Clone, Copy, Default)]
struct Face {
    cover: f64,
    share: f64,
    d_cover: f64,
    d_rest: f64,
    several: bool,
}

/// The band half width b of a face whose members (`member`, ranks of `hits`) have the total
/// cover `cg`, and ∂b/∂c_m per member: 2·SCREEN_BAND·(1 − Σ(c_k/c_g)²), which is
/// SCREEN_BAND for two equal covers and vanishes with either.
fn band_of(hits: &[Hit; SLOTS], member: &[bool; SLOTS], cg: f64) -> (f64, [f64; SLOTS]) {
    let mut d = [0.0; SLOTS];
    if cg <= 0.0 {
        return (0.0, d);
    }
    let sq: f64 = (0..SLOTS)
        .filter(|&m| member[m])
        .map(|m| (hits[m].cover / cg).powi(2))
        .sum();
    for m in (0..SLOTS).filter(|&m| member[m]) {
        d[m] = 2.0 * SCREEN_BAND * 2.0 / cg * (sq - hits[m].cover / cg);
    }
    (2.0 * SCREEN_BAND * (1.0 - sq), d)
}

/// The share G of a face of total cover `c` left the rest `rest` of a strip's capacity, with
/// ∂G/∂c, ∂G/∂R and ∂G/∂b: min(c, R), smoothed over c − R ∈ (−b, b) as
/// G = c − (c − R + b)²/4b, whose value and slopes meet both sides; never below 0.
fn screen_share(c: f64, rest: f64, b: f64) -> (f64, f64, f64, f64) {
    let x = c - rest;
    if x <= -b {
        (c, 1.0, 0.0, 0.0)
    } else if x >= b {
        (rest, 0.0, 1.0, 0.0)
    } else {
        let t = (x + b) / (2.0 * b);
        let share = c - b * t * t;
        if share > 0.0 {
            (share, 1.0 - t, t, -(x + b) * (b - x) / (4.0 * b * b))
        } else {
            (0.0, 0.0, 0.0, 0.0)
        }
    }
}

/// The screening group of a hit: the plate of a body, each wall its own.
fn hit_group(h: &Hit, bodies: &Bodies) -> Option<u32> {
    match h.on.target {
        Target::Body(j, _, _) => Some(bodies.plate[j as usize]),
        Target::Wall(w) => Some(u32::MAX - w as u32),
        Target::None => None,
    }
}

/// The nearest hit of another group than the nearest one, when it lies within
/// [`BLEND_WIDTH`] of it: its rank, and Δλ/width.
fn blend_pair(hits: &[Hit; SLOTS], ranks: usize, bodies: &Bodies) -> Option<(usize, f64)> {
    let g0 = hit_group(&hits[0], bodies)?;
    let rb = (1..ranks).find(|&r| matches!(hit_group(&hits[r], bodies), Some(g) if g != g0))?;
    let dl = hits[rb].lam - hits[0].lam;
    (dl < BLEND_WIDTH).then_some((rb, dl / BLEND_WIDTH))
}

/// The hits with the group of rank `rb` moved to the front, the rest in their order.
fn swap_front(hits: &[Hit; SLOTS], ranks: usize, rb: usize, bodies: &Bodies) -> [Hit; SLOTS] {
    let gb = hit_group(&hits[rb], bodies);
    let mut out = [NO_HIT; SLOTS];
    let front = (0..ranks).filter(|&r| hit_group(&hits[r], bodies) == gb);
    let back = (0..ranks).filter(|&r| hit_group(&hits[r], bodies) != gb);
    for (o, r) in out.iter_mut().zip(front.chain(back)) {
        *o = hits[r];
    }
    out
}

/// |cos| between a ray along `d` and the normal of the face it hits (at least 0.1).
fn hit_cos(h: &Hit, d: V2, segs: &[Segment]) -> f64 {
    let n = match h.on.target {
        Target::Body(j, _, _) => segs[j as usize].normal(),
        Target::Wall(w) => wall_normal(w),
        Target::None => return 1.0,
    };
    d.dot(&n).abs().max(0.1)
}

/// Keep the [`SLOTS`] nearest hits of a strip, nearest first (ties in the order offered).
#[inline]
fn offer(slots: &mut [Offer], h: Offer) {
    let mut p = slots.len();
    if h.lam >= slots[p - 1].lam {
        return;
    }
    while p > 1 && h.lam < slots[p - 2].lam {
        slots[p - 1] = slots[p - 2];
        p -= 1;
    }
    slots[p - 1] = h;
}

/// Body i's own pass: its strips against neighbours and walls, and its wall contacts.
///
/// A strip partly covered by a neighbour's face takes the covered fraction of its force, so
/// forces change continuously as plates slide past each other's ends; the part a nearer face
/// leaves uncovered goes to the next face behind it. Under the conservative rule a strip's
/// share is its hat (the energy density interpolated between strip centres) weighed by the
/// face's ψ ([`super::fringe`]), so the gradient, the cover forces included, is continuous
/// too where face ends pass strip boundaries, each other's ends and joints.
///
/// `CONS` is the force field's `conservative`, a constant so that each rule's pass is compiled
/// without the other's branches and with its own number of ranks: with both in one body the
/// ray rule's pass ran about 30 % slower (the same results bit for bit).
pub(super) fn body_pass<const CONS: bool>(
    i: usize,
    (bodies, layouts, segs, cell, tables, ff, inter): SceneRef,
    energy: bool,
    PassScratch {
        facings,
        best,
        ray_caps,
        slot,
    }: &mut PassScratch,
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
    // Under the conservative rule the strips and their capacities (each strip's share of the
    // face) come from the run's layouts; under the ray rule the face is sharp and every
    // strip's capacity is 1.
    let (layout, caps): (Layout, &[f64]) = if CONS {
        let (l, c) = layouts.get(i);
        (*l, c)
    } else {
        let l = Layout::sharp(i, bodies);
        ray_caps.clear();
        ray_caps.resize(l.k, 1.0);
        (l, ray_caps)
    };
    let Layout {
        fringe,
        k,
        ds,
        x_start,
    } = layout;
    let cons = CONS;
    let hat = |s: usize| layout.hat(s);
    best.clear();
    // Hits kept and ranked a strip: two under the ray rule, all [`SLOTS`] under the
    // conservative one.
    let ranks = if cons { SLOTS } else { 2 };
    best.resize(2 * ranks * k, NO_OFFER);
    facings.clear();
    let nbrs = inter.neighbours(i);
    for (e, &Neighbour { j, img, .. }) in nbrs.iter().enumerate() {
        let ju = j as usize;
        let rel = cell.image(segs[ju].center, img) - si.center;
        let mut sj = segs[ju];
        sj.center = si.center + rel;
        let floor = -0.5 * si.thick.min(sj.thick);
        for (side_idx, side) in [(0usize, 1.0f64), (1, -1.0)] {
            let Some(f) = Facing::between_over(&si, &sj, rel, side, fringe.lo, fringe.hi) else {
                continue;
            };
            // λ is linear in ξ: a face behind the floor at both ends of the interval is
            // behind it at every strip.
            if f.lambda0 + f.lambda1 * f.xi_lo <= floor && f.lambda0 + f.lambda1 * f.xi_hi <= floor
            {
                continue;
            }
            let (taper, taper_d) = if cons {
                taper(nrm * side, sj.axis)
            } else {
                (1.0, 0.0)
            };
            let fidx = facings.len() as u32;
            facings.push(FacingRec {
                target: Target::Body(j, img, e as u32),
                lam1: f.lambda1,
                xlo: f.xi_lo,
                xhi: f.xi_hi,
                taper,
                taper_d,
            });
            // Strips whose extent [ξ − ds/2, ξ + ds/2] meets [xi_lo, xi_hi] (truncation is
            // the floor of a non-negative number, and the ceiling follows from it).
            if cons {
                // Centres whose hat reaches into [xi_lo, xi_hi].
                let s_lo = ((f.xi_lo - x_start) / ds - 1.5).floor().max(0.0) as usize;
                let s_hi = (((f.xi_hi - x_start) / ds + 0.5).ceil().max(0.0) as usize).min(k);
                for (s, &cap_s) in caps.iter().enumerate().take(s_hi).skip(s_lo) {
                    let h = hat(s);
                    let lam = f.lambda0 + f.lambda1 * h.c;
                    if lam <= floor {
                        continue;
                    }
                    // A hat wholly inside the facing interval is covered to its capacity.
                    let whole = (s > 0 || f.xi_lo == f64::NEG_INFINITY)
                        && (s + 1 < k || f.xi_hi == f64::INFINITY)
                        && f.xi_lo <= h.c - ds
                        && f.xi_hi >= h.c + ds;
                    let share = if whole {
                        cap_s
                    } else {
                        fringe.weighted(f.xi_lo, f.xi_hi, &h) / ds
                    };
                    let cover = share * fade(lam, floor).0;
                    if cover > 0.0 {
                        let base = ranks * (side_idx * k + s);
                        offer(
                            &mut best[base..base + ranks],
                            Offer {
                                lam,
                                cover,
                                xi: h.c,
                                facing: fidx,
                            },
                        );
                    }
                }
                continue;
            }
            let k_lo = ((f.xi_lo - x_start) / ds).max(0.0) as usize;
            let x_hi = (f.xi_hi - x_start) / ds;
            let k_hi = if x_hi > 0.0 {
                let t = x_hi as usize;
                (if (t as f64) < x_hi { t + 1 } else { t }).min(k)
            } else {
                0
            };
            for s in k_lo..k_hi {
                let x0 = x_start + s as f64 * ds;
                let lo = x0.max(f.xi_lo);
                let hi = (x0 + ds).min(f.xi_hi);
                if hi <= lo {
                    continue;
                }
                let xi = 0.5 * (lo + hi);
                let lam = f.lambda0 + f.lambda1 * xi;
                if lam > floor {
                    let base = ranks * (side_idx * k + s);
                    offer(
                        &mut best[base..base + ranks],
                        Offer {
                            lam,
                            cover: (hi - lo) / ds,
                            xi,
                            facing: fidx,
                        },
                    );
                }
            }
        }
    }
    // Walls: bottom (y = 0), top (y = top) and, without periodicity, x = 0 and x = width;
    // facing w0 + w is wall w.
    let w0 = facings.len() as u32;
    for w in 0..4 {
        facings.push(FacingRec {
            target: Target::Wall(w),
            ..NO_FACING_REC
        });
    }
    for (side_idx, side) in [(0usize, 1.0f64), (1, -1.0)] {
        let d = nrm * side;
        let base_pt = si.center + nrm * (side * 0.5 * si.thick);
        for (s, &cover) in caps.iter().enumerate() {
            let xi = x_start + (s as f64 + 0.5) * ds;
            let p = base_pt + u * xi;
            let base = ranks * (side_idx * k + s);
            let slots = &mut best[base..base + ranks];
            let mut consider = |lam: f64, w: u8| {
                if lam > -0.5 * si.thick {
                    offer(
                        slots,
                        Offer {
                            lam,
                            cover,
                            xi,
                            facing: w0 + w as u32,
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
    for (idx, offers) in best.chunks_exact(ranks).enumerate() {
        let hits: [Hit; SLOTS] =
            std::array::from_fn(|r| offers.get(r).map_or(NO_HIT, |o| o.expand(facings)));
        let side = if idx < k { 1.0 } else { -1.0 };
        let d = nrm * side;
        let face = nrm * (side * 0.5 * si.thick);
        let x0 = x_start + (idx % k) as f64 * ds;
        let h_s = hat(idx % k);
        let cap = caps[idx % k];
        // The strip's energy is ½Δs Σ w_r W̃_r. The faces take their covers w_r = c_r in order
        // of distance while they fit in what the nearer ones leave of the capacity; the first
        // that does not (screened) takes that rest R, the faces behind it nothing. Under the
        // conservative rule the joined segments of one plate are ranked together as one face
        // (a bent face), at the nearest of them; screened, they share R in proportion to their
        // covers, so the energy does not depend on which of them is nearer. Otherwise a kink
        // where their distances cross makes the force jump by ½PΔs·(c_B + c_C − R)·|n_B − n_C|.
        // Two faces of different plates (or a face and a wall) whose distances along the ray
        // come within BLEND_WIDTH of each other swap ranks there, and a swap moves the strip's
        // energy by ½Δs·c·(W̃_A − W̃_B) unless their energies at that λ agree (they do not for a
        // face against a wall, whose image is twice as far, nor for faces of different
        // mineral pairs). The conservative rule blends the two orders over that width.
        let blend = if cons {
            blend_pair(&hits, ranks, bodies)
        } else {
            None
        };
        let blending = blend.is_some();
        // The orders evaluated: without a blend the ranked hits at weight 1; with one, the
        // ranked and the swapped hits at weight 0 for their energies E (J/m) and force scales
        // Σ ½|P|Δs·w (N/m), then both at their weights `mult` (on forces, stiffnesses and
        // energy), the front hit of each with the blend's pull −∂E/∂λ (N/m) and its
        // stiffness. One loop, so the strip's body is compiled once, inline; its parameters
        // are scalars, so the common pass costs no copies.
        let swapped = blend.map(|(rb, _)| swap_front(&hits, ranks, rb, bodies));
        let mut energies = [(0.0f64, 0.0f64); 2];
        let (mut s, mut pull, mut k_pull) = (1.0, 0.0, 0.0);
        for p in 0..if blending { 4 } else { 1 } {
            if let (2, Some((rb, t))) = (p, blend) {
                let ((e_ab, f_ab), (e_ba, f_ba)) = (energies[0], energies[1]);
                // E = s·E_AB + (1 − s)·E_BA with s = ½ + ½·smoothstep(Δ/w), Δ = λ_B − λ_A:
                // s = ½ where the order flips and 1 at Δ = w, its slope 0 at both, so the
                // energy and its gradient are continuous.
                s = 0.5 + 0.5 * t * t * (3.0 - 2.0 * t);
                let ds_dl = 3.0 * t * (1.0 - t) / BLEND_WIDTH;
                let de = e_ab - e_ba;
                let g2 =
                    (1.0 / hit_cos(&hits[0], d, segs) + 1.0 / hit_cos(&hits[rb], d, segs)).powi(2);
                pull = de * ds_dl;
                k_pull = (de.abs() * 3.0 / (BLEND_WIDTH * BLEND_WIDTH)
                    + 1.5 / BLEND_WIDTH * f_ab.max(f_ba))
                    * g2;
            }
            // (which order, its weight, whether it counts hits, the front hit's pull)
            let (which, mult, counts_hits, front_pull) = match (blending, p) {
                (false, _) => (0, 1.0, true, 0.0),
                (true, 0) => (0, 0.0, false, 0.0),
                (true, 1) => (1, 0.0, false, 0.0),
                (true, 2) => (0, s, true, pull),
                _ => (1, 1.0 - s, false, -pull),
            };
            let hits = match (which, &swapped) {
                (1, Some(sw)) => sw,
                _ => &hits,
            };
            let mut e_strip = 0.0;
            let mut f_strip = 0.0;
            let group = |r: usize| hit_group(&hits[r], bodies);
            let mut weights = [0.0; SLOTS];
            // Members of a face whose share depends on the rest it is left (screening, or in
            // the band of `screen_share`): their W̃ enters the gains of the faces in front.
            let mut in_sat = [false; SLOTS];
            // Conservative rule: each rank's face, and the faces in order.
            let mut grp = [usize::MAX; SLOTS];
            // ∂G/∂b·∂b/∂c_r of each rank's face through its band.
            let mut d_band = [0.0; SLOTS];
            let mut faces = [Face::default(); SLOTS];
            let mut n_faces = 0;
            if cons {
                let mut rest = cap;
                for r in 0..ranks {
                    if grp[r] != usize::MAX {
                        continue;
                    }
                    let g = group(r);
                    let (mut cg, mut count) = (0.0, 0);
                    for m in r..ranks {
                        if grp[m] == usize::MAX && group(m) == g {
                            grp[m] = n_faces;
                            cg += hits[m].cover;
                            count += 1;
                        }
                    }
                    let member: [bool; SLOTS] = std::array::from_fn(|m| grp[m] == n_faces);
                    let (b, db) = if count > 1 {
                        band_of(hits, &member, cg)
                    } else {
                        (0.0, [0.0; SLOTS])
                    };
                    let (share, d_c, d_rest) = if b > 0.0 {
                        let (share, d_c, d_rest, d_b) = screen_share(cg + 2.0 * b, rest, b);
                        for m in (0..SLOTS).filter(|&m| member[m]) {
                            d_band[m] = (d_b + 2.0 * d_c) * db[m];
                        }
                        (share, d_c, d_rest)
                    } else if cg > rest + 1e-9 {
                        (rest, 0.0, 1.0)
                    } else {
                        (cg, 1.0, 0.0)
                    };
                    for m in (r..ranks).filter(|&m| member[m]) {
                        weights[m] = if count == 1 {
                            share
                        } else {
                            hits[m].cover * (share / cg)
                        };
                        in_sat[m] = d_rest > 0.0;
                    }
                    faces[n_faces] = Face {
                        cover: cg,
                        share,
                        d_cover: d_c,
                        d_rest,
                        several: count > 1,
                    };
                    n_faces += 1;
                    rest -= share;
                    if d_rest == 1.0 {
                        break;
                    }
                }
            } else {
                // The ray rule: the nearest hit takes its cover, the next at most the rest.
                weights[0] = hits[0].cover;
                let rest = cap - hits[0].cover;
                weights[1] = hits[1].cover.min(rest);
            }
            // An end of a facing interval where it moves this strip's energy: where j's face ends
            // (not where i's own rays do), inside the strip under the ray rule, where ψφ > 0 under
            // the conservative one.
            let inside = |end: f64| {
                if cons {
                    end.is_finite() && fringe.at(end) * h_s.at(end) > 0.0
                } else {
                    end > x0 && end < x0 + ds && fringe.at(end) > 0.0
                }
            };
            let edges_in = |h: &Hit| inside(h.on.xlo) || inside(h.on.xhi);
            // The screening faces' W̃ is needed where the covers move their shares or their
            // members' parts of them: a face of several members, a face in the band, an edge or
            // a fade (λ < 0) that changes a cover in front.
            let face_of = |r: usize| (grp[r] != usize::MAX).then(|| faces[grp[r]]);
            let sat_w =
                cons && faces[..n_faces].iter().any(|f| f.d_rest > 0.0)
                    && (faces[..n_faces].iter().any(|f| {
                        (f.several && f.share > 0.0) || (f.d_cover > 0.0 && f.d_cover < 1.0)
                    }) || (0..ranks).any(|r| {
                        !in_sat[r] && weights[r] > 0.0 && (hits[r].lam < 0.0 || edges_in(&hits[r]))
                    }));
            let mut law = [StripLaw::default(); SLOTS];
            for (r, hit) in hits.iter().enumerate().take(ranks) {
                let moves = in_sat[r] && sat_w;
                if weights[r] > 0.0 || moves {
                    let need_w = energy
                        || blending
                        || moves
                        || (cons && (edges_in(hit) || hit.on.taper_d != 0.0));
                    // A lone face left only the rest (screened) has a share that does not depend
                    // on its cover, so not on its fade.
                    let fades = cons && face_of(r).is_none_or(|f| f.several || f.d_cover > 0.0);
                    law[r] = strip_law(hit, d, i, (bodies, tables, fades), need_w);
                }
            }
            // Each hit's gain ∂E/∂c_r (per ½Δs). Face g takes the share G_g of the rest R_g it
            // is left and R_{g+1} = R_g − G_g goes on behind it; with W̄_g its energy per unit
            // of its cover and a_g = ∂E/∂R_g = (∂G_g/∂R_g)·W̄_g + (1 − ∂G_g/∂R_g)·a_{g+1}
            // (0 behind the last face), a member's gain is (G_g/c_g)(W̃_r − W̄_g) +
            // (∂G_g/∂c_g)(W̄_g − a_{g+1}): W̃_r − W̄ in front of a screened face W̄,
            // (R/c)(W̃_r − W̄) for a member of a screened face of several.
            let mut gain = [0.0; SLOTS];
            // (q′/q)·X_r is what a fade adds to the law's P − (q′/q)W̃_r: a fading hit's cover
            // c_r = q_r·χ_r moves the energy by −(q′/q)·c_r·gain per unit λ, which on its
            // weight w_r = c_r·G/c_g is −(q′/q)(W̃_r − X_r) with X_r = W̃_r − gain·c_g/G.
            if cons && n_faces > 0 {
                let mut w_bar = [0.0; SLOTS];
                for (g, wb) in w_bar.iter_mut().enumerate().take(n_faces) {
                    let cg = faces[g].cover;
                    let members = (0..ranks).filter(|&r| grp[r] == g);
                    *wb = if !faces[g].several {
                        members.map(|r| law[r].w).sum()
                    } else if cg > 0.0 {
                        members.map(|r| hits[r].cover * law[r].w).sum::<f64>() / cg
                    } else {
                        0.0
                    };
                }
                let mut behind = [0.0; SLOTS];
                let mut a = 0.0;
                for g in (0..n_faces).rev() {
                    behind[g] = a;
                    a = faces[g].d_rest * w_bar[g] + (1.0 - faces[g].d_rest) * a;
                }
                for r in 0..ranks {
                    let g = grp[r];
                    if g == usize::MAX {
                        continue;
                    }
                    let Face {
                        cover: cg,
                        share,
                        d_cover: d_c,
                        several,
                        ..
                    } = faces[g];
                    let split = if several && cg > 0.0 {
                        share / cg * (law[r].w - w_bar[g])
                    } else {
                        0.0
                    };
                    gain[r] = split + (d_c + d_band[r]) * (w_bar[g] - behind[g]);
                    // (X_r = a_{g+1} for a lone face that takes its whole cover.)
                    let x = match (several, d_c == 1.0) {
                        (false, true) => behind[g],
                        _ if share > 0.0 => law[r].w - gain[r] * (cg / share),
                        _ => 0.0,
                    };
                    law[r].p += law[r].fade_rate * x;
                }
            }
            for (rank, hit) in hits.iter().enumerate().take(ranks) {
                if hit.on.target == Target::None {
                    continue;
                }
                // Only the blend's energy passes read these.
                if blending && p < 2 && weights[rank] > 0.0 {
                    e_strip += 0.5 * law[rank].w * ds * weights[rank];
                    f_strip += 0.5 * law[rank].p.abs() * ds * weights[rank];
                }
                let weight = weights[rank] * mult;
                let (y_extra, k_extra) = if rank == 0 && front_pull != 0.0 {
                    (front_pull, k_pull)
                } else {
                    (0.0, 0.0)
                };
                if weight <= 0.0 && y_extra == 0.0 {
                    continue;
                }
                let StripLaw { p, dp, w, .. } = law[rank];
                let lam = hit.lam;
                let lever = face + u * hit.xi;
                let dsw = ds * weight;
                if energy {
                    out.potential += 0.5 * w * dsw;
                }
                match hit.on.target {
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
                        // Where the hit lies; under the conservative rule also j's normal, the
                        // cosine between it and the ray, and the levers of i's and j's turns on λ
                        // (the ray rule reads none of them).
                        let at = lever + d * lam;
                        let (nj, c, li, lj) = if cons {
                            let nj = segs[ju].normal();
                            let (li, lj) = (cross(at, nj).abs(), cross(at - rel, nj).abs());
                            (nj, d.dot(&nj).abs(), li, lj)
                        } else {
                            (V2::zeros(), 1.0, 0.0, 0.0)
                        };
                        // The blend's pull on λ (see `blend_pair`), at the hit point.
                        if y_extra != 0.0 {
                            let fx = -nj * (y_extra / d.dot(&nj));
                            out.f += fx;
                            out.torque += cross(at, fx);
                            r.f -= fx;
                            r.torque += cross(at - rel, -fx);
                            out.stiff += k_extra;
                            out.stiff_t.add_iso(k_extra);
                            out.rot_stiff += k_extra * at.norm_squared();
                            r.stiff += k_extra;
                            r.stiff_t.add_iso(k_extra);
                            r.rot_stiff += k_extra * (at - rel).norm_squared();
                        }
                        if weight <= 0.0 {
                            continue;
                        }
                        // ∂E/∂ξ at each end of the facing interval that lies inside this strip:
                        // the end moves the cover (by ±1/Δs) and the centre of the covered part
                        // (by ½), and so the energy.
                        for (end, sign) in [(hit.on.xlo, -1.0), (hit.on.xhi, 1.0)] {
                            // The cover that the end moves is the faded one.
                            let dw = gain[rank] * law[rank].fade;
                            if !cons || dw == 0.0 || !inside(end) {
                                continue;
                            }
                            // The hit stays at the strip's centre, so only the weight ψφ moves.
                            let wpsi = 0.5 * law[rank].fade * fringe.at(end) * h_s.at(end);
                            let g = wpsi * gain[rank] * sign * mult;
                            let corner = face + u * end + d * (lam + hit.on.lam1 * (end - hit.xi));
                            edge_force(g, u, corner, rel, &mut out.f, &mut out.torque, r);
                            // Where ψφ slopes the cover force changes with sliding: a stiffness.
                            let ke = 0.5
                                * mult
                                * dw.abs()
                                * (fringe.slope(end) * h_s.at(end)
                                    + fringe.at(end) * h_s.slope(end));
                            if ke > 0.0 {
                                out.stiff_t.add(ke, u);
                                r.stiff_t.add(ke, u);
                                // Turning either plate slides the corner along u as well.
                                out.rot_stiff += ke * corner.norm_squared();
                                r.rot_stiff += ke * (corner - rel).norm_squared();
                            }
                            // The force g along u changes with λ (by about P per unit of λ, which
                            // either body moves along n_j by 1/cos θ and turns by its lever over
                            // cos θ), and its torque as the corner swings with j's turn.
                            let kl = mult * wpsi * p.abs() / c;
                            out.stiff_t.add_iso(kl);
                            r.stiff_t.add_iso(kl);
                            out.rot_stiff +=
                                kl * li * cross(corner, u).abs() + g.abs() * corner.norm();
                            r.rot_stiff += kl * lj * cross(corner - rel, u).abs()
                                + g.abs() * (corner - rel).norm();
                        }
                        if lam >= law[rank].h_cut {
                            continue;
                        }
                        let fm = 0.5 * p * dsw;
                        let f = if cons {
                            // The taper turns both plates (equal and opposite torques).
                            let tq = 0.5 * dsw * law[rank].w_raw * hit.on.taper_d;
                            out.torque += tq;
                            r.torque -= tq;
                            // The gradient of ½W(λ)Δs: λ is the ray's distance to j's face line,
                            // so the force is normal to that face, P Δs / cos between the
                            // normals, at the hit point.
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
                        let kc = if weights[rank] < cap {
                            0.5 * mult * p.abs()
                        } else {
                            0.0
                        };
                        // The ray's length λ to j's face changes with i's position along n_j/cos θ
                        // (θ between the ray and j's normal), so the strip's stiffness is the
                        // rank-one d ⊗ n_j·kk/cos θ, whose norm kk/cos θ ≤ kk(1 + |tan θ|) exceeds
                        // kk once plates meet at an angle; |tan θ| = |dλ/dξ|. Weighed at kk
                        // alone, a plate meeting another at an angle was too light for the unit
                        // step of density scaling (tests/dem.rs).
                        let kg = kk * hit.on.lam1.abs();
                        // A fading hit's force changes with λ through its fade as well.
                        let kk = kk
                            + 0.5 * dsw / law[rank].fade.max(f64::MIN_POSITIVE) * law[rank].fade_k;
                        if cons {
                            // The conservative rule's stiffness is the Hessian of ½W(λ)Δs, whose
                            // leading part is kk ∇λ ∇λᵀ: λ moves with either body along n_j by
                            // 1/cos θ, and with either body's turn by its lever to the hit point
                            // crossed with n_j, over cos θ. So it is kk/cos²θ along n_j, not kk
                            // along the ray: for rays meeting a face at 70° from its normal, 8.5
                            // times kk where kk(1 + |tan θ|) gave 3.7. Plates crossing at such
                            // angles were too light for the unit step of density scaling and
                            // rattled without settling (README). Turning bends λ as well
                            // (∂²λ/∂θ² = D/cos θ − 2 tan θ ∂λ/∂θ, D the distance along n_j from the
                            // turning body's centre to j's face: n_j·at for i, half j's thickness
                            // for j), which the force P·½Δs weighs.
                            let kn = kk / (c * c);
                            let tan2 = 2.0 * hit.on.lam1.abs();
                            let pw = 0.5 * p.abs() * dsw / c;
                            out.stiff += kn;
                            out.stiff_t.add(kn, nj);
                            out.stiff_t.add_iso(kc);
                            out.rot_stiff += kn * li * li + pw * (nj.dot(&at).abs() + tan2 * li);
                            r.stiff += kn;
                            r.stiff_t.add(kn, nj);
                            r.rot_stiff += kn * lj * lj + pw * (0.5 * segs[ju].thick + tan2 * lj);
                            r.stiff_t.add_iso(kc);
                        } else {
                            out.stiff += kk;
                            out.stiff_t.add(kk, d);
                            out.stiff_t.add_iso(kc + kg);
                            out.rot_stiff += (kk + kg) * lever.norm_squared();
                            r.stiff += kk;
                            r.stiff_t.add(kk, d);
                            r.stiff_t.add_iso(kc + kg);
                        }
                        out.scale += fm.abs();
                        r.f -= f;
                        r.torque += cross(at - rel, -f);
                        r.scale += fm.abs();
                        if counts_hits {
                            out.hits += 1;
                            if j != last_partner {
                                out.partners += 1;
                                last_partner = j;
                            }
                        }
                    }
                    Target::Wall(wall) => {
                        let wn = wall_normal(wall);
                        let c = d.dot(&wn);
                        if y_extra != 0.0 {
                            let at = lever + d * lam;
                            let fx = -wn * (y_extra / c);
                            out.f += fx;
                            out.torque += cross(at, fx);
                            out.stiff += k_extra;
                            out.stiff_t.add_iso(k_extra);
                            out.rot_stiff += k_extra * at.norm_squared();
                            if wall == 1 {
                                out.top_f -= fx.y;
                                out.top_stiff += k_extra;
                            }
                        }
                        let h = 2.0 * lam;
                        if weight <= 0.0 || h >= law[rank].h_cut {
                            continue;
                        }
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
            if p < 2 {
                energies[p] = (e_strip, f_strip);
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
