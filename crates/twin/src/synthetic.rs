//! A synthetic store at the size, for the benchmark and the
//! `big_twin` example: shelf units in aisles, a sampled floor and shelf
//! fronts, tags on the units. Deterministic (low-discrepancy sequences, no
//! random numbers).

use nalgebra::Vector3;
use tagtwin_core::{Epc, PointCloud, TagEstimate, Zone};

/// A 20 x 15 m store: 40 shelf units (1.2 x 0.5 x 2 m) in 8 aisles, the
/// floor and the units' fronts sampled with `n_points` points, `n_tags`
/// tags spread over the units.
pub fn store(n_points: u32, n_tags: u32) -> (PointCloud, Vec<TagEstimate>, Vec<Zone>) {
    let mut zones = Vec::new();
    for a in 0..8 {
        for k in 0..5 {
            zones.push(Zone {
                name: format!("aisle-{a}-unit-{k}"),
                kind: "shelf".into(),
                center: Vector3::new(2.0 + 3.5 * k as f64, 1.0 + 1.8 * a as f64, 1.0),
                size: Vector3::new(1.2, 0.5, 2.0),
                yaw_rad: 0.0,
            });
        }
    }
    // Deterministic low-discrepancy samples (no RNG needed for a bench).
    let frac = |x: f64| x - x.floor();
    let mut points = Vec::with_capacity(n_points as usize);
    let mut colours = Vec::with_capacity(n_points as usize);
    for i in 0..n_points {
        let u = frac(f64::from(i) * 0.754_877_666);
        let v = frac(f64::from(i) * 0.569_840_291);
        let p = if i % 2 == 0 {
            [20.0 * u, 15.0 * v, 0.0]
        } else {
            let z = &zones[(i as usize / 2) % zones.len()];
            let front = z.center
                + Vector3::new((u - 0.5) * z.size.x, -0.5 * z.size.y, (v - 0.5) * z.size.z);
            [front.x, front.y, front.z]
        };
        points.push([p[0] as f32, p[1] as f32, p[2] as f32]);
        colours.push([(200.0 * u) as u8, 120, (200.0 * v) as u8]);
    }
    let tags = (0..n_tags)
        .map(|i| {
            let z = &zones[i as usize % zones.len()];
            let u = frac(f64::from(i) * 0.618_033_988);
            let epc: Epc = format!("3034{i:020x}")
                .parse()
                .unwrap_or_else(|_| unreachable!());
            TagEstimate {
                epc,
                position: Some(z.center + Vector3::new((u - 0.5) * 1.1, 0.0, (u - 0.5) * 1.8)),
                sigma: Some(Vector3::new(0.1 + 0.2 * u, 0.15, 0.08)),
                n_reads: 100,
                method: "pf".into(),
                flags: Vec::new(),
            }
        })
        .collect();
    (
        PointCloud {
            points,
            colours: Some(colours),
        },
        tags,
        zones,
    )
}
