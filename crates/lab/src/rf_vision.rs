//! RF Vision (Deyle et al.): fuse the RSSI image of a tag with a camera
//! image and a registered depth image to pick the tagged object in 3D
//! (eqs. 1-5), and the paper's evaluation in simulation: its 18 trials with
//! and without the RSSI image, a larger randomized set, and bearing
//! estimation over randomized scenes.
//!
//! Everything here works on values in memory; reading the files of a real
//! scan and writing the montage is the CLI's job.

use std::time::Instant;

use nalgebra::Point3;
use rayon::prelude::*;
use tagtwin_core::{Camera, DepthImage, Device, Epc, EpcError, Pose, ReadLog, RgbImage};
use tagtwin_locate::pipeline::Progress;
use tagtwin_report::Rate;
use tagtwin_rfvision::VisionError;
use tagtwin_rfvision::bearing::{BearingOptions, estimate_bearing};
use tagtwin_rfvision::colour::{
    ColourBins, ColourModel, ColourSmoothing, ObjectPixels, background_histogram, object_histogram,
};
use tagtwin_rfvision::fusion::{
    Fusion, FusionInput, FusionModels, FusionOptions, RssiModel, RssiTrainOptions, Term, fuse,
};
use tagtwin_rfvision::register::{RegisterOptions, registered_rssi};
use tagtwin_rfvision::rssi_image::{RssiImageOptions, rssi_image};
use tagtwin_sim::pantilt::{Spread, Trial, paper_trials, random_trial};

/// Scenes of the paper's evaluation (its 18 trials: 6 scenes of 3 tagged
/// objects).
const PAPER_SCENES: usize = 6;

/// Seed offset of the scenes the RSSI model is learned from (disjoint from
/// the test scenes).
const TRAIN_SEED_OFFSET: u64 = 500_000;

/// Seed offset of the bearing scenes.
const BEARING_SEED_OFFSET: u64 = 100_000;

/// What can go wrong in a fusion or the evaluation.
#[derive(Debug, thiserror::Error)]
pub enum RfVisionError {
    /// The requested object's database image gives no colour histogram
    /// (e.g. no object pixels in it).
    #[error("the object's database image")]
    ObjectImage(#[source] VisionError),
    /// An RSSI image, its registration, the colour model, the fusion or
    /// the training of the RSSI model failed.
    #[error(transparent)]
    Vision(#[from] VisionError),
    /// A simulated object's tag is not a valid EPC.
    #[error("{epc}: {source}")]
    BadEpc {
        /// The text that failed to parse.
        epc: String,
        /// Why.
        source: EpcError,
    },
    /// A simulated trial has no database image for a requested object.
    #[error("the trial has no database image for {epc}")]
    NoObjectImage {
        /// The requested object's tag.
        epc: String,
    },
}

/// Everything one fusion needs, in memory.
pub struct Case<'a> {
    /// The scan.
    pub reads: &'a ReadLog,
    /// The antennas.
    pub device: &'a Device,
    /// The camera.
    pub camera: &'a Camera,
    /// Colour image.
    pub rgb: &'a RgbImage,
    /// Depth image.
    pub depth: &'a DepthImage,
    /// The requested tag.
    pub epc: &'a Epc,
    /// Its database image.
    pub object_image: &'a RgbImage,
    /// Environment images for the background histogram.
    pub background: &'a [&'a RgbImage],
    /// `T_WD`, for the point in the world.
    pub world_from_device: Option<&'a Pose>,
}

/// One labelled example for learning the RSSI model: a tagged object's
/// RSSI image registered to the camera, and the mask of its pixels.
pub type LabelledExample = (Vec<f32>, Vec<bool>);

/// Whether a fusion uses the RSSI image (the paper's comparison is with
/// and without it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RssiUse {
    /// Fuse the registered RSSI image with colour and depth.
    With,
    /// Colour and depth only.
    Without,
}

/// The RSSI image of `case.epc` registered to the camera.
pub fn registered(case: &Case<'_>) -> Result<Vec<f32>, RfVisionError> {
    let im = rssi_image(
        case.reads,
        case.device,
        case.epc,
        &RssiImageOptions::default(),
    )?;
    Ok(registered_rssi(
        &im,
        case.camera,
        Some(case.depth),
        &RegisterOptions::default(),
    )?)
}

/// Fuse one case: the colour model from the object's database image
/// against the background images, the RSSI image if `rssi` says so, and
/// `rssi_model` for its feature.
pub fn fuse_case(
    case: &Case<'_>,
    rssi_model: &RssiModel,
    rssi: RssiUse,
) -> Result<Fusion, RfVisionError> {
    let bins = ColourBins::default();
    let object = object_histogram(case.object_image, ObjectPixels::default(), bins)
        .map_err(RfVisionError::ObjectImage)?;
    let background = background_histogram(case.background, bins)?;
    let colour = ColourModel::new(&object, &background, &ColourSmoothing::default())?;
    let reg = match rssi {
        RssiUse::With => Some(registered(case)?),
        RssiUse::Without => None,
    };
    let input = FusionInput {
        rgb: case.rgb,
        depth: case.depth,
        registered_rssi: reg.as_deref(),
        camera: case.camera,
        world_from_device: case.world_from_device,
    };
    let models = FusionModels {
        rssi: Some(rssi_model),
        colour: Some(&colour),
    };
    let opts = FusionOptions {
        rssi: match rssi {
            RssiUse::With => Term::Use,
            RssiUse::Without => Term::Ignore,
        },
        ..FusionOptions::default()
    };
    Ok(fuse(&input, &models, &opts)?)
}

/// The labelled examples of one trial: per tagged object, its registered
/// RSSI image and its pixel mask (objects without an RSSI image are left
/// out).
fn examples_of(trial: &Trial) -> Vec<LabelledExample> {
    let imgs = trial.images();
    trial
        .objects
        .iter()
        .filter_map(|o| {
            let epc: Epc = o.epc.parse().ok()?;
            let im = rssi_image(
                trial.reads(),
                trial.device(),
                &epc,
                &RssiImageOptions::default(),
            )
            .ok()?;
            let reg = registered_rssi(
                &im,
                trial.camera(),
                Some(trial.depth()),
                &RegisterOptions::default(),
            )
            .ok()?;
            let label = (o.object + 1) as u16;
            let mask = imgs.labels.iter().map(|l| *l == label).collect();
            Some((reg, mask))
        })
        .collect()
}

/// Learn the RSSI model from simulated trials.
pub fn train_on(trials: &[Trial]) -> Result<RssiModel, RfVisionError> {
    let ex: Vec<LabelledExample> = trials.par_iter().flat_map(examples_of).collect();
    train_model(&ex)
}

/// The labelled examples of one scan: for the `i`-th of `tags` (pixels
/// labelled `i + 1` in `labels`), its registered RSSI image and its pixel
/// mask. Tags that are `None` or that the scan gives no RSSI image for are
/// left out.
pub fn labelled_examples(
    reads: &ReadLog,
    device: &Device,
    camera: &Camera,
    depth: &DepthImage,
    labels: &DepthImage,
    tags: &[Option<Epc>],
) -> Result<Vec<LabelledExample>, RfVisionError> {
    let mut ex = Vec::new();
    for (i, epc) in tags.iter().enumerate() {
        let Some(epc) = epc else {
            continue;
        };
        let Ok(im) = rssi_image(reads, device, epc, &RssiImageOptions::default()) else {
            continue;
        };
        let reg = registered_rssi(&im, camera, Some(depth), &RegisterOptions::default())?;
        let mask: Vec<bool> = labels
            .data
            .iter()
            .map(|l| usize::from(*l) == i + 1)
            .collect();
        ex.push((reg, mask));
    }
    Ok(ex)
}

/// Learn the RSSI model from labelled examples (registered RSSI image,
/// object mask).
pub fn train_model(examples: &[LabelledExample]) -> Result<RssiModel, RfVisionError> {
    let refs: Vec<(&[f32], &[bool])> = examples
        .iter()
        .map(|(r, m)| (r.as_slice(), m.as_slice()))
        .collect();
    Ok(RssiModel::train(&refs, &RssiTrainOptions::default())?)
}

/// One requested object of a trial, fused with and without the RSSI image,
/// judged against the trial's truth (the 3D point within `margin_m` of the
/// object's surface).
struct Judged {
    /// Success with the RSSI image.
    with: bool,
    /// Success without it.
    without: bool,
    /// The fusion with the RSSI image.
    fusion: Fusion,
}

fn judge(
    trial: &Trial,
    epc: &str,
    model: &RssiModel,
    margin_m: f64,
) -> Result<Judged, RfVisionError> {
    let e: Epc = epc.parse().map_err(|source| RfVisionError::BadEpc {
        epc: epc.to_string(),
        source,
    })?;
    let obj = trial
        .object_image(epc)
        .ok_or_else(|| RfVisionError::NoObjectImage {
            epc: epc.to_string(),
        })?;
    let wd = trial.world_from_device();
    let rgb = trial.rgb();
    let bg = [rgb];
    let case = Case {
        reads: trial.reads(),
        device: trial.device(),
        camera: trial.camera(),
        rgb,
        depth: trial.depth(),
        epc: &e,
        object_image: obj,
        background: &bg,
        world_from_device: Some(&wd),
    };
    let on = |f: &Fusion| {
        f.selected
            .point_in_world
            .is_some_and(|p| trial.on_object(epc, &Point3::from(p), margin_m))
    };
    let with = fuse_case(&case, model, RssiUse::With)?;
    let without = fuse_case(&case, model, RssiUse::Without)?;
    Ok(Judged {
        with: on(&with),
        without: on(&without),
        fusion: with,
    })
}

/// Configuration of the evaluation.
#[derive(Clone, Debug)]
pub struct RfVisionEval {
    /// Randomized fusion trials (scenes; each has several tagged objects).
    pub scenes: usize,
    /// Randomized bearing scenes.
    pub bearing_scenes: usize,
    /// Scenes for learning the RSSI model (the paper: 60 labelled
    /// observations; disjoint seeds from the test scenes).
    pub train_scenes: usize,
    /// First seed of the randomized scenes.
    pub seed: u64,
    /// A 3D point within this of the object's surface counts as on it, m.
    pub margin_m: f64,
    /// Render the first paper trial's montage (the paper's Fig. 6).
    pub montage: Montage,
}

/// Whether the evaluation renders the Fig. 6 montage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Montage {
    /// Render it.
    Render,
    /// Leave it out.
    Skip,
}

impl Default for RfVisionEval {
    fn default() -> Self {
        RfVisionEval {
            scenes: 70,
            bearing_scenes: 40,
            train_scenes: 20,
            seed: 1000,
            margin_m: 0.02,
            montage: Montage::Render,
        }
    }
}

/// The results of the evaluation.
#[derive(Debug, serde::Serialize)]
pub struct EvalReport {
    /// The paper's 18 trials with the RSSI image.
    pub paper_with: Rate,
    /// The same without it.
    pub paper_without: Rate,
    /// Randomized trials with the RSSI image.
    pub random_with: Rate,
    /// Without.
    pub random_without: Rate,
    /// Bearing estimation: object in the camera's field of view after
    /// turning to the bearing.
    pub bearing: Rate,
    /// Examples the RSSI model was learned from.
    pub train_examples: usize,
    /// Wall time, s.
    pub seconds: f64,
}

impl EvalReport {
    /// The table `fuse eval` and `demo` print.
    pub fn table(&self) -> String {
        format!(
            "fusion (3D point on the requested object), paper trials: with RSSI image {} | without {}  (paper: 17/18 vs 15/18)\n\
             fusion, randomized trials:                              with RSSI image {} | without {}\n\
             bearing (object in view after turning to it):           {}  (paper: 8/9)\n\
             (RSSI model learned from {} labelled objects of separate scenes; {:.1} s)",
            self.paper_with.describe(),
            self.paper_without.describe(),
            self.random_with.describe(),
            self.random_without.describe(),
            self.bearing.describe(),
            self.train_examples,
            self.seconds
        )
    }
}

/// Trials scored: (objects, successes with, successes without, the first
/// object's montage if asked for).
struct Score {
    n: usize,
    with: usize,
    without: usize,
    montage: Option<RgbImage>,
}

fn score(
    trials: &[Trial],
    model: &RssiModel,
    margin_m: f64,
    montage: Montage,
) -> Result<Score, RfVisionError> {
    let res: Vec<(bool, bool, Option<RgbImage>)> = trials
        .par_iter()
        .enumerate()
        .flat_map(|(ti, t)| {
            t.objects
                .iter()
                .enumerate()
                .map(|(oi, o)| {
                    let j = judge(t, &o.epc, model, margin_m)?;
                    let m = (montage == Montage::Render && ti == 0 && oi == 0).then(|| {
                        tagtwin_rfvision::render::montage(
                            t.rgb(),
                            &j.fusion,
                            t.object_image(&o.epc),
                            &Default::default(),
                        )
                    });
                    Ok((j.with, j.without, m))
                })
                .collect::<Vec<Result<_, RfVisionError>>>()
        })
        .collect::<Result<_, _>>()?;
    Ok(Score {
        n: res.len(),
        with: res.iter().filter(|r| r.0).count(),
        without: res.iter().filter(|r| r.1).count(),
        montage: res.into_iter().find_map(|r| r.2),
    })
}

/// Whether bearing estimation turns the camera onto each object of a
/// wide-spread trial (the object within half the horizontal field of view
/// of the estimated azimuth).
fn bearing_hits(t: &Trial) -> Vec<bool> {
    let half_fov = (t.camera().cx / t.camera().fx).atan();
    t.objects
        .iter()
        .map(|o| {
            let Ok(epc) = o.epc.parse::<Epc>() else {
                return false;
            };
            match estimate_bearing(t.reads(), t.device(), &epc, &BearingOptions::default()) {
                Ok(b) => b.azimuth_rad.is_some_and(|az| {
                    tagtwin_rfvision::angles::wrap_near(o.azimuth_rad - az, 0.0).abs() < half_fov
                }),
                Err(_) => false,
            }
        })
        .collect()
}

/// Run the evaluation: learn the RSSI model on separate scenes, score the
/// paper's trials and the randomized ones with and without the RSSI image,
/// and the bearings. `progress` sees one stage, "scenes", with one step per
/// scene. The montage is the first paper trial's Fig. 6, if asked for.
pub fn evaluate(
    cfg: &RfVisionEval,
    progress: &dyn Progress,
) -> Result<(EvalReport, Option<RgbImage>), RfVisionError> {
    let t0 = Instant::now();
    progress.start(
        "scenes",
        cfg.train_scenes + PAPER_SCENES + cfg.scenes + cfg.bearing_scenes,
    );
    let train_trials: Vec<Trial> = (0..cfg.train_scenes as u64)
        .into_par_iter()
        .map(|k| {
            let t = random_trial(cfg.seed + TRAIN_SEED_OFFSET + k, Spread::InView);
            progress.inc();
            t
        })
        .collect();
    let model = train_on(&train_trials)?;
    let train_examples = model.examples;
    let paper = paper_trials();
    for _ in &paper {
        progress.inc();
    }
    let paper_score = score(&paper, &model, cfg.margin_m, cfg.montage)?;
    let random: Vec<Trial> = (0..cfg.scenes as u64)
        .into_par_iter()
        .map(|k| {
            let t = random_trial(cfg.seed + k, Spread::InView);
            progress.inc();
            t
        })
        .collect();
    let random_score = score(&random, &model, cfg.margin_m, Montage::Skip)?;
    let hits: Vec<bool> = (0..cfg.bearing_scenes as u64)
        .into_par_iter()
        .flat_map(|k| {
            let t = random_trial(cfg.seed + BEARING_SEED_OFFSET + k, Spread::Wide);
            progress.inc();
            bearing_hits(&t)
        })
        .collect();
    progress.finish();
    let report = EvalReport {
        paper_with: Rate::new(paper_score.with, paper_score.n),
        paper_without: Rate::new(paper_score.without, paper_score.n),
        random_with: Rate::new(random_score.with, random_score.n),
        random_without: Rate::new(random_score.without, random_score.n),
        bearing: Rate::new(hits.iter().filter(|b| **b).count(), hits.len()),
        train_examples,
        seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((report, paper_score.montage))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagtwin_locate::pipeline::NoProgress;

    /// The paper's evaluation has 18 trials whatever the randomized set,
    /// every randomized scene counts its objects, and the montage is there
    /// when asked for.
    #[test]
    fn evaluation_counts_the_papers_18_trials_and_renders_the_montage() {
        let cfg = RfVisionEval {
            scenes: 1,
            bearing_scenes: 1,
            train_scenes: 2,
            ..RfVisionEval::default()
        };
        let (report, montage) = evaluate(&cfg, &NoProgress).expect("evaluation runs");
        assert_eq!(report.paper_with.trials, 18);
        assert_eq!(report.paper_without.trials, 18);
        assert_eq!(report.random_with.trials, report.random_without.trials);
        assert!(report.random_with.trials > 0);
        assert!(report.bearing.trials > 0);
        assert!(report.train_examples > 0);
        let m = montage.expect("montage rendered");
        assert!(m.width > 0 && m.height > 0);
    }
}
