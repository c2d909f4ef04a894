//! What the scan cannot observe (module doc of [`super`], "What the scan
//! cannot observe"): the rig directions whose information, with every
//! other unknown marginalized, leaves a data sigma above
//! [`RefineConfig::unobservable_m`].

use nalgebra::{DMatrix, DVector};
use tagtwin_core::Device;

use super::problem::{Priors, Problem, State, linearize};
use super::{Block, Note, RefineConfig, RefineError, Unobserved, UnobservedKind};

/// A rank-one pin `(w, v, m)` of [`Priors::pins`].
pub(crate) type Pin = (f64, DVector<f64>, f64);

/// The rig directions (lever arms, and the clock in metres through the
/// antenna's RMS speed) the data does not determine at `s`: eigenvectors
/// of the rig block of the reduced information (the rig's own priors
/// left out, the other globals marginalized with theirs) whose data sigma
/// exceeds [`RefineConfig::unobservable_m`]. Returns a pin holding each at
/// its start value and the note that reports it.
pub(crate) fn unobservable(
    p: &Problem<'_>,
    s: &State,
    pri: &Priors,
    cfg: &RefineConfig,
    device: &Device,
) -> Result<(Vec<Pin>, Vec<Note>), RefineError> {
    // Observability of the rig: data information with the other globals
    // marginalized (their priors kept), clock in metres.
    let mut notes = Vec::new();
    let mut pins = Vec::new();
    let ng = p.n_globals();
    let n_ports = p.n_ports;
    let rig: Vec<usize> = (0..n_ports)
        .filter(|_| cfg.solves(Block::LeverArm))
        .flat_map(|j| (0..3).map(move |a| 3 * j + a))
        .chain(cfg.solves(Block::Clock).then_some(3 * n_ports))
        .collect();
    let speed_rms = {
        let ss: f64 = p
            .obs
            .iter()
            .map(|o| p.antenna(s, o).1.norm_squared())
            .sum::<f64>();
        (ss / p.obs.len().max(1) as f64).sqrt().max(1e-3)
    };
    if !rig.is_empty() {
        let mut data_pri = pri.clone();
        for &i in &rig {
            data_pri.diag[i] = 0.0;
        }
        let lin = linearize(p, s, &data_pri);
        let red = lin.reduce(0.0);
        let others: Vec<usize> = (0..ng).filter(|i| !rig.contains(i)).collect();
        let pick = |rows: &[usize], cols: &[usize]| {
            DMatrix::from_fn(rows.len(), cols.len(), |a, b| red.s[(rows[a], cols[b])])
        };
        let srr = pick(&rig, &rig);
        let m = if others.is_empty() {
            srr
        } else {
            let sro = pick(&rig, &others);
            let mut soo = pick(&others, &others);
            let ridge = 1e-12 * soo.diagonal().amax();
            for i in 0..soo.nrows() {
                soo[(i, i)] += ridge;
            }
            match super::dense::cholesky(soo) {
                Some(ch) => &srr - &sro * ch.solve(&sro.transpose()),
                None => return Err(RefineError::Singular("observability")),
            }
        };
        // Clock scaled to metres: g_clock = x / speed.
        let scal: Vec<f64> = rig
            .iter()
            .map(|&i| {
                if i == p.i_clock() {
                    1.0 / speed_rms
                } else {
                    1.0
                }
            })
            .collect();
        let ms = DMatrix::from_fn(rig.len(), rig.len(), |a, b| m[(a, b)] * scal[a] * scal[b]);
        let eig = nalgebra::SymmetricEigen::new(ms);
        for (e, lam) in eig.eigenvalues.iter().enumerate() {
            let sigma = 1.0 / lam.max(1e-30).sqrt();
            if sigma <= cfg.unobservable_m {
                continue;
            }
            let v = eig.eigenvectors.column(e);
            let mut full = DVector::zeros(ng);
            for (a, &i) in rig.iter().enumerate() {
                full[i] = v[a] * scal[a];
            }
            let norm = full.norm().max(1e-30);
            full /= norm;
            let start_g = p.globals(s);
            pins.push((1e12, full.clone(), full.dot(&start_g)));
            let clock_part = rig
                .iter()
                .position(|&i| i == p.i_clock())
                .map_or(0.0, |a| v[a]);
            let lever: Vec<(u32, [f64; 3])> = (0..n_ports)
                .filter(|_| cfg.solves(Block::LeverArm))
                .map(|j| {
                    let pos = |a: usize| rig.iter().position(|&i| i == 3 * j + a);
                    let c = |a| pos(a).map_or(0.0, |q| v[q]);
                    (device.antennas[j].port, [c(0), c(1), c(2)])
                })
                .collect();
            notes.push(Note::Unobservable(Unobserved {
                kind: if clock_part.abs() > std::f64::consts::FRAC_1_SQRT_2 {
                    UnobservedKind::Clock
                } else {
                    UnobservedKind::LeverArm
                },
                lever,
                clock_s_per_m: clock_part / speed_rms,
                data_sigma_m: sigma,
            }));
        }
    }
    Ok((pins, notes))
}
