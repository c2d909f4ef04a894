//! transform.toml: one rigid transform `T_GL` that places a local frame `L`
//! in a global frame `G` (Turner et al. eqs. 8-10), e.g. the world the tags
//! were localized in placed in the frame of an RTAB-Map map.
//!
//! ```toml
//! translation = [1.0, 2.0, 0.0]     # L's origin in G, m (default 0)
//! rotation = [0.0, 0.0, 0.0, 1.0]   # qx qy qz qw, Hamilton (default identity)
//! # or, instead of rotation, L's unit axes in G (the direction cosines):
//! # x_axis = [0, 1, 0]
//! # y_axis = [-1, 0, 0]
//! # z_axis = [0, 0, 1]
//! ```

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use tagtwin_core::{Pose, frames};
use toml::Spanned;

use crate::error::IoError;
use crate::geom::{QUAT_HINT, pose};
use crate::input::{read_input, text};
use crate::ranges;
use crate::tomlx;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TransformToml {
    translation: Option<Spanned<[f64; 3]>>,
    rotation: Option<Spanned<[f64; 4]>>,
    x_axis: Option<Spanned<[f64; 3]>>,
    y_axis: Option<[f64; 3]>,
    z_axis: Option<[f64; 3]>,
}

const HINT: &str = "see docs/FORMATS.md, transform.toml: translation = [x, y, z] and either rotation = [qx, qy, qz, qw] or x_axis, y_axis, z_axis";

/// Parse transform.toml.
pub fn parse_transform(bytes: &[u8], name: &str) -> Result<Pose, IoError> {
    let text = text(bytes, name)?;
    let raw: TransformToml =
        toml::from_str(text).map_err(|e| tomlx::de_error(name, text, &e, HINT))?;
    let t = match &raw.translation {
        Some(v) => {
            if let Some(m) = v
                .get_ref()
                .iter()
                .find_map(|x| ranges::COORD_M.check(*x).err())
            {
                return Err(tomlx::at(
                    name,
                    text,
                    Some(v.span()),
                    format!("translation: {m}. Fix: {}", ranges::COORD_M.hint),
                ));
            }
            *v.get_ref()
        }
        None => [0.0; 3],
    };
    let axes = (raw.x_axis, raw.y_axis, raw.z_axis);
    match (raw.rotation, axes) {
        (Some(r), (None, None, None)) => pose(t, *r.get_ref())
            .map_err(|m| tomlx::at(name, text, Some(r.span()), format!("{m}. Fix: {QUAT_HINT}"))),
        (None, (None, None, None)) => Ok(Isometry3::translation(t[0], t[1], t[2])),
        (None, (Some(x), Some(y), Some(z))) => {
            let r = frames::rotation_from_axes(
                Vector3::from(*x.get_ref()),
                Vector3::from(y),
                Vector3::from(z),
            )
            .map_err(|e| {
                tomlx::at(
                    name,
                    text,
                    Some(x.span()),
                    format!("x_axis, y_axis, z_axis are not a rotation: {e}. Fix: give three perpendicular unit vectors, right-handed"),
                )
            })?;
            Ok(Isometry3::from_parts(
                Translation3::from(Vector3::from(t)),
                UnitQuaternion::from_rotation_matrix(&r),
            ))
        }
        (Some(r), _) => Err(tomlx::at(
            name,
            text,
            Some(r.span()),
            format!("give either rotation or the three axes, not both. Fix: {HINT}"),
        )),
        (None, _) => Err(tomlx::at(
            name,
            text,
            None,
            format!(
                "x_axis, y_axis and z_axis go together: one or two of them are missing. Fix: {HINT}"
            ),
        )),
    }
}

/// Read a transform.toml file.
pub fn read_transform_file(path: impl AsRef<Path>) -> Result<Pose, IoError> {
    let path = path.as_ref();
    parse_transform(&read_input(path)?, &path.display().to_string())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    #[test]
    fn quaternion_and_axes_forms_agree() {
        let q = parse_transform(
            b"translation = [1, 2, 0]\nrotation = [0, 0, 0.7071067811865476, 0.7071067811865476]\n",
            "t.toml",
        )
        .unwrap();
        let a = parse_transform(
            b"translation = [1, 2, 0]\nx_axis = [0, 1, 0]\ny_axis = [-1, 0, 0]\nz_axis = [0, 0, 1]\n",
            "t.toml",
        )
        .unwrap();
        let p = Point3::new(1.0, 0.0, 0.5);
        // A quarter turn about z, then the shift: (1, 2, 0) + (0, 1, 0.5).
        for t in [q, a] {
            assert!(((t * p) - Point3::new(1.0, 3.0, 0.5)).norm() < 1e-12);
        }
    }

    #[test]
    fn bad_transforms_say_where() {
        let e = parse_transform(
            b"x_axis = [2, 0, 0]\ny_axis = [0, 1, 0]\nz_axis = [0, 0, 1]\n",
            "t.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("t.toml:1:10:") && e.contains("length 2.000000"),
            "{e}"
        );
        let e = parse_transform(b"x_axis = [1, 0, 0]\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("go together"), "{e}");
        let e = parse_transform(b"rotation = [0, 0, 0, 0]\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("t.toml:1:12:"), "{e}");
        let e = parse_transform(b"scale = 2\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field"), "{e}");
    }
}
