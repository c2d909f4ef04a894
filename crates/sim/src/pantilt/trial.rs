//! A trial: a pan/tilt scenario simulated, with the truth of every tagged
//! object.

use nalgebra::{Point2, Point3};
use tagtwin_core::{Camera, DepthImage, Device, Pose, ReadLog, RgbImage};

use crate::engine::{Dataset, SimError, simulate};
use crate::render::CameraImages;
use crate::scene::Scenario;

/// The truth of one tagged object in a trial.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectTruth {
    /// Its tag's EPC, lower-case hex.
    pub epc: String,
    /// The object's name.
    pub name: String,
    /// Index into `Scene.objects` (and label `object + 1` in the images).
    pub object: usize,
    /// The object's centre in `W`, m.
    pub center_world: Point3<f64>,
    /// The object's centre in the camera frame `C` at the capture, m.
    pub center_camera: Point3<f64>,
    /// Where the centre projects in the image (`None` behind the camera;
    /// it may fall outside the image).
    pub center_pixel: Option<Point2<f64>>,
    /// Bounding box `[x0, y0, x1, y1]` (inclusive) of the pixels on which
    /// the object is the nearest surface; `None` when it is not seen.
    pub bounding_box: Option<[u32; 4]>,
    /// Number of those pixels.
    pub pixels: usize,
    /// The tag's position in `W`, m.
    pub tag_world: Point3<f64>,
    /// Direction from each antenna's origin to the tag in `D`, as
    /// `(port, azimuth_rad, elevation_rad)` with the pan/tilt convention
    /// (`(cos e cos a, cos e sin a, sin e)`): the bearing a perfect scan
    /// finds.
    pub bearings: Vec<(u32, f64, f64)>,
    /// Azimuth of the object's centre about the device's z axis (from the
    /// device origin), rad: what the robot turns to.
    pub azimuth_rad: f64,
}

/// One simulated trial: a scenario, what the robot recorded, and truth.
#[derive(Clone, Debug)]
pub struct Trial {
    /// Name, e.g. "paper-scene-2-placement-3" or "random-17".
    pub name: String,
    /// The simulation seed.
    pub seed: u64,
    /// What was simulated.
    pub scenario: Scenario,
    /// What was recorded: reads (with `pan_rad`, `tilt_rad`, port), device
    /// (both antennas), camera, images, tag truth, scene.
    pub dataset: Dataset,
    /// Truth of each tagged object, in the order of `Scene.objects`.
    pub objects: Vec<ObjectTruth>,
}

impl Trial {
    /// The reads of the scan.
    pub fn reads(&self) -> &ReadLog {
        &self.dataset.reads
    }

    /// The reader and its two antennas.
    pub fn device(&self) -> &Device {
        &self.dataset.device
    }

    /// The camera (intrinsics and `T_DC`).
    pub fn camera(&self) -> &Camera {
        self.scenario
            .camera
            .as_ref()
            .expect("pan-tilt trials have a camera")
    }

    /// The camera images, labels and object-database images.
    pub fn images(&self) -> &CameraImages {
        self.dataset
            .images
            .as_ref()
            .expect("pan-tilt trials render their images")
    }

    /// The colour image.
    pub fn rgb(&self) -> &RgbImage {
        &self.images().rgb
    }

    /// The registered depth image.
    pub fn depth(&self) -> &DepthImage {
        &self.images().depth
    }

    /// The robot's pose `T_WD` (it does not move).
    pub fn world_from_device(&self) -> Pose {
        self.scenario.motion.pose(0.0)
    }

    /// The database image of the object tagged `epc`.
    pub fn object_image(&self, epc: &str) -> Option<&RgbImage> {
        self.images().object_image(epc).map(|o| &o.image)
    }

    /// The truth of the object tagged `epc`.
    pub fn truth(&self, epc: &str) -> Option<&ObjectTruth> {
        self.objects
            .iter()
            .find(|o| o.epc.eq_ignore_ascii_case(epc))
    }

    /// Whether the point `p_world` lies on the object tagged `epc`: inside
    /// its shape grown by `margin_m` (the paper's success criterion, "the
    /// 3D point belongs to the desired object"; a depth-noise margin of a
    /// centimetre or two suits points from the depth image).
    pub fn on_object(&self, epc: &str, p_world: &Point3<f64>, margin_m: f64) -> bool {
        self.truth(epc)
            .is_some_and(|t| self.scenario.scene.objects[t.object].contains(p_world, margin_m))
    }

    /// The object (index into `Scene.objects`) whose shape grown by
    /// `margin_m` holds `p_world`, the nearest centre first when several
    /// do.
    pub fn object_at(&self, p_world: &Point3<f64>, margin_m: f64) -> Option<usize> {
        let objects = &self.scenario.scene.objects;
        (0..objects.len())
            .filter(|&i| objects[i].contains(p_world, margin_m))
            .min_by(|&a, &b| {
                let d = |i: usize| (Point3::from(objects[i].center) - p_world).norm();
                d(a).total_cmp(&d(b))
            })
    }
}

/// Simulate `scenario` with `seed` and gather the truth of its tagged
/// objects.
pub fn run_trial(scenario: Scenario, seed: u64) -> Result<Trial, SimError> {
    let dataset = simulate(&scenario, seed, &mut |_| {})?;
    let Some(images) = dataset.images.as_ref() else {
        return Err(SimError::Config(format!(
            "scenario '{}' renders no images: it needs a camera, objects and images.enabled",
            scenario.name
        )));
    };
    let Some(cam) = scenario.camera.as_ref() else {
        return Err(SimError::Config("a pan-tilt trial needs a camera".into()));
    };
    let world_from_device = scenario.motion.pose(images.time_s);
    let device_from_world = world_from_device.inverse();
    let camera_from_world = images.world_from_camera.inverse();
    let objects = scenario
        .scene
        .objects
        .iter()
        .enumerate()
        .filter_map(|(i, o)| {
            let epc = o.epc.as_ref()?.to_ascii_lowercase();
            let tag = scenario.scene.tags.iter().find(|t| t.epc == epc)?;
            let center_world = Point3::from(o.center);
            let center_camera = camera_from_world * center_world;
            let tag_world = Point3::from(tag.position);
            let tag_d = device_from_world * tag_world;
            let bearings = dataset
                .device
                .antennas
                .iter()
                .map(|a| {
                    let d = tag_d - Point3::from(a.device_from_antenna.translation.vector);
                    (a.port, d.y.atan2(d.x), d.z.atan2(d.x.hypot(d.y)))
                })
                .collect();
            let c_d = device_from_world * center_world;
            Some(ObjectTruth {
                epc,
                name: o.name.clone(),
                object: i,
                center_world,
                center_camera,
                center_pixel: cam.project(&center_camera),
                bounding_box: images.bounding_box(i),
                pixels: images.pixel_count(i),
                tag_world,
                bearings,
                azimuth_rad: c_d.y.atan2(c_d.x),
            })
        })
        .collect();
    Ok(Trial {
        name: scenario.name.clone(),
        seed,
        scenario,
        dataset,
        objects,
    })
}
