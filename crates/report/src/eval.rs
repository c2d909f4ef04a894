//! Evaluation of tag estimates against ground truth: per-tag errors, the
//! tags that could not be compared, error statistics per method, and a
//! sigma-coverage (calibration) check.

use std::collections::{HashMap, HashSet};

use nalgebra::Vector3;
use serde::Serialize;
use tagtwin_core::{Epc, TagEstimate, TruthTag};

use crate::text::{Align, Table, num, pct};

/// Name of the summary group that pools every method.
pub const ALL_METHODS: &str = "all";

/// Probability that a 3D standard normal vector lies within radius k, for
/// k = 1, 2, 3 (chi distribution with 3 degrees of freedom): what a
/// well-calibrated estimator's [`SigmaCoverage`] should approach.
pub const EXPECTED_COVERAGE_3D: [f64; 3] = [
    0.198_748_043_098_799,
    0.738_535_870_050_889,
    0.970_709_113_465_112,
];

/// The `q`-th percentile (`q` in `[0, 100]`) of `values` with linear
/// interpolation between the closest ranks — numpy's default
/// (`numpy.percentile(values, q)`, method "linear").
///
/// `None` when `values` is empty, contains NaN, or `q` is outside `[0, 100]`.
///
/// ```
/// use tagtwin_report::percentile;
/// assert_eq!(percentile(&[1.0, 2.0, 3.0, 4.0], 90.0), Some(3.7));
/// assert_eq!(percentile(&[3.0, 1.0, 2.0], 50.0), Some(2.0));
/// ```
pub fn percentile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() || !(0.0..=100.0).contains(&q) || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let pos = q / 100.0 * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    let frac = pos - lo as f64;
    if lo == hi {
        return Some(v[lo]);
    }
    Some(v[lo] + (v[hi] - v[lo]) * frac)
}

/// The median of `values` (numpy's `median`: the mean of the two middle
/// values for an even count). `None` when empty or containing NaN.
pub fn median(values: &[f64]) -> Option<f64> {
    percentile(values, 50.0)
}

/// The error of one estimate whose tag has a true position.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TagError {
    /// Tag id.
    pub epc: Epc,
    /// The estimator that produced the estimate.
    pub method: String,
    /// Euclidean 3D error, metres.
    pub error_3d_m: f64,
    /// Horizontal error in the x-y plane of `W` (z ignored), metres.
    pub error_2d_m: f64,
    /// Signed error `estimate - truth` along x of `W`, metres.
    pub dx_m: f64,
    /// Signed error `estimate - truth` along y of `W`, metres.
    pub dy_m: f64,
    /// Signed error `estimate - truth` along z of `W`, metres.
    pub dz_m: f64,
    /// The estimate's one-sigma uncertainty per axis `[x, y, z]`, metres.
    pub sigma_m: Option<[f64; 3]>,
    /// Mahalanobis distance of the error with the per-axis sigmas
    /// (`sqrt(sum((d_i / sigma_i)^2))`); `None` without usable sigmas
    /// (absent, zero or not finite).
    pub mahalanobis: Option<f64>,
    /// Reads the estimate used.
    pub n_reads: usize,
}

/// An estimate row without a position (the estimator gave up), for a tag
/// that is in the truth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Unlocalized {
    /// Tag id.
    pub epc: Epc,
    /// The estimator that produced the row.
    pub method: String,
    /// Reads the estimator had.
    pub n_reads: usize,
    /// The reason given in the row's `note`, if any.
    pub note: Option<String>,
}

/// Statistics of a set of errors, metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Number of errors.
    pub count: usize,
    /// Mean error.
    pub mean_m: f64,
    /// Median error.
    pub median_m: f64,
    /// 90th percentile (numpy's linear interpolation, see [`percentile`]).
    pub p90_m: f64,
    /// Largest error.
    pub max_m: f64,
    /// Root mean square error.
    pub rmse_m: f64,
}

impl ErrorStats {
    /// Statistics of `errors`; `None` when empty or containing NaN.
    pub fn of(errors: &[f64]) -> Option<Self> {
        let n = errors.len();
        let median_m = median(errors)?;
        let p90_m = percentile(errors, 90.0)?;
        let max_m = errors.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Some(ErrorStats {
            count: n,
            mean_m: errors.iter().sum::<f64>() / n as f64,
            median_m,
            p90_m,
            max_m,
            rmse_m: (errors.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt(),
        })
    }
}

/// Calibration check: the fraction of tags whose error lies within 1, 2 and
/// 3 sigma, measured by the Mahalanobis distance with the per-axis sigmas.
/// Only tags with usable sigmas count. For Gaussian errors with correct
/// sigmas the fractions approach [`EXPECTED_COVERAGE_3D`]; fractions well
/// below it mean the sigmas are too small (overconfident).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SigmaCoverage {
    /// Tags with usable sigmas.
    pub count: usize,
    /// Fraction within 1 sigma.
    pub within_1: f64,
    /// Fraction within 2 sigma.
    pub within_2: f64,
    /// Fraction within 3 sigma.
    pub within_3: f64,
    /// Fraction inside the tag's own 95 % ellipsoid: squared Mahalanobis
    /// distance at most the chi-square 95 % quantile with 3 degrees of
    /// freedom ([`CHI2_3_95`]). Honest sigmas give 0.95.
    pub within_95_ellipsoid: f64,
}

/// The 95 % quantile of the chi-square distribution with 3 degrees of
/// freedom: a 3D Gaussian error lies inside `d^T S^-1 d <= 7.8147` with
/// probability 0.95.
pub const CHI2_3_95: f64 = 7.814_727_903_251_178;

/// An estimate is overconfident when it is further off than this, m ...
pub const OVERCONFIDENT_ERROR_M: f64 = 0.5;
/// ... while its sigma (the norm of the per-axis sigmas) claims less than
/// this, m.
pub const OVERCONFIDENT_SIGMA_M: f64 = 0.05;

impl SigmaCoverage {
    /// Coverage of these Mahalanobis distances; `None` when empty.
    pub fn of(distances: &[f64]) -> Option<Self> {
        if distances.is_empty() {
            return None;
        }
        let n = distances.len() as f64;
        let frac = |k: f64| distances.iter().filter(|d| **d <= k).count() as f64 / n;
        Some(SigmaCoverage {
            count: distances.len(),
            within_1: frac(1.0),
            within_2: frac(2.0),
            within_3: frac(3.0),
            within_95_ellipsoid: frac(CHI2_3_95.sqrt()),
        })
    }
}

/// Summary of one method's estimates (or of all, see [`ALL_METHODS`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MethodSummary {
    /// The method name, or [`ALL_METHODS`] for the pooled group.
    pub method: String,
    /// Estimates with a position compared with the truth.
    pub n_compared: usize,
    /// Rows without a position for tags in the truth.
    pub n_unlocalized: usize,
    /// 3D error statistics; `None` when nothing was compared.
    pub error_3d: Option<ErrorStats>,
    /// Horizontal (x-y) error statistics; `None` when nothing was compared.
    pub error_2d: Option<ErrorStats>,
    /// Sigma coverage; `None` when no compared estimate has usable sigmas.
    pub coverage: Option<SigmaCoverage>,
    /// Share of the compared tags that are overconfident: error above
    /// [`OVERCONFIDENT_ERROR_M`] with a sigma below [`OVERCONFIDENT_SIGMA_M`]
    /// (the worst output an estimator can give); 0 without compared tags.
    pub overconfident: f64,
}

/// Why a tag (or a row) is not among a summary's errors.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "reason")]
pub enum LeftOutReason {
    /// The tag is in the truth but the estimates have no row of it (of
    /// the summary's method).
    NoRow,
    /// The row has no position (the estimator gave up), with its note.
    NoPosition {
        /// The row's note (why).
        note: Option<String>,
    },
    /// The row repeats an earlier row of the same EPC and method.
    RepeatedRow,
    /// The row's tag is not in the truth.
    NotInTruth,
}

impl std::fmt::Display for LeftOutReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LeftOutReason::NoRow => f.write_str("no row"),
            LeftOutReason::NoPosition { note: None } => f.write_str("no position"),
            LeftOutReason::NoPosition { note: Some(n) } => write!(f, "no position: {n}"),
            LeftOutReason::RepeatedRow => f.write_str("repeated row"),
            LeftOutReason::NotInTruth => f.write_str("not in the truth"),
        }
    }
}

/// A tag or row a summary leaves out, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LeftOut {
    /// The tag.
    pub epc: Epc,
    /// Why.
    #[serde(flatten)]
    pub reason: LeftOutReason,
}

/// What one summary of [`Evaluation::summary`] is over: how many tags of
/// the truth it compares and what it leaves out.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SummaryScope {
    /// The summary's method (or [`ALL_METHODS`]).
    pub method: String,
    /// Distinct tags of the truth.
    pub n_truth: usize,
    /// Distinct tags of the truth the summary has an error for.
    pub n_compared_tags: usize,
    /// What it leaves out, in truth order then estimate order: tags of the
    /// truth without a compared row, rows without a position, repeated
    /// rows, rows of tags not in the truth.
    pub left_out: Vec<LeftOut>,
}

/// The result of [`evaluate`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Evaluation {
    /// One entry per estimate with a position whose tag is in the truth, in
    /// estimate order.
    pub tags: Vec<TagError>,
    /// Tags in the truth with no estimate row at all, in truth order.
    pub missing: Vec<Epc>,
    /// Estimate rows without a position for tags in the truth.
    pub unlocalized: Vec<Unlocalized>,
    /// Tags estimated (with or without a position) but not in the truth, in
    /// estimate order, each once.
    pub extra: Vec<Epc>,
    /// Rows left out because an earlier row has the same EPC and method
    /// (the first counts), one entry per row left out, in estimate order.
    pub duplicates: Vec<Epc>,
    /// One summary per method in order of first appearance, then the pooled
    /// [`ALL_METHODS`] group.
    pub summary: Vec<MethodSummary>,
    /// Per summary (same order): the subset of the truth it is over and
    /// what it leaves out, and why (empty for an evaluation built by hand).
    pub scopes: Vec<SummaryScope>,
}

/// Mahalanobis distance of `d` with per-axis `sigma`, if all sigmas are
/// positive and finite.
fn mahalanobis(d: &Vector3<f64>, sigma: &Vector3<f64>) -> Option<f64> {
    if sigma.iter().all(|s| s.is_finite() && *s > 0.0) {
        Some(d.component_div(sigma).norm())
    } else {
        None
    }
}

/// Whether a tag's estimate is overconfident (see
/// [`MethodSummary::overconfident`]).
pub fn is_overconfident(t: &TagError) -> bool {
    t.error_3d_m > OVERCONFIDENT_ERROR_M
        && t.sigma_m.is_some_and(|s| {
            let n = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
            n.is_finite() && n < OVERCONFIDENT_SIGMA_M
        })
}

/// Compare `estimates` with `truth`.
///
/// Every estimate row is judged on its own, so a file mixing methods (one
/// row per tag and method) is evaluated per method; a second row of the
/// same EPC and method is left out and listed in
/// [`Evaluation::duplicates`], so no tag counts twice. When the truth lists
/// an EPC twice, the first position counts.
pub fn evaluate(truth: &[TruthTag], estimates: &[TagEstimate]) -> Evaluation {
    let mut truth_of: HashMap<&Epc, Vector3<f64>> = HashMap::with_capacity(truth.len());
    for t in truth {
        truth_of.entry(&t.epc).or_insert(t.position);
    }
    let estimated: HashSet<&Epc> = estimates.iter().map(|e| &e.epc).collect();

    let mut tags = Vec::new();
    let mut unlocalized = Vec::new();
    let mut extra = Vec::new();
    let mut extra_seen = HashSet::new();
    let mut methods: Vec<&str> = Vec::new();
    let mut duplicates = Vec::new();
    // Per row left out before the comparison: (method, what).
    let mut rows_out: Vec<(&str, LeftOut)> = Vec::new();
    let mut rows_seen: HashSet<(&Epc, &str)> = HashSet::new();
    for est in estimates {
        let out = |reason| LeftOut {
            epc: est.epc.clone(),
            reason,
        };
        if !rows_seen.insert((&est.epc, est.method.as_str())) {
            duplicates.push(est.epc.clone());
            rows_out.push((&est.method, out(LeftOutReason::RepeatedRow)));
            continue;
        }
        if !methods.contains(&est.method.as_str()) {
            methods.push(&est.method);
        }
        let Some(true_pos) = truth_of.get(&est.epc) else {
            if extra_seen.insert(&est.epc) {
                extra.push(est.epc.clone());
            }
            rows_out.push((&est.method, out(LeftOutReason::NotInTruth)));
            continue;
        };
        let Some(pos) = est.position else {
            unlocalized.push(Unlocalized {
                epc: est.epc.clone(),
                method: est.method.clone(),
                n_reads: est.n_reads,
                note: est.note(),
            });
            continue;
        };
        let d = pos - true_pos;
        tags.push(TagError {
            epc: est.epc.clone(),
            method: est.method.clone(),
            error_3d_m: d.norm(),
            error_2d_m: d.xy().norm(),
            dx_m: d.x,
            dy_m: d.y,
            dz_m: d.z,
            sigma_m: est.sigma.map(|s| [s.x, s.y, s.z]),
            mahalanobis: est.sigma.and_then(|s| mahalanobis(&d, &s)),
            n_reads: est.n_reads,
        });
    }

    let mut seen_missing = HashSet::new();
    let missing = truth
        .iter()
        .filter(|t| !estimated.contains(&t.epc) && seen_missing.insert(&t.epc))
        .map(|t| t.epc.clone())
        .collect();

    let summarize = |name: &str, pick: &dyn Fn(&str) -> bool| {
        let rows: Vec<&TagError> = tags.iter().filter(|t| pick(&t.method)).collect();
        let e3: Vec<f64> = rows.iter().map(|t| t.error_3d_m).collect();
        let e2: Vec<f64> = rows.iter().map(|t| t.error_2d_m).collect();
        let m: Vec<f64> = rows.iter().filter_map(|t| t.mahalanobis).collect();
        MethodSummary {
            method: name.to_string(),
            n_compared: rows.len(),
            n_unlocalized: unlocalized.iter().filter(|u| pick(&u.method)).count(),
            error_3d: ErrorStats::of(&e3),
            error_2d: ErrorStats::of(&e2),
            coverage: SigmaCoverage::of(&m),
            overconfident: if rows.is_empty() {
                0.0
            } else {
                rows.iter().filter(|t| is_overconfident(t)).count() as f64 / rows.len() as f64
            },
        }
    };
    let mut summary: Vec<MethodSummary> = methods
        .iter()
        .map(|m| summarize(m, &|x: &str| x == *m))
        .collect();
    summary.push(summarize(ALL_METHODS, &|_: &str| true));

    // The scope of each summary: every distinct truth tag either has a
    // compared row of the method, or is left out with the reason of its
    // row (no position) or for having none.
    let mut truth_epcs: Vec<&Epc> = Vec::new();
    let mut seen = HashSet::new();
    for t in truth {
        if seen.insert(&t.epc) {
            truth_epcs.push(&t.epc);
        }
    }
    let scope = |name: &str, pick: &dyn Fn(&str) -> bool| {
        let compared: HashSet<&Epc> = tags
            .iter()
            .filter(|t| pick(&t.method))
            .map(|t| &t.epc)
            .collect();
        let mut left_out = Vec::new();
        for e in &truth_epcs {
            if compared.contains(e) {
                continue;
            }
            let reason = match unlocalized.iter().find(|u| &u.epc == *e && pick(&u.method)) {
                Some(u) => LeftOutReason::NoPosition {
                    note: u.note.clone(),
                },
                None => LeftOutReason::NoRow,
            };
            left_out.push(LeftOut {
                epc: (*e).clone(),
                reason,
            });
        }
        left_out.extend(
            rows_out
                .iter()
                .filter(|(m, _)| pick(m))
                .map(|(_, o)| o.clone()),
        );
        SummaryScope {
            method: name.to_string(),
            n_truth: truth_epcs.len(),
            n_compared_tags: compared.len(),
            left_out,
        }
    };
    let mut scopes: Vec<SummaryScope> = methods
        .iter()
        .map(|m| scope(m, &|x: &str| x == *m))
        .collect();
    scopes.push(scope(ALL_METHODS, &|_: &str| true));

    Evaluation {
        tags,
        missing,
        unlocalized,
        extra,
        duplicates,
        summary,
        scopes,
    }
}

impl Evaluation {
    /// The pooled summary over all methods.
    pub fn overall(&self) -> Option<&MethodSummary> {
        self.summary.iter().rev().find(|s| s.method == ALL_METHODS)
    }

    /// The summary of one method.
    pub fn method(&self, name: &str) -> Option<&MethodSummary> {
        self.summary[..self.summary.len().saturating_sub(1)]
            .iter()
            .find(|s| s.method == name)
    }

    /// Distinct methods, in order of first appearance (the pooled group
    /// excluded).
    pub fn methods(&self) -> Vec<&str> {
        let n = self.summary.len().saturating_sub(1);
        self.summary[..n]
            .iter()
            .map(|s| s.method.as_str())
            .collect()
    }

    /// A readable report: the per-tag table, the tags that could not be
    /// compared, and the summary table (errors in metres).
    pub fn table(&self) -> String {
        let mut out = String::new();
        out.push_str(&format!(
            "Per-tag errors ({} compared, metres)\n",
            self.tags.len()
        ));
        let mut t = Table::new(&[
            "epc", "method", "err3d", "err2d", "dx", "dy", "dz", "sx", "sy", "sz", "mahal", "reads",
        ])
        .align(1, Align::Left);
        for e in &self.tags {
            let s = |i: usize| num(e.sigma_m.map(|s| s[i]), 3);
            t.row(vec![
                e.epc.to_string(),
                e.method.clone(),
                num(Some(e.error_3d_m), 3),
                num(Some(e.error_2d_m), 3),
                num(Some(e.dx_m), 3),
                num(Some(e.dy_m), 3),
                num(Some(e.dz_m), 3),
                s(0),
                s(1),
                s(2),
                num(e.mahalanobis, 2),
                e.n_reads.to_string(),
            ]);
        }
        out.push_str(&t.render(2));

        if !self.unlocalized.is_empty() {
            out.push_str(&format!("\nUnlocalized ({})\n", self.unlocalized.len()));
            let mut t = Table::new(&["epc", "method", "reads", "note"])
                .align(1, Align::Left)
                .align(3, Align::Left);
            for u in &self.unlocalized {
                t.row(vec![
                    u.epc.to_string(),
                    u.method.clone(),
                    u.n_reads.to_string(),
                    u.note.clone().unwrap_or_default(),
                ]);
            }
            out.push_str(&t.render(2));
        }
        let list = |title: &str, epcs: &[Epc], out: &mut String| {
            if !epcs.is_empty() {
                out.push_str(&format!("\n{title} ({})\n", epcs.len()));
                for e in epcs {
                    out.push_str(&format!("  {e}\n"));
                }
            }
        };
        list("In the truth but not estimated", &self.missing, &mut out);
        list("Estimated but not in the truth", &self.extra, &mut out);
        list(
            "Repeated rows left out (an earlier row has the same epc and method)",
            &self.duplicates,
            &mut out,
        );

        out.push_str("\nSummary (metres; coverage: share within k sigma, Gaussian expects ");
        out.push_str(&format!(
            "{}/{}/{})\n",
            pct(EXPECTED_COVERAGE_3D[0]),
            pct(EXPECTED_COVERAGE_3D[1]),
            pct(EXPECTED_COVERAGE_3D[2])
        ));
        let mut t = Table::new(&[
            "method", "n", "unloc", "dim", "mean", "median", "p90", "max", "rmse", "1sig", "2sig",
            "3sig",
        ])
        .align(3, Align::Left);
        for s in &self.summary {
            for (dim, stats) in [("3D", s.error_3d), ("2D", s.error_2d)] {
                let first = dim == "3D";
                let cov = |f: fn(&SigmaCoverage) -> f64| match (first, &s.coverage) {
                    (true, Some(c)) => pct(f(c)),
                    _ => String::new(),
                };
                t.row(vec![
                    if first {
                        s.method.clone()
                    } else {
                        String::new()
                    },
                    if first {
                        s.n_compared.to_string()
                    } else {
                        String::new()
                    },
                    if first {
                        s.n_unlocalized.to_string()
                    } else {
                        String::new()
                    },
                    dim.to_string(),
                    num(stats.map(|x| x.mean_m), 3),
                    num(stats.map(|x| x.median_m), 3),
                    num(stats.map(|x| x.p90_m), 3),
                    num(stats.map(|x| x.max_m), 3),
                    num(stats.map(|x| x.rmse_m), 3),
                    cov(|c| c.within_1),
                    cov(|c| c.within_2),
                    cov(|c| c.within_3),
                ]);
            }
        }
        out.push_str(&t.render(2));
        out.push_str(&self.scope_lines());
        out
    }

    /// For each summary, the subset of the truth it is over and what it
    /// left out, and why (a few EPCs of each reason; the full lists are
    /// above and in the JSON).
    fn scope_lines(&self) -> String {
        let mut out = String::new();
        for sc in &self.scopes {
            let mut line = format!(
                "  {}: {} of {} truth tags compared",
                sc.method, sc.n_compared_tags, sc.n_truth
            );
            // Group by reason kind, keeping the first note of each.
            let mut groups: Vec<(String, Vec<&LeftOut>)> = Vec::new();
            for o in &sc.left_out {
                let kind = match &o.reason {
                    LeftOutReason::NoPosition { .. } => "no position".to_string(),
                    r => r.to_string(),
                };
                match groups.iter_mut().find(|(k, _)| *k == kind) {
                    Some((_, v)) => v.push(o),
                    None => groups.push((kind, vec![o])),
                }
            }
            for (i, (kind, v)) in groups.iter().enumerate() {
                line.push_str(if i == 0 { "; left out: " } else { ", " });
                let shown: Vec<String> = v
                    .iter()
                    .take(3)
                    .map(|o| match &o.reason {
                        LeftOutReason::NoPosition { note: Some(n) } => format!("{} ({n})", o.epc),
                        _ => o.epc.to_string(),
                    })
                    .collect();
                let more = if v.len() > 3 { ", ..." } else { "" };
                line.push_str(&format!("{} {kind} ({}{more})", v.len(), shown.join(", ")));
            }
            out.push_str(&line);
            out.push('\n');
        }
        if out.is_empty() {
            return out;
        }
        format!("\nWhat each summary is over\n{out}")
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn epc(s: &str) -> Epc {
        s.parse().unwrap()
    }

    fn truth(e: &str, x: f64, y: f64, z: f64) -> TruthTag {
        TruthTag::new(epc(e), Vector3::new(x, y, z))
    }

    fn est(e: &str, x: f64, y: f64, z: f64, method: &str) -> TagEstimate {
        TagEstimate {
            epc: epc(e),
            position: Some(Vector3::new(x, y, z)),
            sigma: None,
            n_reads: 10,
            method: method.to_string(),
            flags: Vec::new(),
        }
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    #[test]
    fn a_summary_over_a_subset_says_what_it_left_out_and_why() {
        let truth = vec![
            truth("01", 0.0, 0.0, 0.0),
            truth("02", 1.0, 0.0, 0.0),
            truth("03", 2.0, 0.0, 0.0),
            truth("04", 3.0, 0.0, 0.0),
        ];
        let mut gave_up = est("02", 0.0, 0.0, 0.0, "pf");
        gave_up.position = None;
        gave_up.flags = vec!["no read inside the search region".into()];
        let ests = vec![
            est("01", 0.1, 0.0, 0.0, "pf"),
            gave_up,
            est("01", 0.2, 0.0, 0.0, "pf"),
            est("09", 0.0, 0.0, 0.0, "pf"),
            est("03", 2.0, 0.5, 0.0, "sar"),
        ];
        let ev = evaluate(&truth, &ests);
        let pf = &ev.scopes[0];
        assert_eq!(
            (pf.method.as_str(), pf.n_truth, pf.n_compared_tags),
            ("pf", 4, 1)
        );
        let reasons: Vec<(String, String)> = pf
            .left_out
            .iter()
            .map(|o| (o.epc.to_string(), o.reason.to_string()))
            .collect();
        let want = [
            ("02", "no position: no read inside the search region"),
            ("03", "no row"),
            ("04", "no row"),
            ("01", "repeated row"),
            ("09", "not in the truth"),
        ];
        let want: Vec<(String, String)> = want
            .iter()
            .map(|(e, r)| (epc(e).to_string(), r.to_string()))
            .collect();
        assert_eq!(reasons, want);
        let all = ev.scopes.last().unwrap();
        assert_eq!((all.n_compared_tags, all.left_out.len()), (2, 4));
        let t = ev.table();
        assert!(
            t.contains("pf: 1 of 4 truth tags compared; left out: 1 no position"),
            "{t}"
        );
        assert!(
            t.contains("sar: 1 of 4 truth tags compared; left out: 3 no row"),
            "{t}"
        );
        let json = serde_json::to_value(&ev).unwrap();
        assert_eq!(json["scopes"][0]["left_out"][0]["reason"], "no_position");
    }

    #[test]
    fn percentile_matches_numpy() {
        // numpy.percentile(x, q) reference values.
        assert_eq!(percentile(&[1.0, 2.0, 3.0, 4.0], 90.0), Some(3.7));
        assert_eq!(percentile(&[3.0, 1.0, 2.0], 50.0), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        close(percentile(&[3.0, 4.0, 5.0], 90.0).unwrap(), 4.8);
        // np.percentile([10, 7, 4, 3, 2, 1], 25) = 2.25; 75 -> 6.25; 0/100 are min/max.
        let v = [10.0, 7.0, 4.0, 3.0, 2.0, 1.0];
        close(percentile(&v, 25.0).unwrap(), 2.25);
        close(percentile(&v, 75.0).unwrap(), 6.25);
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 100.0), Some(10.0));
        assert_eq!(percentile(&[5.0], 37.0), Some(5.0));
        assert_eq!(percentile(&[], 50.0), None);
        assert_eq!(percentile(&[1.0, f64::NAN], 50.0), None);
        assert_eq!(percentile(&[1.0], 101.0), None);
    }

    #[test]
    fn errors_3_4_5() {
        // Errors of 3, 4 and 5 m along different axes.
        let truth = vec![
            truth("01", 0.0, 0.0, 0.0),
            truth("02", 1.0, 1.0, 1.0),
            truth("03", 0.0, 0.0, 0.0),
        ];
        let ests = vec![
            est("01", 3.0, 0.0, 0.0, "rssi"),
            est("02", 1.0, 5.0, 1.0, "rssi"),
            est("03", 0.0, 3.0, 4.0, "rssi"),
        ];
        let ev = evaluate(&truth, &ests);
        assert_eq!(ev.tags.len(), 3);
        let e3: Vec<f64> = ev.tags.iter().map(|t| t.error_3d_m).collect();
        assert_eq!(e3, vec![3.0, 4.0, 5.0]);
        // 2D ignores z: tag 03 is 3 m off horizontally, 4 m vertically.
        close(ev.tags[2].error_2d_m, 3.0);
        assert_eq!(
            (ev.tags[2].dx_m, ev.tags[2].dy_m, ev.tags[2].dz_m),
            (0.0, 3.0, 4.0)
        );
        assert_eq!(
            (ev.tags[1].dx_m, ev.tags[1].dy_m, ev.tags[1].dz_m),
            (0.0, 4.0, 0.0)
        );
        let all = ev.overall().unwrap();
        let s = all.error_3d.unwrap();
        assert_eq!(s.count, 3);
        close(s.mean_m, 4.0);
        close(s.median_m, 4.0);
        close(s.p90_m, 4.8);
        close(s.max_m, 5.0);
        close(s.rmse_m, (50.0f64 / 3.0).sqrt());
        let s2 = all.error_2d.unwrap();
        // 2D errors 3, 4, 3.
        close(s2.mean_m, 10.0 / 3.0);
        close(s2.max_m, 4.0);
        close(s2.median_m, 3.0);
        assert!(ev.missing.is_empty() && ev.extra.is_empty() && ev.unlocalized.is_empty());
        assert_eq!(ev.methods(), vec!["rssi"]);
        assert_eq!(ev.method("rssi").unwrap().error_3d, all.error_3d);
        assert!(all.coverage.is_none());
    }

    #[test]
    fn missing_extra_unlocalized() {
        let truth = vec![
            truth("01", 0.0, 0.0, 0.0),
            truth("02", 0.0, 0.0, 0.0),
            truth("03", 0.0, 0.0, 0.0),
        ];
        let ests = vec![
            est("01", 1.0, 0.0, 0.0, "m"),
            TagEstimate::unlocalized(epc("02"), 3, "m", "too few reads"),
            est("99", 1.0, 0.0, 0.0, "m"),
            TagEstimate::unlocalized(epc("99"), 0, "m", "no reads"),
        ];
        let ev = evaluate(&truth, &ests);
        assert_eq!(ev.tags.len(), 1);
        assert_eq!(ev.missing, vec![epc("03")]);
        assert_eq!(ev.extra, vec![epc("99")]);
        assert_eq!(ev.unlocalized.len(), 1);
        assert_eq!(ev.unlocalized[0].epc, epc("02"));
        assert_eq!(ev.unlocalized[0].note.as_deref(), Some("too few reads"));
        assert_eq!(ev.overall().unwrap().n_unlocalized, 1);
        let text = ev.table();
        assert!(text.contains("too few reads"));
        assert!(text.contains("In the truth but not estimated (1)\n  03\n"));
        assert!(text.contains("Estimated but not in the truth (1)\n  99\n"));
    }

    #[test]
    fn groups_by_method() {
        let truth = vec![truth("01", 0.0, 0.0, 0.0), truth("02", 0.0, 0.0, 0.0)];
        let ests = vec![
            est("01", 1.0, 0.0, 0.0, "phase"),
            est("01", 2.0, 0.0, 0.0, "rssi"),
            est("02", 0.0, 3.0, 0.0, "phase"),
            est("02", 0.0, 0.0, 6.0, "rssi"),
        ];
        let ev = evaluate(&truth, &ests);
        assert_eq!(ev.methods(), vec!["phase", "rssi"]);
        assert_eq!(ev.summary.len(), 3);
        let p = ev.method("phase").unwrap().error_3d.unwrap();
        let r = ev.method("rssi").unwrap().error_3d.unwrap();
        let a = ev.overall().unwrap().error_3d.unwrap();
        assert_eq!((p.count, p.mean_m, p.max_m), (2, 2.0, 3.0));
        assert_eq!((r.count, r.mean_m, r.max_m), (2, 4.0, 6.0));
        assert_eq!((a.count, a.mean_m, a.max_m), (4, 3.0, 6.0));
        // rssi's 2D errors are 2 and 0 (the 6 m error is vertical).
        let r2 = ev.method("rssi").unwrap().error_2d.unwrap();
        assert_eq!((r2.mean_m, r2.max_m), (1.0, 2.0));
        assert!(ev.method("all").is_none());
        let text = ev.table();
        for m in ["phase", "rssi", "all"] {
            assert!(
                text.lines().any(|l| l.trim_start().starts_with(m)),
                "{m} row in\n{text}"
            );
        }
    }

    #[test]
    fn sigma_coverage() {
        // Sigma 1 m on every axis except tag 04 (2 m on x). Mahalanobis:
        // 0.5, 1.5, 2.5 (along different axes), 4.0/2 = 2.0, and tag 05 without sigma.
        let truth: Vec<TruthTag> = ["01", "02", "03", "04", "05"]
            .iter()
            .map(|e| truth(e, 0.0, 0.0, 0.0))
            .collect();
        let mut ests = vec![
            est("01", 0.5, 0.0, 0.0, "m"),
            est("02", 0.0, 1.5, 0.0, "m"),
            est("03", 0.0, 0.0, 2.5, "m"),
            est("04", 4.0, 0.0, 0.0, "m"),
            est("05", 9.0, 0.0, 0.0, "m"),
        ];
        for e in ests.iter_mut().take(4) {
            e.sigma = Some(Vector3::new(1.0, 1.0, 1.0));
        }
        ests[3].sigma = Some(Vector3::new(2.0, 1.0, 1.0));
        let ev = evaluate(&truth, &ests);
        close(ev.tags[3].mahalanobis.unwrap(), 2.0);
        assert!(ev.tags[4].mahalanobis.is_none());
        let c = ev.overall().unwrap().coverage.unwrap();
        assert_eq!(c.count, 4);
        assert_eq!((c.within_1, c.within_2, c.within_3), (0.25, 0.75, 1.0));
        // Per-axis scaling: a 1 m error with sigmas (1, 0.5, 0.5) split over y and z.
        let d = Vector3::new(0.0, 0.6, 0.8);
        close(mahalanobis(&d, &Vector3::new(1.0, 0.5, 0.5)).unwrap(), 2.0);
        assert!(mahalanobis(&d, &Vector3::new(1.0, 0.0, 0.5)).is_none());
    }

    #[test]
    fn empty_inputs() {
        let ev = evaluate(&[], &[]);
        assert_eq!(ev.summary.len(), 1);
        assert!(ev.overall().unwrap().error_3d.is_none());
        assert!(ev.table().contains("all"));
        let json = serde_json::to_string(&ev).unwrap();
        assert!(json.contains("\"method\":\"all\""));
    }
}
