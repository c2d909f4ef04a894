//! Caps on the sizes the estimators allocate, and the size each knob gives,
//! in one place: a knob that sets a count (grid cells, particles, planes)
//! is checked here before anything is allocated, with an error that says
//! the size it gives and what to change.
//!
//! ```
//! use tagtwin_locate::caps::{Caps, grid_cells};
//!
//! let caps = Caps::default();
//! // The refinement pass of `grid` spans at most a 1 m box per axis.
//! assert!(caps.check_grid("--grid-fine-m", 0.01, grid_cells([1.0; 3], 0.01)).is_ok());
//! let e = caps.check_grid("--grid-fine-m", 0.0001, grid_cells([1.0; 3], 0.0001)).unwrap_err();
//! assert!(e.to_string().starts_with("--grid-fine-m 0.0001 gives 1.0e12 cells (cap 1.0e7)"));
//! ```

/// The most of each count the estimators allocate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Caps {
    /// Grid cells of one pass of the grid filter (about 32 bytes each).
    pub grid_cells: f64,
    /// Particles per tag of the particle filter.
    pub particles: f64,
    /// Known reflector planes of `--reflectors`.
    pub planes: f64,
}

impl Default for Caps {
    fn default() -> Self {
        Caps {
            grid_cells: 1e7,
            particles: 1e6,
            planes: 1e5,
        }
    }
}

/// A knob whose value gives more than its cap.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{knob} {value} gives {count:.1e} {what} (cap {cap:.1e}); {fix}")]
pub struct CapError {
    /// The knob (flag name).
    pub knob: String,
    /// Its value.
    pub value: f64,
    /// The count it gives.
    pub count: f64,
    /// What is counted.
    pub what: &'static str,
    /// The cap.
    pub cap: f64,
    /// What to change.
    pub fix: String,
}

/// Cells of a grid over a box of `size_m` at `cell_m` (as the grid filter
/// lays them: at least one per axis).
pub fn grid_cells(size_m: [f64; 3], cell_m: f64) -> f64 {
    size_m
        .iter()
        .map(|s| (s / cell_m).round().max(1.0))
        .product()
}

/// Edge of the largest box the grid filter's refinement pass spans, m, for
/// a coarse cell of `coarse_m` (three sigmas under 0.5 m, at least a coarse
/// cell, either side of the mean).
pub fn fine_box_m(coarse_m: f64) -> f64 {
    2.0 * coarse_m.max(0.5)
}

impl Caps {
    fn check(
        knob: &str,
        value: f64,
        count: f64,
        what: &'static str,
        cap: f64,
        fix: String,
    ) -> Result<(), CapError> {
        if count.is_finite() && count <= cap {
            return Ok(());
        }
        Err(CapError {
            knob: knob.to_string(),
            value,
            count,
            what,
            cap,
            fix,
        })
    }

    /// A grid pass of `count` cells set by the cell size `knob` = `value`.
    pub fn check_grid(&self, knob: &str, value: f64, count: f64) -> Result<(), CapError> {
        Self::check(
            knob,
            value,
            count,
            "cells",
            self.grid_cells,
            format!("raise {knob}"),
        )
    }

    /// `count` particles.
    pub fn check_particles(&self, knob: &str, count: f64) -> Result<(), CapError> {
        Self::check(
            knob,
            count,
            count,
            "particles",
            self.particles,
            format!("lower {knob}"),
        )
    }

    /// `count` reflector planes read from `knob`.
    pub fn check_planes(&self, knob: &str, count: f64) -> Result<(), CapError> {
        Self::check(
            knob,
            count,
            count,
            "planes",
            self.planes,
            "keep the planes near the scan (merge or drop far ones)".to_string(),
        )
    }

    /// The cell size of a grid pass over `size_m` that stays within the cap:
    /// `cell_m`, or larger when it would give more cells.
    pub fn grid_cell_within(&self, size_m: [f64; 3], cell_m: f64) -> f64 {
        let mut cell = cell_m;
        while grid_cells(size_m, cell) > self.grid_cells {
            cell *= 1.25;
        }
        cell
    }
}
