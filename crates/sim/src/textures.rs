//! Surface patterns of the camera images (the RGB-D images of
//! [`crate::render`] and the marker images of [`crate::camera_images`]):
//! how a surface's colour or grey level varies over it, from cell noise
//! keyed by position, so the same point always looks the same.

use nalgebra::Point3;

use crate::noise;

/// How a surface's colour varies over it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Pattern {
    Plain,
    /// A floor: tiles a few levels apart and a fine 2 cm variation.
    Checker {
        tile_m: f64,
    },
    /// Wood: stripes across `across` (a horizontal unit vector), wavy.
    Grain {
        across: [f64; 2],
    },
    /// A faint per-5 cm variation (paint, plaster).
    Speckle,
}

/// `floor(x)` as an integer (saturating far out).
pub(crate) fn ifloor(x: f64) -> i64 {
    x.floor() as i64
}

/// A uniform in `[-0.5, 0.5)` per integer cell (up to three cell indices;
/// no allocation, it runs per pixel).
pub(crate) fn cell_noise(stream: u64, cells: &[i64]) -> f64 {
    let mut parts = [0u64; 3];
    let n = cells.len().min(parts.len());
    for (p, c) in parts.iter_mut().zip(cells) {
        *p = *c as u64;
    }
    noise::uniform(noise::key(stream, &parts[..n])) - 0.5
}

impl Pattern {
    /// The change of the base colour at `p`, 8-bit levels.
    pub(crate) fn delta(&self, p: &Point3<f64>) -> f64 {
        match *self {
            Pattern::Plain => 0.0,
            Pattern::Checker { tile_m } => {
                let tile = ifloor(p.x / tile_m) + ifloor(p.y / tile_m);
                let sign = if tile.rem_euclid(2) == 0 { 9.0 } else { -9.0 };
                sign + 12.0 * cell_noise(0x7e47, &[ifloor(p.x * 50.0), ifloor(p.y * 50.0)])
            }
            Pattern::Grain { across } => {
                let a = across[0] * p.x + across[1] * p.y;
                let along = -across[1] * p.x + across[0] * p.y;
                let phase = std::f64::consts::TAU * a / 0.011 + 2.5 * (7.0 * along).sin();
                9.0 * phase.sin() + 4.0 * cell_noise(0x600d, &[ifloor(a * 400.0)])
            }
            Pattern::Speckle => {
                6.0 * cell_noise(
                    0x5bec,
                    &[ifloor(p.x * 20.0), ifloor(p.y * 20.0), ifloor(p.z * 20.0)],
                )
            }
        }
    }
}
