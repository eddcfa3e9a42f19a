//! The speed-error report's SVG: relative Cc error against wall time, one labelled point per
//! rung, drawn with plotters.

use std::path::Path;

use super::{errors, Outcome};

/// The log-log SVG of relative Cc error against wall time, one labelled point per rung; the
/// seed spread (σ_Cc/|Cc_ref|) as a horizontal line when it is defined.
pub fn plot(
    outcomes: &[Outcome],
    reference: &Outcome,
    floor: Option<f64>,
    path: &Path,
) -> Result<(), String> {
    use plotters::prelude::*;
    // (wall s, error, label): the label is the rung's table number; rungs with the same Cc share
    // one label at the first of them ("2,7,8"), since their points coincide in error.
    let mut pts: Vec<(f64, f64, String)> = Vec::new();
    let mut key: Vec<String> = Vec::new();
    let mut first_of: Vec<(f64, usize)> = Vec::new();
    let mut hidden: Vec<String> = Vec::new();
    for (i, o) in outcomes.iter().enumerate() {
        let e = errors(o, reference).cc_rel.unwrap_or(0.0);
        if !(e > 0.0 && o.wall_s > 0.0 && o.wall_s.is_finite()) {
            hidden.push(format!("{}: {}", i + 1, o.name));
            continue;
        }
        key.push(format!("{}: {}", i + 1, o.name));
        let cc = o.cc.unwrap_or(f64::NAN);
        match first_of.iter().find(|(c, _)| *c == cc) {
            Some(&(_, j)) => {
                pts[j].2.push_str(&format!(",{}", i + 1));
                pts.push((o.wall_s, e, String::new()));
            }
            None => {
                first_of.push((cc, pts.len()));
                pts.push((o.wall_s, e, (i + 1).to_string()));
            }
        }
    }
    let span = |v: &mut dyn Iterator<Item = f64>, lo: f64, hi: f64| {
        let (a, b) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        if a.is_finite() && b.is_finite() {
            (a / 3.0, b * 3.0)
        } else {
            (lo, hi)
        }
    };
    let (x0, x1) = span(&mut pts.iter().map(|p| p.0), 1e-3, 1e3);
    let (y0, y1) = span(
        &mut pts.iter().map(|p| p.1).chain(floor.filter(|f| *f > 0.0)),
        1e-3,
        1.0,
    );
    let err = |e: &dyn std::fmt::Display| format!("plot {}: {e}", path.display());
    let root = SVGBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (left, right) = root.split_horizontally(680);
    let mut chart = ChartBuilder::on(&left)
        .caption(
            "relative Cc error against wall time (log-log)",
            ("sans-serif", 20),
        )
        .margin(20)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("wall time, s")
        .y_desc("|Cc − Cc_ref| / Cc_ref")
        .x_label_formatter(&|x| format!("{x:.0e}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()
        .map_err(|e| err(&e))?;
    if let Some(f) = floor.filter(|f| *f > 0.0 && f.is_finite()) {
        chart
            .draw_series(LineSeries::new([(x0, f), (x1, f)], BLUE.stroke_width(1)))
            .map_err(|e| err(&e))?;
        chart
            .draw_series([Text::new(
                "seed spread σ(Cc)/Cc_ref",
                (x0 * 1.2, f * 1.15),
                ("sans-serif", 13).into_font().color(&BLUE),
            )])
            .map_err(|e| err(&e))?;
    }
    chart
        .draw_series(pts.iter().map(|(x, y, label)| {
            EmptyElement::at((*x, *y))
                + Circle::new((0, 0), 4, RED.filled())
                + Text::new(label.clone(), (6, -14), ("sans-serif", 13).into_font())
        }))
        .map_err(|e| err(&e))?;
    let mut lines = vec!["rungs (numbers of the table)".to_string()];
    lines.extend(key.iter().flat_map(|l| wrap(l, KEY_WIDTH)));
    lines.push(String::new());
    lines.push("not shown (Cc error 0 or undefined):".to_string());
    lines.extend(hidden.iter().flat_map(|l| wrap(l, KEY_WIDTH)));
    for (i, line) in lines.iter().enumerate() {
        right
            .draw(&Text::new(
                line.clone(),
                (0, 40 + 18 * i as i32),
                ("sans-serif", 12).into_font(),
            ))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Characters of the plot's key that fit its 320-pixel column at 12-pixel sans-serif.
pub(super) const KEY_WIDTH: usize = 50;

/// Indent of a wrapped key line: two no-break spaces, which SVG text does not collapse.
pub(super) const INDENT: &str = "\u{a0}\u{a0}";

/// `text` broken at spaces into lines of at most `width` characters (a longer word keeps a
/// line of its own); lines after the first are indented by [`INDENT`].
pub(super) fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split(' ') {
        match lines.last_mut() {
            Some(line) if line.chars().count() + 1 + word.chars().count() <= width => {
                line.push(' ');
                line.push_str(word);
            }
            Some(_) => lines.push(format!("{INDENT}{word}")),
            None => lines.push(word.to_string()),
        }
    }
    lines
}
