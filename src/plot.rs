//! The sweep's plots, as hand-written SVG (no fonts measured, no randomness:
//! the same rows give the same bytes). Up to three panels, stacked, each drawn
//! only when the sweep varies its x axis: issue utilization against contexts
//! with the latency-hiding prediction min(1, N·(C+1)/(C+1+L)) beside the
//! measured points; SIMD efficiency against the measured fraction of lanes
//! that take the branch (`--divergence`); cycles per fragment against lanes.

use crate::sweep::PARAM_COLUMNS;
use std::fmt::Write;

const WIDTH: f64 = 760.0;
const HEIGHT: f64 = 380.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 520.0;
const TOP: f64 = 56.0;
const BOTTOM: f64 = 326.0;
const PALETTE: [&str; 10] =
    ["#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#b07aa1", "#edc948", "#ff9da7", "#9c755f", "#bab0ac"];
const MAX_LEGEND: usize = 14;

struct Series {
    label: String,
    points: Vec<(f64, f64)>,
    /// A curve drawn dashed beside the points (the prediction).
    curve: Vec<(f64, f64)>,
}

struct Panel {
    title: String,
    note: String,
    x_label: String,
    y_label: String,
    x_log2: bool,
    x_range: (f64, f64),
    y_range: (f64, f64),
    /// Tick positions on x (data values).
    x_ticks: Vec<f64>,
    series: Vec<Series>,
    dashed_key: Option<String>,
}

struct Rows<'a> {
    header: &'a [String],
    rows: &'a [Vec<String>],
}

impl Rows<'_> {
    fn col(&self, name: &str) -> Result<usize, String> {
        self.header.iter().position(|h| h == name).ok_or_else(|| format!("the rows have no column '{name}'"))
    }
    fn num(&self, row: &[String], name: &str) -> Option<f64> {
        let c = self.col(name).ok()?;
        row[c].parse::<f64>().ok().filter(|v| v.is_finite())
    }
    fn text<'r>(&self, row: &'r [String], name: &str) -> &'r str {
        self.col(name).map_or("", |c| row[c].as_str())
    }
    /// Distinct values of a column, in order of appearance.
    fn distinct(&self, name: &str, rows: &[&Vec<String>]) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for r in rows {
            let v = self.text(r, name).to_string();
            if !out.contains(&v) {
                out.push(v);
            }
        }
        out
    }
    /// Groups rows by the values of `key` columns, in order of first appearance; labels name the
    /// key columns that vary.
    fn group<'r>(&self, rows: &[&'r Vec<String>], key: &[&str]) -> Vec<(String, Vec<&'r Vec<String>>)> {
        let varying: Vec<&str> = key.iter().copied().filter(|k| self.distinct(k, rows).len() > 1).collect();
        type Group<'g> = (Vec<String>, String, Vec<&'g Vec<String>>);
        let mut groups: Vec<Group> = Vec::new();
        for &r in rows {
            let k: Vec<String> = key.iter().map(|c| self.text(r, c).to_string()).collect();
            match groups.iter_mut().find(|g| g.0 == k) {
                Some(g) => g.2.push(r),
                None => {
                    let label: Vec<String> =
                        varying.iter().map(|c| format!("{}={}", short(c), self.text(r, c))).collect();
                    groups.push((k, label.join(", "), vec![r]));
                }
            }
        }
        groups.into_iter().map(|(_, l, r)| (if l.is_empty() { "measured".to_string() } else { l }, r)).collect()
    }
}

fn short(column: &str) -> &str {
    match column {
        "tex_latency" => "L",
        "lanes" => "W",
        "contexts" => "N",
        "tex_rate" => "rate",
        other => other,
    }
}

/// The parameter columns other than `x`.
fn key_without(x: &str) -> Vec<&'static str> {
    PARAM_COLUMNS.iter().copied().filter(|c| *c != x).collect()
}

fn inputs(r: &Rows, rows: &[&Vec<String>]) -> String {
    r.distinct("input", rows).join(", ")
}

fn utilization_panel(r: &Rows) -> Option<Panel> {
    let rows: Vec<&Vec<String>> = r
        .rows
        .iter()
        .filter(|row| r.num(row, "issue_utilization").is_some() && r.num(row, "contexts").is_some())
        .collect();
    if r.distinct("contexts", &rows).len() < 2 {
        return None;
    }
    let mut series = Vec::new();
    let mut cs = Vec::new();
    for (label, group) in r.group(&rows, &key_without("contexts")) {
        let mut points: Vec<(f64, f64)> = group
            .iter()
            .map(|row| (r.num(row, "contexts").unwrap_or(0.0), r.num(row, "issue_utilization").unwrap_or(0.0)))
            .collect();
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        let first = group[0];
        let (x0, x1) = (points[0].0, points[points.len() - 1].0);
        let fit = match (r.num(first, "register_file"), r.num(first, "registers_per_context")) {
            (Some(f), Some(p)) if p > 0.0 => (f / p).floor(),
            _ => f64::INFINITY,
        };
        let latency = r.num(first, "tex_latency").unwrap_or(0.0);
        let curve = match r.num(first, "alu_per_sample") {
            Some(c) => {
                if !cs.contains(&c) {
                    cs.push(c);
                }
                (0..=200)
                    .map(|k| {
                        let x = x0 + (x1 - x0) * k as f64 / 200.0;
                        let n = x.min(fit);
                        (x, (n * (c + 1.0) / (c + 1.0 + latency)).min(1.0))
                    })
                    .collect()
            }
            None => vec![(x0, 1.0), (x1, 1.0)],
        };
        series.push(Series { label, points, curve });
    }
    let xs: Vec<f64> = rows.iter().filter_map(|row| r.num(row, "contexts")).collect();
    let (lo, hi) = (xs.iter().cloned().fold(f64::INFINITY, f64::min), xs.iter().cloned().fold(0.0, f64::max));
    let c_text = match cs.as_slice() {
        [c] => format!("C = {} (other instructions per sample)", trim(*c)),
        _ => "C from each series' counts".to_string(),
    };
    Some(Panel {
        title: format!("Issue utilization against contexts: {}", inputs(r, &rows)),
        note: format!(
            "points: measured ({}); dashed: min(1, N·(C+1)/(C+1+L)), {c_text}",
            r.distinct("mode", &rows).join(", ")
        ),
        x_label: "contexts N".into(),
        y_label: "issue utilization".into(),
        x_log2: false,
        x_range: (lo, hi),
        y_range: (0.0, 1.0),
        x_ticks: nice_ticks(lo, hi, 8),
        series,
        dashed_key: Some("prediction".into()),
    })
}

fn simd_panel(r: &Rows) -> Option<Panel> {
    let rows: Vec<&Vec<String>> = r
        .rows
        .iter()
        .filter(|row| r.num(row, "taken_fraction").is_some() && r.num(row, "simd_efficiency").is_some())
        .collect();
    if r.distinct("divergence", &rows).len() < 2 {
        return None;
    }
    let key = ["input", "batch", "lanes", "filter", "precision", "divergence_input", "divergence_seed", "max_issues"];
    let mut series = Vec::new();
    for (label, group) in r.group(&rows, &key) {
        let mut points: Vec<(f64, f64)> = Vec::new();
        for row in group {
            let p = (r.num(row, "taken_fraction").unwrap_or(0.0), r.num(row, "simd_efficiency").unwrap_or(0.0));
            if !points.contains(&p) {
                points.push(p);
            }
        }
        points.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        series.push(Series { label, points, curve: Vec::new() });
    }
    Some(Panel {
        title: format!("SIMD efficiency against divergence: {}", inputs(r, &rows)),
        note: "x: the measured fraction of fragments whose --divergence-input is 1 (the branch taken)".into(),
        x_label: "fraction of lanes taking the branch".into(),
        y_label: "SIMD efficiency".into(),
        x_log2: false,
        x_range: (0.0, 1.0),
        y_range: (0.0, 1.0),
        x_ticks: nice_ticks(0.0, 1.0, 6),
        series,
        dashed_key: None,
    })
}

fn lanes_panel(r: &Rows) -> Option<Panel> {
    let rows: Vec<&Vec<String>> = r
        .rows
        .iter()
        .filter(|row| r.num(row, "cycles_per_fragment").is_some() && r.num(row, "lanes").is_some_and(|w| w > 0.0))
        .collect();
    let lanes = r.distinct("lanes", &rows);
    if lanes.len() < 2 {
        return None;
    }
    let mut series = Vec::new();
    let mut top: f64 = 0.0;
    for (label, group) in r.group(&rows, &key_without("lanes")) {
        let mut points: Vec<(f64, f64)> = group
            .iter()
            .map(|row| (r.num(row, "lanes").unwrap_or(8.0), r.num(row, "cycles_per_fragment").unwrap_or(0.0)))
            .collect();
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        top = points.iter().map(|p| p.1).fold(top, f64::max);
        series.push(Series { label, points, curve: Vec::new() });
    }
    let mut ticks: Vec<f64> = lanes.iter().filter_map(|w| w.parse::<f64>().ok()).collect();
    ticks.sort_by(|a, b| a.total_cmp(b));
    let y_top = nice_ticks(0.0, top.max(1e-9), 6).last().copied().unwrap_or(1.0).max(top);
    Some(Panel {
        title: format!("Cycles per fragment against lanes: {}", inputs(r, &rows)),
        note: format!("cycles ({}) / fragments; x on a log2 scale", r.distinct("mode", &rows).join(", ")),
        x_label: "lanes W".into(),
        y_label: "cycles per fragment".into(),
        x_log2: true,
        x_range: (ticks[0], ticks[ticks.len() - 1]),
        y_range: (0.0, y_top),
        x_ticks: ticks,
        series,
        dashed_key: None,
    })
}

/// A number for a label: at most 4 decimals, no trailing zeros.
fn trim(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// Ticks at 1, 2 or 5 × 10^k steps covering [lo, hi].
fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / target as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + step * 1e-9 {
        out.push((t / step).round() * step);
        t += step;
    }
    out
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn draw(svg: &mut String, p: &Panel, y0: f64) {
    let (x_lo, x_hi) = p.x_range;
    let fx = |x: f64| -> f64 {
        let (a, b, v) = if p.x_log2 { (x_lo.log2(), x_hi.log2(), x.log2()) } else { (x_lo, x_hi, x) };
        if b > a {
            LEFT + (v - a) / (b - a) * (RIGHT - LEFT)
        } else {
            (LEFT + RIGHT) / 2.0
        }
    };
    let (y_lo, y_hi) = p.y_range;
    let fy = |y: f64| -> f64 { y0 + BOTTOM - (y - y_lo) / (y_hi - y_lo).max(1e-12) * (BOTTOM - TOP) };
    let _ = writeln!(
        svg,
        r#"<text x="{LEFT}" y="{:.1}" font-size="15" font-weight="bold">{}</text>"#,
        y0 + 22.0,
        esc(&p.title)
    );
    let _ =
        writeln!(svg, r##"<text x="{LEFT}" y="{:.1}" font-size="11" fill="#555">{}</text>"##, y0 + 40.0, esc(&p.note));
    // Grid and ticks.
    for &t in &nice_ticks(y_lo, y_hi, 5) {
        let y = fy(t);
        let _ = writeln!(svg, r##"<line x1="{LEFT}" y1="{y:.1}" x2="{RIGHT}" y2="{y:.1}" stroke="#e3e3e3"/>"##);
        let _ = writeln!(
            svg,
            r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="end">{}</text>"#,
            LEFT - 6.0,
            y + 4.0,
            trim(t)
        );
    }
    for &t in &p.x_ticks {
        let x = fx(t);
        let _ = writeln!(
            svg,
            r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#e3e3e3"/>"##,
            y0 + TOP,
            y0 + BOTTOM
        );
        let _ = writeln!(
            svg,
            r#"<text x="{x:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"#,
            y0 + BOTTOM + 16.0,
            trim(t)
        );
    }
    let _ = writeln!(
        svg,
        r##"<rect x="{LEFT}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#333"/>"##,
        y0 + TOP,
        RIGHT - LEFT,
        BOTTOM - TOP
    );
    let _ = writeln!(
        svg,
        r#"<text x="{:.1}" y="{:.1}" font-size="12" text-anchor="middle">{}</text>"#,
        (LEFT + RIGHT) / 2.0,
        y0 + BOTTOM + 36.0,
        esc(&p.x_label)
    );
    let (lx, ly) = (18.0, y0 + (TOP + BOTTOM) / 2.0);
    let _ = writeln!(
        svg,
        r#"<text x="{lx}" y="{ly:.1}" font-size="12" text-anchor="middle" transform="rotate(-90 {lx} {ly:.1})">{}</text>"#,
        esc(&p.y_label)
    );
    // Series.
    let path = |pts: &[(f64, f64)]| -> String {
        pts.iter().map(|&(x, y)| format!("{:.1},{:.1}", fx(x), fy(y))).collect::<Vec<_>>().join(" ")
    };
    for (i, s) in p.series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        if s.curve.len() > 1 {
            let _ = writeln!(
                svg,
                r#"<polyline points="{}" fill="none" stroke="{color}" stroke-width="1.5" stroke-dasharray="6 4"/>"#,
                path(&s.curve)
            );
        }
        if s.points.len() > 1 {
            let _ = writeln!(
                svg,
                r#"<polyline points="{}" fill="none" stroke="{color}" stroke-width="1" stroke-opacity="0.6"/>"#,
                path(&s.points)
            );
        }
        for &(x, y) in &s.points {
            let _ = writeln!(svg, r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="{color}"/>"#, fx(x), fy(y));
        }
    }
    // Legend.
    let lx = RIGHT + 16.0;
    let mut y = y0 + TOP + 6.0;
    for (i, s) in p.series.iter().enumerate().take(MAX_LEGEND) {
        let color = PALETTE[i % PALETTE.len()];
        let _ = writeln!(svg, r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="{color}"/>"#, lx + 8.0, y);
        let _ =
            writeln!(svg, r#"<text x="{:.1}" y="{:.1}" font-size="11">{}</text>"#, lx + 20.0, y + 4.0, esc(&s.label));
        y += 17.0;
    }
    if p.series.len() > MAX_LEGEND {
        let _ = writeln!(
            svg,
            r#"<text x="{:.1}" y="{:.1}" font-size="11">and {} more (colours repeat)</text>"#,
            lx + 20.0,
            y + 4.0,
            p.series.len() - MAX_LEGEND
        );
        y += 17.0;
    }
    if let Some(k) = &p.dashed_key {
        y += 6.0;
        let _ = writeln!(
            svg,
            r##"<line x1="{lx:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#333" stroke-width="1.5" stroke-dasharray="6 4"/>"##,
            lx + 16.0
        );
        let _ = writeln!(svg, r#"<text x="{:.1}" y="{:.1}" font-size="11">{}</text>"#, lx + 20.0, y + 4.0, esc(k));
    }
}

/// The plots of a sweep's rows (its CSV header and rows), one panel per varied x axis.
pub fn sweep_svg(header: &[String], rows: &[Vec<String>]) -> Result<String, String> {
    let r = Rows { header, rows };
    for c in ["contexts", "lanes", "divergence", "issue_utilization", "simd_efficiency", "cycles_per_fragment"] {
        r.col(c)?;
    }
    let panels: Vec<Panel> = [utilization_panel(&r), simd_panel(&r), lanes_panel(&r)].into_iter().flatten().collect();
    if panels.is_empty() {
        return Err("--plot: nothing to draw: the plots need two values or more of --contexts (with cycle figures), \
                    --divergence, or --lanes (with cycle figures)"
            .into());
    }
    let height = HEIGHT * panels.len() as f64;
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" viewBox="0 0 {WIDTH} {height}" font-family="sans-serif">"#
    );
    let _ = writeln!(svg, r#"<rect width="{WIDTH}" height="{height}" fill="white"/>"#);
    for (i, p) in panels.iter().enumerate() {
        draw(&mut svg, p, i as f64 * HEIGHT);
    }
    svg.push_str("</svg>\n");
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_numbers_covering_the_range() {
        assert_eq!(nice_ticks(1.0, 16.0, 8), vec![2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0]);
        let t: Vec<String> = nice_ticks(0.0, 1.0, 5).into_iter().map(trim).collect();
        assert_eq!(t, ["0", "0.2", "0.4", "0.6", "0.8", "1"]);
        assert_eq!(trim(0.5), "0.5");
        assert_eq!(trim(2.0), "2");
    }
}
