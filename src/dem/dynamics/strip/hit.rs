//! What a strip's ray meets: the facings of one body's pass (a neighbour's face or a wall), the
//! hits along them, and the few nearest hits kept per strip.

use crate::dem::geometry::segment::{Segment, V2};

/// Where a strip's ray ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Target {
    None,
    /// A body, its periodic image and its place in the neighbour list.
    Body(u32, i32, u32),
    /// A wall by index: 0 bottom, 1 top, 2 left, 3 right.
    Wall(u8),
}

/// What all the hits of one facing (a neighbour's face, or a wall) share: the target, dλ/dξ,
/// the ξ-interval [xlo, xhi] whose rays meet the target's face (unbounded for a wall), and the
/// facing's taper (1 unless the rays run nearly along the target's face) with its derivative in
/// the target's angle (the negative of that in i's angle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FacingRec {
    pub(super) target: Target,
    pub(super) lam1: f64,
    pub(super) xlo: f64,
    pub(super) xhi: f64,
    pub(super) taper: f64,
    pub(super) taper_d: f64,
}

/// The record of no facing: no target, an unbounded interval, no taper. Walls take its
/// interval and taper.
pub(super) const NO_FACING_REC: FacingRec = FacingRec {
    target: Target::None,
    lam1: 0.0,
    xlo: f64::NEG_INFINITY,
    xhi: f64::INFINITY,
    taper: 1.0,
    taper_d: 0.0,
};

/// One strip's hit while the nearest [`SLOTS`](super::screen::SLOTS) are sought: what varies along the facing, and the
/// facing's index in [`PassScratch::facings`] ([`NO_FACING`] for none). 32 bytes to a
/// [`Hit`]'s 80, so the search over the dozens of facings moves little memory.
#[derive(Debug, Clone, Copy)]
pub(super) struct Offer {
    pub(super) lam: f64,
    pub(super) cover: f64,
    pub(super) xi: f64,
    pub(super) facing: u32,
}

pub(super) const NO_FACING: u32 = u32::MAX;

pub(super) const NO_OFFER: Offer = Offer {
    lam: f64::INFINITY,
    cover: 0.0,
    xi: 0.0,
    facing: NO_FACING,
};

impl Offer {
    /// The full hit, with its facing's shared data.
    #[inline]
    pub(super) fn expand(&self, facings: &[FacingRec]) -> Hit {
        facings.get(self.facing as usize).map_or(NO_HIT, |&on| Hit {
            lam: self.lam,
            cover: self.cover,
            xi: self.xi,
            on,
        })
    }
}

/// What a strip's ray meets: its distance λ, the covered fraction of the strip, the position
/// ξ (along the body's axis) of the centre of the covered part, and the facing it belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Hit {
    pub(super) lam: f64,
    pub(super) cover: f64,
    pub(super) xi: f64,
    pub(super) on: FacingRec,
}

pub(super) const NO_HIT: Hit = Hit {
    lam: f64::INFINITY,
    cover: 0.0,
    xi: 0.0,
    on: NO_FACING_REC,
};

/// Outward normal of wall `w` (0 bottom, 1 top, 2 left, 3 right).
pub(super) fn wall_normal(w: u8) -> V2 {
    match w {
        0 => V2::new(0.0, -1.0),
        1 => V2::new(0.0, 1.0),
        2 => V2::new(-1.0, 0.0),
        _ => V2::new(1.0, 0.0),
    }
}

/// |cos| between a ray along `d` and the normal of the face it hits (at least 0.1).
pub(super) fn hit_cos(h: &Hit, d: V2, segs: &[Segment]) -> f64 {
    let n = match h.on.target {
        Target::Body(j, _, _) => segs[j as usize].normal(),
        Target::Wall(w) => wall_normal(w),
        Target::None => return 1.0,
    };
    d.dot(&n).abs().max(0.1)
}

/// Keep the [`SLOTS`](super::screen::SLOTS) nearest hits of a strip, nearest first (ties in the order offered).
#[inline]
pub(super) fn offer(slots: &mut [Offer], h: Offer) {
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
