//! The mass matrix of a flexible plate: a chain of segments whose joints couple each segment to
//! the next, so the matrix is block tridiagonal with one 3×3 block (x, y, ℓθ) per segment.
//!
//! Density scaling puts a body at a fixed fraction of its own stability limit by giving it a mass
//! from the stiffness acting on it. The joints of a flexible plate are stiff penalty springs
//! (they hold the joint closed under the whole plate's load), and lumped onto each segment as a
//! diagonal mass they make the segment as heavy as the joint is stiff in every direction: a plate
//! in a stack then swells at the pace of its joints, not of the double layer that moves it. Kept
//! as a matrix, the joint stiffness weighs only on the motions that open or bend a joint; moving
//! the whole plate costs only the mass of what acts on it from outside.
//!
//! The rotation is carried as ℓθ (ℓ a length of the plate, m), so every entry of a block is a
//! stiffness per unit depth, N/m², and the blocks stay well scaled.

use nalgebra::{Matrix3, Vector3};

use crate::dem::geometry::segment::V2;

pub type M3 = Matrix3<f64>;
pub type V3 = Vector3<f64>;

/// A symmetric positive definite block-tridiagonal matrix: `diag[i]` is the block of segment i,
/// `off[i]` the block in row i, column i + 1 (its transpose sits in row i + 1, column i).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BlockTri {
    pub diag: Vec<M3>,
    pub off: Vec<M3>,
    /// Block Cholesky factor L of the last factorisation: its diagonal blocks (lower
    /// triangular) and its sub-diagonal blocks (`low[i]` in row i + 1, column i).
    chol: Vec<M3>,
    low: Vec<M3>,
}

/// How a joint point at lever l moves with the scaled rotation: d(R(θ) l)/d(ℓθ) = perp(l)/ℓ.
#[inline]
fn lever_column(l: V2, ell: f64) -> V2 {
    V2::new(-l.y / ell, l.x / ell)
}

/// GᵀH for the 2×3 maps G = [I | p] and H = [I | q] of two joint points, p and q their lever
/// columns.
#[inline]
fn gram(p: V2, q: V2) -> M3 {
    M3::new(
        1.0,
        0.0,
        q.x,
        0.0,
        1.0,
        q.y,
        p.x,
        p.y,
        p.x * q.x + p.y * q.y,
    )
}

impl BlockTri {
    /// Start an n-segment matrix with the given diagonal blocks and no coupling.
    pub fn reset(&mut self, diag: impl Iterator<Item = M3>) {
        self.diag.clear();
        self.diag.extend(diag);
        self.off.clear();
        self.off
            .resize(self.diag.len().saturating_sub(1), M3::zeros());
    }

    /// The matrix of the given diagonal and upper blocks, not yet factorised.
    pub fn from_blocks(diag: impl Iterator<Item = M3>, off: impl Iterator<Item = M3>) -> Self {
        Self {
            diag: diag.collect(),
            off: off.collect(),
            ..Self::default()
        }
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.diag.len()
    }

    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }

    /// Add the joint between segments i and i + 1: a spring of stiffness `k` (N/m²) between the
    /// point at lever `la` from segment i's centre and the point at lever `lc` from segment
    /// i + 1's, and a bending spring `k_bend` (N·m/m) on their relative angle. `ell` is the
    /// length that scales the rotations, m.
    pub fn add_joint(&mut self, i: usize, k: f64, la: V2, lc: V2, k_bend: f64, ell: f64) {
        let (pa, pc) = (lever_column(la, ell), lever_column(lc, ell));
        self.diag[i] += gram(pa, pa) * k;
        self.diag[i + 1] += gram(pc, pc) * k;
        self.off[i] -= gram(pa, pc) * k;
        let kb = k_bend / (ell * ell);
        self.diag[i][(2, 2)] += kb;
        self.diag[i + 1][(2, 2)] += kb;
        self.off[i][(2, 2)] -= kb;
    }

    /// self·x into `out`.
    pub fn times(&self, x: &[V3], out: &mut [V3]) {
        let n = self.len();
        for i in 0..n {
            let mut y = self.diag[i] * x[i];
            if i + 1 < n {
                y += self.off[i] * x[i + 1];
            }
            if i > 0 {
                y += self.off[i - 1].transpose() * x[i - 1];
            }
            out[i] = y;
        }
    }

    /// Factorise as L Lᵀ (block Cholesky); false if the matrix is not positive definite.
    pub fn factor(&mut self) -> bool {
        let n = self.len();
        self.chol.clear();
        self.low.clear();
        for i in 0..n {
            let mut s = self.diag[i];
            if i > 0 {
                // C = (L_{i−1}⁻¹ B_{i−1})ᵀ, the block of L below L_{i−1}.
                let Some(x) = self.chol[i - 1].solve_lower_triangular(&self.off[i - 1]) else {
                    return false;
                };
                let c = x.transpose();
                s -= c * x;
                self.low.push(c);
            }
            let Some(l) = s.cholesky() else {
                return false;
            };
            self.chol.push(l.l());
        }
        true
    }

    /// r ← L⁻¹ r.
    pub fn lower_solve(&self, r: &mut [V3]) {
        for i in 0..self.len() {
            let mut y = r[i];
            if i > 0 {
                y -= self.low[i - 1] * r[i - 1];
            }
            r[i] = self.chol[i].solve_lower_triangular(&y).unwrap_or(y);
        }
    }

    /// r ← L⁻ᵀ r.
    pub fn upper_solve(&self, r: &mut [V3]) {
        let n = self.len();
        for i in (0..n).rev() {
            let mut y = r[i];
            if i + 1 < n {
                y -= self.low[i].transpose() * r[i + 1];
            }
            r[i] = self.chol[i].tr_solve_lower_triangular(&y).unwrap_or(y);
        }
    }

    /// x ← Lᵀ x.
    pub fn upper_times(&self, x: &mut [V3]) {
        let n = self.len();
        for i in 0..n {
            let mut y = self.chol[i].transpose() * x[i];
            if i + 1 < n {
                y += self.low[i].transpose() * x[i + 1];
            }
            x[i] = y;
        }
    }

    /// Solve self·x = r in place (r becomes x), after [`BlockTri::factor`].
    pub fn solve(&self, r: &mut [V3]) {
        self.lower_solve(r);
        self.upper_solve(r);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    fn dense(m: &BlockTri) -> DMatrix<f64> {
        let n = m.len();
        let mut d = DMatrix::zeros(3 * n, 3 * n);
        for i in 0..n {
            d.view_mut((3 * i, 3 * i), (3, 3)).copy_from(&m.diag[i]);
            if i + 1 < n {
                d.view_mut((3 * i, 3 * i + 3), (3, 3)).copy_from(&m.off[i]);
                d.view_mut((3 * i + 3, 3 * i), (3, 3))
                    .copy_from(&m.off[i].transpose());
            }
        }
        d
    }

    fn plate(n: usize) -> BlockTri {
        let mut m = BlockTri::default();
        m.reset((0..n).map(|i| M3::from_diagonal(&V3::new(1.0 + i as f64, 2.0, 0.5))));
        let (a, ell) = (25e-9, 25e-9);
        for i in 0..n - 1 {
            let th: f64 = 0.1 * i as f64;
            let la = V2::new(th.cos(), th.sin()) * a;
            let lc = -V2::new((th + 0.1).cos(), (th + 0.1).sin()) * a;
            m.add_joint(i, 40.0, la, lc, 3e-16, ell);
        }
        m
    }

    /// The joint blocks are the stiffness of ½k|Δp|² + ½k_θ Δθ², checked against a finite
    /// difference of that energy's gradient, and the solve inverts the product.
    #[test]
    fn joint_blocks_are_the_joint_energy_hessian_and_the_solve_inverts() {
        let (k, kb, ell) = (7.0, 2e-16, 25e-9);
        let la = V2::new(20e-9, 5e-9);
        let lc = V2::new(-24e-9, 3e-9);
        let mut m = BlockTri::default();
        m.reset((0..2).map(|_| M3::zeros()));
        m.add_joint(0, k, la, lc, kb, ell);
        // Energy of the joint for small scaled displacements q = (x, y, ℓθ) of both segments,
        // with the lever rotated exactly.
        let energy = |q: &[f64; 6]| {
            let rot = |l: V2, t: f64| {
                V2::new(l.x * t.cos() - l.y * t.sin(), l.x * t.sin() + l.y * t.cos())
            };
            let pa = V2::new(q[0], q[1]) + rot(la, q[2] / ell);
            let pc = V2::new(q[3], q[4]) + rot(lc, q[5] / ell);
            let gap0 = lc - la;
            let g = pc - pa - gap0;
            0.5 * k * g.norm_squared() + 0.5 * kb * ((q[5] - q[2]) / ell).powi(2)
        };
        let d = dense(&m);
        let h = 1e-12;
        for r in 0..6 {
            for c in 0..6 {
                let mut q = [0.0; 6];
                let f = |dr: f64, dc: f64, q: &mut [f64; 6]| {
                    q.iter_mut().for_each(|x| *x = 0.0);
                    q[r] += dr;
                    q[c] += dc;
                    energy(q)
                };
                let hess = (f(h, h, &mut q) - f(h, -h, &mut q) - f(-h, h, &mut q)
                    + f(-h, -h, &mut q))
                    / (4.0 * h * h);
                assert!(
                    (hess - d[(r, c)]).abs() < 1e-5 * (1.0 + d[(r, c)].abs()),
                    "({r},{c}): {hess} vs {}",
                    d[(r, c)]
                );
            }
        }
        let mut m = plate(5);
        let x: Vec<V3> = (0..5)
            .map(|i| V3::new(1.0 - i as f64, 0.3 * i as f64, -0.7))
            .collect();
        let mut r = vec![V3::zeros(); 5];
        m.times(&x, &mut r);
        let dx = DMatrix::from_iterator(15, 1, x.iter().flat_map(|v| v.iter().cloned()));
        let dr = dense(&m) * dx;
        for i in 0..15 {
            assert!((dr[i] - r[i / 3][i % 3]).abs() < 1e-12 * (1.0 + dr[i].abs()));
        }
        assert!(m.factor());
        m.solve(&mut r);
        for i in 0..5 {
            assert!(
                (r[i] - x[i]).norm() < 1e-10,
                "{i}: {:?} vs {:?}",
                r[i],
                x[i]
            );
        }
    }

    /// Moving the whole plate opens no joint: the joint blocks give a translation no stiffness.
    #[test]
    fn moving_the_whole_plate_costs_no_joint_stiffness() {
        let mut j = plate(4);
        j.diag.iter_mut().for_each(|d| *d = M3::zeros());
        j.off.iter_mut().for_each(|d| *d = M3::zeros());
        let a = 25e-9;
        for i in 0..3 {
            let th: f64 = 0.1 * i as f64;
            let la = V2::new(th.cos(), th.sin()) * a;
            let lc = -V2::new((th + 0.1).cos(), (th + 0.1).sin()) * a;
            j.add_joint(i, 40.0, la, lc, 3e-16, a);
        }
        let x = vec![V3::new(0.3, -1.1, 0.0); 4];
        let mut out = vec![V3::zeros(); 4];
        j.times(&x, &mut out);
        assert!(out.iter().all(|v| v.norm() < 1e-12), "{out:?}");
    }
}
