//! The whole evaluation ([`evaluate_trajectories`]) and its text table.

use super::*;

/// The association of a [`TrajEvaluation`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AssociationSummary {
    /// Pose pairs found.
    pub n_pairs: usize,
    /// The allowed time difference, seconds.
    pub max_diff_s: f64,
    /// The offset added to the estimate's timestamps, seconds.
    pub offset_s: f64,
    /// The largest time difference of a pair, seconds.
    pub max_abs_dt_s: f64,
}

/// The RPE of a [`TrajEvaluation`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RpeResult {
    /// Pair spacing.
    pub delta: RpeDelta,
    /// Consecutive or all pairs.
    pub pairs: RpePairs,
    /// The trajectory whose path chose the pairs.
    pub pairs_from: PairsFrom,
    /// Translation part, metres.
    pub translation_m: PoseErrorStats,
    /// The pairs, as indices into the associated poses.
    #[serde(skip)]
    pub index_pairs: Vec<(usize, usize)>,
    /// The error of each pair, metres.
    #[serde(skip)]
    pub errors_m: Vec<f64>,
}

/// Everything [`evaluate_trajectories`] finds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrajEvaluation {
    /// Poses of the reference trajectory.
    pub n_reference: usize,
    /// Poses of the estimated trajectory.
    pub n_estimate: usize,
    /// How the poses were matched.
    pub association: AssociationSummary,
    /// The transform applied to the estimate (`None` without alignment).
    pub alignment: Option<Alignment>,
    /// APE, translation part, metres.
    pub ape_translation_m: PoseErrorStats,
    /// RPE, translation part (`None` when not asked for).
    pub rpe: Option<RpeResult>,
    /// Reference timestamp of each associated pair, seconds.
    #[serde(skip)]
    pub times_s: Vec<f64>,
    /// Associated reference poses.
    #[serde(skip)]
    pub reference: Vec<Pose>,
    /// Associated estimated poses, after the alignment.
    #[serde(skip)]
    pub estimate: Vec<Pose>,
    /// APE of each pair, metres.
    #[serde(skip)]
    pub ape_errors_m: Vec<f64>,
}

/// Associate, align, and compute the APE and RPE (translation parts) of
/// `estimate` against `reference`, as `evo_ape` and `evo_rpe` do with the
/// same settings (the RPE on the aligned estimate, as `evo_rpe -a`).
pub fn evaluate_trajectories(
    reference: &Trajectory,
    estimate: &Trajectory,
    cfg: &TrajEvalConfig,
) -> Result<TrajEvaluation, TrajEvalError> {
    let assoc = associate(reference, estimate, cfg.max_diff_s, cfg.offset_s)?;
    let n = assoc.pairs.len();
    let alignment = match cfg.align {
        AlignMode::None => None,
        mode => {
            let from: Vec<Vector3<f64>> = assoc
                .estimate
                .iter()
                .map(|p| p.translation.vector)
                .collect();
            let to: Vec<Vector3<f64>> = assoc
                .reference
                .iter()
                .map(|p| p.translation.vector)
                .collect();
            Some(umeyama(&from, &to, mode)?)
        }
    };
    let est: Vec<Pose> = match &alignment {
        Some(a) => assoc.estimate.iter().map(|p| a.apply(p)).collect(),
        None => assoc.estimate.clone(),
    };
    let ape = ape_translation(&assoc.reference, &est);
    let ape_stats = PoseErrorStats::of(&ape).ok_or_else(|| {
        TrajEvalError::InvalidConfig("the APE is not finite (NaN in a pose)".into())
    })?;
    let rpe = match cfg.rpe {
        None => None,
        Some(rc) => {
            let on = match rc.pairs_from {
                PairsFrom::Estimate => &est,
                PairsFrom::Reference => &assoc.reference,
            };
            let index_pairs = rpe_pairs(on, rc.delta, rc.pairs, rc.rel_delta_tol)?;
            let errors_m = rpe_translation(&assoc.reference, &est, &index_pairs);
            let stats = PoseErrorStats::of(&errors_m).ok_or_else(|| {
                TrajEvalError::InvalidConfig("the RPE is not finite (NaN in a pose)".into())
            })?;
            Some(RpeResult {
                delta: rc.delta,
                pairs: rc.pairs,
                pairs_from: rc.pairs_from,
                translation_m: stats,
                index_pairs,
                errors_m,
            })
        }
    };
    Ok(TrajEvaluation {
        n_reference: reference.len(),
        n_estimate: estimate.len(),
        association: AssociationSummary {
            n_pairs: n,
            max_diff_s: cfg.max_diff_s,
            offset_s: cfg.offset_s,
            max_abs_dt_s: assoc.max_abs_dt_s,
        },
        alignment,
        ape_translation_m: ape_stats,
        rpe,
        times_s: assoc.times_s,
        reference: assoc.reference,
        estimate: est,
        ape_errors_m: ape,
    })
}

impl TrajEvaluation {
    /// The result as text: the association, the alignment found, and the
    /// statistics of the APE and RPE (metres, six decimals like evo).
    pub fn table(&self) -> String {
        let a = &self.association;
        let mut items = vec![
            (
                "poses".to_string(),
                format!(
                    "reference {}, estimate {}",
                    self.n_reference, self.n_estimate
                ),
            ),
            (
                "associated".to_string(),
                format!(
                    "{} pairs (max diff {} s, offset {} s; largest |dt| {:.6} s)",
                    a.n_pairs, a.max_diff_s, a.offset_s, a.max_abs_dt_s
                ),
            ),
        ];
        match &self.alignment {
            None => items.push(("alignment".into(), "none".into())),
            Some(al) => {
                items.push((
                    "alignment".into(),
                    format!(
                        "{} Umeyama on {} pairs, estimate -> reference: x' = s R x + t",
                        al.mode, al.n_pairs
                    ),
                ));
                let m = &al.rotation;
                items.push((
                    "R".into(),
                    format!(
                        "[{:.6} {:.6} {:.6}; {:.6} {:.6} {:.6}; {:.6} {:.6} {:.6}]",
                        m[(0, 0)],
                        m[(0, 1)],
                        m[(0, 2)],
                        m[(1, 0)],
                        m[(1, 1)],
                        m[(1, 2)],
                        m[(2, 0)],
                        m[(2, 1)],
                        m[(2, 2)]
                    ),
                ));
                if let Some((axis, deg)) = al.axis_angle_deg() {
                    items.push((
                        "rotation".into(),
                        format!(
                            "{deg:.4} deg about [{:.6} {:.6} {:.6}]",
                            axis[0], axis[1], axis[2]
                        ),
                    ));
                }
                let t = al.translation_m;
                items.push(("t".into(), format!("[{:.6} {:.6} {:.6}] m", t.x, t.y, t.z)));
                items.push(("s".into(), format!("{:.6}", al.scale)));
            }
        }
        let mut out = section(
            "Trajectory evaluation (translation part, metres, as evo computes it)",
            &items,
        );
        out.push('\n');
        let mut t = Table::new(&[
            "metric", "pairs", "rmse", "mean", "median", "std", "min", "max",
        ]);
        let row = |name: String, s: &PoseErrorStats| {
            let f = |v: f64| format!("{v:.6}");
            vec![
                name,
                s.n.to_string(),
                f(s.rmse),
                f(s.mean),
                f(s.median),
                f(s.std),
                f(s.min),
                f(s.max),
            ]
        };
        t.row(row("APE".into(), &self.ape_translation_m));
        if let Some(r) = &self.rpe {
            let from = match r.pairs_from {
                PairsFrom::Estimate => "estimate",
                PairsFrom::Reference => "reference",
            };
            let mode = match r.pairs {
                RpePairs::Consecutive => "consecutive",
                RpePairs::All => "all pairs",
            };
            t.row(row(
                format!("RPE (delta {}, {mode}, from the {from})", r.delta),
                &r.translation_m,
            ));
        }
        out.push_str(&t.render(2));
        out
    }
}
