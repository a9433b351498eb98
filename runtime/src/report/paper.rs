//! REFERENCE DATA: the paper's own numbers (Mubdir & Prempain, MATLAB +
//! CasADi + Ipopt), hard-coded so that the report can print them beside
//! dnmpc's. Nothing here is computed.
//!
//! Sources: Table 3 (step characteristics) and Table 4 (infinity shape and
//! multiple short rectangles) of `paper.txt`, as transcribed in the last
//! section of `SPEC.md`. SPEC.md rounds some of them and omits the rows it
//! does not need (transient time, settling min and max, total solve time);
//! those are taken with their printed digits from `paper.txt`, where they are
//! legible. The paper prints no solve times for the rectangles and no z RMSE
//! there (the extracted Table 4 is garbled in that part), so those are
//! absent (`None`).
//!
//! The printed averages are the printed totals over 800 solves, except
//! DNMPC's: 25.0127 s / 800 = 31.27 ms against the printed 31.22 ms. Both are
//! kept as printed.

use serde::Serialize;

/// The paper's configurations, in its column order (the names of
/// `dnmpc run --controller`).
pub const CONFIGS: [&str; 4] = ["cnmpc-f", "cnmpc-r", "dnmpc", "mpc-pid"];

/// The paper's name of a configuration (`cnmpc-f` -> `CNMPC-F`); other
/// names are upper-cased.
pub fn display_name(config: &str) -> String {
    config.to_uppercase()
}

/// One column of Table 3: `stepinfo` of x(t) for the 5 m step in x.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperStep {
    /// Rise time, 10 % to 90 % (s).
    pub rise_time: f64,
    /// Transient time (s).
    pub transient_time: f64,
    /// Settling time, 2 % band (s).
    pub settling_time: f64,
    /// Settling min (m).
    pub settling_min: f64,
    /// Settling max (m).
    pub settling_max: f64,
    /// Overshoot (%).
    pub overshoot: f64,
    /// Peak (m).
    pub peak: f64,
    /// Peak time (s).
    pub peak_time: f64,
}

/// One column of Table 4 for the infinity shape (40 s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperInfinity {
    /// RMSE in x, y, z (m).
    pub rmse: [f64; 3],
    /// Total solving time over the run (s), as printed.
    pub total_solve_s: f64,
    /// Average solving time per control step (ms), as printed (total / 800,
    /// to 0.05 ms for DNMPC).
    pub mean_solve_ms: f64,
}

/// One column of Table 4 for the multiple short rectangles (26 s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperRectangles {
    /// RMSE in x, y (m); the paper prints no z RMSE and no solve time here.
    pub rmse_xy: [f64; 2],
}

/// Table 3 of the paper, in [`CONFIGS`] order.
pub const TABLE3: [PaperStep; 4] = [
    PaperStep {
        rise_time: 1.4207,
        transient_time: 2.5409,
        settling_time: 2.5409,
        settling_min: 4.5022,
        settling_max: 5.0001,
        overshoot: 0.0017,
        peak: 5.0001,
        peak_time: 5.65,
    },
    PaperStep {
        rise_time: 1.567,
        transient_time: 2.7869,
        settling_time: 2.7869,
        settling_min: 4.5288,
        settling_max: 5.0001,
        overshoot: 0.0015,
        peak: 5.0001,
        peak_time: 5.40,
    },
    PaperStep {
        rise_time: 2.1466,
        transient_time: 3.4209,
        settling_time: 3.4209,
        settling_min: 4.5387,
        settling_max: 5.0000,
        overshoot: 0.0,
        peak: 5.0000,
        peak_time: 7.00,
    },
    PaperStep {
        rise_time: 2.3924,
        transient_time: 3.509,
        settling_time: 3.509,
        settling_min: 4.5608,
        settling_max: 5.0159,
        overshoot: 0.3157,
        peak: 5.0159,
        peak_time: 4.15,
    },
];

/// Table 4 of the paper, infinity shape, in [`CONFIGS`] order.
pub const TABLE4_INFINITY: [PaperInfinity; 4] = [
    PaperInfinity {
        rmse: [0.3556, 0.35302, 0.40636],
        total_solve_s: 68.3392,
        mean_solve_ms: 85.42,
    },
    PaperInfinity {
        rmse: [0.29982, 0.30021, 0.40672],
        total_solve_s: 14.9918,
        mean_solve_ms: 18.74,
    },
    PaperInfinity {
        rmse: [0.29688, 0.2982, 0.53857],
        total_solve_s: 25.0127,
        mean_solve_ms: 31.22,
    },
    PaperInfinity {
        rmse: [0.22453, 0.23771, 0.29981],
        total_solve_s: 10.8356,
        mean_solve_ms: 13.54,
    },
];

/// Table 4 of the paper, multiple short rectangles, in [`CONFIGS`] order.
pub const TABLE4_RECTANGLES: [PaperRectangles; 4] = [
    PaperRectangles {
        rmse_xy: [0.96495, 0.68085],
    },
    PaperRectangles {
        rmse_xy: [1.0071, 0.67747],
    },
    PaperRectangles {
        rmse_xy: [1.0551, 0.71234],
    },
    PaperRectangles {
        rmse_xy: [1.0633, 0.712],
    },
];

/// The number of optimisations behind the paper's averages (800 in 40 s at
/// Ts = 0.05 s, SPEC.md).
pub const SOLVES_INFINITY: usize = 800;

fn index(config: &str) -> Option<usize> {
    CONFIGS.iter().position(|c| *c == config)
}

/// The paper's Table 3 column of `config`, if the paper has one.
pub fn step(config: &str) -> Option<&'static PaperStep> {
    index(config).map(|i| &TABLE3[i])
}

/// The paper's Table 4 infinity column of `config`, if any.
pub fn infinity(config: &str) -> Option<&'static PaperInfinity> {
    index(config).map(|i| &TABLE4_INFINITY[i])
}

/// The paper's Table 4 rectangles column of `config`, if any.
pub fn rectangles(config: &str) -> Option<&'static PaperRectangles> {
    index(config).map(|i| &TABLE4_RECTANGLES[i])
}

/// All reference data, for `summary.json`.
#[derive(Debug, Serialize)]
pub struct PaperData {
    /// Where the numbers come from.
    pub source: &'static str,
    /// Column order.
    pub configurations: [&'static str; 4],
    /// Table 3.
    pub table3_step: [PaperStep; 4],
    /// Table 4, infinity shape.
    pub table4_infinity: [PaperInfinity; 4],
    /// Table 4, rectangles.
    pub table4_rectangles: [PaperRectangles; 4],
}

/// The reference data as one value.
pub fn data() -> PaperData {
    PaperData {
        source: "Mubdir & Prempain, Tables 3 and 4 (MATLAB + CasADi + Ipopt); paper.txt / SPEC.md",
        configurations: CONFIGS,
        table3_step: TABLE3,
        table4_infinity: TABLE4_INFINITY,
        table4_rectangles: TABLE4_RECTANGLES,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averages_are_totals_over_800_solves() {
        for p in TABLE4_INFINITY {
            let mean = p.total_solve_s * 1e3 / SOLVES_INFINITY as f64;
            // DNMPC's printed mean is 0.047 ms off its total / 800
            assert!((mean - p.mean_solve_ms).abs() < 0.05, "{p:?}");
        }
        assert_eq!(step("dnmpc").unwrap().rise_time, 2.1466);
        assert!(step("pid").is_none());
    }
}
