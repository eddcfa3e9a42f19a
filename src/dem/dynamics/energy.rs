//! The energy-conservation check: an undamped leapfrog with fixed masses, and the total energy
//! of the assembly (kinetic plus the potential that [`Forces`] reports when it tracks energy).
//!
//! The quasi-static integrator rescales masses every step, damps and caps displacements, so it
//! conserves nothing by design; this one does none of that, so any drift in its total energy
//! comes from the forces not being the gradient of the potential, or from the time step.

use super::bodies::{add_joint_stiffness, Bodies, Bond};
use super::forces::Forces;
use crate::dem::geometry::segment::V2;

/// Fixed per-body masses and inertias (per unit depth, in the scaled units where Δt = 1).
#[derive(Debug, Clone, PartialEq)]
pub struct FreeFlight {
    mass: Vec<f64>,
    inertia: Vec<f64>,
    /// Velocities before the last step's kick (for the kinetic energy at the force's time).
    vel_before: Vec<V2>,
    omega_before: Vec<f64>,
}

impl FreeFlight {
    /// Masses from the stiffness each body feels in `forces` (its interactions and joints), as
    /// density scaling sets them for a time-step factor `factor`, and never below `floor`
    /// (N/m²), so a body that touches nothing now still moves a bounded distance per step.
    pub fn new(bodies: &Bodies, forces: &Forces, bonds: &[Bond], factor: f64, floor: f64) -> Self {
        let n = bodies.len();
        let mut k = forces.stiff.clone();
        let mut kr = forces.rot_stiff.clone();
        add_joint_stiffness(bonds, &bodies.half_len, &mut k, &mut kr);
        let c2 = (0.5 / factor).powi(2);
        let mass: Vec<f64> = k.iter().map(|&k| k.max(floor) * c2).collect();
        let inertia = (0..n)
            .map(|i| {
                let a2 = bodies.half_len[i].powi(2) / 3.0;
                (kr[i] * c2).max(mass[i] * a2)
            })
            .collect();
        FreeFlight {
            mass,
            inertia,
            vel_before: bodies.vel.clone(),
            omega_before: bodies.omega.clone(),
        }
    }

    /// One leapfrog step of Δt = 1 under the forces evaluated at the current positions:
    /// v ← v + F/m, x ← x + v, and the same for the rotation.
    pub fn step(&mut self, bodies: &mut Bodies, forces: &Forces) {
        self.vel_before.clone_from(&bodies.vel);
        self.omega_before.clone_from(&bodies.omega);
        for i in 0..bodies.len() {
            bodies.vel[i] += forces.force[i] / self.mass[i];
            bodies.omega[i] += forces.torque[i] / self.inertia[i];
            bodies.pos[i] += bodies.vel[i];
            bodies.angle[i] += bodies.omega[i];
        }
    }

    /// Kinetic energy at the time of the last step's forces, J/m: ½m v₋·v₊ with the velocities
    /// half a step before and after, the form whose sum with the potential leapfrog keeps
    /// (exactly for a harmonic spring).
    pub fn kinetic(&self, bodies: &Bodies) -> f64 {
        (0..bodies.len())
            .map(|i| {
                0.5 * self.mass[i] * self.vel_before[i].dot(&bodies.vel[i])
                    + 0.5 * self.inertia[i] * self.omega_before[i] * bodies.omega[i]
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::mineral::MineralKind;

    /// A body on a linear spring in translation and in rotation: leapfrog keeps
    /// ½m v₋·v₊ + ½k x² exactly (to round-off) for a harmonic oscillator, while the energy
    /// swings between its kinetic and potential parts.
    #[test]
    fn a_harmonic_oscillator_keeps_its_energy() {
        let (k, kr) = (2e5, 3e-12);
        let mut b = Bodies::default();
        b.push(V2::zeros(), 0.0, 10e-9, 1e-9, MineralKind::Kaolinite, 0, 4);
        b.pos[0] = V2::new(3e-9, -4e-9);
        b.angle[0] = 0.2;
        let mut forces = Forces::default();
        forces.force = vec![V2::zeros()];
        forces.torque = vec![0.0];
        forces.stiff = vec![k];
        forces.rot_stiff = vec![kr];
        let mut ff = FreeFlight::new(&b, &forces, &[], 0.35, 1.0);
        let mut energies = Vec::new();
        let mut kinetic_max: f64 = 0.0;
        for _ in 0..2000 {
            forces.force[0] = -b.pos[0] * k;
            forces.torque[0] = -b.angle[0] * kr;
            let potential = 0.5 * (k * b.pos[0].norm_squared() + kr * b.angle[0].powi(2));
            ff.step(&mut b, &forces);
            let kin = ff.kinetic(&b);
            kinetic_max = kinetic_max.max(kin);
            energies.push(kin + potential);
        }
        let e0 = energies[0];
        assert!(
            kinetic_max > 0.5 * e0,
            "the energy must change form: {kinetic_max} of {e0}"
        );
        for e in energies {
            assert!((e - e0).abs() <= 1e-12 * e0, "{e} vs {e0}");
        }
    }
}
