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

mod hit;
mod law;
mod screen;

use hit::{
    hit_cos, offer, wall_normal, FacingRec, Hit, Offer, Target, NO_FACING_REC, NO_HIT, NO_OFFER,
};
use law::{edge_force, fade, strip_law, taper, StripLaw};
use screen::{band_of, blend_pair, hit_group, screen_share, swap_front, Face, BLEND_WIDTH, SLOTS};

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
/// ray rule's pass ran about 30 % slower (the same results bit for bit). For the same reason
/// the screening and the gains stay inline: moved into functions of `screen.rs` returning
/// their shares as a struct, the same bits took 4.6 % more instructions (cachegrind).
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
    gather_faces::<CONS>(&si, nbrs, (segs, cell), (&layout, caps), facings, best);
    gather_walls(&si, cell, (&layout, caps), ranks, facings, best);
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
    wall_contacts(&si, ff, cell, energy, out);
}

/// The facings of body i (pose `si`) on its neighbours `nbrs`, one per neighbour face that a
/// side's rays reach, in the list's order, and the nearest hits of each strip on them (the
/// conservative rule's hats, or the ray rule's sharp strips).
fn gather_faces<const CONS: bool>(
    si: &Segment,
    nbrs: &[Neighbour],
    (segs, cell): (&[Segment], &Cell),
    (layout, caps): (&Layout, &[f64]),
    facings: &mut Vec<FacingRec>,
    best: &mut [Offer],
) {
    let Layout {
        fringe,
        k,
        ds,
        x_start,
    } = *layout;
    let cons = CONS;
    let hat = |s: usize| layout.hat(s);
    let ranks = if cons { SLOTS } else { 2 };
    let nrm = si.normal();
    for (e, &Neighbour { j, img, .. }) in nbrs.iter().enumerate() {
        let ju = j as usize;
        let rel = cell.image(segs[ju].center, img) - si.center;
        let mut sj = segs[ju];
        sj.center = si.center + rel;
        let floor = -0.5 * si.thick.min(sj.thick);
        for (side_idx, side) in [(0usize, 1.0f64), (1, -1.0)] {
            let Some(f) = Facing::between_over(si, &sj, rel, side, fringe.lo, fringe.hi) else {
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
}

/// The walls as facings (facing w0 + w is wall w: 0 bottom, 1 top, 2 left, 3 right) and each
/// strip's hits on the bottom and top platens and, without periodicity, the side walls.
fn gather_walls(
    si: &Segment,
    cell: &Cell,
    (layout, caps): (&Layout, &[f64]),
    ranks: usize,
    facings: &mut Vec<FacingRec>,
    best: &mut [Offer],
) {
    let Layout { k, ds, x_start, .. } = *layout;
    let (u, nrm) = (si.axis, si.normal());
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
}

/// Mechanical contact of the rounded ends of body i (pose `si`) with the walls (frictionless),
/// and its smallest gaps to them.
fn wall_contacts(si: &Segment, ff: &ForceField, cell: &Cell, energy: bool, out: &mut BodyOut) {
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
