//! The oedometer protocol: bottom platen fixed, top platen load-controlled to each stage stress,
//! zero lateral strain; each stage relaxed to static equilibrium (physics.md §6), then the
//! e–log σ' curve, Cc and Cs (§8).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use super::checkpoint::{Checkpoint, InStage};
use super::dynamics::{Bodies, Cell, ForceField, Forces, Integrator, Interactions};
use super::geometry::segment::V2;
use super::mineral::MineralKind;
use super::pairs::{self, Materials, PairTables};
use super::result::{IndexFit, JobResult, ParticleCounts, Progress, RunError, StagePoint};
use super::sample::{self, Sample};
use super::spec::{Fabric, JobSpec, Model, StripRule};
use super::stage::{StageState, StallWatch};
use super::theory;

/// Steps between equilibrium checks (and the shortest stall window, `solver.stall_window_steps`).
pub const CHECK_EVERY: u64 = 50;
/// Steps between the checkpoints a stage hands on while it runs (a multiple of
/// [`CHECK_EVERY`]): the reference scene's stages take 50 000 steps of 20–70 ms each on this
/// 2-core machine, so a run that is killed loses at most a few minutes of work, not hours.
pub const MID_STAGE_EVERY: u64 = 5000;
/// Length of the conservative strip rule's ramps of ψ at plate ends and joints, in strips
/// (`dynamics::fringe`): two strips, so that the sideways cover force of a face end fades
/// over about half a Debye length (strips are at most 0.25/κ long).
const FRINGE_STRIPS: f64 = 2.0;
/// Window over which the change of e must stay below [`E_WINDOW_TOL`].
const E_WINDOW: u64 = 500;
const E_WINDOW_TOL: f64 = 1e-4;
/// Platen stress tolerance (physics.md §6 (b)).
const STRESS_TOL: f64 = 0.005;
/// How far past the admissible overlap an equilibrium may sit before the contacts are stiffened.
const OVERLAP_SLACK: f64 = 1.1;
/// Stiffness floor of density scaling (a body with no interaction still has a mass), N/m²:
/// this fraction of the contact stiffness at [`FLOOR_STRESS`]. One floor for the whole run,
/// whatever its stages, so a stage runs the same whatever stages come after it. (Taken from
/// the spec's largest stress, as it was, the seating of a one-stage spec and of the whole
/// curve differed; taken from each stage's own stress, rattlers at 10 kPa were 160 times
/// lighter and a falling kaolinite plate overlapped 10.5 % of its thickness.)
const STIFF_FLOOR: f64 = 1e-9;
/// Stress whose contact stiffness sets the floor, Pa: the largest of the default stages.
const FLOOR_STRESS: f64 = 1.6e6;
/// Normal contact stiffness, N/m², that keeps the overlap of the thinnest plate (`t_min`, m)
/// within `overlap_ratio` of it under the stress `stress` (Pa) over the longest plate (`l_max`,
/// m): physics.md §6.
fn contact_stiffness(stress: f64, l_max: f64, overlap_ratio: f64, t_min: f64) -> f64 {
    stress * l_max / (overlap_ratio * t_min)
}

/// Largest opening of a joint of a flexible plate under the whole plate's load at the stage
/// stress, as a fraction of the segment length.
const JOINT_TOL: f64 = 0.01;

/// Net sideways travel of a plate over a stage, in cell widths, past which a stage that did not
/// converge names it as a reason. No plate needs to cross the cell to reach a quasi-static
/// equilibrium: one that has travelled farther is being carried along by a sustained drive,
/// not settling (README: rafts of plates sliding across the periodic cell).
const SLIDE_WIDTHS: f64 = 1.0;

/// Everything the stepping loop works on.
pub struct Scene {
    pub bodies: Bodies,
    pub bonds: Vec<super::dynamics::Bond>,
    pub cell: Cell,
    pub tables: PairTables,
    pub ff: ForceField,
    pub inter: Interactions,
    pub forces: Forces,
    pub integrator: Integrator,
    pub solid_area: f64,
    /// Longest plate, m (for the contact stiffness; the thinnest plate and the admissible
    /// overlap are the force field's `t_ref` and `overlap_ratio`).
    l_max: f64,
    /// Factor (≥ 1) on the contact stiffness of [`Scene::set_stage`], raised whenever a contact
    /// overlaps more than the admissible ratio (see [`Scene::stiffen_contacts`]).
    contact_boost: f64,
}

impl Scene {
    /// Build the scene of a spec: tables for the mineral pairs present, the sample, the laws.
    pub fn build(spec: &JobSpec) -> Result<(Scene, super::result::ParticleCounts), RunError> {
        let mat = Materials::from_spec(spec);
        let present = pairs::present(spec.mixture.montmorillonite_fraction);
        let kinds: Vec<MineralKind> = MineralKind::ALL
            .into_iter()
            .filter(|k| present[*k as usize])
            .collect();
        let mut pair_list = Vec::new();
        for (x, &a) in kinds.iter().enumerate() {
            for &b in &kinds[x..] {
                pair_list.push((a, b));
            }
        }
        let tables = PairTables::build(&mat, &pair_list, pairs::cut_tolerance(spec));
        let first_pa = spec.loading.stages_kpa[0] * 1e3;
        let gap_of = |k: MineralKind| theory::loading_gap(tables.get(k, k), first_pa).gap;
        let e0 = spec.sample.initial_void_ratio.unwrap_or_else(|| {
            let e1 = theory::run(spec).curve[0].void_ratio;
            (1.2 * e1).clamp(1.0, 60.0)
        });
        let Sample {
            bodies,
            bonds,
            cell,
            counts,
        } = sample::generate(spec, &mat, e0, &gap_of).map_err(RunError::Failed)?;
        let t_min = bodies.thick.iter().cloned().fold(f64::INFINITY, f64::min);
        let l_max = bodies
            .plate
            .iter()
            .zip(&bodies.half_len)
            .map(|(_, a)| 2.0 * a)
            .fold(0.0, f64::max)
            .max(
                kinds
                    .iter()
                    .map(|k| mat.mineral(*k).length)
                    .fold(0.0, f64::max),
            );
        // The stiffnesses of the first stage; every stage sets its own (`set_stage`).
        let k_n = contact_stiffness(first_pa, l_max, spec.solver.max_overlap_ratio, t_min);
        let h_cut = tables.max_cutoff();
        let ff = ForceField {
            k_n,
            k_s: 0.5 * k_n,
            t_ref: t_min,
            overlap_ratio: spec.solver.max_overlap_ratio,
            mu: spec.solver.friction_coefficient,
            h_cut,
            skin: (0.2 * h_cut).max(2e-9),
            dt: 1.0,
            conservative: spec.solver.strip_rule == StripRule::Conservative,
            fringe_strips: FRINGE_STRIPS,
        };
        let integrator = Integrator::new(
            spec.solver.scheme,
            spec.solver.damping,
            spec.solver.time_step_factor(),
            0.25 * ff.skin,
            contact_stiffness(FLOOR_STRESS, l_max, spec.solver.max_overlap_ratio, t_min)
                * STIFF_FLOOR,
            t_min,
        );
        let solid_area = bodies.solid_area();
        Ok((
            Scene {
                bodies,
                bonds,
                cell,
                tables,
                ff,
                inter: Interactions::default(),
                forces: Forces::default(),
                integrator,
                solid_area,
                l_max,
                contact_boost: 1.0,
            },
            counts,
        ))
    }

    /// Set the stiffnesses for the stage stress `stress` (Pa). Contact: the overlap at the largest
    /// expected contact force (the stress over a whole plate) stays within max_overlap_ratio of
    /// the thinnest plate. Joints: a penalty that opens a joint by at most [`JOINT_TOL`] of a
    /// segment under the whole plate's load, capped by the layer's own E·t/l. Neither is
    /// stiffer than the stage needs, so the masses (density scaling) and the number of steps
    /// to equilibrium stay low at low stress.
    pub fn set_stage(&mut self, stress: f64) {
        self.ff.k_n = contact_stiffness(
            self.contact_boost * stress,
            self.l_max,
            self.ff.overlap_ratio,
            self.ff.t_ref,
        );
        self.ff.k_s = 0.5 * self.ff.k_n;
        for b in &mut self.bonds {
            b.k_axial = (stress * b.plate_len / (JOINT_TOL * b.seg_len)).min(b.k_layer);
        }
    }

    /// Stiffen every contact when, at equilibrium, the deepest overlap `seen` (/ thinner
    /// thickness) exceeds the admissible one by more than [`OVERLAP_SLACK`]; returns whether it
    /// did. The stress over a whole plate, from which [`Scene::set_stage`] sizes k_n,
    /// underestimates the force in a chain of plates carrying the load of its neighbours, and
    /// physics.md §6 bounds the overlap at the largest contact force that actually occurs.
    /// Only an equilibrium says what that force is: while bodies still move, an overlap has not
    /// yet answered the last stiffening, and raising k_n on it would ratchet without end. The
    /// factor is never lowered, so a stiffness that was needed once stays for the whole run.
    pub fn stiffen_contacts(&mut self, seen: f64) -> bool {
        let f = seen / self.ff.overlap_ratio;
        if f <= OVERLAP_SLACK {
            return false;
        }
        self.contact_boost *= f;
        self.ff.k_n *= f;
        self.ff.k_s *= f;
        true
    }

    /// The state between stages (see [`Checkpoint`]), with the run's curve, warnings and
    /// segment-steps so far.
    fn checkpoint(
        &self,
        spec_hash: String,
        (curve, warnings, segment_steps): (&[StagePoint], &[String], u64),
        elapsed_s: f64,
        in_stage: Option<InStage>,
    ) -> Checkpoint {
        Checkpoint {
            spec_hash,
            elapsed_s,
            segment_steps,
            curve: curve.to_vec(),
            warnings: warnings.to_vec(),
            pos: self.bodies.pos.iter().map(|p| [p.x, p.y]).collect(),
            angle: self.bodies.angle.clone(),
            top: self.cell.top,
            contact_boost: self.contact_boost,
            integrator: self.integrator.memory(),
            list: self.inter.snapshot(),
            in_stage,
        }
    }

    /// The motion and stiffness of the moment with the state of the stage in progress, for a
    /// checkpoint taken in its middle.
    fn in_stage(&self, stage: &StageState) -> InStage {
        InStage {
            stage: stage.clone(),
            vel: self.bodies.vel.iter().map(|v| [v.x, v.y]).collect(),
            omega: self.bodies.omega.clone(),
            top_vel: self.cell.top_vel,
            k_n: self.ff.k_n,
            k_s: self.ff.k_s,
            conservative: self.ff.conservative,
            motion: self.integrator.motion(),
        }
    }

    /// Take up the motion and stiffness of a stage in progress (after [`Scene::set_stage`] and
    /// the integrator's reset at its start) and return its state.
    fn resume_stage(&mut self, s: &InStage) -> Result<StageState, RunError> {
        let n = self.bodies.len();
        if !self.integrator.restore_motion(&s.motion, n, &self.bonds) {
            return Err(RunError::Failed(
                "checkpoint: its flexible plates do not fit the sample".into(),
            ));
        }
        for (i, v) in s.vel.iter().enumerate() {
            self.bodies.vel[i] = V2::new(v[0], v[1]);
        }
        self.bodies.omega.clone_from(&s.omega);
        self.cell.top_vel = s.top_vel;
        self.ff.k_n = s.k_n;
        self.ff.k_s = s.k_s;
        self.ff.conservative = s.conservative;
        Ok(s.stage.clone())
    }

    /// Take up the state of checkpoint `c` of the spec of hash `spec_hash` (`stages` stages).
    /// Velocities stay zero: every stage starts from rest.
    fn resume(&mut self, c: &Checkpoint, spec_hash: &str, stages: usize) -> Result<(), RunError> {
        let n = self.bodies.len();
        if let Some(why) = c.mismatch(spec_hash, n, stages) {
            return Err(RunError::Failed(why));
        }
        let list = Interactions::restore(&c.list, n).ok_or_else(|| {
            RunError::Failed("checkpoint: its neighbour list does not fit the sample".into())
        })?;
        if !self.integrator.restore(&c.integrator, n) {
            return Err(RunError::Failed(
                "checkpoint: its stiffness memories do not fit the sample".into(),
            ));
        }
        for (i, p) in c.pos.iter().enumerate() {
            self.bodies.pos[i] = V2::new(p[0], p[1]);
        }
        self.bodies.angle.clone_from(&c.angle);
        self.cell.top = c.top;
        self.contact_boost = c.contact_boost;
        self.inter = list;
        Ok(())
    }

    /// Largest net sideways travel of any body since `x_start` (each body's x then), in cell
    /// widths. Positions are never wrapped into the periodic cell, so this is the real travel.
    pub fn lateral_travel(&self, x_start: &[f64]) -> f64 {
        self.bodies
            .pos
            .iter()
            .zip(x_start)
            .map(|(p, x0)| (p.x - x0).abs())
            .fold(0.0, f64::max)
            / self.cell.width
    }

    /// Void ratio of the cell, e = (A_cell − A_solid)/A_solid.
    pub fn void_ratio(&self) -> f64 {
        (self.cell.width * self.cell.top - self.solid_area) / self.solid_area
    }

    /// Evaluate forces at the current state.
    pub fn evaluate(&mut self) {
        self.inter.update(&self.bodies, &self.cell, &self.ff);
        self.forces.compute(
            &self.bodies,
            &self.bonds,
            &self.cell,
            &self.tables,
            &self.ff,
            &mut self.inter,
        );
    }

    /// One step: forces, then the integrator with the platen loaded by `stress` (Pa).
    pub fn step(&mut self, stress: Option<f64>) {
        // The tangential springs grow by the relative displacement of the last step.
        self.ff.dt = self.integrator.dt();
        self.evaluate();
        let load = stress.map(|s| s * self.cell.width);
        self.integrator.step(
            &mut self.bodies,
            &mut self.cell,
            &self.forces,
            &self.bonds,
            load,
        );
    }

    /// Unbalanced-force ratio: Σ|F_i| (and the platen's) over Σ of interaction magnitudes.
    pub fn unbalanced_ratio(&self, stress: f64) -> f64 {
        let load = stress * self.cell.width;
        let num: f64 = self.forces.force.iter().map(|f| f.norm()).sum::<f64>()
            + (self.forces.top_force - load).abs();
        let den: f64 = self.forces.scale.iter().sum::<f64>() + load;
        if den > 0.0 {
            num / den
        } else {
            0.0
        }
    }

    /// Mean angle of the plates from the horizontal, degrees.
    pub fn mean_orientation_deg(&self) -> f64 {
        let n = self.bodies.len().max(1) as f64;
        self.bodies
            .angle
            .iter()
            .map(|a| {
                let x = a.rem_euclid(std::f64::consts::PI);
                x.min(std::f64::consts::PI - x).to_degrees()
            })
            .sum::<f64>()
            / n
    }
}

/// The largest random sample at which Cc is known still to change with the sample's size: on
/// the speed-error ladder (docs/speed-vs-error.md) Cc of the 50 % mixture rose at every size
/// measured, from 5 to 80 plates, by far more than its spread over seeds.
const SIZE_STILL_MATTERS: u32 = 80;

/// Fewer plates of a mineral than this, but some, cannot represent it (issue #3: a warning).
const FEW_PLATES: u32 = 10;

/// What a user must know of a mineral present with fewer than [`FEW_PLATES`] plates.
fn count_warnings(counts: &ParticleCounts) -> Vec<String> {
    [
        (MineralKind::Montmorillonite, counts.montmorillonite),
        (MineralKind::Kaolinite, counts.kaolinite),
    ]
    .into_iter()
    .filter(|&(_, n)| n > 0 && n < FEW_PLATES)
    .map(|(k, n)| {
        format!(
            "only {n} {} plate{}: too few to represent that mineral; raise sample.particles",
            k.name(),
            if n == 1 { "" } else { "s" }
        )
    })
    .collect()
}

/// What a user must know before trusting the indices of a small random sample: at its size they
/// are known to depend on how many plates there are, not only on the clay.
pub fn size_warning(spec: &JobSpec) -> Option<String> {
    let n = spec.sample.particles;
    (spec.sample.fabric == Fabric::Random && n <= SIZE_STILL_MATTERS).then(|| {
        format!(
            "a random fabric of {n} plates: up to {SIZE_STILL_MATTERS} plates, Cc and Cs of the \
             random 50 % mixture changed with the number of plates by far more than their spread \
             over seeds (docs/speed-vs-error.md); at this size expect them to depend on the \
             sample's size as much as on the clay; raise sample.particles"
        )
    })
}

/// What a user must know before trusting an index: that it fits stages which did not converge,
/// and that its sign is one no equilibrated sample gives (e falling as the load is removed, or
/// rising as it is added).
fn index_warnings(name: &str, fit: Option<&IndexFit>) -> Vec<String> {
    let Some(f) = fit else {
        return Vec::new();
    };
    let mut w = Vec::new();
    if f.unconverged_points > 0 {
        w.push(format!(
            "{name} fits {} stages ({} to {} kPa), {} of which did not converge: it is an estimate \
             from budget-bound states; raise solver.max_steps_per_stage",
            f.points, f.from_kpa, f.to_kpa, f.unconverged_points
        ));
    }
    if f.value < 0.0 {
        w.push(format!(
            "{name} is negative ({:.3}): e moved against the load over {} to {} kPa, which an \
             equilibrated sample does not do",
            f.value, f.from_kpa, f.to_kpa
        ));
    }
    w
}

/// Run the DEM oedometer test from `resume` (a [`Checkpoint`] of the same spec) or from its
/// start, handing `checkpoint` the state after every stage but the last and every
/// [`MID_STAGE_EVERY`] steps within a stage (a resumed run goes on from either). The result is the
/// uninterrupted run's, bit for bit, but for the wall time (the stages' before the checkpoint
/// and this run's).
pub fn run_from(
    spec: &JobSpec,
    progress: &mut (dyn FnMut(&Progress) + Send),
    cancel: &AtomicBool,
    resume: Option<&Checkpoint>,
    checkpoint: &mut dyn FnMut(&Checkpoint),
) -> Result<JobResult, RunError> {
    let start = Instant::now();
    let (mut scene, counts) = Scene::build(spec)?;
    let stages = theory::stages(spec);
    let spec_hash = spec.canonical_hash();
    let mut warnings = Vec::new();
    let mut curve = Vec::with_capacity(stages.len());
    let mut segment_steps = 0u64;
    let mut elapsed_before = 0.0;
    let first = match resume {
        Some(c) => {
            scene.resume(c, &spec_hash, stages.len())?;
            warnings.clone_from(&c.warnings);
            curve.clone_from(&c.curve);
            segment_steps = c.segment_steps;
            elapsed_before = c.elapsed_s;
            c.next_stage()
        }
        None => 0,
    };
    // The sample's warnings, once: a resumed run has them from its checkpoint.
    if resume.is_none() {
        warnings.extend(count_warnings(&counts));
        warnings.extend(size_warning(spec));
    }
    let budget = spec.solver.max_steps_per_stage;
    let tol = spec.solver.tolerance;
    let nbodies = scene.bodies.len() as u64;
    for (si, &(stress_kpa, branch)) in stages.iter().enumerate().skip(first) {
        let stress = stress_kpa * 1e3;
        // Contacts and joints take the stiffness of this stage's stress, on unloading too:
        // the overlaps then stay near the same fraction of a plate at every stage, so the
        // penalty springs give back no artificial swelling, and the masses (density scaling)
        // stay as light as the stage allows. Forces locked in at the peak that overlap past
        // the bound are caught at equilibrium by `stiffen_contacts`.
        scene.set_stage(stress);
        scene.integrator.reset(&mut scene.bodies, &mut scene.cell);
        let mut st = match resume.and_then(|c| c.in_stage.as_ref()) {
            Some(s) if si == first => scene.resume_stage(s)?,
            _ => {
                scene.ff.conservative = spec.solver.strip_rule == StripRule::Conservative;
                StageState::start(
                    scene.bodies.pos.iter().map(|p| p.x).collect(),
                    (spec.solver.strip_rule == StripRule::Hybrid)
                        .then(|| StallWatch::new(spec.solver.stall_window_steps)),
                )
            }
        };
        let mut converged = false;
        while st.steps < budget {
            scene.step(Some(stress));
            st.steps += 1;
            let steps = st.steps;
            st.max_overlap = st.max_overlap.max(scene.forces.max_overlap_ratio);
            // Every step: one relaxed load beside a force evaluation costs nothing, and one step
            // of 8000 segments is already 72 ms of work on one thread (`claydem bench`), near
            // the 100 ms within which a cancel must take effect.
            if cancel.load(Ordering::Relaxed) {
                return Err(RunError::Cancelled);
            }
            if steps.is_multiple_of(CHECK_EVERY) {
                st.ratio = scene.unbalanced_ratio(stress);
                st.stress_err = (scene.forces.top_force / scene.cell.width - stress).abs() / stress;
                let e = scene.void_ratio();
                if !e.is_finite() || !st.ratio.is_finite() {
                    return Err(RunError::Failed(format!(
                        "stage {} ({stress_kpa} kPa): the integration became unstable",
                        si + 1
                    )));
                }
                st.e_hist.push(e);
                if st
                    .watch
                    .as_mut()
                    .is_some_and(|w| w.stalled(st.ratio, steps))
                {
                    scene.ff.conservative = true;
                    st.conservative_from = Some(steps);
                    st.watch = None;
                }
                let back = (E_WINDOW / CHECK_EVERY) as usize;
                let h = &st.e_hist;
                st.de = (h.len() > back).then(|| (e - h[h.len() - 1 - back]).abs());
                if st.ratio < tol
                    && st.stress_err < STRESS_TOL
                    && st.de.is_some_and(|de| de < E_WINDOW_TOL)
                {
                    // At equilibrium the contact forces are the ones the stage really carries:
                    // if one of them overlaps past the bound, stiffen and relax again.
                    if scene.stiffen_contacts(scene.forces.max_overlap_ratio) {
                        st.e_hist.clear();
                        st.stiffened_at = Some(steps);
                        continue;
                    }
                    converged = true;
                    break;
                }
                if steps.is_multiple_of(4 * CHECK_EVERY) {
                    let frac = (si as f64 + steps as f64 / budget as f64) / stages.len() as f64;
                    progress(&Progress {
                        stage: si,
                        stages: stages.len(),
                        step: steps,
                        void_ratio: e,
                        unbalanced_ratio: st.ratio,
                        fraction: frac.min(1.0),
                    });
                }
                // A long stage is kept as it goes, so that losing the run loses at most the
                // last MID_STAGE_EVERY steps of it.
                if steps.is_multiple_of(MID_STAGE_EVERY) && steps < budget && st.is_finite() {
                    checkpoint(&scene.checkpoint(
                        spec_hash.clone(),
                        (&curve, &warnings, segment_steps),
                        elapsed_before + start.elapsed().as_secs_f64(),
                        Some(scene.in_stage(&st)),
                    ));
                }
            }
        }
        let StageState {
            steps,
            ratio,
            stress_err,
            de,
            max_overlap,
            x_start,
            conservative_from,
            stiffened_at,
            ..
        } = st;
        segment_steps += steps * nbodies;
        let e = scene.void_ratio();
        let reason = (!converged).then(|| {
            let mut why = vec![format!("step budget of {budget} reached")];
            if ratio >= tol {
                why.push(format!("unbalanced-force ratio {ratio:.2e} ≥ {tol:.0e}"));
            }
            if stress_err >= STRESS_TOL {
                why.push(format!("platen stress off by {:.2} %", 100.0 * stress_err));
            }
            // The change of e is measured over the last E_WINDOW steps; a stage too short for
            // that window since its start or since its contacts were stiffened has no measure.
            if let Some(de) = de.filter(|&de| de >= E_WINDOW_TOL) {
                why.push(format!(
                    "void ratio still changing ({de:.2e} per {E_WINDOW} steps)"
                ));
            } else if de.is_none() {
                why.push(match stiffened_at {
                    Some(s) => format!(
                        "contacts stiffened at step {s}, too late to measure the change of e over {E_WINDOW} steps"
                    ),
                    None => format!("the change of e needs {E_WINDOW} steps, more than the stage ran"),
                });
            }
            let slid = scene.lateral_travel(&x_start);
            if slid > SLIDE_WIDTHS {
                why.push(format!(
                    "plates sliding sideways (one travelled {slid:.1} cell widths in the stage)"
                ));
            }
            why.join("; ")
        });
        if !converged {
            warnings.push(format!(
                "stage {} ({stress_kpa} kPa) did not converge",
                si + 1
            ));
        }
        let n = scene.bodies.len().max(1) as f64;
        curve.push(StagePoint {
            stress_kpa,
            measured_stress_kpa: scene.forces.top_force / scene.cell.width / 1e3,
            void_ratio: e,
            branch,
            converged,
            reason,
            steps,
            unbalanced_ratio: if ratio.is_finite() { ratio } else { 0.0 },
            max_overlap_ratio: max_overlap,
            final_overlap_ratio: scene.forces.max_overlap_ratio,
            mean_orientation_deg: scene.mean_orientation_deg(),
            coordination: scene.forces.partners.iter().map(|&p| p as f64).sum::<f64>() / n,
            collapsed: false,
            conservative_from_step: conservative_from,
        });
        progress(&Progress {
            stage: si,
            stages: stages.len(),
            step: steps,
            void_ratio: e,
            unbalanced_ratio: if ratio.is_finite() { ratio } else { 0.0 },
            fraction: (si + 1) as f64 / stages.len() as f64,
        });
        if si + 1 < stages.len() {
            checkpoint(&scene.checkpoint(
                spec_hash.clone(),
                (&curve, &warnings, segment_steps),
                elapsed_before + start.elapsed().as_secs_f64(),
                None,
            ));
        }
    }
    let (cc, cs) = theory::indices_of(&curve);
    warnings.extend(index_warnings("Cc", cc.as_ref()));
    warnings.extend(index_warnings("Cs", cs.as_ref()));
    Ok(JobResult {
        model: Model::Dem,
        curve,
        cc,
        cs,
        particles: counts,
        segment_steps,
        wall_time_s: elapsed_before + start.elapsed().as_secs_f64(),
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lateral_travel_is_the_largest_net_shift_in_cell_widths() {
        let mut spec = JobSpec::default();
        spec.model = Model::Dem;
        spec.mixture.montmorillonite_fraction = 0.0;
        spec.sample.particles = 4;
        let (mut scene, _) = Scene::build(&spec).expect("a small kaolinite scene");
        let x0: Vec<f64> = scene.bodies.pos.iter().map(|p| p.x).collect();
        assert_eq!(scene.lateral_travel(&x0), 0.0);
        let w = scene.cell.width;
        scene.bodies.pos[1].x -= 2.5 * w;
        scene.bodies.pos[2].x += 0.75 * w;
        assert!((scene.lateral_travel(&x0) - 2.5).abs() < 1e-12);
    }

    #[test]
    fn a_mineral_of_fewer_than_ten_plates_is_flagged_and_an_absent_one_not() {
        let counts = |montmorillonite, kaolinite| ParticleCounts {
            montmorillonite,
            kaolinite,
        };
        assert_eq!(
            count_warnings(&counts(1, 12)),
            ["only 1 montmorillonite plate: too few to represent that mineral; raise sample.particles"]
        );
        let w = count_warnings(&counts(30, 9));
        assert_eq!(w.len(), 1);
        assert!(w[0].starts_with("only 9 kaolinite plates"), "{w:?}");
        assert!(count_warnings(&counts(10, 10)).is_empty());
        assert!(
            count_warnings(&counts(0, 40)).is_empty(),
            "fraction 0: no montmorillonite"
        );
        // From a spec: 12 plates of the 50 % mixture hold few of one mineral or the other.
        let mut spec = JobSpec::default();
        spec.model = Model::Dem;
        spec.sample.particles = 12;
        let (_, c) = Scene::build(&spec).unwrap();
        assert_eq!(c.montmorillonite + c.kaolinite, 12);
        assert!(!count_warnings(&c).is_empty(), "{c:?}");
    }

    #[test]
    fn small_random_samples_are_flagged_and_stacks_and_large_samples_not() {
        let mut spec = JobSpec::default();
        spec.model = Model::Dem;
        spec.sample.particles = 20;
        let w = size_warning(&spec).expect("20 random plates are flagged");
        assert!(w.starts_with("a random fabric of 20 plates"), "{w}");
        assert!(w.contains("raise sample.particles"), "{w}");
        spec.sample.particles = SIZE_STILL_MATTERS;
        assert!(size_warning(&spec).is_some());
        spec.sample.particles = SIZE_STILL_MATTERS + 1;
        assert_eq!(size_warning(&spec), None);
        spec.sample.particles = 20;
        spec.sample.fabric = Fabric::Parallel;
        assert_eq!(
            size_warning(&spec),
            None,
            "a stack is the theory's own fabric"
        );
    }

    #[test]
    fn an_index_from_missed_stages_or_of_the_wrong_sign_is_flagged() {
        let fit = |value, unconverged_points| IndexFit {
            value,
            from_kpa: 100.0,
            to_kpa: 1600.0,
            r2: 1.0,
            points: 5,
            unconverged_points,
        };
        assert!(index_warnings("Cc", None).is_empty());
        assert!(index_warnings("Cc", Some(&fit(0.5, 0))).is_empty());
        let w = index_warnings("Cs", Some(&fit(-0.7, 2)));
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].starts_with("Cs fits 5 stages (100 to 1600 kPa), 2 of which"));
        assert!(w[1].starts_with("Cs is negative (-0.700)"));
    }
}
