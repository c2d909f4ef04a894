//! Traversal: the nearest hit of a ray over a scene's candidate surfaces,
//! the one inner loop of every ray cast in the simulator.

use nalgebra::{Point3, Vector3};

use super::cull::Bound;
use super::shapes::Shape;
use super::surface::Hit;

/// The nearest hit of the ray `origin + t dir`, `t_min < t < t_max`,
/// among `candidates` (each a surface index with its [`Bound`], in
/// ascending order of the bound), `shape(i)` the shape of surface `i`: a
/// candidate beyond the best hit so far ends the search, one the ray
/// surely misses is skipped.
pub fn nearest<'a, B: Bound>(
    candidates: impl IntoIterator<Item = B>,
    shape: impl Fn(usize) -> &'a Shape,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    t_min: f64,
    t_max: f64,
) -> Option<Hit> {
    let len2 = dir.norm_squared();
    let mut best = None;
    let mut t_hi = t_max;
    for c in candidates {
        if c.beyond(t_hi, len2) {
            break;
        }
        if c.missed(dir, len2) {
            continue;
        }
        let surface = c.surface();
        if let Some(h) = shape(surface).intersect(origin, dir, t_min, t_hi) {
            t_hi = h.t;
            best = Some(Hit {
                t: h.t,
                normal: h.normal,
                surface,
            });
        }
    }
    best
}
