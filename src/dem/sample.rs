//! The sample generator: how many plates of each mineral, their segments and bonds, and where
//! they start (loose random placement, or a face-to-face stack for validation).

use std::f64::consts::PI;

use super::dynamics::{Bodies, Bond, Cell};
use super::geometry::segment::{closest_points, Segment, V2};
use super::mineral::{Mineral, MineralKind};
use super::pairs::{Materials, H_MIN};
use super::result::ParticleCounts;
use super::rng::Rng;
use super::spec::{Fabric, JobSpec, LateralBoundary};

/// A generated assembly in its cell.
#[derive(Debug, Clone)]
pub struct Sample {
    pub bodies: Bodies,
    pub bonds: Vec<Bond>,
    pub cell: Cell,
    pub counts: ParticleCounts,
}

/// Plate counts from the dry-mass fraction (physics.md §3):
/// N_M/N_K = [w/(1−w)] · (Gs_K L_K t_K)/(Gs_M L_M t_M).
pub fn particle_counts(total: u32, w: f64, m: &Mineral, k: &Mineral) -> ParticleCounts {
    if w <= 0.0 {
        return ParticleCounts {
            montmorillonite: 0,
            kaolinite: total,
        };
    }
    if w >= 1.0 {
        return ParticleCounts {
            montmorillonite: total,
            kaolinite: 0,
        };
    }
    let mass = |x: &Mineral| x.specific_gravity * x.length * x.particle_thickness();
    let ratio = w / (1.0 - w) * mass(k) / mass(m);
    let nm = (total as f64 * ratio / (1.0 + ratio)).round() as u32;
    let nm = nm.clamp(u32::from(total >= 2), total.saturating_sub(1).max(1));
    ParticleCounts {
        montmorillonite: nm,
        kaolinite: total - nm,
    }
}

/// Strips per face for a segment of half length `a` of a plate of length `plate_len`, with
/// strip length ≤ min(0.25/K, L/20) (physics.md §5) unless the spec fixes the count.
pub fn strips_for(a: f64, plate_len: f64, kappa: f64, fixed: Option<u32>) -> u32 {
    fixed.unwrap_or_else(|| {
        let ds = (0.25 / kappa).min(plate_len / 20.0);
        ((2.0 * a / ds).ceil() as u32).max(1)
    })
}

/// One plate's template: mineral, segment count, sizes.
#[derive(Debug, Clone, Copy)]
struct PlateKind {
    kind: MineralKind,
    length: f64,
    thick: f64,
    segments: u32,
    strips: u32,
    k_axial: f64,
    k_bend: f64,
}

fn plate_kind(kind: MineralKind, m: &Mineral, kappa: f64, strips: Option<u32>) -> PlateKind {
    let segments = m.segments.max(1);
    let l = m.length / segments as f64;
    let t = m.particle_thickness();
    PlateKind {
        kind,
        length: m.length,
        thick: t,
        segments,
        strips: strips_for(0.5 * l, m.length, kappa, strips),
        k_axial: m.youngs_modulus * t / l,
        k_bend: m.youngs_modulus * t * t * t / 12.0 / l,
    }
}

fn add_plate(b: &mut Bodies, bonds: &mut Vec<Bond>, pk: &PlateKind, plate: u32, c: V2, angle: f64) {
    let l = pk.length / pk.segments as f64;
    let u = V2::new(angle.cos(), angle.sin());
    let first = b.len() as u32;
    for s in 0..pk.segments {
        let off = (s as f64 + 0.5) * l - 0.5 * pk.length;
        b.push(
            c + u * off,
            angle,
            0.5 * l,
            pk.thick,
            pk.kind,
            plate,
            pk.strips,
        );
        if s > 0 {
            bonds.push(Bond {
                a: first + s - 1,
                b: first + s,
                k_axial: pk.k_axial,
                k_layer: pk.k_axial,
                plate_len: pk.length,
                seg_len: pk.length / pk.segments as f64,
                k_bend: pk.k_bend,
            });
        }
    }
}

/// Generate the sample of `spec` at initial void ratio `e0`.
/// `gap_of` gives the equilibrium face-to-face gap of a mineral at the first stage (parallel
/// fabric).
pub fn generate(
    spec: &JobSpec,
    mat: &Materials,
    e0: f64,
    gap_of: &dyn Fn(MineralKind) -> f64,
) -> Result<Sample, String> {
    let kappa = mat.fluid.inverse_debye_length();
    let mm = mat.mineral(MineralKind::Montmorillonite);
    let mk = mat.mineral(MineralKind::Kaolinite);
    let counts = particle_counts(
        spec.sample.particles,
        spec.mixture.montmorillonite_fraction,
        mm,
        mk,
    );
    let strips = spec.solver.strips_per_face;
    let kinds = [
        plate_kind(MineralKind::Montmorillonite, mm, kappa, strips),
        plate_kind(MineralKind::Kaolinite, mk, kappa, strips),
    ];
    // Largest plates first: they are the hardest to place.
    let mut order: Vec<usize> = Vec::new();
    order.extend(std::iter::repeat_n(1, counts.kaolinite as usize));
    order.extend(std::iter::repeat_n(0, counts.montmorillonite as usize));
    let mut rng = Rng::new(spec.sample.seed);
    let solid: f64 = order
        .iter()
        .map(|&k| kinds[k].length * kinds[k].thick)
        .sum();
    let l_max = order.iter().map(|&k| kinds[k].length).fold(0.0, f64::max);
    let periodic = spec.sample.lateral_boundary == LateralBoundary::Periodic;
    let mut bodies = Bodies::default();
    let mut bonds = Vec::new();
    match spec.sample.fabric {
        Fabric::Parallel => {
            // Shuffle minerals through the stack so a mixture is not segregated.
            for i in (1..order.len()).rev() {
                let j = rng.below(i as u64 + 1) as usize;
                order.swap(i, j);
            }
            let width = l_max;
            let mut cell = Cell {
                width,
                periodic,
                top: 0.0,
                top_vel: 0.0,
            };
            let mut y = 0.0;
            let mut prev_gap: Option<f64> = None;
            for (p, &k) in order.iter().enumerate() {
                let pk = &kinds[k];
                let g = gap_of(pk.kind);
                y += match prev_gap {
                    None => 0.5 * g,
                    Some(pg) => 0.5 * (pg + g),
                } + 0.5 * pk.thick;
                add_plate(
                    &mut bodies,
                    &mut bonds,
                    pk,
                    p as u32,
                    V2::new(0.5 * width, y),
                    0.0,
                );
                y += 0.5 * pk.thick;
                prev_gap = Some(g);
            }
            cell.top = y + 0.5 * prev_gap.unwrap_or(0.0);
            Ok(Sample {
                bodies,
                bonds,
                cell,
                counts,
            })
        }
        Fabric::Random => {
            let mut area = (1.0 + e0) * solid;
            let width = area.sqrt().max(1.5 * l_max);
            let mut cell = Cell {
                width,
                periodic,
                top: area / width,
                top_vel: 0.0,
            };
            let mut placed: Vec<(Segment, usize)> = Vec::new();
            for (p, &k) in order.iter().enumerate() {
                let pk = &kinds[k];
                let mut tries = 0u32;
                loop {
                    tries += 1;
                    if tries.is_multiple_of(400) {
                        // Too dense to place: loosen the cell by 5 %.
                        area *= 1.05;
                        cell.top = area / width;
                    }
                    if tries > 40_000 {
                        return Err(format!(
                            "could not place plate {p} of {} without overlap",
                            pk.kind.name()
                        ));
                    }
                    let angle = rng.uniform() * PI;
                    let half_h = 0.5 * pk.length * angle.sin().abs() + pk.thick;
                    if cell.top <= 2.0 * half_h + 2.0 * H_MIN {
                        area *= 1.05;
                        cell.top = area / width;
                        continue;
                    }
                    let half_w = 0.5 * pk.length * angle.cos().abs() + pk.thick;
                    let x = if periodic {
                        rng.uniform() * width
                    } else {
                        if width <= 2.0 * half_w {
                            return Err("the cell is narrower than a plate".into());
                        }
                        half_w + rng.uniform() * (width - 2.0 * half_w)
                    };
                    let y = half_h + H_MIN + rng.uniform() * (cell.top - 2.0 * (half_h + H_MIN));
                    let cand = Segment::new(V2::new(x, y), angle, 0.5 * pk.length, pk.thick);
                    let images: &[i32] = if periodic { &[-1, 0, 1] } else { &[0] };
                    let clear = placed.iter().all(|(s, _)| {
                        images.iter().all(|&k| {
                            let mut o = *s;
                            o.center = cell.image(s.center, k);
                            let (a, b, _, _) = closest_points(&cand, &o);
                            (b - a).norm() >= 0.5 * (cand.thick + o.thick) + H_MIN
                        })
                    });
                    if clear {
                        placed.push((cand, k));
                        add_plate(&mut bodies, &mut bonds, pk, p as u32, cand.center, angle);
                        break;
                    }
                }
            }
            Ok(Sample {
                bodies,
                bonds,
                cell,
                counts,
            })
        }
    }
}
