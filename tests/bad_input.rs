//! Bad input, generated: the example specs mutated (fields deleted, types changed, unknown keys,
//! out-of-range, huge and NaN-like numbers, wrong enum strings, deep nesting, truncated text).
//! `JobSpec::parse` never panics and either accepts a valid spec or names the offending field;
//! the live server answers every such body on `/api/jobs` and `/api/sweeps`, and any query
//! string on `/api/predict`, with a documented 4xx (or 200/201/503 for valid ones), never 5xx.

mod service_support;

use claydem::dem::JobSpec;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use serde_json::{json, Value};
use service_support::*;

const EXAMPLES: [&str; 5] = [
    "{}",
    include_str!("../api/examples/dem-small.json"),
    include_str!("../api/examples/dem-reference.json"),
    include_str!("../api/examples/parallel-stack.json"),
    include_str!("../api/examples/theory-30pct.json"),
];

const WORDS: &[&str] = &[
    "dem",
    "theory",
    "magic",
    "random",
    "parallel",
    "walls",
    "periodic",
    "fire",
    "cundall",
    "adaptive",
    "constant_charge",
    "constant_potential",
    "NaN",
    "Infinity",
    "-inf",
    "1e400",
    "",
    "null",
    "mixture",
    "montmorillonite_fraction",
    "particles",
    "stages_kpa",
    "\u{0}",
    "é€😀",
];

/// A value of any JSON type, biased to the edges of the admissible ranges.
fn wild() -> impl Strategy<Value = Value> {
    let edge = prop::sample::select(vec![
        0.0,
        -0.0,
        -1.0,
        0.5,
        1.0,
        1.0000001,
        2.0,
        1e-300,
        1e300,
        -1e300,
        f64::MAX,
        f64::MIN,
        f64::MIN_POSITIVE,
        1e7,
        1e9,
        4294967296.0,
        1.5,
        1e-7,
        249.9,
        450.1,
    ]);
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        edge.prop_map(|f| json!(f)),
        any::<f64>().prop_map(|f| json!(f)),
        prop::sample::select(WORDS).prop_map(Value::from),
        "\\PC{0,12}".prop_map(Value::from),
        "x{190,210}".prop_map(Value::from),
        prop::collection::vec(-10.0f64..2000.0, 0..5).prop_map(|v| json!(v)),
        Just(json!([])),
        Just(json!({})),
        Just(json!({"nested": {"deeper": [1, {"x": null}]}})),
    ]
}

#[derive(Debug, Clone)]
enum Edit {
    Delete(usize),
    Replace(usize, Value),
    Unknown(usize, String, Value),
    Nest(usize, usize),
}

#[derive(Debug, Clone)]
enum TextEdit {
    None,
    Truncate(f64),
    /// Replace the n-th number literal with something JSON has no number for.
    Number(usize, &'static str),
    /// Replace the text from a fraction onward by deep nesting.
    Deep(f64, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<usize>().prop_map(Edit::Delete),
        (any::<usize>(), wild()).prop_map(|(i, v)| Edit::Replace(i, v)),
        (any::<usize>(), "[a-z_]{1,10}", wild()).prop_map(|(i, k, v)| Edit::Unknown(i, k, v)),
        (any::<usize>(), 1usize..40).prop_map(|(i, d)| Edit::Nest(i, d)),
    ]
}

fn text_edit() -> impl Strategy<Value = TextEdit> {
    let literal = prop::sample::select(vec![
        "1e400",
        "-1e400",
        "NaN",
        "Infinity",
        "-Infinity",
        "01",
        "1.",
        ".5",
        "0x10",
        "1e-400",
        "18446744073709551616",
        "-9223372036854775809",
        "+1",
        "1_000",
    ]);
    prop_oneof![
        4 => Just(TextEdit::None),
        1 => (0.0f64..1.0).prop_map(TextEdit::Truncate),
        2 => (any::<usize>(), literal).prop_map(|(i, l)| TextEdit::Number(i, l)),
        1 => (0.0f64..1.0, 100usize..300).prop_map(|(f, d)| TextEdit::Deep(f, d)),
    ]
}

/// Every JSON pointer of a document, the root first.
fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
    out.push(at.clone());
    match v {
        Value::Object(o) => o.iter().for_each(|(k, x)| {
            pointers(
                x,
                format!("{at}/{}", k.replace('~', "~0").replace('/', "~1")),
                out,
            )
        }),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| pointers(x, format!("{at}/{i}"), out)),
        _ => {}
    }
}

fn apply(doc: &mut Value, e: &Edit) {
    let mut all = Vec::new();
    pointers(doc, String::new(), &mut all);
    let pick = |i: usize| all[i % all.len()].clone();
    match e {
        Edit::Delete(i) => {
            let p = pick(*i);
            if let Some((parent, key)) = p.rsplit_once('/') {
                match doc.pointer_mut(parent) {
                    Some(Value::Object(o)) => {
                        o.remove(&key.replace("~1", "/").replace("~0", "~"));
                    }
                    Some(Value::Array(a)) => {
                        if let Ok(k) = key.parse::<usize>() {
                            a.remove(k);
                        }
                    }
                    _ => {}
                }
            }
        }
        Edit::Replace(i, v) => *doc.pointer_mut(&pick(*i)).unwrap() = v.clone(),
        Edit::Unknown(i, k, v) => {
            if let Some(Value::Object(o)) = doc.pointer_mut(&pick(*i)) {
                o.insert(k.clone(), v.clone());
            }
        }
        Edit::Nest(i, depth) => {
            let node = doc.pointer_mut(&pick(*i)).unwrap();
            for d in 0..*depth {
                *node = if d % 2 == 0 {
                    json!([node.take()])
                } else {
                    json!({ "x": node.take() })
                };
            }
        }
    }
}

fn apply_text(text: String, e: &TextEdit) -> String {
    let cut = |f: f64| {
        let mut at = (f * text.len() as f64) as usize;
        while !text.is_char_boundary(at) {
            at -= 1;
        }
        at
    };
    match e {
        TextEdit::None => text,
        TextEdit::Truncate(f) => text[..cut(*f)].to_string(),
        TextEdit::Deep(f, d) => format!("{}{}{}", &text[..cut(*f)], "[".repeat(*d), "]".repeat(*d)),
        TextEdit::Number(n, lit) => {
            let b = text.as_bytes();
            let starts: Vec<usize> = (0..b.len())
                .filter(|&i| {
                    (b[i].is_ascii_digit() || b[i] == b'-')
                        && (i == 0 || b"[:, ".contains(&b[i - 1]))
                })
                .collect();
            let Some(&s) = starts.get(n % starts.len().max(1)) else {
                return text;
            };
            let e = (s + 1..b.len())
                .find(|&i| !b"0123456789.eE+-".contains(&b[i]))
                .unwrap_or(b.len());
            format!("{}{lit}{}", &text[..s], &text[e..])
        }
    }
}

/// A mutated example spec as JSON text.
fn spec_text() -> impl Strategy<Value = String> {
    (
        prop::sample::select(EXAMPLES.to_vec()),
        prop::collection::vec(edit(), 0..4),
        text_edit(),
    )
        .prop_map(|(base, edits, t)| {
            let mut doc: Value = serde_json::from_str(base).unwrap();
            edits.iter().for_each(|e| apply(&mut doc, e));
            apply_text(doc.to_string(), &t)
        })
}

/// What the library says of a body: `Ok` for a valid spec, else the field it names. Checks
/// the properties every answer has (no panic, finite numbers, a named field).
fn judge(text: &str) -> Result<Result<JobSpec, String>, TestCaseError> {
    let doc = serde_json::from_str::<Value>(text);
    match JobSpec::parse(text) {
        Ok(spec) => {
            prop_assert_eq!(spec.validate(), Ok(()));
            let again = serde_json::to_value(&spec).unwrap();
            assert_finite(&again, "accepted spec");
            prop_assert_eq!(JobSpec::from_value(again), Ok(spec.clone()));
            Ok(Ok(spec))
        }
        Err(e) => {
            prop_assert!(!e.message.trim().is_empty(), "{e:?}");
            match &doc {
                Ok(Value::Object(o)) => {
                    let first = e.field.split('/').nth(1).unwrap_or("");
                    let first = first.replace("~1", "/").replace("~0", "~");
                    prop_assert!(
                        e.field.starts_with('/') && o.contains_key(&first),
                        "{e:?} does not name a field of {text}"
                    );
                }
                _ => prop_assert_eq!(&e.field, "", "{:?}", e),
            }
            Ok(Err(e.field))
        }
    }
}

/// Statuses seen by a server property; each must have met accepted and rejected bodies.
#[derive(Default)]
struct Tally(std::cell::RefCell<std::collections::BTreeMap<u16, u32>>);

impl Tally {
    fn add(&self, status: u16) {
        *self.0.borrow_mut().entry(status).or_default() += 1;
    }

    fn check(&self, what: &str, accepted: &[u16], rejected: &[u16]) {
        let seen = self.0.borrow();
        eprintln!("{what}: statuses {seen:?}");
        let any = |codes: &[u16]| codes.iter().any(|c| seen.contains_key(c));
        assert!(any(accepted) && any(rejected), "{what}: {seen:?}");
    }
}

fn runner(cases: u32) -> TestRunner {
    TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    })
}

#[test]
fn the_library_accepts_a_valid_spec_or_names_the_field() {
    let valid = std::cell::Cell::new(0);
    runner(3000)
        .run(&spec_text(), |text| {
            valid.set(valid.get() + judge(&text)?.is_ok() as u32);
            Ok(())
        })
        .unwrap();
    let valid = valid.get();
    // The generator is not all garbage: some specs survive their mutations.
    assert!(valid > 100, "only {valid} valid specs generated");
}

fn server() -> (tokio::runtime::Runtime, TestServer) {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let t = rt.block_on(TestServer::start(|c| {
        c.runner = slow_runner();
        c.workers = 1;
    }));
    (rt, t)
}

fn post(rt: &tokio::runtime::Runtime, t: &TestServer, path: &str, text: &str) -> Resp {
    let body = Some(("application/json", text.as_bytes().to_vec()));
    rt.block_on(t.call_raw("POST", path, &[], body, &[]))
}

#[test]
fn the_server_answers_mutated_job_specs_with_4xx_naming_the_field() {
    let (rt, mut t) = server();
    let tally = Tally::default();
    runner(300)
        .run(&spec_text(), |text| {
            let r = post(&rt, &t, "/api/jobs", &text);
            tally.add(r.status);
            let doc = serde_json::from_str::<Value>(&text).ok();
            let in_contract = doc.as_ref().is_some_and(|d| is_valid(&t.doc, "JobSpec", d));
            match judge(&text)? {
                // Over a server limit, a derived default out of range in the canonical form,
                // or outside the contract (a section given as an array, read by position).
                Ok(spec) if r.status == 422 => prop_assert!(
                    r.json["limit"].is_string()
                        || spec.canonical().validate().err().map(|e| e.field)
                            == r.json["field"].as_str().map(String::from)
                        || !in_contract,
                    "{r:?}"
                ),
                Ok(_) => {
                    prop_assert!([200, 201, 503].contains(&r.status), "{r:?}");
                    prop_assert!(in_contract, "accepted outside the contract: {text}");
                }
                Err(_) if serde_json::from_str::<Value>(&text).is_err() => {
                    prop_assert_eq!(r.status, 400, "{:?}", r)
                }
                Err(field) => {
                    prop_assert_eq!(r.status, 422, "{:?}", r);
                    prop_assert_eq!(r.json["field"].as_str(), Some(field.as_str()));
                }
            }
            Ok(())
        })
        .unwrap();
    tally.check("POST /api/jobs", &[200, 201, 503], &[400, 422]);
    rt.block_on(t.stop());
}

fn sweep_text() -> impl Strategy<Value = String> {
    let fractions = prop_oneof![
        4 => prop::collection::vec(0.0f64..=1.0, 0..4).prop_map(|v| json!(v)),
        1 => prop::collection::vec(wild(), 0..4).prop_map(Value::from),
        1 => wild(),
    ];
    let seeds = prop_oneof![4 => (1u64..4).prop_map(Value::from), 1 => wild()];
    let base = prop_oneof![
        prop::sample::select(EXAMPLES.to_vec()).prop_map(String::from),
        spec_text(),
    ];
    (base, fractions, seeds, prop::collection::vec(edit(), 0..2)).prop_map(|(base, f, s, edits)| {
        let base = serde_json::from_str::<Value>(&base).unwrap_or_else(|_| json!(base));
        let mut doc = json!({"base": base, "montmorillonite_fractions": f, "seeds": s});
        edits.iter().for_each(|e| apply(&mut doc, e));
        doc.to_string()
    })
}

#[test]
fn the_server_answers_mutated_sweeps_with_4xx_naming_the_field() {
    let (rt, mut t) = server();
    let tally = Tally::default();
    runner(200)
        .run(&sweep_text(), |text| {
            let r = post(&rt, &t, "/api/sweeps", &text);
            tally.add(r.status);
            // Edits can nest a body deeper than a JSON parser's recursion limit (128): that
            // body is malformed to the server as to serde_json here, a 400.
            let Ok(doc) = serde_json::from_str::<Value>(&text) else {
                prop_assert_eq!(r.status, 400, "{:?}", r);
                return Ok(());
            };
            prop_assert!([201, 422, 503].contains(&r.status), "{r:?}");
            if let (422, Value::Object(o)) = (r.status, &doc) {
                let field = r.json["field"].as_str().unwrap_or("");
                let first = field.split('/').nth(1).unwrap_or("");
                prop_assert!(
                    o.contains_key(first) || field == "/montmorillonite_fractions",
                    "{field:?} is not a field of {text}"
                );
            }
            Ok(())
        })
        .unwrap();
    tally.check("POST /api/sweeps", &[201, 503], &[422]);
    rt.block_on(t.stop());
}

/// `application/x-www-form-urlencoded` escaping of every byte but unreserved ones.
fn escape(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'a'..=b'z' | b'A'..=b'Z' | b'0'..=b'9' | b'-' | b'.' | b'_' | b'~' => {
                (b as char).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

fn query() -> impl Strategy<Value = (Vec<(String, String)>, String)> {
    let key = prop_oneof![
        prop::sample::select(vec![
            "montmorillonite_fraction",
            "concentration_mol_per_l",
            "valence",
            "temperature_k",
            "relative_permittivity",
            "boundary_condition",
            "particles",
            "fabric",
            "refine",
            "seeds",
            "solver.max_steps_per_stage",
            "sample.seed",
            "loading.stages_kpa",
            "minerals.kaolinite.length_nm",
            "model",
            "name",
            "",
            ".",
            "a..b",
            "mixture",
            "mixture.montmorillonite_fraction.x",
            "fluid",
            "solver.threads",
            "van_der_waals",
        ])
        .prop_map(String::from),
        "[a-z._]{0,16}",
    ];
    let value = prop_oneof![
        3 => (0.0f64..1.0).prop_map(|f| f.to_string()),
        1 => wild().prop_map(|v| v.as_str().map_or(v.to_string(), String::from)),
        1 => prop::sample::select(vec!["true", "false", "-0", "1e400", "nan", "inf", "2", "0"])
            .prop_map(String::from),
    ];
    // Raw fragments and the key each decodes to.
    let raw = prop::sample::select(vec![
        ("", None),
        ("", None),
        ("", None),
        ("", None),
        ("&&=&", Some("")),
        ("%", Some("%")),
        ("%zz=1", Some("%zz")),
        ("a=b=c", Some("a")),
        ("%FF=%FE", Some("\u{FFFD}")),
    ]);
    (
        prop::collection::vec((key, value), 0..3),
        any::<bool>(),
        raw,
    )
        .prop_map(|(mut pairs, with_fraction, (raw, raw_key))| {
            if with_fraction {
                pairs.insert(0, ("montmorillonite_fraction".into(), "0.4".into()));
            }
            let mut q: Vec<String> = pairs
                .iter()
                .map(|(k, v)| format!("{}={}", escape(k), escape(v)))
                .collect();
            q.push(raw.to_string());
            if let Some(k) = raw_key {
                pairs.push((k.to_string(), String::new()));
            }
            (pairs, q.join("&"))
        })
}

#[test]
fn the_server_answers_random_predict_queries_with_200_or_422_naming_the_parameter() {
    let (rt, mut t) = server();
    let tally = Tally::default();
    runner(300)
        .run(&query(), |(pairs, q)| {
            let r = rt.block_on(t.get(&format!("/api/predict?{q}"), &[]));
            tally.add(r.status);
            prop_assert!([200, 422, 503].contains(&r.status), "{q}: {r:?}");
            if r.status == 422 {
                let field = r.json["field"].as_str().unwrap_or("<none>").to_string();
                prop_assert!(
                    pairs.iter().any(|(k, _)| *k == field) || field == "montmorillonite_fraction",
                    "{q}: field {field:?} is not a parameter"
                );
            }
            Ok(())
        })
        .unwrap();
    tally.check("GET /api/predict", &[200], &[422]);
    rt.block_on(t.stop());
}

#[test]
fn a_derived_value_out_of_range_is_refused_naming_the_field_and_a_bound_is_accepted() {
    let (rt, mut t) = server();
    // Eq. 5 thickness 2000/(S·Gs) = 2000/(0.001·2.6) nm, far above 1000 nm.
    let spec =
        json!({"model": "theory", "minerals": {"kaolinite": {"specific_surface_m2_per_g": 0.001}}});
    let r = post(&rt, &t, "/api/jobs", &spec.to_string());
    assert_eq!(r.status, 422, "{r:?}");
    assert_eq!(r.json["field"], "/minerals/kaolinite/thickness_nm", "{r:?}");
    // 1000 nm exactly, the documented maximum, survives the canonical form's unit round trip.
    let spec = json!({"model": "theory", "minerals": {"montmorillonite": {"thickness_nm": 1000}}});
    let r = post(&rt, &t, "/api/jobs", &spec.to_string());
    assert_eq!(r.status, 201, "{r:?}");
    rt.block_on(t.stop());
}

#[test]
fn a_vanishing_surface_charge_is_computed_not_a_5xx() {
    let (rt, mut t) = server();
    // A vanishing CEC: valid (positive). It once panicked the theory model at 50 %.
    let minerals = json!({"kaolinite": {"cec_meq_per_100g": 5e-324}});
    let base = json!({"model": "theory", "minerals": minerals});
    let sweep = json!({"base": base, "montmorillonite_fractions": [0.5]}).to_string();
    let r = post(&rt, &t, "/api/sweeps", &sweep);
    assert_eq!(r.status, 201, "{r:?}");
    for index in ["cc", "cs"] {
        let v = &r.json["table"][0]["theory"][index];
        assert!(v.as_f64().is_some_and(f64::is_finite), "{index}: {r:?}");
    }
    let q = "montmorillonite_fraction=0.5&minerals.kaolinite.cec_meq_per_100g=5e-324";
    let r = rt.block_on(t.get(&format!("/api/predict?{q}"), &[]));
    assert_eq!(
        (r.status, &r.json["source"]),
        (200, &json!("theory")),
        "{r:?}"
    );
    let r = post(&rt, &t, "/api/jobs", &base.to_string());
    let id = r.json["id"].as_str().unwrap().to_string();
    rt.block_on(t.wait_status(&id, "succeeded"));
    rt.block_on(t.stop());
}
