//! Camera images and CameraInfo into the files `track --frames` reads:
//! 8-bit images as PNG (mono8 as greyscale; rgb8, bgr8, rgba8, bgra8 as
//! RGB), mono16 as 8-bit greyscale as cv_bridge converts mono16 to mono8
//! (`convertTo(.., 255. / 65535.)` in `toCvCopyImpl`, cv_bridge.cpp of
//! ros-perception/vision_opencv, OpenCV rounding to nearest: `round(v / 257)`,
//! which is `(v + 128) / 257` in integers since `v / 257` is never a half;
//! each pixel in the message's byte order; 16UC1 is a depth image and is
//! counted, not written), compressed images written as they came (`.jpg` / `.png`), and the
//! first CameraInfo as camera.toml (`plumb_bob` / `rational_polynomial`
//! coefficients `k1 k2 p1 p2 k3`).

use std::path::Path;

use tagtwin_core::{Camera, GrayImage, RgbImage};

use crate::error::BagError;
use crate::known::{CameraImage, CameraInfo};

/// Write frame `index` into `dir`: `Ok(Ok(file name))`, or `Ok(Err(encoding))`
/// for an image this cannot turn into an 8-bit frame (counted, not written).
pub fn write_frame(
    dir: &Path,
    index: usize,
    img: &CameraImage,
) -> Result<Result<String, String>, BagError> {
    match img {
        CameraImage::Compressed { format, data, .. } => {
            let f = format.to_ascii_lowercase();
            let ext = if data.starts_with(&[0x89, b'P', b'N', b'G']) || f.contains("png") {
                "png"
            } else if data.starts_with(&[0xff, 0xd8]) || f.contains("jpeg") || f.contains("jpg") {
                "jpg"
            } else {
                return Ok(Err(format!("compressed '{format}'")));
            };
            let name = format!("{index:06}.{ext}");
            tagtwin_io::write_atomic(&dir.join(&name), |w| w.write_all(data))?;
            Ok(Ok(name))
        }
        CameraImage::Raw {
            height,
            width,
            encoding,
            is_bigendian,
            step,
            data,
            ..
        } => {
            let (w, h, step) = (*width as usize, *height as usize, *step as usize);
            // (channels, bytes per channel)
            let (ch, depth) = match encoding.as_str() {
                "mono8" | "8UC1" => (1, 1),
                "mono16" => (1, 2),
                "rgb8" | "bgr8" | "8UC3" => (3, 1),
                "rgba8" | "bgra8" | "8UC4" => (4, 1),
                other => return Ok(Err(other.to_string())),
            };
            let row_bytes = w.checked_mul(ch * depth);
            let total = step.checked_mul(h);
            if row_bytes.is_none_or(|r| step < r) || total.is_none_or(|t| data.len() < t) {
                return Ok(Err(format!(
                    "{encoding} (data shorter than {h} rows of {step} bytes, or rows shorter than {w} pixels)"
                )));
            }
            let name = format!("{index:06}.png");
            let path = dir.join(&name);
            if ch == 1 {
                let mut px = Vec::with_capacity(w * h);
                for r in 0..h {
                    let row = &data[r * step..r * step + w * depth];
                    if depth == 1 {
                        px.extend_from_slice(row);
                    } else {
                        px.extend(row.chunks_exact(2).map(|p| {
                            let v = if *is_bigendian {
                                u16::from_be_bytes([p[0], p[1]])
                            } else {
                                u16::from_le_bytes([p[0], p[1]])
                            };
                            mono16_to_8(v)
                        }));
                    }
                }
                let img = GrayImage {
                    width: *width,
                    height: *height,
                    data: px,
                };
                tagtwin_io::write_gray_png_file(&path, &img)?;
            } else {
                let bgr = encoding.starts_with("bgr");
                let mut px = Vec::with_capacity(w * h * 3);
                for r in 0..h {
                    let row = &data[r * step..r * step + w * ch];
                    for p in row.chunks_exact(ch) {
                        if bgr {
                            px.extend_from_slice(&[p[2], p[1], p[0]]);
                        } else {
                            px.extend_from_slice(&p[..3]);
                        }
                    }
                }
                let img = RgbImage {
                    width: *width,
                    height: *height,
                    data: px,
                };
                tagtwin_io::write_rgb_png_file(&path, &img)?;
            }
            Ok(Ok(name))
        }
    }
}

/// A mono16 pixel as cv_bridge's mono16 -> mono8: `round(v / 257)`, so
/// 0 -> 0, 65535 -> 255, 128 -> 0, 129 -> 1.
pub fn mono16_to_8(v: u16) -> u8 {
    // At most (65535 + 128) / 257 = 255.
    ((u32::from(v) + 128) / 257) as u8
}

/// camera.toml's camera from a CameraInfo (`T_DC` identity: set it).
pub fn camera_from_info(file: &str, ci: &CameraInfo) -> Result<Camera, BagError> {
    let mut distortion = [0.0; 5];
    match ci.distortion_model.as_str() {
        "plumb_bob" | "rational_polynomial" | "" => {
            for (d, v) in distortion.iter_mut().zip(&ci.d) {
                *d = *v;
            }
        }
        other => {
            return Err(BagError::Usage(format!(
                "{file}: CameraInfo distortion model '{other}' has no camera.toml form (supported: plumb_bob, rational_polynomial's first five)"
            )));
        }
    }
    Ok(Camera {
        width: ci.width,
        height: ci.height,
        fx: ci.k[0],
        fy: ci.k[4],
        cx: ci.k[2],
        cy: ci.k[5],
        distortion,
        device_from_camera: tagtwin_core::trajectory::Pose::identity(),
        dictionary: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::known::Header;

    fn header() -> Header {
        Header {
            stamp_ns: 5,
            frame_id: "cam".into(),
        }
    }

    #[test]
    fn raw_images_become_pngs_and_other_encodings_are_counted() {
        let dir = tempfile::tempdir().expect("tmp");
        // 2 x 2 bgr8 with a padded step of 8 bytes.
        let data = vec![1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0];
        let img = CameraImage::Raw {
            header: header(),
            height: 2,
            width: 2,
            encoding: "bgr8".into(),
            is_bigendian: false,
            step: 8,
            data,
        };
        let name = write_frame(dir.path(), 3, &img)
            .expect("io")
            .expect("written");
        assert_eq!(name, "000003.png");
        let back = tagtwin_io::read_rgb_png_file(dir.path().join(&name)).expect("png");
        assert_eq!(back.data, vec![3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
        let depth = CameraImage::Raw {
            header: header(),
            height: 1,
            width: 1,
            encoding: "16UC1".into(),
            is_bigendian: false,
            step: 2,
            data: vec![0, 1],
        };
        assert_eq!(
            write_frame(dir.path(), 4, &depth).expect("io"),
            Err("16UC1".into())
        );
        let jpeg = CameraImage::Compressed {
            header: header(),
            format: "rgb8; jpeg compressed bgr8".into(),
            data: vec![0xff, 0xd8, 0xff],
        };
        assert_eq!(
            write_frame(dir.path(), 5, &jpeg).expect("io"),
            Ok("000005.jpg".into())
        );
    }

    #[test]
    fn camera_info_gives_intrinsics() {
        let ci = CameraInfo {
            header: header(),
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.1, -0.2, 0.001, 0.002, 0.03],
            k: [500.0, 0.0, 320.5, 0.0, 501.0, 240.5, 0.0, 0.0, 1.0],
        };
        let c = camera_from_info("b", &ci).expect("camera");
        assert_eq!(
            (c.width, c.height, c.fx, c.fy, c.cx, c.cy),
            (640, 480, 500.0, 501.0, 320.5, 240.5)
        );
        assert_eq!(c.distortion, [0.1, -0.2, 0.001, 0.002, 0.03]);
        let fisheye = CameraInfo {
            distortion_model: "equidistant".into(),
            ..ci
        };
        assert!(
            camera_from_info("b", &fisheye)
                .unwrap_err()
                .to_string()
                .contains("equidistant")
        );
    }
}
