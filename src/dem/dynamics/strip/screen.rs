//! The conservative rule's screening of a strip: the faces it meets ranked by distance, each
//! taking its share of what the nearer ones leave, smoothed where covers and distances cross.

use super::super::bodies::Bodies;
use super::hit::{Hit, Target, NO_HIT};

/// Hits kept per strip and side. The ray rule ranks the nearest two; the conservative rule
/// screens along all three, so that where a strip sees one face and, behind it, the two joined
/// segments of another plate meeting over the strip, the share left behind the nearest goes to
/// both segments (ranked as one face, [`body_pass`](super::body_pass)) and does not swap from one to the other
/// where their distances cross (a jump in the energy of ½Δs·W·|c₁ − c₂|).
pub(super) const SLOTS: usize = 3;

/// Width in λ, m, over which the conservative rule blends the two orders of a strip's two
/// nearest faces of different plates (or a face and a wall) where their distances cross.
pub(super) const BLEND_WIDTH: f64 = 0.25e-9;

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
pub(super) const SCREEN_BAND: f64 = 0.05;

/// A face of a strip under the conservative rule (a body's joined segments ranked as one, or
/// a wall): its members' total cover c, its share G of the rest R it is left, ∂G/∂c, ∂G/∂R,
/// and whether it has several members.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Face {
    pub(super) cover: f64,
    pub(super) share: f64,
    pub(super) d_cover: f64,
    pub(super) d_rest: f64,
    pub(super) several: bool,
}

/// The band half width b of a face whose members (`member`, ranks of `hits`) have the total
/// cover `cg`, and ∂b/∂c_m per member: 2·SCREEN_BAND·(1 − Σ(c_k/c_g)²), which is
/// SCREEN_BAND for two equal covers and vanishes with either.
pub(super) fn band_of(hits: &[Hit; SLOTS], member: &[bool; SLOTS], cg: f64) -> (f64, [f64; SLOTS]) {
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
pub(super) fn screen_share(c: f64, rest: f64, b: f64) -> (f64, f64, f64, f64) {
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
pub(super) fn hit_group(h: &Hit, bodies: &Bodies) -> Option<u32> {
    match h.on.target {
        Target::Body(j, _, _) => Some(bodies.plate[j as usize]),
        Target::Wall(w) => Some(u32::MAX - w as u32),
        Target::None => None,
    }
}

/// The nearest hit of another group than the nearest one, when it lies within
/// [`BLEND_WIDTH`] of it: its rank, and Δλ/width.
pub(super) fn blend_pair(
    hits: &[Hit; SLOTS],
    ranks: usize,
    bodies: &Bodies,
) -> Option<(usize, f64)> {
    let g0 = hit_group(&hits[0], bodies)?;
    let rb = (1..ranks).find(|&r| matches!(hit_group(&hits[r], bodies), Some(g) if g != g0))?;
    let dl = hits[rb].lam - hits[0].lam;
    (dl < BLEND_WIDTH).then_some((rb, dl / BLEND_WIDTH))
}

/// The hits with the group of rank `rb` moved to the front, the rest in their order.
pub(super) fn swap_front(
    hits: &[Hit; SLOTS],
    ranks: usize,
    rb: usize,
    bodies: &Bodies,
) -> [Hit; SLOTS] {
    let gb = hit_group(&hits[rb], bodies);
    let mut out = [NO_HIT; SLOTS];
    let front = (0..ranks).filter(|&r| hit_group(&hits[r], bodies) == gb);
    let back = (0..ranks).filter(|&r| hit_group(&hits[r], bodies) != gb);
    for (o, r) in out.iter_mut().zip(front.chain(back)) {
        *o = hits[r];
    }
    out
}
