//! Which interaction law acts between which minerals: one pressure table per mineral pair that
//! the scene contains, and none for pairs that cannot meet.

use rayon::prelude::*;

use super::ddl::DdlPair;
use super::fluid::Fluid;
use super::mineral::{Mineral, MineralKind};
use super::spec::{BoundaryCondition, JobSpec};
use super::table::{PairLaw, PressureTable};
use super::vdw;

/// Floor gap of physics.md §5: DDL and vdW are evaluated at max(h, h_min), m.
pub const H_MIN: f64 = 0.4e-9;
/// Largest interaction cut-off, m: at 1e-7 M the double layer reaches ~2 µm, beyond the plates'
/// own size; interactions past 1 µm are dropped.
pub const H_CUT_MAX: f64 = 1.0e-6;
/// The cut-off is where the net pressure falls below this fraction of the smallest stage stress.
pub const CUT_TOLERANCE: f64 = 1e-4;

/// The physical setting shared by every model: fluid, both minerals resolved, chemistry options.
#[derive(Debug, Clone, PartialEq)]
pub struct Materials {
    pub fluid: Fluid,
    pub boundary_condition: BoundaryCondition,
    pub van_der_waals: bool,
    /// Indexed by `MineralKind as usize`.
    pub minerals: [Mineral; 2],
}

impl Materials {
    pub fn from_spec(spec: &JobSpec) -> Materials {
        use super::mineral::MineralDefaults as D;
        Materials {
            fluid: Fluid::from_spec(&spec.fluid),
            boundary_condition: spec.fluid.boundary_condition,
            van_der_waals: spec.van_der_waals,
            minerals: [
                Mineral::resolve(&spec.minerals.montmorillonite, &D::MONTMORILLONITE),
                Mineral::resolve(&spec.minerals.kaolinite, &D::KAOLINITE),
            ],
        }
    }

    pub fn mineral(&self, k: MineralKind) -> &Mineral {
        &self.minerals[k as usize]
    }

    /// The law between a particle of mineral `a` and one of mineral `b`.
    pub fn law(&self, a: MineralKind, b: MineralKind) -> PairLaw {
        let (ma, mb) = (self.mineral(a), self.mineral(b));
        PairLaw {
            ddl: DdlPair::new(
                &self.fluid,
                ma.surface_charge(),
                mb.surface_charge(),
                self.boundary_condition,
            ),
            vdw: self.van_der_waals.then(|| {
                (
                    vdw::combined_hamaker(ma.hamaker, mb.hamaker),
                    ma.particle_thickness(),
                    mb.particle_thickness(),
                )
            }),
        }
    }
}

/// Pressure tables for the mineral pairs of one scene.
#[derive(Debug, Clone)]
pub struct PairTables {
    index: [[Option<usize>; 2]; 2],
    /// Table of a plate of each mineral against a platen or wall.
    walls: [Option<usize>; 2],
    tables: Vec<PressureTable>,
}

impl PairTables {
    /// Build one table per pair in `pairs` (unordered; duplicates ignored), in parallel, and
    /// one wall table per mineral of the pairs. `tol` is the pressure (Pa) below which the
    /// interaction is cut off.
    ///
    /// A platen acts on a plate as a mirror plane of the double layer: the plate meets its own
    /// image at twice its gap. The image carries no van der Waals attraction: a platen is not
    /// clay and the spec gives it no Hamaker constant, and a mirrored attraction would glue
    /// every face-on plate to the platens in the primary minimum. Without van der Waals the
    /// wall table is the plate's own pair table.
    pub fn build(materials: &Materials, pairs: &[(MineralKind, MineralKind)], tol: f64) -> Self {
        let mut unique: Vec<(MineralKind, MineralKind)> = Vec::new();
        let mut kinds: Vec<MineralKind> = Vec::new();
        for &(a, b) in pairs {
            let key = if a <= b { (a, b) } else { (b, a) };
            if !unique.contains(&key) {
                unique.push(key);
            }
            for k in [a, b] {
                if !kinds.contains(&k) {
                    kinds.push(k);
                }
            }
        }
        let mut laws: Vec<PairLaw> = unique.iter().map(|&(a, b)| materials.law(a, b)).collect();
        let mut walls = [None; 2];
        for &k in &kinds {
            let own = unique.iter().position(|&p| p == (k, k));
            walls[k as usize] = match (materials.van_der_waals, own) {
                (false, Some(i)) => Some(i),
                _ => {
                    laws.push(PairLaw {
                        vdw: None,
                        ..materials.law(k, k)
                    });
                    Some(laws.len() - 1)
                }
            };
        }
        let tables: Vec<PressureTable> = laws
            .par_iter()
            .map(|law| PressureTable::build(law, H_MIN, H_CUT_MAX, tol))
            .collect();
        let mut index = [[None; 2]; 2];
        for (i, &(a, b)) in unique.iter().enumerate() {
            index[a as usize][b as usize] = Some(i);
            index[b as usize][a as usize] = Some(i);
        }
        PairTables {
            index,
            walls,
            tables,
        }
    }

    /// The table of a plate of mineral `k` against a platen or wall.
    #[inline]
    pub fn wall(&self, k: MineralKind) -> &PressureTable {
        &self.tables[self.walls[k as usize].expect("wall table built for this scene")]
    }

    /// The table of a pair; panics if the pair was not built (a scene bug, not user input).
    #[inline]
    pub fn get(&self, a: MineralKind, b: MineralKind) -> &PressureTable {
        let i = self.index[a as usize][b as usize].expect("pair table built for this scene");
        &self.tables[i]
    }

    /// Table index of a pair, if built.
    pub fn slot(&self, a: MineralKind, b: MineralKind) -> Option<usize> {
        self.index[a as usize][b as usize]
    }

    pub fn by_slot(&self, i: usize) -> &PressureTable {
        &self.tables[i]
    }

    /// How many tables were built, pair and wall tables together.
    pub fn count(&self) -> usize {
        self.tables.len()
    }

    /// Largest cut-off over all tables, m.
    pub fn max_cutoff(&self) -> f64 {
        self.tables.iter().map(|t| t.h_cut).fold(0.0, f64::max)
    }

    /// Largest tangent stiffness |dP/dh| over all tables, Pa/m.
    pub fn max_stiffness(&self) -> f64 {
        self.tables
            .iter()
            .map(|t| t.max_stiffness)
            .fold(0.0, f64::max)
    }
}

/// Cut-off tolerance for a spec: `CUT_TOLERANCE` times its smallest stage stress, Pa.
pub fn cut_tolerance(spec: &JobSpec) -> f64 {
    let min_kpa = spec
        .loading
        .stages_kpa
        .iter()
        .chain(&spec.loading.unloading_kpa)
        .cloned()
        .fold(f64::INFINITY, f64::min);
    CUT_TOLERANCE * min_kpa * 1e3
}

/// Which minerals a mixture holds: a mineral whose mass fraction is 0 is not modelled.
pub fn present(fraction: f64) -> [bool; 2] {
    [fraction > 0.0, fraction < 1.0]
}
