//! DEM checks of issue 3 against independent values: the pressure tables and the theory model.

use std::sync::atomic::AtomicBool;

use claydem::dem::dynamics::stiffness::Sym2;
use claydem::dem::dynamics::{Bodies, Cell, ForceField, Forces, Interactions};
use claydem::dem::geometry::segment::{cross, V2};
use claydem::dem::mineral::MineralKind;
use claydem::dem::pairs::{Materials, PairTables};
use claydem::dem::result::StagePoint;
use claydem::dem::spec::{BoundaryCondition, Fabric, JobSpec, Model, Scheme};
use claydem::dem::{self, JobResult};

const M: MineralKind = MineralKind::Montmorillonite;

fn run(spec: &JobSpec) -> JobResult {
    dem::run(spec, &mut |_| {}, &AtomicBool::new(false)).expect("run succeeds")
}

/// The largest change of body `watch`'s force between neighbouring positions as body `mover`
/// slides by `x0..x1` along x in `n` steps under the conservative rule (no contacts, no
/// joints), N/m.
fn largest_force_step(b: &Bodies, mover: usize, watch: usize, x0: f64, x1: f64, n: usize) -> f64 {
    let (_, cell, tables, mut ff) = two_plates(0.0, V2::zeros());
    ff.conservative = true;
    ff.k_n = 0.0;
    ff.k_s = 0.0;
    let base = b.pos[mover].x;
    let mut last: Option<V2> = None;
    let mut worst: f64 = 0.0;
    for s in 0..=n {
        let mut q = b.clone();
        q.pos[mover].x = base + x0 + (x1 - x0) * s as f64 / n as f64;
        let mut inter = Interactions::default();
        inter.update(&q, &cell, &ff);
        let mut f = Forces::default();
        f.compute(&q, &[], &cell, &tables, &ff, &mut inter);
        if let Some(l) = last {
            worst = worst.max((f.force[watch] - l).norm());
        }
        last = Some(f.force[watch]);
    }
    worst
}

/// Plate 0 lying; plate 1 3 nm above it, its left end over plate 0's right half; plate 2 a
/// bent pair of segments 7 nm above plate 0 with its joint near plate 1's end, so that plate 0's
/// strips there see three faces: plate 1 in front, the two segments behind.
fn three_faces() -> Bodies {
    let (two, ..) = two_plates(0.0, V2::zeros());
    let t = two.thick[0];
    let mut b = Bodies::default();
    let c = V2::new(2e-6, 2e-6);
    b.push(c, 0.0, 100e-9, t, M, 0, 80);
    b.push(c + V2::new(130e-9, 3e-9), 0.0, 100e-9, t, M, 1, 80);
    let joint_at = c + V2::new(28e-9, 7e-9);
    for (sign, angle) in [(-1.0, 0.03f64), (1.0, -0.02f64)] {
        let axis = V2::new(angle.cos(), angle.sin());
        b.push(joint_at + axis * (sign * 50e-9), angle, 50e-9, t, M, 2, 40);
    }
    b
}

/// Plate 0 as two 100 nm segments joined at x = 2 µm, plate 1 lying 6 nm above, centred over
/// the joint: plate 1's strips there see both segments, whose covers add up to the strip's
/// capacity when the joint is closed.
fn joint_under_plate() -> Bodies {
    let (two, ..) = two_plates(0.0, V2::zeros());
    let t = two.thick[0];
    let mut b = Bodies::default();
    b.push(V2::new(2e-6 - 50e-9, 2e-6), 0.0, 50e-9, t, M, 0, 40);
    b.push(V2::new(2e-6 + 50e-9, 2e-6), 0.0, 50e-9, t, M, 0, 40);
    b.push(V2::new(2e-6, 2e-6 + 6e-9), 0.0, 100e-9, t, M, 1, 80);
    b
}

/// Two parallel plates standing at 123° on the bottom platen, as struts of a loose first
/// stage do: plate 0's lower end 0.45 nm above the platen, plate 1 beside it, 25 nm away
/// across their faces and shifted by `dx` along x. Rays from plate 1's strips pass where plate
/// 0's face meets the platen, so which of the two they meet first swaps along plate 1.
fn struts_on_platen(dx: f64) -> Bodies {
    let (two, ..) = two_plates(0.0, V2::zeros());
    let t = two.thick[0];
    let angle = 2.147f64;
    let a = 100e-9;
    let c0 = V2::new(2e-6, a * angle.sin() + 0.45e-9);
    let mut b = Bodies::default();
    b.push(c0, angle, a, t, M, 0, 80);
    b.push(c0 + V2::new(30e-9 + dx, 0.0), angle, a, t, M, 1, 80);
    b
}

/// The conservative rule's forces are continuous where a face end passes another face's end
/// (a free end, and the joint of a flexible plate) and where a plate stands steeply on
/// another's face: halving the step of a slide halves the largest change of force a step,
/// where a jump would keep it. Sharp faces had a jump of ½W where ends pass, the sideways cover
/// force switching off at once, and a jump of P(h_min)·Δs where the ray of a strip near the
/// standing plate's end crossed the floor λ = −t/2 inside the other plate. Where a strip sees
/// three faces (one in front, a bent plate's two joined segments behind), keeping only the
/// nearest two, or ranking the segments apart, made the force jump where their distances
/// cross. Where a strip's ray passes the corner between a plate standing on the platen and
/// the platen, the nearest face swaps from one to the other, and with it the strip's energy
/// (the platen's image is twice as far): unblended, the force jumped there by about one
/// strip's P·Δs, which kept loose first stages of montmorillonite rattling (README). Where a
/// plate lies over a flexible plate's joint, the two segments' covers of its strips there add
/// up to the strip's capacity as the joint closes: the share min(c, R) had a kink there, and
/// the joint chattered across the jump of its axial force (README).
#[test]
fn conservative_forces_are_continuous_where_face_ends_pass() {
    let (free, ..) = two_plates(0.0, V2::new(200e-9, 6e-9));
    // Plate 0 as two 100 nm segments joined at x = 2 µm; plate 1 above, its left end near
    // the joint.
    let t = free.thick[0];
    let mut joint = Bodies::default();
    joint.push(V2::new(2e-6 - 50e-9, 2e-6), 0.0, 50e-9, t, M, 0, 40);
    joint.push(V2::new(2e-6 + 50e-9, 2e-6), 0.0, 50e-9, t, M, 0, 40);
    joint.push(
        V2::new(2e-6 + 100e-9, 2e-6 + 6e-9),
        0.0,
        100e-9,
        t,
        M,
        1,
        80,
    );
    // Plate 1 at 69°, its lower end 0.3 nm above plate 0's face.
    let angle = 1.204f64;
    let (steep, ..) = two_plates(
        angle,
        V2::new(
            20e-9 + 100e-9 * angle.cos(),
            100e-9 * angle.sin() + t + 0.3e-9,
        ),
    );
    let under = joint_under_plate();
    let three = three_faces();
    let struts = struts_on_platen(0.0);
    let cases = [
        ("beside a strut on the platen", &struts, 1, 1, 4e-9),
        ("free end", &free, 1, 0, 8e-9),
        ("joint", &joint, 2, 0, 8e-9),
        ("joint opening under a plate, segment", &under, 0, 0, 0.6e-9),
        ("joint opening under a plate, plate", &under, 0, 2, 0.6e-9),
        ("three faces", &three, 0, 0, 4e-9),
        ("steep crossing, lying plate", &steep, 1, 0, 1.5e-9),
        ("steep crossing, standing plate", &steep, 1, 1, 1.5e-9),
    ];
    for (name, b, mover, watch, reach) in cases {
        let n = (reach / 2.5e-12) as usize;
        let coarse = largest_force_step(b, mover, watch, -reach, reach, n);
        let fine = largest_force_step(b, mover, watch, -reach, reach, 2 * n);
        assert!(coarse > 0.0, "{name}: the plates interact");
        assert!(
            fine < 0.67 * coarse,
            "{name}: the force jumps ({coarse} N/m a step, {fine} at half the step)"
        );
    }
}

/// A DEM spec of a random fabric: `particles` plates at montmorillonite mass fraction
/// `fraction`, generated from `seed`; every other field at its default.
fn random_spec(fraction: f64, particles: u32, seed: u64) -> JobSpec {
    let mut s = JobSpec::default();
    s.model = Model::Dem;
    s.mixture.montmorillonite_fraction = fraction;
    s.sample.particles = particles;
    s.sample.seed = seed;
    s
}

/// Two montmorillonite plates far from the platens, in a wide non-periodic cell.
fn two_plates(angle_b: f64, offset: V2) -> (Bodies, Cell, PairTables, ForceField) {
    let spec = JobSpec::default();
    let mat = Materials::from_spec(&spec);
    let tables = PairTables::build(&mat, &[(M, M)], 1.0);
    let t = mat.mineral(M).particle_thickness();
    let mut b = Bodies::default();
    let c = V2::new(2e-6, 2e-6);
    b.push(c, 0.0, 100e-9, t, M, 0, 80);
    b.push(c + offset, angle_b, 100e-9, t, M, 1, 80);
    let cell = Cell {
        width: 4e-6,
        periodic: false,
        top: 4e-6,
        top_vel: 0.0,
    };
    let ff = ForceField {
        k_n: 1e10,
        k_s: 5e9,
        t_ref: 1e-9,
        overlap_ratio: 0.02,
        mu: 0.3,
        h_cut: tables.max_cutoff(),
        skin: 2e-9,
        dt: 1.0,
        conservative: false,
        fringe_strips: 2.0,
    };
    (b, cell, tables, ff)
}

/// Check 1: two parallel plates face to face push each other with P(h)·L from the tables, under
/// either strip rule, rigid or as chains of joined segments (the conservative rule's ψ integrates
/// to the plate length).
#[test]
fn parallel_plates_force_is_pressure_times_length() {
    let t = Materials::from_spec(&JobSpec::default())
        .mineral(M)
        .particle_thickness();
    for conservative in [false, true] {
        for segments in [1, 2] {
            for gap_nm in [0.5, 2.0, 7.0, 20.0] {
                let gap = gap_nm * 1e-9;
                let (_, cell, tables, mut ff) = two_plates(0.0, V2::zeros());
                ff.conservative = conservative;
                // Two 200 nm plates face to face, each of `segments` joined segments.
                let mut b = Bodies::default();
                let half = 100e-9 / segments as f64;
                for (plate, y) in [(0, 2e-6), (1, 2e-6 + gap + t)] {
                    for s in 0..segments {
                        let x = 2e-6 - 100e-9 + (2 * s + 1) as f64 * half;
                        b.push(V2::new(x, y), 0.0, half, t, M, plate, 80 / segments);
                    }
                }
                let mut inter = Interactions::default();
                inter.update(&b, &cell, &ff);
                let mut f = Forces::default();
                f.compute(&b, &[], &cell, &tables, &ff, &mut inter);
                let want = tables.get(M, M).pressure(gap) * 200e-9;
                let on = |plate: u32| -> V2 {
                    (0..b.len())
                        .filter(|&s| b.plate[s] == plate)
                        .map(|s| f.force[s])
                        .sum()
                };
                let (lower, upper) = (on(0), on(1));
                let case =
                    format!("conservative {conservative}, {segments} segments, h={gap_nm} nm");
                assert!(
                    ((upper.y - want) / want).abs() < 1e-6,
                    "{case}: {} vs {want}",
                    upper.y
                );
                assert!(upper.x.abs() < 1e-12 * want.abs(), "{case}");
                assert!((lower.y + upper.y).abs() <= 1e-12 * want.abs(), "{case}");
            }
        }
    }
}

/// A platen is a mirror plane of the double layer and nothing else: a plate lying face-on at
/// gap λ from the bottom platen feels the closed-form double-layer pressure at 2λ over its
/// length, with van der Waals on (the platen is not clay and does not glue plates to itself).
#[test]
fn a_platen_repels_by_the_double_layer_alone() {
    let spec = JobSpec::default();
    assert!(spec.van_der_waals);
    let mat = Materials::from_spec(&spec);
    let tables = PairTables::build(&mat, &[(M, M)], 1.0);
    let t = mat.mineral(M).particle_thickness();
    let law = mat.law(M, M);
    let (_, cell, _, ff) = two_plates(0.0, V2::new(0.0, 10e-9));
    for lam_nm in [0.2, 1.0, 5.0] {
        let lam = lam_nm * 1e-9;
        let mut b = Bodies::default();
        b.push(V2::new(2e-6, lam + 0.5 * t), 0.0, 100e-9, t, M, 0, 80);
        let mut inter = Interactions::default();
        inter.update(&b, &cell, &ff);
        let mut f = Forces::default();
        f.compute(&b, &[], &cell, &tables, &ff, &mut inter);
        let want = law.ddl.pressure(2.0 * lam) * 200e-9;
        let got = f.force[0].y;
        assert!(want > 0.0);
        assert!(
            ((got - want) / want).abs() < 1e-4,
            "λ = {lam_nm} nm: {got} vs {want}"
        );
        assert!(f.torque[0].abs() < 1e-12 * want * 100e-9);
    }
}

#[test]
fn inclined_plates_obey_newtons_third_law() {
    let (b, cell, tables, ff) = two_plates(0.2, V2::new(30e-9, 8e-9));
    let mut inter = Interactions::default();
    inter.update(&b, &cell, &ff);
    let mut f = Forces::default();
    f.compute(&b, &[], &cell, &tables, &ff, &mut inter);
    let scale = f.force[0].norm();
    assert!(scale > 0.0, "the plates interact");
    assert!((f.force[0] + f.force[1]).norm() <= 1e-12 * scale);
    // Each strip force acts along its ray between its two application points, so the total
    // moment about any point vanishes.
    let moment: f64 = (0..2)
        .map(|i| cross(b.pos[i], f.force[i]) + f.torque[i])
        .sum();
    assert!(moment.abs() <= 1e-9 * scale * 200e-9, "moment {moment}");
    assert!(f.torque[1].abs() > 0.0);
}

/// Density scaling sets each body's mass from the stiffness the interaction loop reports, so
/// that stiffness must bound the real one, also when plates meet at an angle: then a strip's
/// ray length to the other face changes with the body's position and angle by 1/cos θ more
/// than across the face (θ between ray and normal), and turning a tilted plate swings its end
/// towards the other face; without it a plate at 30° turned with |∂τ/∂θ| 1.3 times its
/// rotational stiffness. Here the derivatives of
/// each plate's force and torque in its own position and angle come from central differences:
/// the spectral norm of the force Jacobian must not exceed the largest eigenvalue of the
/// stiffness tensor, nor |∂τ/∂θ| the rotational stiffness of the inertia, max(k_θ, k a²/3).
///
/// Under the conservative rule the force is normal to the face hit, so its stiffness is kk/cos²θ
/// along that normal, with levers to the hit point; weighed as the ray rule's kk(1 + |tan θ|)
/// along the ray, the Jacobian's norm reached 4 times the reported stiffness at 85° and |∂τ/∂θ|
/// 300 times the rotational one at 70° (plates that crossed at such angles rattled without
/// settling in random montmorillonite). Its rotational estimate leaves out part of the change of
/// the cover forces where a face ends over the strips, and is held to half of |∂τ/∂θ|: the unit
/// step of density scaling is stable while the real stiffness stays below 1/f² (8.2 at the
/// default f = 0.35) times the one the mass is set from.
#[test]
fn the_mass_bounds_the_strip_stiffness_of_inclined_plates() {
    let t = Materials::from_spec(&JobSpec::default())
        .mineral(M)
        .particle_thickness();
    let cases = [false, true].into_iter().flat_map(|cons| {
        [30.0f64, 60.0, 70.0, 80.0, 85.0]
            .into_iter()
            .flat_map(move |d| [(cons, d, 1e-9), (cons, d, 5e-9), (cons, d, 15e-9)])
    });
    for (cons, deg, gap) in cases {
        // Plate B's lower corner `gap` above the middle of plate A's face, B turned by `deg`:
        // at the wider gaps more of B's rays are longer than their lever arms ξ, so the part
        // λ tan θ of a ray's change in length as B turns (ξ + λ tan θ per radian) weighs more.
        let th = deg.to_radians();
        let end = V2::new(0.0, 0.5 * t + gap + 0.5 * t * th.cos());
        let offset = end + V2::new(th.cos(), th.sin()) * 100e-9;
        let (b0, cell, tables, mut ff) = two_plates(th, offset);
        ff.conservative = cons;
        let rule = if cons { "conservative" } else { "ray" };
        let forces_at = |b: &Bodies| {
            let mut inter = Interactions::default();
            inter.update(b, &cell, &ff);
            let mut f = Forces::default();
            f.compute(b, &[], &cell, &tables, &ff, &mut inter);
            f
        };
        let f0 = forces_at(&b0);
        assert!(
            f0.force[0].norm() > 0.0,
            "{rule}, {deg}°: the plates interact"
        );
        for i in 0..2 {
            let h = 1e-12;
            let mut jac = [[0.0; 2]; 2];
            for (c, dir) in [V2::new(h, 0.0), V2::new(0.0, h)].into_iter().enumerate() {
                let (mut bp, mut bm) = (b0.clone(), b0.clone());
                bp.pos[i] += dir;
                bm.pos[i] -= dir;
                let df = (forces_at(&bp).force[i] - forces_at(&bm).force[i]) / (2.0 * h);
                jac[0][c] = df.x;
                jac[1][c] = df.y;
            }
            // Spectral norm of the 2×2 Jacobian: the root of the largest eigenvalue of JᵀJ.
            let (a, b, c, d) = (jac[0][0], jac[0][1], jac[1][0], jac[1][1]);
            let jtj = Sym2 {
                xx: a * a + c * c,
                xy: a * b + c * d,
                yy: b * b + d * d,
            };
            let norm = jtj.eigenvalues().0.sqrt();
            let k_mass = f0.stiff_t[i].eigenvalues().0;
            assert!(
                k_mass >= norm,
                "{rule}, {deg}°, gap {gap:e}, plate {i}: stiffness {k_mass:.3e} < Jacobian norm {norm:.3e}"
            );
            let (mut bp, mut bm) = (b0.clone(), b0.clone());
            let dth = 1e-6;
            bp.angle[i] += dth;
            bm.angle[i] -= dth;
            let dtq = (forces_at(&bp).torque[i] - forces_at(&bm).torque[i]) / (2.0 * dth);
            let k_rot = f0.rot_stiff[i].max(f0.stiff[i] * b0.half_len[i].powi(2) / 3.0);
            let need = if cons { 0.5 } else { 1.0 };
            assert!(
                k_rot >= need * dtq.abs(),
                "{rule}, {deg}°, gap {gap:e}, plate {i}: rotational stiffness {k_rot:.3e} < |∂τ/∂θ| {:.3e}",
                dtq.abs()
            );
        }
    }
}

/// A contact that slips still weighs its tangential spring in the body's stiffness, from which
/// density scaling sets the mass: the spring takes hold again the moment the slip reverses, and
/// a plate standing on its end, made light along the face it slides on, overshot by its whole
/// step cap every step and slid back and forth at the Coulomb limit for 40 000 steps.
#[test]
fn a_slipping_contact_keeps_its_tangential_stiffness_in_the_mass() {
    let t = Materials::from_spec(&JobSpec::default())
        .mineral(M)
        .particle_thickness();
    // Plate b stands on its end on plate a's upper face, overlapping by 1 % of a thickness.
    let (mut b, cell, tables, ff) = two_plates(
        std::f64::consts::FRAC_PI_2,
        V2::new(20e-9, 100e-9 + 0.99 * t),
    );
    let mut inter = Interactions::default();
    inter.update(&b, &cell, &ff);
    let along = |b: &Bodies, inter: &mut Interactions| {
        let mut f = Forces::default();
        f.compute(b, &[], &cell, &tables, &ff, inter);
        (f.stiff_t[1].xx, f.force[1].x)
    };
    let (k_stick, f_stick) = along(&b, &mut inter);
    // Sliding along a's face, far past the Coulomb limit in one step.
    b.vel[1] = V2::new(1e-9, 0.0);
    let (k_slip, f_slip) = along(&b, &mut inter);
    let (k_n, k_s) = ff.contact_stiffness(t);
    let f_n = k_n * 0.01 * t;
    assert!(
        f_stick.abs() < 1e-9 * f_n,
        "at rest, no friction: {f_stick}"
    );
    assert!(
        (f_slip + ff.mu * f_n).abs() < 1e-6 * f_n,
        "slipping at the Coulomb limit: {f_slip} against {}",
        -ff.mu * f_n
    );
    assert!(k_stick >= k_s, "{k_stick}");
    assert!(
        (k_slip - k_stick).abs() <= 1e-12 * k_stick,
        "{k_slip} {k_stick}"
    );
}

/// How a released assembly keeps its energy: damping and friction off, fixed masses (density
/// scaling for `factor`, never below four contact stiffnesses), leapfrog, platens held, for
/// `steps` steps after displacing body i across its faces by `shift[i]` (m). Returns the
/// largest excursion of the total energy (kinetic + strips + platen images + contacts +
/// joints) from its start, the difference of its means over the last and the first tenth of
/// the run, the largest kinetic energy, and the starting energy (all J/m).
fn released_energy(spec: &JobSpec, shift: &[f64], factor: f64, steps: usize) -> [f64; 4] {
    use claydem::dem::dynamics::energy::FreeFlight;
    use claydem::dem::oedometer::Scene;
    let (mut sc, _) = Scene::build(spec).expect("scene");
    sc.set_stage(spec.loading.stages_kpa[0] * 1e3);
    for (i, dy) in shift.iter().enumerate() {
        sc.bodies.pos[i].y += dy;
    }
    sc.forces.track_energy = true;
    sc.evaluate();
    let mut flight = FreeFlight::new(&sc.bodies, &sc.forces, &sc.bonds, factor, 4.0 * sc.ff.k_n);
    let mut energy = Vec::with_capacity(steps);
    let mut kinetic_max: f64 = 0.0;
    for k in 0..steps {
        if k > 0 {
            sc.evaluate();
        }
        let potential = sc.forces.potential;
        flight.step(&mut sc.bodies, &sc.forces);
        let kinetic = flight.kinetic(&sc.bodies);
        kinetic_max = kinetic_max.max(kinetic);
        energy.push(potential + kinetic);
    }
    let e0 = energy[0];
    let worst = energy.iter().map(|e| (e - e0).abs()).fold(0.0, f64::max);
    let w = steps / 10;
    let mean = |e: &[f64]| e.iter().sum::<f64>() / e.len() as f64;
    let drift = (mean(&energy[steps - w..]) - mean(&energy[..w])).abs();
    [worst, drift, kinetic_max, e0]
}

/// Check 3 with the strip rule as the gradient of the strip energy
/// (`solver.strip_rule: "conservative"`): a random assembly of eight plates (seven flexible
/// montmorillonite, one kaolinite), damping, friction and van der Waals off, released from
/// its generated state. Over 10 000 steps, while most of its energy turns kinetic and back,
/// the total stays within 1e-3 of its start and does not drift. Under the default ray rule of
/// physics.md §5 the same assembly gains or loses over 1 % of its energy: that rule pushes
/// along each strip's ray, not along the gradient, once plates tilt.
#[test]
fn a_released_random_assembly_keeps_its_energy_under_the_conservative_strip_rule() {
    use claydem::dem::spec::StripRule;
    let mut spec = random_spec(0.5, 8, 1);
    spec.van_der_waals = false;
    spec.solver.friction_coefficient = 0.0;
    spec.solver.strip_rule = StripRule::Conservative;
    let [worst, drift, kinetic_max, e0] = released_energy(&spec, &[], 0.1, 10_000);
    assert!(
        kinetic_max > 0.5 * e0,
        "energy must turn kinetic: {kinetic_max} of {e0}"
    );
    assert!(worst < 1e-3 * e0, "energy wandered {worst} from {e0}");
    assert!(drift < 1e-3 * e0, "energy drifted {drift} of {e0}");
    spec.solver.strip_rule = StripRule::Ray;
    let [_, drift, _, e0] = released_energy(&spec, &[], 0.1, 10_000);
    assert!(
        drift > 1e-2 * e0,
        "the ray rule drifted only {drift} of {e0}"
    );
}

/// Check 3 for the default ray rule where it is the gradient of the strip energy: a
/// face-to-face stack of six rigid kaolinite plates, periodic, each displaced across its faces
/// (they stay level, so every ray meets its face square on). Over 10 000 steps the energy stays
/// within 1e-3 of its start and its mean moves by less than 1e-3 of the largest kinetic energy.
/// A strip force that were not −∇ of its energy (half of it from each side, P against the
/// tabulated W), or a leapfrog kick out of step with its drift, breaks both bounds.
#[test]
fn a_released_parallel_stack_keeps_its_energy() {
    let mut spec = JobSpec::default();
    spec.model = Model::Dem;
    spec.mixture.montmorillonite_fraction = 0.0;
    spec.sample.fabric = Fabric::Parallel;
    spec.sample.particles = 6;
    spec.van_der_waals = false;
    spec.solver.friction_coefficient = 0.0;
    let shift = [-2e-9, 1e-9, 2e-9, -1e-9, 0.5e-9, -1.5e-9];
    let [worst, drift, kinetic_max, e0] = released_energy(&spec, &shift, 0.2, 10_000);
    assert!(
        kinetic_max > 1e-3 * e0,
        "the plates must move: {kinetic_max} of {e0}"
    );
    assert!(worst < 1e-3 * e0, "energy wandered {worst} from {e0}");
    assert!(
        drift < 1e-3 * kinetic_max,
        "energy drifted {drift} (kinetic up to {kinetic_max})"
    );
}

/// Net work of the strip forces on plate 0 as it slides along its axis, through 500 nm, past
/// plate 1 lying 8 nm above and tilted by 0.05 rad, from out of reach on one side to out of
/// reach on the other (midpoint rule, 4000 positions), J/m, with the largest force seen (N/m).
fn work_sliding_past_a_tilted_plate(conservative: bool) -> (f64, f64) {
    let (b0, cell, tables, mut ff) = two_plates(0.05, V2::new(0.0, 8e-9));
    ff.conservative = conservative;
    ff.k_n = 0.0;
    ff.k_s = 0.0;
    let (x0, x1, n) = (-250e-9, 250e-9, 4000);
    let dx = (x1 - x0) / n as f64;
    let (mut work, mut f_max) = (0.0, 0.0f64);
    for k in 0..n {
        let mut b = b0.clone();
        b.pos[0].x += x0 + (k as f64 + 0.5) * dx;
        let mut inter = Interactions::default();
        inter.update(&b, &cell, &ff);
        let mut f = Forces::default();
        f.compute(&b, &[], &cell, &tables, &ff, &mut inter);
        work += f.force[0].x * dx;
        f_max = f_max.max(f.force[0].norm());
    }
    (work, f_max)
}

/// The energy is the same at both ends of the path (no interaction), so conservative forces do
/// no net work along it: the closed form is 0. The conservative rule's come to −7.8e-17 J/m,
/// the ray rule's to 2.6e-10 J/m (session 26; the largest force is 5.1e-2 N/m): a sideways
/// push of 5.1e-4 N/m on average over the path, which is how floating plates under the ray
/// rule slide across the periodic cell without end (README, "The two strip rules"). Held to
/// 1e-4 of the largest force times the path.
#[test]
fn conservative_strip_forces_do_no_net_work_on_a_plate_sliding_past_a_tilted_one() {
    let (work, f_max) = work_sliding_past_a_tilted_plate(true);
    assert!(f_max > 1e-3, "the plates interact: {f_max} N/m");
    let bound = 1e-4 * f_max * 500e-9;
    assert!(
        work.abs() < bound,
        "net work {work} J/m against a bound of {bound}"
    );
    let (ray_work, _) = work_sliding_past_a_tilted_plate(false);
    assert!(
        ray_work.abs() > 10.0 * bound,
        "the ray rule's net work {ray_work} J/m: the test would not see a drive"
    );
}

/// The conservative strip rule is the gradient of the energy it reports: forces and torques
/// against central differences of the potential, for two plates crossing at an angle with
/// their faces ending over each other (the cover forces), at 85.5° where rays graze a face
/// (the taper), a tilted plate over the bottom platen (the image's torque), and two plates
/// whose ends lie in each other's fringe (the ramps of ψ).
#[test]
fn conservative_strip_forces_are_the_energy_gradient() {
    let t = Materials::from_spec(&JobSpec::default())
        .mineral(M)
        .particle_thickness();
    let mut cases = vec![];
    for (angle, offset, low) in [
        (0.2, V2::new(30e-9, 8e-9), None),
        (1.492, V2::new(60e-9, 40e-9), None),
        (0.1, V2::new(150e-9, 6e-9), Some(5e-9 + 0.5 * t)),
        (0.03, V2::new(198e-9, 6e-9), None),
    ] {
        let (mut b, ..) = two_plates(angle, offset);
        if let Some(y) = low {
            b.pos[0].y = y + 100e-9 * 0.1f64.sin();
            b.angle[0] = 0.1;
            b.pos[1].y = 2e-6;
        }
        cases.push((format!("{angle}"), b));
    }
    // Where plate 0's strips see plate 1's ramp in front of a bent plate's joint, the segments
    // screened together (sharing the rest), at the joint and 1.2 nm to either side of it.
    for dx in [0.0, -1.2e-9, 1.2e-9] {
        let mut b = three_faces();
        b.pos[0].x += dx;
        cases.push((format!("three faces {dx}"), b));
    }
    // Beside a strut on the platen, where the nearest face swaps between the strut and the
    // platen: over one strip's period of shifts, so some strips lie where the orders blend.
    for k in 0..40 {
        let dx = k as f64 * 0.1e-9;
        cases.push((format!("beside a strut {dx}"), struts_on_platen(dx)));
    }
    // A plate over a flexible plate's joint, the joint closed, pressed together by 0.1 nm, or
    // opened by up to 0.6 nm: the segments' covers of the strips over it add up to about the
    // capacity, and their share is smoothed where the joint opens by 0.125–0.375 nm
    // (`strip.rs`, SCREEN_BAND).
    for dx in [-6e-10, -3e-10, -2e-10, -1.5e-10, -1e-10, 0.0, 1e-10] {
        let mut b = joint_under_plate();
        b.pos[0].x += dx;
        cases.push((format!("joint under a plate {dx}"), b));
    }
    let (_, cell, tables, mut ff) = two_plates(0.0, V2::zeros());
    ff.conservative = true;
    for (angle, b) in cases {
        let eval = |b: &Bodies| {
            let mut inter = Interactions::default();
            inter.update(b, &cell, &ff);
            let mut f = Forces::default();
            f.track_energy = true;
            f.compute(b, &[], &cell, &tables, &ff, &mut inter);
            f
        };
        let f = eval(&b);
        let scale = f.force.iter().map(|v| v.norm()).fold(0.0, f64::max);
        assert!(scale > 0.0, "case {angle}: the plates interact");
        for i in 0..b.len() {
            for dof in 0..3 {
                let h = if dof == 2 { 1e-7 } else { 1e-13 };
                let mut u = [0.0; 2];
                for (k, sign) in [(0, 1.0), (1, -1.0)] {
                    let mut q = b.clone();
                    match dof {
                        0 => q.pos[i].x += sign * h,
                        1 => q.pos[i].y += sign * h,
                        _ => q.angle[i] += sign * h,
                    }
                    u[k] = eval(&q).potential;
                }
                let grad = -(u[0] - u[1]) / (2.0 * h);
                let (got, tol) = match dof {
                    0 => (f.force[i].x, 1e-5 * scale),
                    1 => (f.force[i].y, 1e-5 * scale),
                    _ => (f.torque[i], 1e-5 * scale * 100e-9),
                };
                assert!(
                    (got - grad).abs() <= tol,
                    "case {angle}, body {i}, dof {dof}: force {got} against −∂U {grad}"
                );
            }
        }
    }
}

fn stack_spec(vdw: bool, bc: BoundaryCondition) -> JobSpec {
    let mut s = JobSpec::default();
    // Flexible plates (the default, 4 segments) in one case, rigid plates in the others to keep
    // the suite fast.
    if vdw || bc == BoundaryCondition::ConstantCharge {
        s.minerals.montmorillonite.flexible = Some(false);
    }
    s.model = Model::Dem;
    s.mixture.montmorillonite_fraction = 1.0;
    s.sample.fabric = Fabric::Parallel;
    s.sample.particles = 20;
    s.van_der_waals = vdw;
    s.fluid.boundary_condition = bc;
    s
}

/// Check 2: a parallel stack of 20 montmorillonite plates follows the theory curve of the same
/// spec within 2 % in e from 20 kPa, under the default relaxation (Cundall damping) in every
/// case, and under FIRE for the flexible plates.
#[test]
fn parallel_stack_reproduces_theory() {
    let mut cases = Vec::new();
    for vdw in [false, true] {
        for bc in [
            BoundaryCondition::ConstantPotential,
            BoundaryCondition::ConstantCharge,
        ] {
            cases.push((stack_spec(vdw, bc), format!("{vdw} {bc:?}")));
        }
    }
    let mut fire = stack_spec(false, BoundaryCondition::ConstantPotential);
    fire.solver.scheme = Scheme::Fire;
    cases.push((fire, "fire, flexible".into()));
    for (s, name) in cases {
        let d = run(&s);
        let mut ts = s.clone();
        ts.model = Model::Theory;
        let t = run(&ts);
        for (p, q) in d.curve.iter().zip(&t.curve) {
            assert!(p.converged, "{name} {p:?}");
            if p.stress_kpa < 20.0 {
                continue;
            }
            let rel = (p.void_ratio - q.void_ratio).abs() / q.void_ratio;
            assert!(
                rel < 0.02,
                "{name} σ={}: DEM e={} theory e={}",
                p.stress_kpa,
                p.void_ratio,
                q.void_ratio
            );
        }
    }
}

/// Check 5 for fraction 0: random kaolinite fabrics (30 plates, seeds 1–4, every other field
/// at its default) reach the equilibrium criteria of physics.md §6 at every one of the 13
/// default stages within the default budget; e falls on every loading stage and rises on every
/// unloading stage; no contact overlaps a tenth of its thinner plate, even while the loose
/// sample seats in the first stage, and at each stage's equilibrium none overlaps more than
/// 1.1 × 2 %. (Montmorillonite fabrics do not converge at every stage yet; see the README.)
#[test]
fn random_kaolinite_fabrics_converge_at_every_stage() {
    for seed in 1..=4 {
        let spec = random_spec(0.0, 30, seed);
        let r = run(&spec);
        assert_eq!(r.curve.len(), 13);
        for p in &r.curve {
            assert!(p.converged, "seed {seed}: {p:?}");
            assert!(p.max_overlap_ratio < 0.1, "seed {seed}: {p:?}");
            assert_equilibrium_overlap(&spec, p, &format!("seed {seed}"));
        }
        for w in r.curve.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            if b.stress_kpa > a.stress_kpa {
                assert!(
                    b.void_ratio < a.void_ratio,
                    "seed {seed}: loading {a:?} -> {b:?}"
                );
            } else {
                assert!(
                    b.void_ratio > a.void_ratio,
                    "seed {seed}: unloading {a:?} -> {b:?}"
                );
            }
        }
        let (cc, cs) = (r.cc.expect("Cc"), r.cs.expect("Cs"));
        assert!(
            cc.value > 0.0 && cs.value > 0.0,
            "seed {seed}: {cc:?} {cs:?}"
        );
    }
}

/// Check 5 of issue #3 under the default (hybrid) strip rule, at 10 plates: random fabrics at
/// montmorillonite fractions 0, 0.5 and 1, seeds 1–4, every other field at its default,
/// converge at every one of the 13 default stages; e falls on every loading stage and rises on
/// every unloading stage; Cc rises with the fraction (mean over the seeds); and Cs ≤ Cc. Cs
/// equals Cc where the plates end as a contact-free parallel stack, which is reversible like
/// the theory's (pure montmorillonite seeds 2 and 3 do), so the check is ≤ (within the stages'
/// convergence), not the strict inequality of the issue. Under the ray rule alone seeds 1 and 4
/// of pure montmorillonite miss 7 and 6 stages. At 30 plates the hybrid rule converges 101 of
/// the 104 montmorillonite-bearing stages (README).
#[test]
fn ten_plate_random_fabrics_converge_at_every_stage() {
    let mut mean_cc = vec![];
    let mut switched = 0;
    for fraction in [0.0, 0.5, 1.0] {
        let mut sum = 0.0;
        for seed in 1..=4 {
            let spec = random_spec(fraction, 10, seed);
            let r = run(&spec);
            switched += r
                .curve
                .iter()
                .filter(|p| p.conservative_from_step.is_some())
                .count();
            let name = format!("fraction {fraction}, seed {seed}");
            assert_eq!(r.curve.len(), 13);
            for p in &r.curve {
                assert!(p.converged, "{name}: {p:?}");
                assert_equilibrium_overlap(&spec, p, &name);
            }
            for w in r.curve.windows(2) {
                let (a, b) = (&w[0], &w[1]);
                let rises = b.void_ratio > a.void_ratio;
                assert_eq!(rises, b.stress_kpa < a.stress_kpa, "{name}: {a:?} -> {b:?}");
            }
            let (cc, cs) = (r.cc.expect("Cc"), r.cs.expect("Cs"));
            // A reversible stack gives Cs = Cc up to the stages' convergence: each e is
            // settled to 1e-4 (physics.md §6 (c)), and a slope over log10(1600/400) = 0.6
            // moves by at most about 2e-4 with it.
            assert!(
                cs.value > 0.0 && cs.value <= cc.value + 2e-4,
                "{name}: {cc:?} {cs:?}"
            );
            sum += cc.value;
        }
        mean_cc.push(sum / 4.0);
    }
    assert!(
        mean_cc[0] < mean_cc[1] && mean_cc[1] < mean_cc[2],
        "mean Cc at fractions 0, 0.5, 1: {mean_cc:?}"
    );
    // The stages the ray rule alone does not settle are settled here by the switch.
    assert!(switched > 0, "no stage switched to the conservative rule");
}

/// The hybrid rule's stall window is the spec's: with a window longer than a stage's budget no
/// stage switches to the conservative rule; with the shortest window, 50 steps, a stage whose
/// ratio has not halved within its first 50 steps switches at once.
#[test]
fn the_hybrid_rule_switches_after_the_specs_stall_window() {
    let mut s = random_spec(1.0, 5, 1);
    s.loading.stages_kpa = vec![20.0, 100.0];
    s.loading.unloading_kpa = vec![50.0];
    s.solver.max_steps_per_stage = 2000;
    s.solver.stall_window_steps = 2000;
    let long = run(&s);
    assert!(
        long.curve
            .iter()
            .all(|p| p.conservative_from_step.is_none()),
        "{:?}",
        long.curve
    );
    s.solver.stall_window_steps = 50;
    let short = run(&s);
    let from: Vec<u64> = short
        .curve
        .iter()
        .filter_map(|p| p.conservative_from_step)
        .collect();
    assert!(!from.is_empty(), "{:?}", short.curve);
    assert!(from.iter().all(|&k| k >= 50 && k % 50 == 0), "{from:?}");
    assert_ne!(short.curve, long.curve);
}

fn small_random(seed: u64) -> JobSpec {
    let mut s = random_spec(0.5, 30, seed);
    s.loading.stages_kpa = vec![20.0, 100.0];
    s.loading.unloading_kpa = vec![50.0];
    s.solver.max_steps_per_stage = 3000;
    s
}

#[test]
fn same_seed_same_curve_at_any_thread_count() {
    let mut a = small_random(5);
    a.solver.threads = Some(1);
    let mut b = a.clone();
    b.solver.threads = Some(2);
    let ra = run(&a);
    let rb = run(&b);
    let ra2 = run(&a);
    assert_eq!(ra.curve, rb.curve);
    assert_eq!(ra.curve, ra2.curve);
    let other = run(&small_random(6));
    assert_ne!(
        ra.curve, other.curve,
        "a different seed gives a different sample"
    );
}

/// A 10-plate mixture (seed 7) loaded to 10 and 100 kPa, 2000 steps a stage, one thread.
fn two_quick_stages() -> JobSpec {
    let mut spec = random_spec(0.5, 10, 7);
    spec.loading.stages_kpa = vec![10.0, 100.0];
    spec.loading.unloading_kpa = vec![];
    spec.solver.max_steps_per_stage = 2000;
    spec.solver.threads = Some(1);
    spec
}

/// The server stores and runs a spec's canonical form (every default filled in): through JSON
/// it must run the very curve the spec as written runs (`claydem run`), bit for bit.
#[test]
fn a_spec_and_its_canonical_form_run_the_same_curve() {
    let spec = two_quick_stages();
    let json = serde_json::to_string(&spec.canonical()).unwrap();
    let canonical = JobSpec::parse(&json).expect("the canonical form parses");
    assert_eq!(run(&canonical).curve, run(&spec).curve, "{json}");
}

/// A stage runs the same whatever stages come after it in the spec: the first two stages of
/// a curve are, bit for bit, the whole curve of a spec that stops after them (one that keeps
/// the same smallest stress, which sets the interaction cut-off). A user who asks for the
/// seating alone gets the seating of the whole test.
#[test]
fn a_stage_runs_the_same_whatever_stages_come_after_it() {
    let short = two_quick_stages();
    let mut long = short.clone();
    long.loading.stages_kpa = vec![10.0, 100.0, 1600.0];
    long.loading.unloading_kpa = vec![400.0, 10.0];
    let (a, b) = (run(&short).curve, run(&long).curve);
    assert_eq!(b.len(), 5);
    assert_eq!(a[..], b[..2]);
}

/// A run of `spec` with every checkpoint it hands on, each taken through JSON as
/// `claydem run --checkpoint` keeps it.
fn run_keeping_checkpoints(spec: &JobSpec) -> (JobResult, Vec<dem::Checkpoint>) {
    let mut saved = Vec::new();
    let whole = dem::run_from(spec, &mut |_| {}, &AtomicBool::new(false), None, &mut |c| {
        saved.push(serde_json::to_string(c).expect("a checkpoint serializes"))
    })
    .expect("run succeeds");
    let saved = saved
        .iter()
        .map(|j| serde_json::from_str(j).expect("a checkpoint parses"))
        .collect();
    (whole, saved)
}

/// Resume `spec` from `c` and check that it ends as the uninterrupted run `whole`: curve,
/// indices, segment-steps and warnings. Returns how many checkpoints the resumed run handed on.
fn assert_resumes_as(spec: &JobSpec, c: &dem::Checkpoint, whole: &JobResult) -> usize {
    let at = (c.next_stage(), c.in_stage.as_ref().map(|s| s.stage.steps));
    let mut later = 0;
    let cancel = AtomicBool::new(false);
    let resumed = dem::run_from(spec, &mut |_| {}, &cancel, Some(c), &mut |_| later += 1)
        .expect("the resumed run succeeds");
    assert_eq!(
        resumed.curve, whole.curve,
        "resumed at (stage, step) {at:?}"
    );
    assert_eq!(
        (
            resumed.cc,
            resumed.cs,
            resumed.segment_steps,
            &resumed.warnings
        ),
        (whole.cc, whole.cs, whole.segment_steps, &whole.warnings),
        "resumed at (stage, step) {at:?}"
    );
    later
}

/// A run resumed from the checkpoint after any of its stages ends with the uninterrupted run's
/// result bit for bit. The stall window is short so that stages switch to the conservative
/// rule, and the adaptive damping carries its coefficient across.
#[test]
fn a_run_resumed_from_a_checkpoint_ends_as_the_uninterrupted_run() {
    let mut spec = small_random(3);
    spec.loading.stages_kpa = vec![10.0, 20.0, 100.0];
    spec.solver.stall_window_steps = 1000;
    spec.solver.threads = Some(1);
    let (whole, saved) = run_keeping_checkpoints(&spec);
    assert_eq!(
        saved.len(),
        3,
        "one checkpoint after each stage but the last"
    );
    assert!(
        whole
            .curve
            .iter()
            .any(|p| p.conservative_from_step.is_some()),
        "some stage switched rules: {:?}",
        whole.curve
    );
    for (k, c) in saved.iter().enumerate() {
        assert_eq!((c.next_stage(), c.in_stage.is_some()), (k + 1, false));
        let later = assert_resumes_as(&spec, c, &whole);
        assert_eq!(later, 2 - k, "checkpoints after the resumed stages");
    }
    // A checkpoint resumes only its own spec.
    let other = small_random(4);
    let err = dem::run_from(
        &other,
        &mut |_| {},
        &AtomicBool::new(false),
        Some(&saved[0]),
        &mut |_| {},
    )
    .expect_err("another spec's checkpoint is refused");
    assert!(err.to_string().contains("another spec"), "{err}");
}

/// A long stage is kept every `MID_STAGE_EVERY` steps as it runs, and a run resumed from such a
/// checkpoint ends as the uninterrupted run, bit for bit: the velocities, the flexible plates'
/// mass matrices, the FIRE state, the hybrid rule's switch and the stage's own history all
/// carry over. The tolerance is out of reach, so every stage runs its whole budget.
#[test]
fn a_run_resumed_in_the_middle_of_a_stage_ends_as_the_uninterrupted_run() {
    let every = dem::oedometer::MID_STAGE_EVERY;
    for scheme in [Scheme::Adaptive, Scheme::Fire] {
        let mut spec = random_spec(0.5, 12, 2);
        spec.loading.stages_kpa = vec![20.0, 100.0];
        spec.loading.unloading_kpa = vec![];
        spec.solver.max_steps_per_stage = every + 1000;
        spec.solver.tolerance = 1e-9;
        spec.solver.stall_window_steps = 1000;
        spec.solver.scheme = scheme;
        spec.solver.threads = Some(1);
        let (whole, saved) = run_keeping_checkpoints(&spec);
        let kinds: Vec<(usize, Option<u64>)> = saved
            .iter()
            .map(|c| (c.next_stage(), c.in_stage.as_ref().map(|s| s.stage.steps)))
            .collect();
        assert_eq!(
            kinds,
            [(0, Some(every)), (1, None), (1, Some(every))],
            "{scheme:?}: in stage 1, after it, in stage 2"
        );
        assert!(
            whole
                .curve
                .iter()
                .all(|p| !p.converged && p.steps == every + 1000),
            "{scheme:?}: {:?}",
            whole.curve
        );
        if scheme == Scheme::Adaptive {
            assert!(
                whole.curve[0]
                    .conservative_from_step
                    .is_some_and(|s| s < every),
                "the hybrid rule switched before the checkpoint: {:?}",
                whole.curve[0]
            );
        }
        for (c, later) in saved.iter().zip([2, 1, 0]) {
            assert_eq!(assert_resumes_as(&spec, c, &whole), later, "{scheme:?}");
        }
    }
}

/// Hard cases: each stage ends converged or not converged with a reason; every number finite.
#[test]
fn hard_cases_stay_finite() {
    let base = || {
        let mut s = JobSpec::default();
        s.model = Model::Dem;
        s.sample.particles = 12;
        s.loading.stages_kpa = vec![20.0, 200.0];
        s.loading.unloading_kpa = vec![50.0];
        s.solver.max_steps_per_stage = 1500;
        s
    };
    // Each case: a name and what it changes in the base spec.
    type Tweak = fn(&mut JobSpec);
    let tweaks: &[(&str, Tweak)] = &[
        ("1e-6 M", |s| s.fluid.concentration_mol_per_l = 1e-6),
        ("1 M", |s| s.fluid.concentration_mol_per_l = 1.0),
        ("fraction 0", |s| s.mixture.montmorillonite_fraction = 0.0),
        ("fraction 1", |s| s.mixture.montmorillonite_fraction = 1.0),
        ("single plate", |s| s.sample.particles = 1),
        ("1e5 kPa", |s| s.loading.stages_kpa = vec![20.0, 1e5]),
        ("dense start", |s| s.sample.initial_void_ratio = Some(0.6)),
        ("very stiff bending", |s| {
            s.minerals.montmorillonite.youngs_modulus_gpa = Some(1e4)
        }),
        ("very soft bending", |s| {
            s.minerals.montmorillonite.youngs_modulus_gpa = Some(0.01)
        }),
        ("tactoids of 8", |s| {
            s.minerals.montmorillonite.layers_per_particle = Some(8)
        }),
        ("vdW stronger than DDL", |s| {
            s.fluid.concentration_mol_per_l = 1.0;
            s.minerals.montmorillonite.hamaker_j = Some(5e-19);
            s.minerals.kaolinite.hamaker_j = Some(5e-19);
        }),
        // And those of issue 7.
        ("1e-7 M", |s| s.fluid.concentration_mol_per_l = 1e-7),
        ("εr 10", |s| s.fluid.relative_permittivity = 10.0),
        ("373 K", |s| s.fluid.temperature_k = 373.0),
        ("valence 3", |s| s.fluid.valence = 3),
        ("one stage", |s| {
            s.loading.stages_kpa = vec![100.0];
            s.loading.unloading_kpa = vec![];
        }),
        ("40 stages", |s| {
            s.loading.stages_kpa = (0..30).map(|k| 10.0 * 1.19f64.powi(k)).collect();
            s.loading.unloading_kpa = (1..=10).map(|k| 10.0 * 1.19f64.powi(29 - 2 * k)).collect();
            s.solver.max_steps_per_stage = 300;
        }),
        ("unloading to 1 kPa", |s| {
            s.loading.unloading_kpa = vec![50.0, 1.0]
        }),
        ("fraction 1e-4", |s| {
            s.mixture.montmorillonite_fraction = 1e-4
        }),
        ("50 nm plates", |s| {
            s.minerals.montmorillonite.length_nm = Some(50.0);
            s.minerals.kaolinite.length_nm = Some(50.0);
        }),
        ("5000 nm plates", |s| {
            s.minerals.montmorillonite.length_nm = Some(5000.0);
            s.minerals.kaolinite.length_nm = Some(5000.0);
            s.sample.particles = 4;
            s.solver.max_steps_per_stage = 300;
        }),
        ("8 segments of a 200 nm plate", |s| {
            s.minerals.montmorillonite.segments = Some(8)
        }),
    ];
    let cases = tweaks.iter().map(|(name, tweak)| {
        let mut s = base();
        tweak(&mut s);
        (*name, s)
    });
    for (name, spec) in cases {
        spec.validate().expect("valid hard case");
        let r = run(&spec);
        assert_finite(&r, name);
        let stages = spec.loading.stages_kpa.len() + spec.loading.unloading_kpa.len();
        assert_eq!(r.curve.len(), stages, "{name}");
        for p in &r.curve {
            assert!(p.steps <= spec.solver.max_steps_per_stage, "{name}");
            assert!(
                p.converged || p.reason.as_deref().is_some_and(|s| !s.is_empty()),
                "{name}: {p:?}"
            );
            assert_equilibrium_overlap(&spec, p, name);
        }
    }
}

/// physics.md §6: at a converged stage no contact overlaps more than the admissible fraction
/// of its thinner plate (with the 10 % slack before the contacts are stiffened).
fn assert_equilibrium_overlap(spec: &JobSpec, p: &StagePoint, name: &str) {
    if p.converged {
        assert!(
            p.final_overlap_ratio <= 1.1 * spec.solver.max_overlap_ratio,
            "{name}: {p:?}"
        );
    }
}

/// serde_json writes NaN as null, so check the numbers themselves.
fn assert_finite(r: &JobResult, name: &str) {
    for p in &r.curve {
        for x in [
            p.stress_kpa,
            p.measured_stress_kpa,
            p.void_ratio,
            p.unbalanced_ratio,
            p.max_overlap_ratio,
            p.final_overlap_ratio,
            p.mean_orientation_deg,
            p.coordination,
        ] {
            assert!(x.is_finite(), "{name}: {p:?}");
        }
    }
    for f in [r.cc, r.cs].into_iter().flatten() {
        for x in [f.value, f.from_kpa, f.to_kpa, f.r2] {
            assert!(x.is_finite(), "{name}: {f:?}");
        }
    }
    assert!(r.wall_time_s.is_finite());
    // Nor may a number written into a reason or a warning be infinite or NaN.
    let texts = r.curve.iter().filter_map(|p| p.reason.as_deref());
    for text in texts.chain(r.warnings.iter().map(String::as_str)) {
        let bad = text
            .split(|c: char| !c.is_ascii_alphanumeric())
            .any(|w| w.eq_ignore_ascii_case("inf") || w.eq_ignore_ascii_case("nan"));
        assert!(!bad, "{name}: {text}");
    }
}
