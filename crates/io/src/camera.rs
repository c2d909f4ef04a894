//! camera.toml: a pinhole camera with OpenCV distortion and its mounting
//! `T_DC` (docs/FORMATS.md, "camera.toml").
//!
//! `width`, `height`, `fx`, `fy`, `cx`, `cy` are required; `distortion`
//! (`k1 k2 p1 p2 k3`) defaults to zeros, `translation` to zeros, `rotation`
//! (`qx qy qz qw`) to the identity, and `dictionary` is optional. Unknown
//! keys are an error.

use std::io::{Read as IoRead, Write};
use std::path::Path;

use serde::Deserialize;
use tagtwin_core::Camera;
use toml::Spanned;

use crate::atomic::write_atomic;
use crate::error::IoError;
use crate::geom::{QUAT_HINT, pose, txyz, xyzw};
use crate::input::{read_all, read_input, text};
use crate::tomlx;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraToml {
    width: Spanned<u32>,
    height: Spanned<u32>,
    fx: Spanned<f64>,
    fy: Spanned<f64>,
    cx: Spanned<f64>,
    cy: Spanned<f64>,
    distortion: Option<Spanned<[f64; 5]>>,
    translation: Option<Spanned<[f64; 3]>>,
    rotation: Option<Spanned<[f64; 4]>>,
    dictionary: Option<String>,
}

const HINT: &str = "see docs/FORMATS.md: camera.toml has width, height, fx, fy, cx, cy, and optionally distortion, translation, rotation, dictionary";

/// Read camera.toml from `r`; `name` is used in error messages.
pub fn read_camera(r: impl IoRead, name: &str) -> Result<Camera, IoError> {
    parse_camera(&read_all(r, name)?, name)
}

/// Read a camera.toml file.
pub fn read_camera_file(path: impl AsRef<Path>) -> Result<Camera, IoError> {
    let path = path.as_ref();
    parse_camera(&read_input(path)?, &path.display().to_string())
}

/// Parse camera.toml from bytes.
pub fn parse_camera(bytes: &[u8], name: &str) -> Result<Camera, IoError> {
    let text = text(bytes, name)?;
    let raw: CameraToml =
        toml::from_str(text).map_err(|e| tomlx::de_error(name, text, &e, HINT))?;
    for (v, key) in [(&raw.width, "width"), (&raw.height, "height")] {
        if *v.get_ref() == 0 {
            return Err(tomlx::at(
                name,
                text,
                Some(v.span()),
                format!("{key} is 0. Fix: write the image size in pixels"),
            ));
        }
    }
    for (v, key) in [(&raw.fx, "fx"), (&raw.fy, "fy")] {
        if !(v.get_ref().is_finite() && *v.get_ref() > 0.0) {
            return Err(tomlx::at(
                name,
                text,
                Some(v.span()),
                format!(
                    "{key} must be a positive focal length in pixels. Fix: write e.g. {key} = 910.0"
                ),
            ));
        }
    }
    // A focal length is impossible when it implies a field of view beyond
    // 170 degrees or under 0.5 degrees across the image's side.
    for (v, key, side) in [
        (&raw.fx, "fx", *raw.width.get_ref()),
        (&raw.fy, "fy", *raw.height.get_ref()),
    ] {
        let f = *v.get_ref();
        let fov = 2.0 * (f64::from(side) / (2.0 * f)).atan().to_degrees();
        if !(0.5..=170.0).contains(&fov) {
            return Err(tomlx::at(
                name,
                text,
                Some(v.span()),
                format!(
                    "{key} = {f} px gives a field of view of {fov:.2} degrees over {side} px, which no camera has. Fix: write the focal length in pixels of this image size (fx = focal_mm / pixel_pitch_mm; a 70-degree lens over {side} px has {:.0})",
                    f64::from(side) / (2.0 * 35f64.to_radians().tan())
                ),
            ));
        }
    }
    let ratio = *raw.fx.get_ref() / *raw.fy.get_ref();
    if !(0.2..=5.0).contains(&ratio) {
        return Err(tomlx::at(
            name,
            text,
            Some(raw.fy.span()),
            format!(
                "fx / fy = {ratio:.3}: pixels that far from square are a mistake. Fix: check fx and fy (usually within a few percent of each other)"
            ),
        ));
    }
    for (v, key, side) in [
        (&raw.cx, "cx", *raw.width.get_ref()),
        (&raw.cy, "cy", *raw.height.get_ref()),
    ] {
        let s = f64::from(side);
        if !(v.get_ref().is_finite() && *v.get_ref() >= -0.5 * s && *v.get_ref() <= 1.5 * s) {
            return Err(tomlx::at(
                name,
                text,
                Some(v.span()),
                format!(
                    "{key} = {} is far outside the {side} px image. Fix: the principal point is in pixels, usually near the image centre ({})",
                    v.get_ref(),
                    s / 2.0
                ),
            ));
        }
    }
    let distortion = raw.distortion.as_ref().map_or([0.0; 5], |d| *d.get_ref());
    if distortion.iter().any(|k| !k.is_finite()) {
        return Err(tomlx::at(
            name,
            text,
            raw.distortion.as_ref().map(|d| d.span()),
            "distortion coefficients must be finite. Fix: write OpenCV's k1 k2 p1 p2 k3"
                .to_string(),
        ));
    }
    let (q, qspan) = match &raw.rotation {
        Some(r) => (*r.get_ref(), Some(r.span())),
        None => ([0.0, 0.0, 0.0, 1.0], None),
    };
    let t = match &raw.translation {
        Some(v) => {
            let r = &crate::ranges::DEVICE_OFFSET_M;
            if let Some(m) = v.get_ref().iter().find_map(|x| r.check(*x).err()) {
                return Err(tomlx::at(
                    name,
                    text,
                    Some(v.span()),
                    format!("translation: {m}. Fix: {}", r.hint),
                ));
            }
            *v.get_ref()
        }
        None => [0.0; 3],
    };
    let device_from_camera =
        pose(t, q).map_err(|m| tomlx::at(name, text, qspan, format!("{m}. Fix: {QUAT_HINT}")))?;
    Ok(Camera {
        width: *raw.width.get_ref(),
        height: *raw.height.get_ref(),
        fx: *raw.fx.get_ref(),
        fy: *raw.fy.get_ref(),
        cx: *raw.cx.get_ref(),
        cy: *raw.cy.get_ref(),
        distortion,
        device_from_camera,
        dictionary: raw.dictionary,
    })
}

/// Write camera.toml.
pub fn write_camera(mut w: impl Write, cam: &Camera) -> std::io::Result<()> {
    writeln!(w, "width = {}", cam.width)?;
    writeln!(w, "height = {}", cam.height)?;
    writeln!(w, "fx = {}", tomlx::float(cam.fx))?;
    writeln!(w, "fy = {}", tomlx::float(cam.fy))?;
    writeln!(w, "cx = {}", tomlx::float(cam.cx))?;
    writeln!(w, "cy = {}", tomlx::float(cam.cy))?;
    writeln!(w, "distortion = {}", tomlx::array(&cam.distortion))?;
    writeln!(
        w,
        "translation = {}",
        tomlx::array(&txyz(&cam.device_from_camera))
    )?;
    writeln!(
        w,
        "rotation = {}",
        tomlx::array(&xyzw(&cam.device_from_camera.rotation))
    )?;
    if let Some(d) = &cam.dictionary {
        let quoted = toml::Value::String(d.clone()).to_string();
        writeln!(w, "dictionary = {quoted}")?;
    }
    w.flush()
}

/// Write a camera.toml file atomically.
pub fn write_camera_file(path: impl AsRef<Path>, cam: &Camera) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_camera(w, cam))
}
