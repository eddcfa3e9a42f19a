//! Physics-core benchmarks (issue 2): table lookup, table building, theory curve.

use criterion::{black_box, criterion_group, criterion_main, Criterion};

use claydem::dem::mineral::MineralKind::{Kaolinite as K, Montmorillonite as M};
use claydem::dem::pairs::{cut_tolerance, Materials, PairTables};
use claydem::dem::spec::{JobSpec, Model};
use claydem::dem::theory;

fn benches(c: &mut Criterion) {
    let spec = JobSpec::default();
    let mat = Materials::from_spec(&spec);
    let tol = cut_tolerance(&spec);
    let tables = PairTables::build(&mat, &[(M, M), (K, K), (M, K)], tol);
    let t = tables.get(M, K);
    let gaps: Vec<f64> = (0..1024)
        .map(|i| 0.4e-9 * (1.0 + i as f64 * 0.07))
        .collect();
    c.bench_function("table lookup with dP/dh (1024 gaps)", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for &h in &gaps {
                let (p, d) = t.eval(black_box(h));
                s += p + d;
            }
            s
        })
    });
    c.bench_function("build MM, KK, MK tables", |b| {
        b.iter(|| PairTables::build(&mat, &[(M, M), (K, K), (M, K)], black_box(tol)))
    });
    let mut th = spec.clone();
    th.model = Model::Theory;
    c.bench_function(
        "theory curve, 50 % mixture, 13 stages (with its tables)",
        |b| b.iter(|| theory::run(black_box(&th))),
    );
    let stacks = theory::tables_for(&th, &mat);
    c.bench_function(
        "theory curve, 50 % mixture, 13 stages (tables built)",
        |b| b.iter(|| theory::run_with(black_box(&th), &mat, &stacks)),
    );
}

criterion_group!(physics, benches);
criterion_main!(physics);
