//! Spec validation: `{}` is valid, and each kind of bad input names its field.

use claydem::dem::spec::JobSpec;

fn field_of(json: &str) -> String {
    JobSpec::parse(json).expect_err("must be rejected").field
}

#[test]
fn empty_spec_is_valid_with_physics_defaults() {
    let s = JobSpec::parse("{}").unwrap();
    assert_eq!(s.fluid.concentration_mol_per_l, 1e-3);
    assert_eq!(s.fluid.relative_permittivity, 78.5);
    assert_eq!(
        s.loading.stages_kpa,
        vec![10.0, 20.0, 50.0, 100.0, 200.0, 400.0, 800.0, 1600.0]
    );
    assert_eq!(
        s.loading.unloading_kpa,
        vec![800.0, 400.0, 200.0, 100.0, 50.0]
    );
    let c = s.canonical();
    let mm = c.minerals.montmorillonite;
    assert!((mm.thickness_nm.unwrap() - 2000.0 / (800.0 * 2.7)).abs() < 1e-12);
    assert_eq!(mm.segments, Some(4));
}

#[test]
fn bad_inputs_name_their_field() {
    let cases = [
        (
            r#"{"mixture": {"montmorillonite_fraction": 1.5}}"#,
            "/mixture/montmorillonite_fraction",
        ),
        (
            r#"{"mixture": {"montmorillonite_fraction": -0.1}}"#,
            "/mixture/montmorillonite_fraction",
        ),
        (
            r#"{"fluid": {"concentration_mol_per_l": -1e-3}}"#,
            "/fluid/concentration_mol_per_l",
        ),
        (r#"{"fluid": {"valence": 4}}"#, "/fluid/valence"),
        (r#"{"fluid": {"colour": "blue"}}"#, "/fluid/colour"),
        (r#"{"bogus": 1}"#, "/bogus"),
        (
            r#"{"loading": {"stages_kpa": [10, 20, 15]}}"#,
            "/loading/stages_kpa/2",
        ),
        (
            r#"{"loading": {"unloading_kpa": [800, 900]}}"#,
            "/loading/unloading_kpa/1",
        ),
        (r#"{"loading": {"stages_kpa": []}}"#, "/loading/stages_kpa"),
        (r#"{"sample": {"particles": "many"}}"#, "/sample/particles"),
        (
            r#"{"mixture": {"montmorillonite_fraction": "half"}}"#,
            "/mixture/montmorillonite_fraction",
        ),
        (r#"{"model": "magic"}"#, "/model"),
        (
            r#"{"minerals": {"kaolinite": {"length_nm": 0}}}"#,
            "/minerals/kaolinite/length_nm",
        ),
        (r#"{"solver": {"tolerance": 0}}"#, "/solver/tolerance"),
    ];
    for (json, field) in cases {
        let e = JobSpec::parse(json).expect_err(json);
        assert_eq!(e.field, field, "{json}: {e}");
        assert!(!e.message.is_empty());
    }
    assert_eq!(field_of("[1, 2]"), "");
    assert_eq!(field_of("{not json"), "");
}

#[test]
fn canonical_form_ignores_explicit_defaults() {
    let a = JobSpec::parse("{}").unwrap();
    let b =
        JobSpec::parse(r#"{"minerals": {"montmorillonite": {"specific_surface_m2_per_g": 800}}}"#)
            .unwrap();
    let c = JobSpec::parse(r#"{"mixture": {"montmorillonite_fraction": 0.3}}"#).unwrap();
    assert_eq!(a.canonical_hash(), b.canonical_hash());
    let named = JobSpec::parse(r#"{"name": "my run"}"#).unwrap();
    assert_eq!(a.canonical_hash(), named.canonical_hash());
    assert_ne!(a.canonical_hash(), c.canonical_hash());
    // The time-step factor left out is the scheme's own.
    let hash = |t: &str| JobSpec::parse(t).unwrap().canonical_hash();
    assert_eq!(
        a.canonical_hash(),
        hash(r#"{"solver": {"scheme": "adaptive", "time_step_factor": 0.35}}"#)
    );
    // Plain Cundall damping is another scheme, so its results are cached apart.
    assert_ne!(
        a.canonical_hash(),
        hash(r#"{"solver": {"scheme": "cundall"}}"#)
    );
    assert_eq!(
        hash(r#"{"solver": {"scheme": "fire"}}"#),
        hash(r#"{"solver": {"scheme": "fire", "time_step_factor": 0.2}}"#)
    );
    assert_ne!(
        hash(r#"{"solver": {"scheme": "fire"}}"#),
        hash(r#"{"solver": {"scheme": "fire", "time_step_factor": 0.35}}"#)
    );
    // The strip rule is written out, so the default's results never share a key with another
    // rule's: not with the ray rule's, the default before the hybrid rule.
    assert_eq!(
        a.canonical_hash(),
        hash(r#"{"solver": {"strip_rule": "hybrid"}}"#)
    );
    for other in ["ray", "conservative"] {
        let spec = format!(r#"{{"solver": {{"strip_rule": "{other}"}}}}"#);
        assert_ne!(a.canonical_hash(), hash(&spec), "{other}");
    }
    let written = serde_json::to_string(&a.canonical()).unwrap();
    assert!(written.contains(r#""strip_rule":"hybrid""#), "{written}");
    // So is the hybrid rule's stall window: another window is another computation.
    assert!(
        written.contains(r#""stall_window_steps":5000"#),
        "{written}"
    );
    assert_eq!(
        a.canonical_hash(),
        hash(r#"{"solver": {"stall_window_steps": 5000}}"#)
    );
    assert_ne!(
        a.canonical_hash(),
        hash(r#"{"solver": {"stall_window_steps": 10000}}"#)
    );
}

#[test]
fn a_stall_window_shorter_than_the_check_interval_is_rejected() {
    for bad in ["49", "0", "1.5", "-50"] {
        let json = format!(r#"{{"solver": {{"stall_window_steps": {bad}}}}}"#);
        assert_eq!(field_of(&json), "/solver/stall_window_steps", "{bad}");
    }
    let json = r#"{"solver": {"stall_window_steps": 50}}"#;
    assert_eq!(JobSpec::parse(json).unwrap().solver.stall_window_steps, 50);
}

#[test]
fn sections_must_be_objects() {
    assert_eq!(field_of(r#"{"mixture": []}"#), "/mixture");
    assert_eq!(
        field_of(r#"{"minerals": {"kaolinite": [null, null]}}"#),
        "/minerals/kaolinite"
    );
}

#[test]
fn bounds_survive_the_canonical_round_trip_and_names_count_characters() {
    let s = JobSpec::parse(r#"{"minerals": {"kaolinite": {"thickness_nm": 1000}}}"#).unwrap();
    s.canonical()
        .validate()
        .expect("1000 nm is the documented maximum");
    let name = "é".repeat(200);
    JobSpec::parse(&format!(r#"{{"name": "{name}"}}"#)).expect("200 characters are allowed");
    assert_eq!(field_of(&format!(r#"{{"name": "{name}é"}}"#)), "/name");
}

/// JSON Schema's `integer` (api/openapi.yaml) is any number without a fractional part: the
/// integer fields take `3.0` as 3, and still refuse a fraction, a negative number or one past
/// their type, naming the field.
#[test]
fn integer_fields_take_numbers_without_a_fractional_part() {
    let s = JobSpec::parse(
        r#"{"fluid": {"valence": 2.0}, "sample": {"particles": 10.0, "seed": 7.0},
            "minerals": {"montmorillonite": {"segments": 3.0, "layers_per_particle": 1.0}},
            "solver": {"max_steps_per_stage": 100.0, "strips_per_face": 4.0, "threads": 1.0}}"#,
    )
    .unwrap();
    let written = JobSpec::parse(
        r#"{"fluid": {"valence": 2}, "sample": {"particles": 10, "seed": 7},
            "minerals": {"montmorillonite": {"segments": 3, "layers_per_particle": 1}},
            "solver": {"max_steps_per_stage": 100, "strips_per_face": 4, "threads": 1}}"#,
    )
    .unwrap();
    assert_eq!(s, written);
    assert_eq!(s.canonical_hash(), written.canonical_hash());
    let nulls = JobSpec::parse(r#"{"solver": {"threads": null, "strips_per_face": null}}"#);
    assert_eq!(nulls.unwrap().solver.threads, None);
    for (json, field) in [
        (r#"{"fluid": {"valence": 2.5}}"#, "/fluid/valence"),
        (r#"{"sample": {"particles": -1}}"#, "/sample/particles"),
        (r#"{"sample": {"particles": -1.0}}"#, "/sample/particles"),
        (
            r#"{"sample": {"particles": 4294967296}}"#,
            "/sample/particles",
        ),
        (
            r#"{"sample": {"seed": 1.8446744073709552e19}}"#,
            "/sample/seed",
        ),
        (r#"{"solver": {"threads": 1.5}}"#, "/solver/threads"),
        (
            r#"{"solver": {"max_steps_per_stage": "many"}}"#,
            "/solver/max_steps_per_stage",
        ),
    ] {
        assert_eq!(field_of(json), field, "{json}");
    }
}

/// The names the command line lists and parses (`Model::name` and the like) are the spec's own:
/// each one, set in a spec, reads back as the value it names, and together they are the
/// OpenAPI enum.
#[test]
fn enum_names_are_the_spec_names() {
    use claydem::dem::spec::{Model, Scheme, StripRule};
    for m in Model::ALL {
        let s = JobSpec::parse(&format!(r#"{{"model": "{}"}}"#, m.name())).unwrap();
        assert_eq!(s.model, m);
    }
    for r in StripRule::ALL {
        let json = format!(r#"{{"solver": {{"strip_rule": "{}"}}}}"#, r.name());
        assert_eq!(JobSpec::parse(&json).unwrap().solver.strip_rule, r);
    }
    for k in Scheme::ALL {
        let json = format!(r#"{{"solver": {{"scheme": "{}"}}}}"#, k.name());
        assert_eq!(JobSpec::parse(&json).unwrap().solver.scheme, k);
    }
    // And the lists are whole: each holds every name of the HTTP contract's enum, so a variant
    // left out of `ALL` (and so of the command line) fails here.
    let api: serde_yaml::Value = serde_yaml::from_str(include_str!("../api/openapi.yaml")).unwrap();
    let schemas = &api["components"]["schemas"];
    let solver = &schemas["JobSpec"]["properties"]["solver"]["properties"];
    let names = |v: &serde_yaml::Value| -> Vec<String> {
        let mut n: Vec<String> = v["enum"]
            .as_sequence()
            .expect("an enum")
            .iter()
            .map(|x| x.as_str().unwrap().to_string())
            .collect();
        n.sort();
        n
    };
    let sorted = |v: Vec<&str>| {
        let mut v: Vec<String> = v.into_iter().map(String::from).collect();
        v.sort();
        v
    };
    assert_eq!(
        names(&schemas["Model"]),
        sorted(Model::ALL.map(Model::name).to_vec())
    );
    assert_eq!(
        names(&solver["strip_rule"]),
        sorted(StripRule::ALL.map(StripRule::name).to_vec())
    );
    assert_eq!(
        names(&solver["scheme"]),
        sorted(Scheme::ALL.map(Scheme::name).to_vec())
    );
}

#[test]
fn a_range_error_says_the_range_with_its_unit_if_it_has_one() {
    let why = |json: &str| JobSpec::parse(json).expect_err("must be rejected").message;
    assert_eq!(
        why(r#"{"solver": {"damping": 2}}"#),
        "must be between 0 and 0.99, got 2"
    );
    assert_eq!(
        why(r#"{"fluid": {"temperature_k": 100}}"#),
        "must be between 250 and 450 K, got 100"
    );
}

#[test]
fn an_error_of_the_document_itself_reads_without_an_empty_field() {
    let e = JobSpec::parse("[]").expect_err("an array is not a spec");
    assert_eq!(e.field, "");
    assert_eq!(e.to_string(), "a job spec must be a JSON object");
    let e = JobSpec::parse(r#"{"solver": {"damping": 2}}"#).expect_err("out of range");
    assert_eq!(
        e.to_string(),
        "/solver/damping: must be between 0 and 0.99, got 2"
    );
}
