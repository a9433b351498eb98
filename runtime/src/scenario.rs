//! Scenarios: the step, infinity and rectangles references of SPEC.md,
//! user trajectory files and the obstacles scenario (a straight line
//! through keep-out cylinders), with horizon preview `r_k = ref(t + k Ts)`.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::settings::Settings;
use crate::state::{at_rest, State};

/// The reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefSample {
    /// Position `[x, y, z]` (m).
    pub position: [f64; 3],
    /// Velocity `[U, V, W]` (m/s), analytic (0 for piecewise-constant
    /// references).
    pub velocity: [f64; 3],
    /// Acceleration (m/s^2), analytic.
    pub acceleration: [f64; 3],
    /// Heading `psi` (rad).
    pub psi: f64,
}

/// A reference trajectory.
pub trait Reference {
    /// The reference at time `t` (s).
    fn sample(&self, t: f64) -> RefSample;

    /// The horizon preview `out[k] = ref(t + k ts)`, `k = 0..out.len()`,
    /// without allocating.
    fn preview(&self, t: f64, ts: f64, out: &mut [RefSample]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.sample(t + k as f64 * ts);
        }
    }
}

/// Names accepted by [`Scenario::from_name`].
pub const SCENARIO_NAMES: &[&str] = &["step", "infinity", "rectangles", "trajectory", "obstacles"];

/// A vertical keep-out cylinder `(x - xo)^2 + (y - yo)^2 >= r^2`, unbounded in z.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Cylinder {
    /// Centre x (m).
    pub x: f64,
    /// Centre y (m).
    pub y: f64,
    /// Radius (m), the true obstacle's (without any margin).
    pub r: f64,
}

impl Cylinder {
    /// Distance of `(x, y)` to the cylinder's surface (m), negative inside.
    pub fn clearance(&self, x: f64, y: f64) -> f64 {
        (x - self.x).hypot(y - self.y) - self.r
    }
}

/// The shape of a scenario's reference.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A constant reference (the step: from t = 0 the reference is `target`).
    Step {
        /// The reference position (m).
        target: [f64; 3],
    },
    /// `x = ax sin(2 pi t / period)`, `y = ay sin(4 pi t / period)`, `z` constant.
    Infinity {
        /// Amplitude in x (m).
        ax: f64,
        /// Amplitude in y (m).
        ay: f64,
        /// Period (s).
        period: f64,
        /// Altitude (m).
        z: f64,
    },
    /// Piecewise-constant corners, each held `hold` seconds; the last is
    /// held to the end.
    Corners {
        /// Corners `[x, y, z]` (m).
        corners: Vec<[f64; 3]>,
        /// Hold time of each corner (s).
        hold: f64,
    },
    /// A user trajectory, linearly interpolated.
    Trajectory(Trajectory),
    /// The straight line from `from` to `to` at constant `speed`, then `to` held.
    Line {
        /// First point (m).
        from: [f64; 3],
        /// Last point (m).
        to: [f64; 3],
        /// Speed along the line (m/s), > 0.
        speed: f64,
    },
}

/// A scenario: reference, duration and initial state.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Its name (`step`, `infinity`, `rectangles`, `trajectory`, `obstacles`).
    pub name: String,
    /// The reference.
    pub shape: Shape,
    /// Duration (s).
    pub duration: f64,
    /// The initial state (at rest, level).
    pub initial_state: State,
    /// Keep-out cylinders (the obstacles scenario's; empty for the others).
    pub obstacles: Vec<Cylinder>,
}

impl Scenario {
    /// The scenario called `name`, from the settings.
    pub fn from_name(name: &str, s: &Settings) -> Result<Scenario> {
        let sc = &s.scenario;
        let (shape, duration, start) = match name {
            "step" => (
                Shape::Step {
                    target: sc.step.target,
                },
                sc.step.duration,
                sc.step.start,
            ),
            "infinity" => {
                let i = &sc.infinity;
                (
                    Shape::Infinity {
                        ax: i.ax,
                        ay: i.ay,
                        period: i.period,
                        z: i.z,
                    },
                    i.duration,
                    i.start,
                )
            }
            "rectangles" => {
                let r = &sc.rectangles;
                let corners = rectangle_corners(r.width, r.height, r.count, r.z);
                let hold = r.duration / corners.len() as f64;
                (Shape::Corners { corners, hold }, r.duration, r.start)
            }
            "trajectory" => {
                if sc.trajectory.file.is_empty() {
                    return Err(Error::invalid(
                        "scenario.trajectory.file",
                        "empty; the trajectory scenario needs a CSV file (--trajectory FILE)",
                    ));
                }
                let traj = Trajectory::from_file(Path::new(&sc.trajectory.file))?;
                let duration = if sc.trajectory.duration > 0.0 {
                    sc.trajectory.duration
                } else {
                    traj.t[traj.t.len() - 1]
                };
                if duration > crate::settings::MAX_DURATION {
                    return Err(Error::invalid(
                        "scenario.trajectory.duration",
                        format!(
                            "the file ends at t = {duration}; allowed: at most {} s (set a shorter duration)",
                            crate::settings::MAX_DURATION
                        ),
                    ));
                }
                if duration <= 0.0 {
                    return Err(Error::invalid(
                        "scenario.trajectory.duration",
                        "the file ends at t <= 0; set a duration > 0",
                    ));
                }
                let r0 = traj.sample(0.0);
                let start = r0.position;
                (Shape::Trajectory(traj), duration, start)
            }
            "obstacles" => {
                let o = &sc.obstacles;
                let line = Shape::Line {
                    from: o.start,
                    to: o.goal,
                    speed: o.speed,
                };
                (line, o.duration, o.start)
            }
            _ => {
                return Err(Error::UnknownScenario {
                    name: name.to_string(),
                    allowed: SCENARIO_NAMES.join(", "),
                })
            }
        };
        let psi0 = if let Shape::Trajectory(t) = &shape {
            t.sample(0.0).psi
        } else {
            0.0
        };
        let obstacles = if name == "obstacles" {
            sc.obstacles
                .cylinders
                .iter()
                .filter(|c| c[2] > 0.0)
                .map(|c| Cylinder {
                    x: c[0],
                    y: c[1],
                    r: c[2],
                })
                .collect()
        } else {
            Vec::new()
        };
        Ok(Scenario {
            name: name.to_string(),
            shape,
            duration,
            initial_state: at_rest(start, psi0),
            obstacles,
        })
    }
}

/// Corners of `count` rectangles `width x height` side by side along +x,
/// each counter-clockwise from its lower-left corner, at altitude `z`.
pub fn rectangle_corners(width: f64, height: f64, count: u32, z: f64) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(4 * count as usize);
    for i in 0..count {
        let x0 = i as f64 * width;
        let x1 = x0 + width;
        out.push([x0, 0.0, z]);
        out.push([x1, 0.0, z]);
        out.push([x1, height, z]);
        out.push([x0, height, z]);
    }
    out
}

impl Reference for Scenario {
    fn sample(&self, t: f64) -> RefSample {
        match &self.shape {
            Shape::Step { target } => RefSample {
                position: *target,
                ..RefSample::default()
            },
            Shape::Infinity { ax, ay, period, z } => {
                let w1 = 2.0 * PI / period;
                let w2 = 2.0 * w1;
                RefSample {
                    position: [ax * (w1 * t).sin(), ay * (w2 * t).sin(), *z],
                    velocity: [ax * w1 * (w1 * t).cos(), ay * w2 * (w2 * t).cos(), 0.0],
                    acceleration: [
                        -ax * w1 * w1 * (w1 * t).sin(),
                        -ay * w2 * w2 * (w2 * t).sin(),
                        0.0,
                    ],
                    psi: 0.0,
                }
            }
            Shape::Corners { corners, hold } => {
                let k = ((t / hold).floor().max(0.0) as usize).min(corners.len() - 1);
                RefSample {
                    position: corners[k],
                    ..RefSample::default()
                }
            }
            Shape::Trajectory(traj) => traj.sample(t),
            Shape::Line { from, to, speed } => {
                let d: [f64; 3] = core::array::from_fn(|i| to[i] - from[i]);
                let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let travel = length / speed;
                if t >= travel || length == 0.0 {
                    return RefSample {
                        position: *to,
                        ..RefSample::default()
                    };
                }
                let a = t.max(0.0) / travel;
                RefSample {
                    position: core::array::from_fn(|i| from[i] + a * d[i]),
                    velocity: core::array::from_fn(|i| d[i] / travel),
                    ..RefSample::default()
                }
            }
        }
    }
}

/// The largest magnitude of a trajectory file's value (s, m, rad): the
/// differences and slopes of the interpolation stay finite.
pub const MAX_TRAJECTORY_VALUE: f64 = 1e9;

/// The smallest time step between two rows of a trajectory file (s), the
/// smallest `plant.dt`: the reference's velocity stays finite.
pub const MIN_TRAJECTORY_STEP: f64 = 1e-6;

/// A user trajectory: samples `(t, x, y, z, psi)`, strictly increasing `t`,
/// interpolated linearly, held constant outside `[t_first, t_last]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The file it was read from.
    pub file: PathBuf,
    /// Times (s).
    pub t: Vec<f64>,
    /// Positions (m).
    pub position: Vec<[f64; 3]>,
    /// Headings (rad); 0 when the file has no `psi` column.
    pub psi: Vec<f64>,
}

impl Trajectory {
    /// Reads a CSV file with header `t,x,y,z` or `t,x,y,z,psi`.
    pub fn from_file(path: &Path) -> Result<Trajectory> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
        Trajectory::parse(path, &text)
    }

    /// Parses CSV text; errors name `file:line`.
    pub fn parse(path: &Path, text: &str) -> Result<Trajectory> {
        let err = |line: usize, reason: String| Error::FileLine {
            file: path.to_path_buf(),
            line,
            reason,
        };
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let mut records = rdr.records();
        let header = match records.next() {
            None => return Err(err(1, "empty file; expected a header t,x,y,z[,psi]".into())),
            Some(Err(e)) => {
                return Err(err(
                    1,
                    format!("unreadable CSV: {}", e.to_string().escape_debug()),
                ))
            }
            Some(Ok(h)) => h,
        };
        let names: Vec<&str> = header.iter().collect();
        let has_psi = match names.as_slice() {
            ["t", "x", "y", "z"] => false,
            ["t", "x", "y", "z", "psi"] => true,
            _ => {
                return Err(err(
                    1,
                    format!(
                        "header '{}'; allowed: t,x,y,z or t,x,y,z,psi",
                        names.join(",").escape_debug()
                    ),
                ))
            }
        };
        let ncol = if has_psi { 5 } else { 4 };
        let mut traj = Trajectory {
            file: path.to_path_buf(),
            t: Vec::new(),
            position: Vec::new(),
            psi: Vec::new(),
        };
        for rec in records {
            let rec = rec.map_err(|e| {
                let line = e.position().map(|p| p.line() as usize).unwrap_or(0);
                err(
                    line,
                    format!("unreadable CSV: {}", e.to_string().escape_debug()),
                )
            })?;
            let line = rec.position().map(|p| p.line() as usize).unwrap_or(0);
            if rec.len() == 1 && rec.get(0) == Some("") {
                continue; // blank line
            }
            if rec.len() != ncol {
                return Err(err(
                    line,
                    format!(
                        "{} fields; allowed: {ncol} ({})",
                        rec.len(),
                        names.join(",")
                    ),
                ));
            }
            let mut v = [0.0; 5];
            for (i, f) in rec.iter().enumerate() {
                v[i] = match f.parse::<f64>() {
                    Ok(x) if x.is_finite() && x.abs() <= MAX_TRAJECTORY_VALUE => x,
                    _ => {
                        return Err(err(
                            line,
                            format!(
                                "column '{}' is '{}'; allowed: a finite number of magnitude at most {MAX_TRAJECTORY_VALUE:e}",
                                names[i],
                                f.escape_debug()
                            ),
                        ))
                    }
                };
            }
            if let Some(&last) = traj.t.last() {
                if v[0] <= last {
                    return Err(err(
                        line,
                        format!(
                            "t = {} is not after the previous t = {last}; t must increase strictly",
                            v[0]
                        ),
                    ));
                }
                if v[0] - last < MIN_TRAJECTORY_STEP {
                    return Err(err(
                        line,
                        format!(
                            "t = {} is less than {MIN_TRAJECTORY_STEP:e} s after the previous t = {last}; allowed: steps of at least {MIN_TRAJECTORY_STEP:e} s",
                            v[0]
                        ),
                    ));
                }
            }
            traj.t.push(v[0]);
            traj.position.push([v[1], v[2], v[3]]);
            traj.psi.push(if has_psi { v[4] } else { 0.0 });
        }
        if traj.t.len() < 2 {
            return Err(err(
                2,
                format!("{} data rows; allowed: at least 2", traj.t.len()),
            ));
        }
        Ok(traj)
    }

    /// The interpolated reference at `t`.
    pub fn sample(&self, t: f64) -> RefSample {
        let n = self.t.len();
        if t <= self.t[0] {
            return RefSample {
                position: self.position[0],
                psi: self.psi[0],
                ..RefSample::default()
            };
        }
        if t >= self.t[n - 1] {
            return RefSample {
                position: self.position[n - 1],
                psi: self.psi[n - 1],
                ..RefSample::default()
            };
        }
        // first index with t_i > t
        let i = self.t.partition_point(|&ti| ti <= t);
        let (t0, t1) = (self.t[i - 1], self.t[i]);
        let a = (t - t0) / (t1 - t0);
        let (p0, p1) = (self.position[i - 1], self.position[i]);
        let mut position = [0.0; 3];
        let mut velocity = [0.0; 3];
        for k in 0..3 {
            position[k] = p0[k] + a * (p1[k] - p0[k]);
            velocity[k] = (p1[k] - p0[k]) / (t1 - t0);
        }
        RefSample {
            position,
            velocity,
            acceleration: [0.0; 3],
            psi: self.psi[i - 1] + a * (self.psi[i] - self.psi[i - 1]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangles_match_spec() {
        let c = rectangle_corners(2.0, 1.0, 3, 4.0);
        let xy: Vec<(f64, f64)> = c.iter().map(|p| (p[0], p[1])).collect();
        assert_eq!(
            xy,
            [
                (0., 0.),
                (2., 0.),
                (2., 1.),
                (0., 1.),
                (2., 0.),
                (4., 0.),
                (4., 1.),
                (2., 1.),
                (4., 0.),
                (6., 0.),
                (6., 1.),
                (4., 1.)
            ]
        );
        let s = Scenario::from_name("rectangles", &Settings::default()).unwrap();
        let hold = 26.0 / 12.0;
        assert_eq!(s.sample(hold * 4.5).position, [2.0, 0.0, 4.0]);
        assert_eq!(s.sample(25.99).position, [4.0, 1.0, 4.0]);
    }

    #[test]
    fn infinity_and_preview() {
        let s = Scenario::from_name("infinity", &Settings::default()).unwrap();
        assert_eq!(s.initial_state[2], 0.0);
        let r = s.sample(5.0);
        assert!((r.position[0] - 4.0).abs() < 1e-12 && r.position[1].abs() < 1e-12);
        let mut out = [RefSample::default(); 41];
        s.preview(1.0, 0.05, &mut out);
        assert_eq!(out[0], s.sample(1.0));
        assert_eq!(out[40], s.sample(1.0 + 40.0 * 0.05));
    }

    #[test]
    fn obstacles_line_runs_to_the_goal_and_holds_it() {
        let s = Scenario::from_name("obstacles", &Settings::default()).unwrap();
        let o = Settings::default().scenario.obstacles;
        assert_eq!(s.initial_state[0], o.start[0]);
        assert_eq!(s.obstacles.len(), 3);
        let length = (o.goal[0] - o.start[0]).hypot(o.goal[1] - o.start[1]);
        let half = s.sample(0.5 * length / o.speed);
        assert!((half.position[0] - 0.5 * (o.start[0] + o.goal[0])).abs() < 1e-12);
        assert!((half.velocity[0] - o.speed).abs() < 1e-12);
        let end = s.sample(length / o.speed + 1.0);
        assert_eq!((end.position, end.velocity), (o.goal, [0.0; 3]));
        assert!(Scenario::from_name("step", &Settings::default())
            .unwrap()
            .obstacles
            .is_empty());
    }

    #[test]
    fn trajectory_interpolates_and_rejects() {
        let p = Path::new("traj.csv");
        let t = Trajectory::parse(p, "t,x,y,z\n0,0,0,1\n2,2,4,1\n").unwrap();
        let r = t.sample(1.0);
        assert_eq!(r.position, [1.0, 2.0, 1.0]);
        assert_eq!(r.velocity, [1.0, 2.0, 0.0]);
        let e = Trajectory::parse(p, "t,x,y,z\n0,0,0,1\n2,2,4,1\n1,0,0,0\n").unwrap_err();
        assert!(e.to_string().starts_with("traj.csv:4:"), "{e}");
        let e = Trajectory::parse(p, "t,x,y,z\n0,0,0,1\n2,2,oops,1\n").unwrap_err();
        assert!(e.to_string().starts_with("traj.csv:3:"), "{e}");
        let e = Trajectory::parse(p, "t,x,y\n0,0,0\n").unwrap_err();
        assert!(e.to_string().starts_with("traj.csv:1:"), "{e}");
    }
}
