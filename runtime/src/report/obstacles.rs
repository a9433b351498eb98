//! The figure of the obstacles scenario: the x-y path of one run against
//! the reference, with the keep-out cylinders drawn as discs (their true
//! radius) and the controller's margin as a thin circle around each, at
//! equal scales on both axes so that the circles are round.

use plotters::prelude::*;

use super::figures::{color, thin_path, Figure, MAX_POINTS};
use crate::metrics::ObstacleMetrics;
use crate::sim::Run;
use crate::state::{X, Y};

/// File name of the figure in a run folder.
pub const FILE: &str = "fig-xy-obstacles.svg";

/// Points of a drawn circle.
const CIRCLE_POINTS: usize = 120;

/// The longer side of the plotting area (pixels).
const MAX_SIDE: f64 = 900.0;

type Res<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// The circle of radius `r` about `(x, y)` as a closed polyline.
fn circle(x: f64, y: f64, r: f64) -> Vec<(f64, f64)> {
    (0..=CIRCLE_POINTS)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / CIRCLE_POINTS as f64;
            (x + r * a.cos(), y + r * a.sin())
        })
        .collect()
}

/// The x-y figure of `run` with the cylinders of `obstacles` and the
/// controller's `margin` (m; 0 draws no margin circle).
pub fn xy_obstacles(run: &Run, obstacles: &ObstacleMetrics, margin: f64) -> Res<Figure> {
    // the range: path, reference and every cylinder with its margin
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let mut extend = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    };
    for row in &run.trace {
        extend(row.state[X], row.state[Y]);
        extend(row.reference.position[0], row.reference.position[1]);
    }
    for c in &obstacles.cylinders {
        let r = c.cylinder.r + margin;
        extend(c.cylinder.x - r, c.cylinder.y - r);
        extend(c.cylinder.x + r, c.cylinder.y + r);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1.0);
    let (xr, yr) = ((x0 - pad, x1 + pad), (y0 - pad, y1 + pad));
    // equal scales: the plotting area's sides in proportion to the ranges
    // (the caption, margins and label areas take `left` and `bottom + top`)
    let scale = MAX_SIDE / (xr.1 - xr.0).max(yr.1 - yr.0);
    let (left, bottom, top) = (60u32, 45u32, 35u32);
    let w = ((xr.1 - xr.0) * scale).round().max(200.0) as u32 + left + 20;
    let h = ((yr.1 - yr.0) * scale).round().max(120.0) as u32 + bottom + top;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "x-y path, obstacles ({}; reference dashed), smallest clearance {:.3} m",
                    run.controller, obstacles.min_clearance
                ),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(bottom - 10)
            .y_label_area_size(left - 10)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for c in &obstacles.cylinders {
            let (x, y, r) = (c.cylinder.x, c.cylinder.y, c.cylinder.r);
            chart.draw_series(std::iter::once(Polygon::new(
                circle(x, y, r),
                RGBColor(160, 160, 160).mix(0.6).filled(),
            )))?;
            if margin > 0.0 {
                chart.draw_series(std::iter::once(PathElement::new(
                    circle(x, y, r + margin),
                    RGBColor(120, 120, 120).stroke_width(1),
                )))?;
            }
        }
        let reference: Vec<(f64, f64)> = run
            .trace
            .iter()
            .map(|row| (row.reference.position[0], row.reference.position[1]))
            .collect();
        chart.draw_series(DashedLineSeries::new(
            thin_path(&reference, MAX_POINTS),
            6,
            4,
            BLACK.stroke_width(1),
        ))?;
        let path: Vec<(f64, f64)> = run
            .trace
            .iter()
            .map(|row| (row.state[X], row.state[Y]))
            .collect();
        chart.draw_series(LineSeries::new(
            thin_path(&path, MAX_POINTS),
            color(&run.controller).stroke_width(2),
        ))?;
        root.present()?;
    }
    Ok(Figure {
        file: FILE.to_string(),
        caption: format!(
            "x-y path of {} in the obstacles scenario (solid) against the reference (dashed); the cylinders grey, the margin of the keep-out rows a thin circle.",
            run.controller
        ),
        svg,
    })
}
