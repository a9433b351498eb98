//! The campaign's figures (SVG, plotters, as the report's): the RMSE
//! distribution of each configuration, the success rate against the wind
//! speed and against the mass error, and the worst runs' x-y paths, which
//! are re-flown from their draws (a run is a function of its key).

use plotters::prelude::*;
use rayon::prelude::*;

use super::runs::{fly, Plan};
use super::store::Record;
use crate::report::figures::{color, draw_legend, legend_line, thin_path, Figure, MAX_POINTS};
use crate::report::paper::display_name;
use crate::sim::Run;
use crate::state::{X, Y};

type Res<T> = std::result::Result<T, Box<dyn std::error::Error + Send + Sync>>;

const FONT: &str = "sans-serif";

/// Worst runs drawn per configuration.
pub const WORST_RUNS: usize = 3;

/// Bins of the success-rate figures.
const BINS: usize = 5;

fn of<'a>(records: &'a [Record], config: &str, scenario: &str) -> Vec<&'a Record> {
    records
        .iter()
        .filter(|r| r.key.config == config && r.key.scenario == scenario)
        .collect()
}

fn err(e: impl std::fmt::Display) -> Box<dyn std::error::Error + Send + Sync> {
    e.to_string().into()
}

/// The empirical distribution of the 3-D RMSE of each configuration (a
/// diverged run, or one beyond the axis, is drawn at the axis' end).
pub fn rmse_distribution(plan: &Plan, records: &[Record], scenario: &str) -> Res<Figure> {
    let limit = super::runs::max_rmse(&plan.settings, scenario);
    let finite: Vec<f64> = records
        .iter()
        .filter(|r| r.key.scenario == scenario && r.rmse[3].is_finite() && !r.diverged)
        .map(|r| r.rmse[3])
        .collect();
    let hi = finite
        .iter()
        .copied()
        .fold(limit, f64::max)
        .min(4.0 * limit)
        * 1.05;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (800, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("3-D RMSE over the draws, {scenario} (threshold dashed)"),
                (FONT, 18),
            )
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..hi, 0.0..1.0)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("RMSE (m)")
            .y_desc("fraction of runs with RMSE <= x")
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(DashedLineSeries::new(
                [(limit, 0.0), (limit, 1.0)],
                6,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(err)?;
        for c in &plan.configs {
            let mut v: Vec<f64> = of(records, c, scenario)
                .into_iter()
                .map(|r| {
                    if r.diverged || !r.rmse[3].is_finite() {
                        hi
                    } else {
                        r.rmse[3].min(hi)
                    }
                })
                .collect();
            if v.is_empty() {
                continue;
            }
            v.sort_by(f64::total_cmp);
            let n = v.len() as f64;
            let mut pts = vec![(0.0, 0.0)];
            for (i, x) in v.iter().enumerate() {
                pts.push((*x, i as f64 / n));
                pts.push((*x, (i + 1) as f64 / n));
            }
            pts.push((hi, 1.0));
            let col = color(c);
            chart
                .draw_series(LineSeries::new(pts, col.stroke_width(2)))
                .map_err(err)?
                .label(display_name(c))
                .legend(legend_line(col.stroke_width(2)));
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight, 13).map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(Figure {
        file: format!("fig-rmse-{scenario}.svg"),
        caption: format!("Empirical distribution of the 3-D RMSE of each configuration over the draws, {scenario}; the dashed line is the success threshold."),
        svg,
    })
}

/// What the success rate is drawn against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Against {
    /// The mean wind speed (m/s).
    Wind,
    /// The mass error, `mass_scale - 1` (-).
    Mass,
    /// The roll-pitch inertia asymmetry `|s_xx - s_yy|` of the inertia
    /// factors (-), which couples yaw to roll and pitch.
    Asymmetry,
}

/// The success rate of each configuration in bins of the wind speed or of
/// the mass error or of the inertia asymmetry (a bin without runs is left
/// out).
pub fn success_against(
    plan: &Plan,
    records: &[Record],
    scenario: &str,
    by: Against,
) -> Res<Figure> {
    let mc = &plan.settings.montecarlo;
    let (lo, hi, name, file, value): Axis = match by {
        Against::Wind => (
            0.0,
            mc.wind_speed_max,
            "mean wind speed (m/s)",
            "wind",
            |r| r.wind_speed,
        ),
        Against::Mass => (
            -mc.mass_error,
            mc.mass_error,
            "mass error (plant mass / model mass - 1)",
            "mass",
            |r| r.mass_scale - 1.0,
        ),
        Against::Asymmetry => (
            0.0,
            2.0 * mc.inertia_error,
            "inertia asymmetry |Ixx factor - Iyy factor|",
            "inertia",
            |r| (r.inertia_scale[0] - r.inertia_scale[1]).abs(),
        ),
    };
    let span = (hi - lo).max(1e-9);
    let width = span / BINS as f64;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (800, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("success rate against the {name}, {scenario}"),
                (FONT, 18),
            )
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d(lo - 0.02 * span..hi + 0.02 * span, 0.0..1.05)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(name)
            .y_desc("success rate")
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        for c in &plan.configs {
            let mut bins = [(0u64, 0u64); BINS];
            for r in of(records, c, scenario) {
                let b = (((value(r) - lo) / width).floor().max(0.0) as usize).min(BINS - 1);
                bins[b].0 += r.success as u64;
                bins[b].1 += 1;
            }
            let pts: Vec<(f64, f64)> = bins
                .iter()
                .enumerate()
                .filter(|(_, b)| b.1 > 0)
                .map(|(i, b)| (lo + (i as f64 + 0.5) * width, b.0 as f64 / b.1 as f64))
                .collect();
            let col = color(c);
            chart
                .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                .map_err(err)?
                .label(display_name(c))
                .legend(legend_line(col.stroke_width(2)));
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 3, col.filled())))
                .map_err(err)?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerLeft, 13).map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(Figure {
        file: format!("fig-success-{file}-{scenario}.svg"),
        caption: format!(
            "Success rate of each configuration in {BINS} equal bins of the {name}, {scenario}."
        ),
        svg,
    })
}

/// A success figure's axis: range, label, file-name part, the value of a run.
type Axis = (f64, f64, &'static str, &'static str, fn(&Record) -> f64);

/// The worst runs of `config`: failures first, then by 3-D RMSE (NaN
/// worst), then by draw.
pub fn worst<'a>(records: &'a [Record], config: &str, scenario: &str) -> Vec<&'a Record> {
    let mut v = of(records, config, scenario);
    let badness = |r: &Record| {
        if r.rmse[3].is_nan() {
            f64::INFINITY
        } else {
            r.rmse[3]
        }
    };
    v.sort_by(|a, b| {
        a.success
            .cmp(&b.success)
            .then(badness(b).total_cmp(&badness(a)))
            .then(a.key.draw.cmp(&b.key.draw))
    });
    v.truncate(WORST_RUNS);
    v
}

/// The x-y paths of each configuration's worst runs against the reference,
/// a panel each; the runs are flown again from their draws.
pub fn worst_paths(plan: &Plan, records: &[Record], scenario: &str) -> anyhow::Result<Figure> {
    // the worst runs re-flown on the plan's threads (a run is a function of its key)
    let chosen: Vec<(&String, &Record)> = plan
        .configs
        .iter()
        .flat_map(|c| worst(records, c, scenario).into_iter().map(move |r| (c, r)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.jobs)
        .stack_size(8 << 20)
        .build()?;
    let flown: Vec<anyhow::Result<Run>> = pool.install(|| {
        chosen
            .par_iter()
            .map(|(_, r)| fly(plan, &r.key).map(|f| f.0))
            .collect()
    });
    let mut panels = Vec::new();
    let mut flown = chosen.into_iter().zip(flown).peekable();
    for c in &plan.configs {
        let mut paths = Vec::new();
        let mut reference = Vec::new();
        while let Some(((_, r), run)) = flown.next_if(|((rc, _), _)| *rc == c) {
            let run = run?;
            if reference.is_empty() {
                reference = run
                    .trace
                    .iter()
                    .map(|t| (t.reference.position[0], t.reference.position[1]))
                    .collect();
            }
            let path: Vec<(f64, f64)> =
                run.trace.iter().map(|t| (t.state[X], t.state[Y])).collect();
            paths.push((r.key.draw, r.success, path));
        }
        panels.push((c.clone(), reference, paths));
    }
    let svg = draw_paths(&panels, scenario).map_err(|e| anyhow::anyhow!("figure: {e}"))?;
    Ok(Figure {
        file: format!("fig-worst-{scenario}.svg"),
        caption: format!("x-y paths of each configuration's {WORST_RUNS} worst runs, {scenario} (reference dashed)."),
        svg,
    })
}

type Panel = (String, Vec<(f64, f64)>, Vec<(u32, bool, Vec<(f64, f64)>)>);

fn draw_paths(panels: &[Panel], scenario: &str) -> Res<String> {
    // one range for all panels: the reference widened by 2 m, data clamped to it
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (_, reference, paths) in panels {
        for p in reference
            .iter()
            .chain(paths.iter().flat_map(|p| p.2.first()))
        {
            x0 = x0.min(p.0);
            x1 = x1.max(p.0);
            y0 = y0.min(p.1);
            y1 = y1.max(p.1);
        }
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let (xr, yr) = ((x0 - 2.0, x1 + 2.0), (y0 - 2.0, y1 + 2.0));
    let clamp = |p: &(f64, f64)| {
        let f = |v: f64, r: (f64, f64)| {
            if v.is_finite() {
                v.clamp(r.0, r.1)
            } else {
                r.1
            }
        };
        (f(p.0, xr), f(p.1, yr))
    };
    let cols = panels.len().clamp(1, 2);
    let rows = panels.len().div_ceil(cols).max(1);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (cols as u32 * 480, rows as u32 * 380 + 30))
            .into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root
            .titled(
                &format!("worst runs' x-y paths, {scenario} (reference dashed)"),
                (FONT, 20),
            )
            .map_err(err)?;
        for (area, (c, reference, paths)) in root.split_evenly((rows, cols)).iter().zip(panels) {
            let mut chart = ChartBuilder::on(area)
                .caption(display_name(c), (FONT, 15))
                .margin(8)
                .x_label_area_size(32)
                .y_label_area_size(42)
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("x (m)")
                .y_desc("y (m)")
                .x_labels(6)
                .y_labels(6)
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err)?;
            chart
                .draw_series(DashedLineSeries::new(
                    thin_path(&reference.iter().map(clamp).collect::<Vec<_>>(), MAX_POINTS),
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(err)?;
            let base = color(c);
            for (i, (draw, ok, path)) in paths.iter().enumerate() {
                let shade = base.mix(1.0 - 0.3 * i as f64);
                chart
                    .draw_series(LineSeries::new(
                        thin_path(&path.iter().map(clamp).collect::<Vec<_>>(), MAX_POINTS),
                        shade.stroke_width(2),
                    ))
                    .map_err(err)?
                    .label(format!("draw {draw}{}", if *ok { "" } else { " (failed)" }))
                    .legend(legend_line(shade.stroke_width(2)));
            }
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 12).map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}
