//! The law at one strip hit: the pair table's pressure and energy with the conservative rule's
//! fade and taper, and the force of a moving cover edge.

use super::super::bodies::Bodies;
use super::hit::{wall_normal, Hit, Target};
use super::Reaction;
use crate::dem::geometry::segment::{cross, V2};
use crate::dem::pairs::PairTables;

/// The law at one hit: net pressure P (Pa), dP/dh (Pa/m), the energy per unit area W̃ the
/// strip carries (J/m²; cos²·W for a platen's image), W itself, the table's cut-off (m, in
/// the hit's own λ for a body, in h = 2λ for a wall), and the hit's [`fade`] q with the extra
/// stiffness (N/m² per unit of Δs·cover) that its change with λ brings.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct StripLaw {
    pub(super) p: f64,
    pub(super) dp: f64,
    pub(super) w: f64,
    pub(super) w_raw: f64,
    pub(super) h_cut: f64,
    pub(super) fade: f64,
    pub(super) fade_k: f64,
    /// q′/q, 1/m.
    pub(super) fade_rate: f64,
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
pub(super) fn fade(lam: f64, floor: f64) -> (f64, f64) {
    if lam >= 0.0 || !floor.is_finite() {
        return (1.0, 0.0);
    }
    let t = ((lam - floor) / -floor).clamp(0.0, 1.0);
    (t * t * (3.0 - 2.0 * t), 6.0 * t * (1.0 - t) / -floor)
}

/// Evaluate the law of `hit` from a strip of body `i` (energies only when `with_w`, or for a
/// hit that fades under the `conservative` rule).
pub(super) fn strip_law(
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
/// ([`Facing::between`](crate::dem::geometry::segment::Facing::between)); up to [`TAPER_HI`] its strips fade in smoothly, so the strip energy
/// has no step where a plate turns through the cut.
pub(super) const TAPER_LO: f64 = 0.05;
pub(super) const TAPER_HI: f64 = 0.1;

/// Taper r of a facing whose rays run along `d` onto a face of axis `ub`, and ∂r/∂θ_b.
pub(super) fn taper(d: V2, ub: V2) -> (f64, f64) {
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

/// The force of a moving cover edge: `g` = ∂E/∂ξ_e, where ξ_e = (e − c_i)·u is the position
/// along i's axis of the ray through j's face corner e (`corner`, relative to i's centre;
/// j's centre at `rel`). On i: g u at its centre and g (e × u); on j the opposite force and
/// −g ((e − c_j) × u). The moments balance, as the energy does not change when the pair turns
/// as one.
pub(super) fn edge_force(
    g: f64,
    u: V2,
    corner: V2,
    rel: V2,
    f: &mut V2,
    torque: &mut f64,
    r: &mut Reaction,
) {
    *f += u * g;
    *torque += g * cross(corner, u);
    r.f -= u * g;
    r.torque -= g * cross(corner - rel, u);
}
