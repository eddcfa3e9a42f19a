//! `GET /api/predict`: Cc and Cs for a mixture from what the store already knows, fastest
//! first: finished DEM runs of that exact spec (any seed), else PCHIP interpolation between
//! the finished DEM runs of the same family (same canonical spec but fraction and seed)
//! bracketing the fraction, else the theory model. `refine=true` queues the DEM runs.

use std::collections::HashMap;
use std::sync::Arc;

use axum::extract::{Query, State};
use axum::http::{header, HeaderMap};
use axum::Json;
use serde_json::{json, Map, Value};

use super::error::{ApiError, ApiResult};
use super::job::{family_hash, now_ms, JobRecord};
use super::queue::SubmitError;
use super::stats::{self, Index, MeanStd, Run, TheoryIndices};
use super::sweeps::{member_specs, theory_at};
use super::AppState;
use crate::dem::JobSpec;

/// Short parameter names and the spec field each sets; any other field is reachable by its
/// dotted path (`solver.max_steps_per_stage`).
const ALIASES: &[(&str, &str)] = &[
    (
        "montmorillonite_fraction",
        "mixture.montmorillonite_fraction",
    ),
    ("concentration_mol_per_l", "fluid.concentration_mol_per_l"),
    ("valence", "fluid.valence"),
    ("temperature_k", "fluid.temperature_k"),
    ("relative_permittivity", "fluid.relative_permittivity"),
    ("boundary_condition", "fluid.boundary_condition"),
    ("particles", "sample.particles"),
    ("fabric", "sample.fabric"),
];

/// Parameters that are not spec fields.
const CONTROL: &[&str] = &["refine", "seeds"];

/// A query value as JSON: boolean, number or string.
fn scalar(raw: &str) -> Value {
    match raw {
        "true" => Value::Bool(true),
        "false" => Value::Bool(false),
        _ => raw
            .parse::<u64>()
            .map(Value::from)
            .or_else(|_| raw.parse::<f64>().map(Value::from))
            .ok()
            .filter(|v| !v.is_f64() || v.as_f64().is_some_and(f64::is_finite))
            .unwrap_or_else(|| Value::String(raw.to_string())),
    }
}

/// Build the DEM spec the parameters describe (defaults elsewhere); errors name the parameter.
/// `check` applies further limits (the server's) with the same naming of the parameter.
pub fn spec_from_params(
    q: &HashMap<String, String>,
    check: impl FnOnce(&JobSpec) -> ApiResult<()>,
) -> ApiResult<JobSpec> {
    if !q.contains_key("montmorillonite_fraction") {
        return Err(ApiError::unprocessable(
            "montmorillonite_fraction is required",
            "montmorillonite_fraction",
        ));
    }
    let mut doc = Map::new();
    let mut by_pointer: Vec<(String, String)> = Vec::new();
    let mut names: Vec<&String> = q.keys().collect();
    names.sort();
    for name in names {
        if CONTROL.contains(&name.as_str()) {
            continue;
        }
        let path = ALIASES
            .iter()
            .find(|(a, _)| a == name)
            .map_or(name.as_str(), |(_, p)| p);
        let parts: Vec<&str> = path.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) || ["model", "name"].contains(&parts[0]) {
            return Err(ApiError::unprocessable(
                format!("{name:?} is not a spec field a prediction can set"),
                name.as_str(),
            ));
        }
        let mut node = &mut doc;
        for p in &parts[..parts.len() - 1] {
            node = node
                .entry(p.to_string())
                .or_insert_with(|| Value::Object(Map::new()))
                .as_object_mut()
                .ok_or_else(|| {
                    ApiError::unprocessable(
                        format!("{name:?} conflicts with another parameter"),
                        name.as_str(),
                    )
                })?;
        }
        node.insert(parts[parts.len() - 1].to_string(), scalar(&q[name]));
        by_pointer.push((format!("/{}", parts.join("/")), name.clone()));
    }
    doc.insert("model".into(), json!("dem"));
    // The parameter an error is about: the one at the field or holding it (`mixture` for
    // `/mixture/x`), else one inside it (`a.b` when `/a` is an unknown field).
    let name_of = |field: &str| {
        by_pointer
            .iter()
            .find(|(ptr, _)| field == ptr || field.starts_with(&format!("{ptr}/")))
            .or_else(|| {
                by_pointer
                    .iter()
                    .find(|(ptr, _)| ptr.starts_with(&format!("{field}/")))
            })
            .map(|(_, n)| n.clone())
            .unwrap_or_else(|| field.trim_start_matches('/').replace('/', "."))
    };
    let spec = JobSpec::from_value(Value::Object(doc)).map_err(|e| {
        let param = name_of(&e.field);
        ApiError::unprocessable(format!("{param}: {}", e.message), param)
    })?;
    check(&spec).map_err(|mut e| {
        if let Some(f) = e.field.take() {
            e.field = Some(name_of(&f));
        }
        e
    })?;
    Ok(spec)
}

/// Where a prediction's answer comes from, fastest first (schema `Prediction.source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Finished DEM runs of the spec itself (any seed).
    Dem,
    /// PCHIP between the DEM runs at the nearest fractions on either side.
    Interpolated,
    /// The theory model of a parallel stack (no run to go on).
    Theory,
}

/// The answer of a prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    pub cc: Option<f64>,
    pub cs: Option<f64>,
    pub source: Source,
    /// DEM runs the answer rests on.
    pub runs: usize,
    /// Standard deviation over seeds (dem), the larger of the neighbours' (interpolated).
    pub spread: Option<(Option<f64>, Option<f64>)>,
    /// Of the runs behind Cc and behind Cs, how many fit stages that did not converge (their
    /// index is an estimate); `None` for theory.
    pub estimates: Option<(usize, usize)>,
    pub theory: TheoryIndices,
}

impl Prediction {
    /// What a user must know before trusting this answer to `spec`, in words: where it comes
    /// from when that is not its own DEM runs, whether it rests on stages that did not converge,
    /// and whether its runs are small enough for their size to decide it.
    pub fn notes(&self, spec: &JobSpec) -> Vec<String> {
        let mut notes = Vec::new();
        match self.source {
            Source::Theory => notes.push(
                "no finished DEM run of this spec at or around this fraction: the answer is the \
                 theory model's, the reversible bound of a parallel stack, so its Cs equals its \
                 Cc (a clay swells far less than it compresses); refine queues the DEM runs \
                 that answer it"
                    .to_string(),
            ),
            Source::Interpolated => notes.push(
                "interpolated between the DEM runs at the nearest fractions on either side"
                    .to_string(),
            ),
            Source::Dem => {}
        }
        if let Some((cc, cs)) = self.estimates.filter(|&(cc, cs)| cc.max(cs) > 0) {
            notes.push(format!(
                "of the {} DEM runs behind it, {} (Cc) and {} (Cs) fit stages that did not \
                 converge: an estimate from budget-bound states",
                self.runs, cc, cs
            ));
        }
        if self.runs > 0 {
            notes.extend(crate::dem::oedometer::size_warning(spec));
        }
        notes
    }

    /// The answer to `spec` as the API shows it (schema `Prediction`), with the ids of the
    /// runs `refine` queued.
    pub fn to_json(&self, spec: &JobSpec, jobs: &[String]) -> Value {
        json!({
            "montmorillonite_fraction": spec.mixture.montmorillonite_fraction,
            "cc": self.cc,
            "cs": self.cs,
            "source": self.source,
            "runs": self.runs,
            "spread": self.spread.map(|(cc, cs)| json!({"cc": cc, "cs": cs})),
            "estimates": self.estimates.map(|(cc, cs)| json!({"cc": cc, "cs": cs})),
            "theory": self.theory,
            "jobs": jobs,
            "notes": self.notes(spec),
        })
    }
}

/// Per fraction: mean ± std of an index over the runs.
fn by_fraction(runs: &[Run], pick: impl Fn(&Run) -> Option<Index>) -> Vec<(f64, MeanStd)> {
    let mut out: Vec<(f64, MeanStd)> = Vec::new();
    let mut i = 0;
    while i < runs.len() {
        let f = runs[i].fraction;
        let mut j = i;
        while j < runs.len() && (runs[j].fraction - f).abs() < stats::SAME_FRACTION {
            j += 1;
        }
        if let Some(m) = MeanStd::of(runs[i..j].iter().map(&pick)) {
            out.push((f, m));
        }
        i = j;
    }
    out
}

/// PCHIP through the per-fraction means, only between the two neighbours bracketing `f`, and
/// never outside their values.
fn interpolate(points: &[(f64, MeanStd)], f: f64) -> Option<(f64, MeanStd, MeanStd)> {
    let upper = points.iter().position(|(x, _)| *x > f)?;
    if upper == 0 {
        return None;
    }
    let (lo, hi) = (points[upper - 1], points[upper]);
    let x: Vec<f64> = points.iter().map(|p| p.0).collect();
    let y: Vec<f64> = points.iter().map(|p| p.1.mean).collect();
    let v = stats::pchip(&x, &y, f)?;
    let (a, b) = (lo.1.mean.min(hi.1.mean), lo.1.mean.max(hi.1.mean));
    Some((v.clamp(a, b), lo.1, hi.1))
}

/// Predict from the succeeded DEM runs of the spec's family (fraction, cc, cs sorted by
/// fraction) and the theory indices.
pub fn predict(f: f64, runs: &[Run], theory: TheoryIndices) -> Prediction {
    let exact: Vec<_> = runs
        .iter()
        .filter(|r| (r.fraction - f).abs() < stats::SAME_FRACTION)
        .collect();
    if !exact.is_empty() {
        let cc = MeanStd::of(exact.iter().map(|r| r.cc));
        let cs = MeanStd::of(exact.iter().map(|r| r.cs));
        return Prediction {
            cc: cc.map(|m| m.mean),
            cs: cs.map(|m| m.mean),
            source: Source::Dem,
            runs: exact.len(),
            spread: Some((cc.map(|m| m.std), cs.map(|m| m.std))),
            estimates: Some((cc.map_or(0, |m| m.estimates), cs.map_or(0, |m| m.estimates))),
            theory,
        };
    }
    let cc = interpolate(&by_fraction(runs, |r| r.cc), f);
    let cs = interpolate(&by_fraction(runs, |r| r.cs), f);
    if let Some((v, lo, hi)) = cc {
        let runs = lo.n + hi.n;
        return Prediction {
            cc: Some(v),
            cs: cs.map(|c| c.0),
            source: Source::Interpolated,
            runs,
            spread: Some((
                Some(lo.std.max(hi.std)),
                cs.map(|(_, a, b)| a.std.max(b.std)),
            )),
            estimates: Some((
                lo.estimates + hi.estimates,
                cs.map_or(0, |(_, a, b)| a.estimates + b.estimates),
            )),
            theory,
        };
    }
    Prediction {
        cc: theory.cc,
        cs: theory.cs,
        source: Source::Theory,
        runs: 0,
        spread: None,
        estimates: None,
        theory,
    }
}

/// Whether the request carries the server's token (when it has one).
fn authorized(state: &AppState, headers: &HeaderMap) -> bool {
    let Some(token) = state.token.as_deref() else {
        return true;
    };
    headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .is_some_and(|given| {
            given.len() == token.len()
                && given
                    .bytes()
                    .zip(token.bytes())
                    .fold(0, |acc, (a, b)| acc | (a ^ b))
                    == 0
        })
}

/// `GET /api/predict?montmorillonite_fraction=…&…[&refine=true&seeds=N]`.
pub async fn handler(
    State(state): State<Arc<AppState>>,
    headers: HeaderMap,
    Query(q): Query<HashMap<String, String>>,
) -> ApiResult<Json<Value>> {
    let refine = super::routes::param(&q, "refine", |s| s.parse::<bool>().ok(), "true or false")?
        .unwrap_or(false);
    let seeds = super::routes::param(
        &q,
        "seeds",
        |s| {
            s.parse::<u64>()
                .ok()
                .filter(|n| (1..=super::sweeps::MAX_SEEDS).contains(n))
        },
        "an integer from 1 to 20",
    )?
    .unwrap_or(1);
    if refine && !authorized(&state, &headers) {
        return Err(ApiError::unauthorized());
    }
    let spec = spec_from_params(&q, |s| {
        super::routes::check_canonical(s)?;
        super::routes::check_limits(&state, s)
    })?;
    let f = spec.mixture.montmorillonite_fraction;
    let family = family_hash(&spec);
    let theory = theory_at(&spec, f);
    let runs = state.store.call(move |s| s.family_runs(&family)).await?;
    let p = predict(f, &runs, theory);
    let mut jobs = Vec::new();
    if refine {
        jobs = refine_runs(&state, &spec, seeds).await?;
    }
    Ok(Json(p.to_json(&spec, &jobs)))
}

/// Queue the DEM runs of `spec` with seeds `seed..seed+seeds` that are neither done nor in
/// flight; returns the ids of the runs queued or already in flight.
async fn refine_runs(state: &AppState, spec: &JobSpec, seeds: u64) -> ApiResult<Vec<String>> {
    let specs = member_specs(spec, &[spec.mixture.montmorillonite_fraction], seeds);
    let queue = state.queue.clone();
    let store = state.store.clone();
    tokio::task::spawn_blocking(move || -> ApiResult<Vec<String>> {
        let mut ids = Vec::new();
        let mut new = Vec::new();
        for s in &specs {
            let hash = s.canonical_hash();
            if store.succeeded_with_hash(&hash)?.is_some() {
                continue;
            }
            match store.active_with_hash(&hash)? {
                Some(j) => ids.push(j.id),
                None => {
                    let job = JobRecord::new(s, None, now_ms());
                    ids.push(job.id.clone());
                    new.push(job);
                }
            }
        }
        queue.submit_all(&new).map_err(|e| match e {
            SubmitError::Full { capacity } => ApiError::queue_full(capacity, 5),
            SubmitError::ShuttingDown => ApiError::new(
                axum::http::StatusCode::SERVICE_UNAVAILABLE,
                "the server is shutting down",
            ),
            SubmitError::Store(e) => e.into(),
        })?;
        Ok(ids)
    })
    .await
    .map_err(|e| ApiError::internal(e.to_string()))?
}

#[cfg(test)]
mod tests {
    use super::*;

    const TH: TheoryIndices = TheoryIndices {
        cc: Some(9.0),
        cs: Some(0.9),
    };

    /// A finished run at `fraction`; `estimate` marks its Cc as fitted to unconverged stages.
    fn run(fraction: f64, cc: f64, cs: f64, estimate: bool) -> Run {
        Run {
            fraction,
            cc: Some(Index {
                value: cc,
                estimate,
            }),
            cs: Some(Index {
                value: cs,
                estimate: false,
            }),
        }
    }

    #[test]
    fn exact_runs_win_then_interpolation_then_theory() {
        let runs = [
            run(0.0, 0.2, 0.02, true),
            run(0.5, 1.0, 0.1, false),
            run(0.5, 1.2, 0.1, true),
            run(1.0, 2.0, 0.3, false),
        ];
        let p = predict(0.5, &runs, TH);
        assert_eq!((p.source, p.runs), (Source::Dem, 2));
        assert!((p.cc.unwrap() - 1.1).abs() < 1e-12);
        assert_eq!(
            p.estimates,
            Some((1, 0)),
            "one of the two Cc fits is an estimate"
        );
        let p = predict(0.25, &runs, TH);
        assert_eq!((p.source, p.runs), (Source::Interpolated, 3));
        let cc = p.cc.unwrap();
        assert!((0.2..=1.1).contains(&cc), "{cc}");
        assert_eq!(
            p.estimates,
            Some((2, 0)),
            "both neighbours hold an estimate"
        );
        let p = predict(0.75, &runs, TH);
        assert_eq!(p.estimates, Some((1, 0)));
        let p = predict(1.0 + 1e-3, &runs[..3], TH);
        assert_eq!(p.source, Source::Theory);
        assert_eq!(p.estimates, None);
        let p = predict(0.75, &runs[..3], TH);
        assert_eq!(
            p.source,
            Source::Theory,
            "never extrapolates past the last run"
        );
        assert_eq!(p.cc, Some(9.0));
    }

    #[test]
    fn notes_say_where_an_answer_comes_from_and_what_holds_it_back() {
        let run = |fraction, estimate| run(fraction, 1.0, 0.1, estimate);
        let mut large = JobSpec::default();
        large.sample.particles = 1000;
        let mut small = large.clone();
        small.sample.particles = 20;
        let has = |notes: &[String], word: &str| notes.iter().any(|n| n.contains(word));
        // Converged runs of a large sample at the fraction itself: nothing to say.
        let exact = predict(0.5, &[run(0.5, false), run(0.5, false)], TH);
        assert_eq!(exact.notes(&large), Vec::<String>::new());
        // The same runs of a small random sample: its size decides the answer.
        let notes = exact.notes(&small);
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(has(&notes, "20 plates"), "{notes:?}");
        // An estimate among them is counted by index.
        let notes = predict(0.5, &[run(0.5, true), run(0.5, false)], TH).notes(&large);
        assert!(
            has(&notes, "of the 2 DEM runs behind it, 1 (Cc) and 0 (Cs)"),
            "{notes:?}"
        );
        let notes = predict(0.25, &[run(0.0, false), run(0.5, false)], TH).notes(&large);
        assert!(has(&notes, "interpolated"), "{notes:?}");
        // No run: the theory, whose Cs is its Cc, and no word on sizes it did not run.
        let notes = predict(0.5, &[], TH).notes(&small);
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(has(&notes, "its Cs equals its Cc"), "{notes:?}");
    }

    fn spec_from_params_ok(q: &HashMap<String, String>) -> ApiResult<JobSpec> {
        spec_from_params(q, |_| Ok(()))
    }

    #[test]
    fn parameters_build_a_spec_and_errors_name_them() {
        let q = |pairs: &[(&str, &str)]| {
            pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect::<HashMap<_, _>>()
        };
        let s = spec_from_params_ok(&q(&[
            ("montmorillonite_fraction", "0.3"),
            ("concentration_mol_per_l", "0.01"),
            ("solver.max_steps_per_stage", "10"),
        ]))
        .unwrap();
        assert_eq!(s.mixture.montmorillonite_fraction, 0.3);
        assert_eq!(s.fluid.concentration_mol_per_l, 0.01);
        assert_eq!(s.solver.max_steps_per_stage, 10);
        let e = spec_from_params_ok(&q(&[("montmorillonite_fraction", "1.5")])).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("montmorillonite_fraction"));
        let e = spec_from_params_ok(&q(&[
            ("montmorillonite_fraction", "0.5"),
            ("concentration_mol_per_l", "salty"),
        ]))
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("concentration_mol_per_l"));
        let e = spec_from_params_ok(&q(&[
            ("montmorillonite_fraction", "0.5"),
            ("colour", "red"),
        ]))
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("colour"));
        let e = spec_from_params_ok(&q(&[("concentration_mol_per_l", "0.1")])).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("montmorillonite_fraction"));
    }
}
