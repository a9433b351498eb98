//! The figures of the report, drawn as SVG with plotters (its SVG backend
//! needs no system fonts): the x-y paths against the reference, a panel per
//! configuration (the paper's Figures 4 and 5); x, y, z against time; the
//! four rotor speeds against time (Figures 6 and 7); the step responses
//! overlaid.
//!
//! Long series are thinned to at most [`MAX_POINTS`] points: min-max
//! buckets for time series (the envelope of a fast oscillation survives),
//! a stride for x-y paths. Data outside a panel's range (a diverged run) is
//! clamped to its border.

use plotters::prelude::*;

use crate::compare::result::Comparison;
use crate::report::paper::display_name;
use crate::state::{X, Y, Z};

/// Points per drawn series at most.
pub const MAX_POINTS: usize = 1200;

/// One figure: its file name in the results folder, caption and SVG text.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File name (`fig-*.svg`).
    pub file: String,
    /// Caption.
    pub caption: String,
    /// The SVG document.
    pub svg: String,
}

type Res<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// The colour of a configuration (fixed, so that figures agree).
pub fn color(config: &str) -> RGBColor {
    match config {
        "cnmpc-f" => RGBColor(31, 119, 180),
        "cnmpc-r" => RGBColor(255, 127, 14),
        "dnmpc" => RGBColor(44, 160, 44),
        "mpc-pid" => RGBColor(214, 39, 40),
        "pid" => RGBColor(148, 103, 189),
        _ => RGBColor(90, 90, 90),
    }
}

const ROTOR_COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
];

const FONT: &str = "sans-serif";

/// Length (px) of a legend entry's line sample.
const LEGEND_LINE: i32 = 20;

/// The legend entry of a series drawn in `style`: a short line of it
/// (for `.legend(..)`).
pub fn legend_line<S: Into<ShapeStyle>>(
    style: S,
) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    let style = style.into();
    move |(x, y)| PathElement::new(vec![(x, y), (x + LEGEND_LINE, y)], style)
}

/// Draws the legend of `chart`'s labelled series at `position`, in the one
/// style of every figure (translucent white, grey border, `font_size` px).
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    font_size: u32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FONT, font_size))
        .draw()
}

/// A label for a configuration's series, marking a diverged run.
fn label(cmp: &Comparison, config: &str, scenario: &str) -> String {
    let mut l = display_name(config);
    if cmp.plan.baseline.as_deref() == Some(config) {
        l.push_str(" (baseline)");
    }
    if let Some(r) = cmp.get(config, scenario) {
        if r.run.metrics.health.diverged {
            l.push_str(&format!(
                " DIVERGED at {:.2} s",
                r.run.metrics.simulated_time
            ));
        }
    }
    l
}

/// Min-max thinning of a time series to about `max` points.
pub fn thin_time(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max || max < 4 {
        return points.to_vec();
    }
    let buckets = max / 2;
    let size = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 1);
    for chunk in points.chunks(size) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    if let (Some(l), Some(o)) = (points.last(), out.last()) {
        if l != o {
            out.push(*l);
        }
    }
    out
}

/// Stride thinning of a path to at most `max` points (the last kept).
pub fn thin_path(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max || max < 2 {
        return points.to_vec();
    }
    let stride = points.len().div_ceil(max - 1);
    let mut out: Vec<(f64, f64)> = points.iter().step_by(stride).copied().collect();
    if out.last() != points.last() {
        out.push(*points.last().expect("non-empty"));
    }
    out
}

/// A padded range covering `values` (finite ones), at least `min_span` wide.
fn range(values: impl Iterator<Item = f64>, min_span: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let mid = 0.5 * (lo + hi);
    let span = (hi - lo).max(min_span);
    (mid - 0.55 * span, mid + 0.55 * span)
}

/// The range of the reference, widened to the data but by at most the
/// reference's span plus 2 m on each side (a diverged run is clamped).
fn robust_range(reference: &[f64], data: &[f64], min_span: f64) -> (f64, f64) {
    let (rlo, rhi) = range(reference.iter().copied(), min_span);
    let slack = (rhi - rlo) + 2.0;
    let (dlo, dhi) = range(data.iter().copied(), min_span);
    let lo = dlo.max(rlo - slack).min(rlo);
    let hi = dhi.min(rhi + slack).max(rhi);
    (lo, hi)
}

fn clamp(p: (f64, f64), x: (f64, f64), y: (f64, f64)) -> (f64, f64) {
    let f = |v: f64, r: (f64, f64)| {
        if v.is_finite() {
            v.clamp(r.0, r.1)
        } else {
            r.1
        }
    };
    (f(p.0, x), f(p.1, y))
}

fn grid(n: usize) -> (usize, usize) {
    let cols = n.clamp(1, 3);
    (n.div_ceil(cols).max(1), cols)
}

/// The x-y path of every configuration against the reference, a panel
/// each (the paper's Figures 4 and 5).
pub fn xy_paths(cmp: &Comparison, scenario: &str) -> Res<Figure> {
    let configs = &cmp.plan.configs;
    let (rows, cols) = grid(configs.len());
    let (pw, ph) = (400u32, 330u32);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (cols as u32 * pw, rows as u32 * ph + 30))
            .into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!("x-y path, {scenario} (reference dashed)"),
            (FONT, 20),
        )?;
        let panels = root.split_evenly((rows, cols));
        // one common range for all panels: the reference and every run
        let mut rx = Vec::new();
        let mut ry = Vec::new();
        let mut dx = Vec::new();
        let mut dy = Vec::new();
        for c in configs {
            if let Some(r) = cmp.get(c, scenario) {
                for row in &r.run.trace {
                    rx.push(row.reference.position[0]);
                    ry.push(row.reference.position[1]);
                    dx.push(row.state[X]);
                    dy.push(row.state[Y]);
                }
                // the start belongs to the flight as much as the reference
                if let Some(first) = r.run.trace.first() {
                    rx.push(first.state[X]);
                    ry.push(first.state[Y]);
                }
            }
        }
        let xr = robust_range(&rx, &dx, 1.0);
        let yr = robust_range(&ry, &dy, 1.0);
        for (area, c) in panels.iter().zip(configs) {
            let Some(r) = cmp.get(c, scenario) else {
                continue;
            };
            let mut chart = ChartBuilder::on(area)
                .caption(label(cmp, c, scenario), (FONT, 15))
                .margin(8)
                .x_label_area_size(32)
                .y_label_area_size(42)
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
            chart
                .configure_mesh()
                .x_desc("x (m)")
                .y_desc("y (m)")
                .x_labels(6)
                .y_labels(6)
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?;
            let reference: Vec<(f64, f64)> = r
                .run
                .trace
                .iter()
                .map(|row| {
                    clamp(
                        (row.reference.position[0], row.reference.position[1]),
                        xr,
                        yr,
                    )
                })
                .collect();
            chart.draw_series(DashedLineSeries::new(
                thin_path(&reference, MAX_POINTS),
                6,
                4,
                BLACK.stroke_width(1),
            ))?;
            let path: Vec<(f64, f64)> = r
                .run
                .trace
                .iter()
                .map(|row| clamp((row.state[X], row.state[Y]), xr, yr))
                .collect();
            chart.draw_series(LineSeries::new(
                thin_path(&path, MAX_POINTS),
                color(c).stroke_width(2),
            ))?;
        }
        root.present()?;
    }
    Ok(Figure {
        file: format!("fig-xy-{scenario}.svg"),
        caption: format!(
            "x-y path of each configuration in the {scenario} scenario (solid) against the reference (dashed); the paper's Figure {}.",
            if scenario == "infinity" { 4 } else { 5 }
        ),
        svg,
    })
}

/// x, y and z against time, every configuration overlaid, the reference
/// dashed.
pub fn xyz_time(cmp: &Comparison, scenario: &str) -> Res<Figure> {
    let configs = &cmp.plan.configs;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 830)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!("position against time, {scenario} (reference dashed)"),
            (FONT, 20),
        )?;
        let panels = root.split_evenly((3, 1));
        let duration = configs
            .iter()
            .filter_map(|c| cmp.get(c, scenario))
            .flat_map(|r| r.run.trace.last().map(|row| row.t + r.run.period))
            .fold(0.0, f64::max)
            .max(1e-3);
        for (axis, (area, name)) in panels.iter().zip(["x", "y", "z"]).enumerate() {
            let idx = [X, Y, Z][axis];
            let mut reference = Vec::new();
            let mut data = Vec::new();
            for c in configs {
                if let Some(r) = cmp.get(c, scenario) {
                    reference.extend(r.run.trace.iter().map(|row| row.reference.position[axis]));
                    reference.extend(r.run.trace.first().map(|row| row.state[idx]));
                    data.extend(r.run.trace.iter().map(|row| row.state[idx]));
                }
            }
            let yr = robust_range(&reference, &data, 0.5);
            let xr = (0.0, duration);
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(format!("{name} (m)"))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?;
            // the reference of the first run (the same for all)
            if let Some(r) = configs.iter().find_map(|c| cmp.get(c, scenario)) {
                let pts: Vec<(f64, f64)> = r
                    .run
                    .trace
                    .iter()
                    .map(|row| clamp((row.t, row.reference.position[axis]), xr, yr))
                    .collect();
                chart
                    .draw_series(DashedLineSeries::new(
                        thin_time(&pts, MAX_POINTS),
                        6,
                        4,
                        BLACK.stroke_width(1),
                    ))?
                    .label("reference")
                    .legend(legend_line(BLACK));
            }
            for c in configs {
                let Some(r) = cmp.get(c, scenario) else {
                    continue;
                };
                let pts: Vec<(f64, f64)> = r
                    .run
                    .trace
                    .iter()
                    .map(|row| clamp((row.t, row.state[idx]), xr, yr))
                    .collect();
                let col = color(c);
                chart
                    .draw_series(LineSeries::new(
                        thin_time(&pts, MAX_POINTS),
                        col.stroke_width(2),
                    ))?
                    .label(label(cmp, c, scenario))
                    .legend(legend_line(col.stroke_width(2)));
            }
            if axis == 0 {
                draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 13)?;
            }
        }
        root.present()?;
    }
    Ok(Figure {
        file: format!("fig-xyz-{scenario}.svg"),
        caption: format!(
            "x, y and z against time in the {scenario} scenario, every configuration overlaid, the reference dashed."
        ),
        svg,
    })
}

/// The four rotor speeds against time, a panel per configuration (the
/// paper's Figures 6 and 7), with `w_max` and the hover speed dotted.
pub fn rotor_speeds(cmp: &Comparison, scenario: &str) -> Res<Figure> {
    let configs = &cmp.plan.configs;
    let (rows, cols) = grid(configs.len());
    let (pw, ph) = (420u32, 300u32);
    let d = cmp.plan.settings.derived();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (cols as u32 * pw, rows as u32 * ph + 60))
            .into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!(
                "rotor speeds, {scenario} (w_max = {:.1} rad/s and hover {:.1} rad/s dotted)",
                d.w_max, d.hover_rotor_speed
            ),
            (FONT, 20),
        )?;
        let (legend_area, body) = root.split_vertically(24);
        for (i, c) in ROTOR_COLORS.iter().enumerate() {
            let x = 20 + 90 * i as i32;
            legend_area.draw(&PathElement::new(
                vec![(x, 12), (x + 24, 12)],
                c.stroke_width(2),
            ))?;
            legend_area.draw(&Text::new(
                format!("w{}", i + 1),
                (x + 30, 5),
                (FONT, 14).into_font(),
            ))?;
        }
        let panels = body.split_evenly((rows, cols));
        let yr = (0.0, d.w_max * 1.08);
        for (area, c) in panels.iter().zip(configs) {
            let Some(r) = cmp.get(c, scenario) else {
                continue;
            };
            let t_end = r
                .run
                .trace
                .last()
                .map(|row| row.t + r.run.period)
                .unwrap_or(1.0)
                .max(1e-3);
            let xr = (0.0, t_end);
            let mut chart = ChartBuilder::on(area)
                .caption(label(cmp, c, scenario), (FONT, 15))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(45)
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc("w (rad/s)")
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?;
            for level in [d.w_max, d.hover_rotor_speed] {
                chart.draw_series(DashedLineSeries::new(
                    vec![(0.0, level), (t_end, level)],
                    2,
                    3,
                    BLACK.stroke_width(1),
                ))?;
            }
            for (k, col) in ROTOR_COLORS.iter().enumerate() {
                let pts: Vec<(f64, f64)> = r
                    .run
                    .trace
                    .iter()
                    .map(|row| clamp((row.t, row.rotor_speeds[k]), xr, yr))
                    .collect();
                chart.draw_series(LineSeries::new(
                    thin_time(&pts, MAX_POINTS),
                    col.stroke_width(1),
                ))?;
            }
        }
        root.present()?;
    }
    Ok(Figure {
        file: format!("fig-rotors-{scenario}.svg"),
        caption: format!(
            "The four rotor speeds applied (after clipping) in the {scenario} scenario, a panel per configuration; the paper's Figure {}.",
            if scenario == "infinity" { 6 } else { 7 }
        ),
        svg,
    })
}

/// The step responses x(t) overlaid, with the 2 % band dotted.
pub fn step_responses(cmp: &Comparison) -> Res<Figure> {
    let configs = &cmp.plan.configs;
    let scenario = "step";
    let target = cmp.plan.settings.scenario.step.target[0];
    let start = cmp.plan.settings.scenario.step.start[0];
    let band = cmp.plan.settings.sim.settling_threshold * (target - start).abs();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!("step responses x(t), {start} m to {target} m (2 % band dotted)"),
            (FONT, 20),
        )?;
        let mut data = Vec::new();
        let mut duration: f64 = 1e-3;
        for c in configs {
            if let Some(r) = cmp.get(c, scenario) {
                data.extend(r.run.trace.iter().map(|row| row.state[X]));
                if let Some(l) = r.run.trace.last() {
                    duration = duration.max(l.t + r.run.period);
                }
            }
        }
        let yr = robust_range(&[start, target], &data, 0.5);
        let xr = (0.0, duration);
        let mut chart = ChartBuilder::on(&root)
            .margin(10)
            .x_label_area_size(32)
            .y_label_area_size(50)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc("x (m)")
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, target), (duration, target)],
                6,
                4,
                BLACK.stroke_width(1),
            ))?
            .label("reference")
            .legend(legend_line(BLACK));
        for level in [target - band, target + band] {
            chart.draw_series(DashedLineSeries::new(
                vec![(0.0, level), (duration, level)],
                2,
                3,
                RGBColor(150, 150, 150).stroke_width(1),
            ))?;
        }
        for c in configs {
            let Some(r) = cmp.get(c, scenario) else {
                continue;
            };
            let pts: Vec<(f64, f64)> = r
                .run
                .trace
                .iter()
                .map(|row| clamp((row.t, row.state[X]), xr, yr))
                .collect();
            let col = color(c);
            chart
                .draw_series(LineSeries::new(
                    thin_time(&pts, MAX_POINTS),
                    col.stroke_width(2),
                ))?
                .label(label(cmp, c, scenario))
                .legend(legend_line(col.stroke_width(2)));
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight, 13)?;
        root.present()?;
    }
    Ok(Figure {
        file: "fig-step.svg".into(),
        caption: "Step responses x(t) of every configuration (Table 3), the reference dashed and the 2 % settling band dotted.".into(),
        svg,
    })
}

/// Every figure of the report, in report order; a figure that cannot be
/// drawn is returned as an error message instead.
pub fn all(cmp: &Comparison) -> Vec<std::result::Result<Figure, String>> {
    let mut out = Vec::new();
    let mut push = |name: &str, r: Res<Figure>| {
        out.push(r.map_err(|e| format!("figure {name} could not be drawn: {e}")))
    };
    if cmp.plan.scenarios.iter().any(|s| s == "step") {
        push("step", step_responses(cmp));
    }
    for s in ["infinity", "rectangles"] {
        if cmp.plan.scenarios.iter().any(|x| x == s) {
            push(&format!("xy-{s}"), xy_paths(cmp, s));
            push(&format!("xyz-{s}"), xyz_time(cmp, s));
            push(&format!("rotors-{s}"), rotor_speeds(cmp, s));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_extremes_and_ends() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64, if i == 5_000 { 100.0 } else { (i % 7) as f64 }))
            .collect();
        let t = thin_time(&pts, 1000);
        assert!(t.len() <= 1002, "{}", t.len());
        assert!(t.iter().any(|p| p.1 == 100.0));
        assert_eq!(t.first(), pts.first());
        assert_eq!(t.last(), pts.last());
        let p = thin_path(&pts, 1000);
        assert!(p.len() <= 1001 && p.last() == pts.last());
    }
}
