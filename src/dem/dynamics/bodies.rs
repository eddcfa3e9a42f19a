//! The state of the assembly: plate segments (structure of arrays), bonds, the oedometer cell.

use crate::dem::geometry::segment::{Segment, V2};
use crate::dem::mineral::MineralKind;

/// Rigid segments; a flexible plate is a chain of them joined by [`Bond`]s.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Bodies {
    /// Centre, m.
    pub pos: Vec<V2>,
    /// Angle of the axis from +x, rad.
    pub angle: Vec<f64>,
    /// Velocity, m per (scaled) time unit.
    pub vel: Vec<V2>,
    pub omega: Vec<f64>,
    /// Half length, m.
    pub half_len: Vec<f64>,
    /// Thickness, m.
    pub thick: Vec<f64>,
    pub mineral: Vec<MineralKind>,
    /// Index of the plate this segment belongs to.
    pub plate: Vec<u32>,
    /// Strips per face for the double-layer integration.
    pub strips: Vec<u32>,
}

impl Bodies {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        pos: V2,
        angle: f64,
        half_len: f64,
        thick: f64,
        mineral: MineralKind,
        plate: u32,
        strips: u32,
    ) {
        self.pos.push(pos);
        self.angle.push(angle);
        self.vel.push(V2::zeros());
        self.omega.push(0.0);
        self.half_len.push(half_len);
        self.thick.push(thick);
        self.mineral.push(mineral);
        self.plate.push(plate);
        self.strips.push(strips);
    }

    pub fn segment(&self, i: usize) -> Segment {
        Segment::new(self.pos[i], self.angle[i], self.half_len[i], self.thick[i])
    }

    /// Solid area per unit depth of all segments, m².
    pub fn solid_area(&self) -> f64 {
        self.half_len
            .iter()
            .zip(&self.thick)
            .map(|(a, t)| 2.0 * a * t)
            .sum()
    }
}

/// A joint between the +end of segment `a` and the −end of segment `b` of one flexible plate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bond {
    pub a: u32,
    pub b: u32,
    /// Joint spring stiffness per unit depth, N/m²: a penalty that keeps the joint closed, set
    /// per stage (see `Scene::set_stage`), never stiffer than `k_layer`.
    pub k_axial: f64,
    /// Axial stiffness of the layer itself, E·t/l, N/m².
    pub k_layer: f64,
    /// Load on the whole plate per unit stress, i.e. the plate length, m.
    pub plate_len: f64,
    /// Length of one segment, m.
    pub seg_len: f64,
    /// Rotational spring k_θ = E I / l per unit depth, N·m/m/rad.
    pub k_bend: f64,
}

/// Add each joint's stiffness to the two segments it joins, for scalar masses: k_axial to the
/// translational stiffness `k` (N/m²), k_bend + k_axial·a² to the rotational `kr` (N·m/m; a
/// the segment's half length, m).
pub fn add_joint_stiffness(bonds: &[Bond], half_len: &[f64], k: &mut [f64], kr: &mut [f64]) {
    for b in bonds {
        for i in [b.a as usize, b.b as usize] {
            let half = half_len[i];
            k[i] += b.k_axial;
            kr[i] += b.k_bend + b.k_axial * half * half;
        }
    }
}

/// The oedometer cell: bottom platen at y = 0, top platen at y = `top`, lateral extent `width`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Width in x, m.
    pub width: f64,
    /// Periodic in x (else rigid frictionless walls at x = 0 and x = width).
    pub periodic: bool,
    /// Height of the top platen, m.
    pub top: f64,
    /// Velocity of the top platen.
    pub top_vel: f64,
}

impl Cell {
    /// Position p seen through periodic image k (shifted by k·width in x).
    #[inline]
    pub fn image(&self, p: V2, k: i32) -> V2 {
        V2::new(p.x + k as f64 * self.width, p.y)
    }

    /// Minimum-image vector from a to b (positions are not wrapped into the box).
    #[inline]
    pub fn delta(&self, a: V2, b: V2) -> V2 {
        let mut d = b - a;
        if self.periodic {
            d.x -= self.width * (d.x / self.width).round();
        }
        d
    }
}
