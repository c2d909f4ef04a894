//! PNG images: 8-bit RGB colour and 16-bit registered depth (millimetres,
//! 0 = no return), the frames folder's images (docs/FORMATS.md).
//!
//! Colour readers take 8-bit RGB, 8-bit RGBA (alpha dropped) and palette
//! PNGs (expanded); depth readers take 16-bit greyscale only, since a depth
//! of 8 bits cannot hold millimetres. Anything else is an
//! [`IoError::Image`] naming the file, what it holds and what to do.
//! Writers compress fast (the images are noisy and large) and write
//! atomically.
//!
//! ```
//! use tagtwin_core::{DepthImage, GrayImage, RgbImage};
//! use tagtwin_io::{read_depth_png, read_rgb_png, write_depth_png, write_rgb_png};
//!
//! let mut rgb = RgbImage::new(3, 2, [10, 20, 30]);
//! rgb.set(2, 1, [255, 0, 7]);
//! let mut bytes = Vec::new();
//! write_rgb_png(&mut bytes, &rgb).unwrap();
//! assert_eq!(read_rgb_png(bytes.as_slice(), "rgb.png").unwrap(), rgb);
//!
//! let mut depth = DepthImage::empty(2, 2);
//! depth.data[1] = 65_000;
//! let mut bytes = Vec::new();
//! write_depth_png(&mut bytes, &depth).unwrap();
//! assert_eq!(read_depth_png(bytes.as_slice(), "depth.png").unwrap(), depth);
//! // A colour image is not a depth image.
//! let mut bytes = Vec::new();
//! write_rgb_png(&mut bytes, &rgb).unwrap();
//! let e = read_depth_png(bytes.as_slice(), "d.png").unwrap_err();
//! assert!(e.to_string().starts_with("d.png: 3-channel (RGB) image"), "{e}");
//! ```

use std::io::{Read as IoRead, Write};
use std::path::Path;

use png::{BitDepth, ColorType, Transformations};
use tagtwin_core::{DepthImage, GrayImage, RgbImage};

use crate::atomic::write_atomic;
use crate::error::IoError;
use crate::input::{read_all, read_input};

/// The eight bytes every PNG file starts with.
const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

fn image_error(name: &str, message: impl Into<String>, hint: impl Into<String>) -> IoError {
    IoError::Image {
        file: name.to_string(),
        message: message.into(),
        hint: hint.into(),
    }
}

fn colour_type_name(c: ColorType) -> &'static str {
    match c {
        ColorType::Grayscale => "1-channel (greyscale)",
        ColorType::GrayscaleAlpha => "2-channel (greyscale + alpha)",
        ColorType::Rgb => "3-channel (RGB)",
        ColorType::Rgba => "4-channel (RGBA)",
        ColorType::Indexed => "palette",
    }
}

fn bits(b: BitDepth) -> u8 {
    match b {
        BitDepth::One => 1,
        BitDepth::Two => 2,
        BitDepth::Four => 4,
        BitDepth::Eight => 8,
        BitDepth::Sixteen => 16,
    }
}

/// A decoder past the PNG header, and what the header says.
struct Header<'a> {
    dec: png::Decoder<&'a [u8]>,
    colour: ColorType,
    depth: BitDepth,
    width: u32,
    height: u32,
}

/// The decoder's header of `bytes`, after checking the signature.
fn decoder<'a>(bytes: &'a [u8], name: &str) -> Result<Header<'a>, IoError> {
    if !bytes.starts_with(SIGNATURE) {
        let what = if bytes.starts_with(b"\xff\xd8\xff") {
            "a JPEG file, not a PNG"
        } else {
            "not a PNG file (it does not start with the PNG signature)"
        };
        return Err(image_error(
            name,
            what,
            "convert the image to PNG (e.g. with ImageMagick: convert in.jpg out.png)",
        ));
    }
    let mut dec = png::Decoder::new(bytes);
    let (colour, depth, w, h) = {
        let info = dec
            .read_header_info()
            .map_err(|e| broken(name, &e.to_string()))?;
        (info.color_type, info.bit_depth, info.width, info.height)
    };
    check_pixels(w, h, name)?;
    Ok(Header {
        dec,
        colour,
        depth,
        width: w,
        height: h,
    })
}

/// The most pixels an image may have (128 Mi: a 16 k x 8 k frame), so that
/// a header claiming a huge image is an error, not an allocation that
/// aborts the process.
pub const MAX_IMAGE_PIXELS: u64 = 1 << 27;

fn check_pixels(width: u32, height: u32, name: &str) -> Result<(), IoError> {
    let n = u64::from(width) * u64::from(height);
    if n == 0 || n > MAX_IMAGE_PIXELS {
        return Err(image_error(
            name,
            format!(
                "the image claims {width} x {height} pixels, outside what tagtwin reads (1 to {MAX_IMAGE_PIXELS} pixels)"
            ),
            "check the file (a damaged header gives this) or scale the image down",
        ));
    }
    Ok(())
}

fn broken(name: &str, why: &str) -> IoError {
    image_error(
        name,
        format!("the PNG data is broken ({why})"),
        "write the image again; a truncated download or copy gives this",
    )
}

/// Decode the whole (first) frame with `transform`; the buffer and the
/// output line size.
fn decode(
    mut dec: png::Decoder<&[u8]>,
    transform: Transformations,
    name: &str,
) -> Result<(Vec<u8>, png::OutputInfo), IoError> {
    dec.set_transformations(transform);
    let mut reader = dec.read_info().map_err(|e| broken(name, &e.to_string()))?;
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| broken(name, &e.to_string()))?;
    Ok((buf, info))
}

/// Read an 8-bit colour PNG from `r`; `name` is used in error messages.
pub fn read_rgb_png(r: impl IoRead, name: &str) -> Result<RgbImage, IoError> {
    parse_rgb_png(&read_all(r, name)?, name)
}

/// Read an 8-bit colour PNG file.
pub fn read_rgb_png_file(path: impl AsRef<Path>) -> Result<RgbImage, IoError> {
    let path = path.as_ref();
    parse_rgb_png(&read_input(path)?, &path.display().to_string())
}

/// Decode an 8-bit colour PNG: RGB, RGBA (alpha dropped) or a palette
/// (expanded).
pub fn parse_rgb_png(bytes: &[u8], name: &str) -> Result<RgbImage, IoError> {
    let Header {
        dec,
        colour,
        depth,
        width,
        height,
    } = decoder(bytes, name)?;
    match colour {
        ColorType::Grayscale | ColorType::GrayscaleAlpha => {
            let what = if depth == BitDepth::Sixteen {
                " with 16-bit samples (a depth image?)"
            } else {
                ""
            };
            return Err(image_error(
                name,
                format!(
                    "{} image{what}, expected a colour image (RGB or RGBA)",
                    colour_type_name(colour)
                ),
                "give the colour image here (depth images go to --depth), or save it as RGB",
            ));
        }
        ColorType::Rgb | ColorType::Rgba if depth != BitDepth::Eight => {
            return Err(image_error(
                name,
                format!(
                    "{} image with {}-bit samples, expected 8 bits per channel",
                    colour_type_name(colour),
                    bits(depth)
                ),
                "save the image with 8 bits per channel",
            ));
        }
        _ => {}
    }
    let (buf, info) = decode(dec, Transformations::EXPAND, name)?;
    let channels = info.color_type.samples();
    if info.bit_depth != BitDepth::Eight || !(channels == 3 || channels == 4) {
        return Err(image_error(
            name,
            format!(
                "{} image with {}-bit samples after expanding the palette, expected 8-bit RGB",
                colour_type_name(info.color_type),
                bits(info.bit_depth)
            ),
            "save the image as 8-bit RGB",
        ));
    }
    let mut data = Vec::with_capacity(3 * width as usize * height as usize);
    for row in buf.chunks(info.line_size).take(height as usize) {
        for px in row[..channels * width as usize].chunks_exact(channels) {
            data.extend_from_slice(&px[..3]);
        }
    }
    Ok(RgbImage {
        width,
        height,
        data,
    })
}

/// Read a 16-bit depth PNG (millimetres, 0 = no return) from `r`.
pub fn read_depth_png(r: impl IoRead, name: &str) -> Result<DepthImage, IoError> {
    parse_depth_png(&read_all(r, name)?, name)
}

/// Read a 16-bit depth PNG file.
pub fn read_depth_png_file(path: impl AsRef<Path>) -> Result<DepthImage, IoError> {
    let path = path.as_ref();
    parse_depth_png(&read_input(path)?, &path.display().to_string())
}

/// Decode a 16-bit greyscale depth PNG.
pub fn parse_depth_png(bytes: &[u8], name: &str) -> Result<DepthImage, IoError> {
    let Header {
        dec,
        colour,
        depth,
        width,
        height,
    } = decoder(bytes, name)?;
    if colour != ColorType::Grayscale {
        return Err(image_error(
            name,
            format!(
                "{} image, expected a 1-channel 16-bit depth image",
                colour_type_name(colour)
            ),
            "give the registered depth image here (16-bit greyscale PNG in millimetres), not the colour image",
        ));
    }
    if depth != BitDepth::Sixteen {
        return Err(image_error(
            name,
            format!(
                "greyscale image with {}-bit samples, expected 16-bit depth in millimetres",
                bits(depth)
            ),
            "save the depth as a 16-bit PNG in millimetres (an 8-bit visualisation of depth cannot be read back)",
        ));
    }
    let (buf, info) = decode(dec, Transformations::IDENTITY, name)?;
    let mut data = Vec::with_capacity(width as usize * height as usize);
    for row in buf.chunks(info.line_size).take(height as usize) {
        data.extend(
            row[..2 * width as usize]
                .chunks_exact(2)
                .map(|b| u16::from_be_bytes([b[0], b[1]])),
        );
    }
    Ok(DepthImage {
        width,
        height,
        data,
    })
}

/// Read a camera frame as 8-bit grayscale from `r` (see
/// [`parse_gray_image`]); `name` is used in error messages.
pub fn read_gray_image(r: impl IoRead, name: &str) -> Result<GrayImage, IoError> {
    parse_gray_image(&read_all(r, name)?, name)
}

/// Read a camera frame file as 8-bit grayscale (see [`parse_gray_image`]).
pub fn read_gray_image_file(path: impl AsRef<Path>) -> Result<GrayImage, IoError> {
    let path = path.as_ref();
    parse_gray_image(&read_input(path)?, &path.display().to_string())
}

/// Decode a camera frame to 8-bit grayscale, what marker detection works
/// on: a PNG with 8-bit (or fewer) samples, greyscale (with or without
/// alpha), RGB, RGBA or palette, colour turned to luma
/// ([`tagtwin_core::image::luma`], BT.601 as OpenCV); or a baseline or
/// progressive JPEG (decoded to luma). 16-bit PNGs are errors (a depth
/// image is one), as is anything else.
pub fn parse_gray_image(bytes: &[u8], name: &str) -> Result<GrayImage, IoError> {
    if bytes.starts_with(b"\xff\xd8\xff") {
        return parse_gray_jpeg(bytes, name);
    }
    if !bytes.starts_with(SIGNATURE) {
        return Err(image_error(
            name,
            "neither a PNG nor a JPEG file (it starts with neither signature)",
            "give a PNG or JPEG camera image here; a truncated or renamed file gives this",
        ));
    }
    let Header {
        dec,
        colour,
        depth,
        width,
        height,
    } = decoder(bytes, name)?;
    if depth == BitDepth::Sixteen {
        let what = if colour == ColorType::Grayscale {
            " (a depth image?)"
        } else {
            ""
        };
        return Err(image_error(
            name,
            format!(
                "{} image with 16-bit samples{what}, expected an 8-bit camera image",
                colour_type_name(colour)
            ),
            "give the camera's colour or greyscale image here (8 bits per channel); depth images go in frames.csv's depth_file column",
        ));
    }
    let (buf, info) = decode(dec, Transformations::EXPAND, name)?;
    let channels = info.color_type.samples();
    if info.bit_depth != BitDepth::Eight || !(1..=4).contains(&channels) {
        return Err(image_error(
            name,
            format!(
                "{} image with {}-bit samples after expanding, expected 8-bit samples",
                colour_type_name(info.color_type),
                bits(info.bit_depth)
            ),
            "save the image as 8-bit greyscale or RGB",
        ));
    }
    let mut data = Vec::with_capacity(width as usize * height as usize);
    for row in buf.chunks(info.line_size).take(height as usize) {
        let px = row[..channels * width as usize].chunks_exact(channels);
        match channels {
            1 | 2 => data.extend(px.map(|p| p[0])),
            _ => data.extend(px.map(|p| tagtwin_core::image::luma([p[0], p[1], p[2]]))),
        }
    }
    Ok(GrayImage {
        width,
        height,
        data,
    })
}

/// A JPEG decoded to luma.
fn parse_gray_jpeg(bytes: &[u8], name: &str) -> Result<GrayImage, IoError> {
    use zune_core::bytestream::ZCursor;
    use zune_core::colorspace::ColorSpace;
    use zune_core::options::DecoderOptions;
    let options = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::Luma);
    let mut dec = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    let broken = |e: zune_jpeg::errors::DecodeErrors| {
        image_error(
            name,
            format!("the JPEG data is broken ({e})"),
            "write the image again; a truncated download or copy gives this",
        )
    };
    dec.decode_headers().map_err(broken)?;
    if let Some((w, h)) = dec.dimensions() {
        check_pixels(w as u32, h as u32, name)?;
    }
    let data = dec.decode().map_err(broken)?;
    let (width, height) = dec
        .info()
        .map(|i| (u32::from(i.width), u32::from(i.height)))
        .unwrap_or((0, 0));
    if width == 0 || height == 0 || data.len() != width as usize * height as usize {
        return Err(image_error(
            name,
            format!(
                "the JPEG decoded to {} bytes for {width} x {height} pixels, expected one luma byte per pixel",
                data.len()
            ),
            "save the image as an 8-bit baseline JPEG or as PNG",
        ));
    }
    Ok(GrayImage {
        width,
        height,
        data,
    })
}

/// Write an 8-bit greyscale PNG.
pub fn write_gray_png(w: impl Write, img: &GrayImage) -> std::io::Result<()> {
    check_size(img.width, img.height, img.data.len(), 1)?;
    encode(
        w,
        img.width,
        img.height,
        ColorType::Grayscale,
        BitDepth::Eight,
        &img.data,
    )
}

/// Write an 8-bit greyscale PNG file, atomically.
pub fn write_gray_png_file(path: impl AsRef<Path>, img: &GrayImage) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_gray_png(w, img))
}

fn check_size(width: u32, height: u32, len: usize, per_pixel: usize) -> std::io::Result<()> {
    if width == 0 || height == 0 || len != per_pixel * width as usize * height as usize {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "image of {width} x {height} pixels with {len} samples (expected {})",
                per_pixel * width as usize * height as usize
            ),
        ));
    }
    Ok(())
}

fn encode(
    w: impl Write,
    width: u32,
    height: u32,
    colour: ColorType,
    depth: BitDepth,
    data: &[u8],
) -> std::io::Result<()> {
    let mut enc = png::Encoder::new(w, width, height);
    enc.set_color(colour);
    enc.set_depth(depth);
    enc.set_compression(png::Compression::Fast);
    let mut writer = enc.write_header().map_err(std::io::Error::other)?;
    writer
        .write_image_data(data)
        .map_err(std::io::Error::other)?;
    writer.finish().map_err(std::io::Error::other)
}

/// Write an 8-bit RGB PNG.
pub fn write_rgb_png(w: impl Write, img: &RgbImage) -> std::io::Result<()> {
    check_size(img.width, img.height, img.data.len(), 3)?;
    encode(
        w,
        img.width,
        img.height,
        ColorType::Rgb,
        BitDepth::Eight,
        &img.data,
    )
}

/// Write an 8-bit RGB PNG file, atomically.
pub fn write_rgb_png_file(path: impl AsRef<Path>, img: &RgbImage) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_rgb_png(w, img))
}

/// Write a 16-bit greyscale PNG of depth in millimetres (0 = no return).
pub fn write_depth_png(w: impl Write, img: &DepthImage) -> std::io::Result<()> {
    check_size(img.width, img.height, img.data.len(), 1)?;
    let bytes: Vec<u8> = img.data.iter().flat_map(|d| d.to_be_bytes()).collect();
    encode(
        w,
        img.width,
        img.height,
        ColorType::Grayscale,
        BitDepth::Sixteen,
        &bytes,
    )
}

/// Write a 16-bit depth PNG file, atomically.
pub fn write_depth_png_file(path: impl AsRef<Path>, img: &DepthImage) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_depth_png(w, img))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn png_bytes(width: u32, height: u32, colour: ColorType, depth: BitDepth) -> Vec<u8> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(colour);
        enc.set_depth(depth);
        if colour == ColorType::Indexed {
            enc.set_palette(vec![0u8, 0, 0, 255, 128, 1]);
        }
        let mut w = enc.write_header().unwrap();
        // One byte row at a time is what the encoder wants: the size it
        // computes from the header.
        let row = (width as usize * colour.samples() * usize::from(bits(depth))).div_ceil(8);
        let data: Vec<u8> = (0..row * height as usize).map(|i| (i % 2) as u8).collect();
        w.write_image_data(&data).unwrap();
        w.finish().unwrap();
        out
    }

    #[test]
    fn rgb_and_depth_round_trip() {
        let mut rgb = RgbImage::new(37, 11, [1, 2, 3]);
        for (i, v) in rgb.data.iter_mut().enumerate() {
            *v = (i * 7 % 256) as u8;
        }
        let mut b = Vec::new();
        write_rgb_png(&mut b, &rgb).unwrap();
        assert_eq!(parse_rgb_png(&b, "a.png").unwrap(), rgb);
        let mut d = DepthImage::empty(19, 5);
        for (i, v) in d.data.iter_mut().enumerate() {
            *v = (i as u16).wrapping_mul(3433);
        }
        d.data[0] = u16::MAX;
        let mut b = Vec::new();
        write_depth_png(&mut b, &d).unwrap();
        assert_eq!(parse_depth_png(&b, "d.png").unwrap(), d);
    }

    #[test]
    fn files_round_trip_and_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rgb.png");
        let rgb = RgbImage::new(4, 4, [200, 10, 30]);
        write_rgb_png_file(&p, &rgb).unwrap();
        assert_eq!(read_rgb_png_file(&p).unwrap(), rgb);
        let e = read_depth_png_file(&p).unwrap_err().to_string();
        assert!(
            e.contains(
                "rgb.png: 3-channel (RGB) image, expected a 1-channel 16-bit depth image. Fix:"
            ),
            "{e}"
        );
        let missing = read_rgb_png_file(dir.path().join("none.png")).unwrap_err();
        assert!(matches!(missing, IoError::NotFound { .. }), "{missing}");
    }

    #[test]
    fn rgba_and_palette_are_read_as_rgb() {
        let b = png_bytes(3, 2, ColorType::Rgba, BitDepth::Eight);
        let im = parse_rgb_png(&b, "x.png").unwrap();
        assert_eq!((im.width, im.height, im.data.len()), (3, 2, 18));
        // Bytes alternate 0, 1 over the 12-byte rows: pixel 0 is 0 1 0 (1).
        assert_eq!(im.get(0, 0), Some([0, 1, 0]));
        let b = png_bytes(4, 1, ColorType::Indexed, BitDepth::Eight);
        let im = parse_rgb_png(&b, "p.png").unwrap();
        assert_eq!(im.get(1, 0), Some([255, 128, 1]));
    }

    #[test]
    fn wrong_images_say_what_they_are() {
        let cases: [(&[u8], bool, &str); 6] = [
            (
                b"time_s,file\n",
                true,
                "x.png: not a PNG file (it does not start with the PNG signature). Fix:",
            ),
            (
                b"\xff\xd8\xff\xe0abc",
                true,
                "x.png: a JPEG file, not a PNG. Fix:",
            ),
            (
                &png_bytes(2, 2, ColorType::Grayscale, BitDepth::Sixteen),
                true,
                "x.png: 1-channel (greyscale) image with 16-bit samples (a depth image?), expected a colour image",
            ),
            (
                &png_bytes(2, 2, ColorType::Rgb, BitDepth::Sixteen),
                true,
                "x.png: 3-channel (RGB) image with 16-bit samples, expected 8 bits per channel",
            ),
            (
                &png_bytes(2, 2, ColorType::Grayscale, BitDepth::Eight),
                false,
                "x.png: greyscale image with 8-bit samples, expected 16-bit depth in millimetres. Fix:",
            ),
            (
                &png_bytes(2, 2, ColorType::Rgba, BitDepth::Eight),
                false,
                "x.png: 4-channel (RGBA) image, expected a 1-channel 16-bit depth image",
            ),
        ];
        for (bytes, rgb, want) in cases {
            let e = if rgb {
                parse_rgb_png(bytes, "x.png").unwrap_err()
            } else {
                parse_depth_png(bytes, "x.png").unwrap_err()
            };
            assert!(e.to_string().starts_with(want), "{e}\nwanted {want}");
        }
        // A PNG cut short.
        let mut b = Vec::new();
        write_rgb_png(&mut b, &RgbImage::new(50, 50, [9, 9, 9])).unwrap();
        let e = parse_rgb_png(&b[..b.len() / 2], "cut.png").unwrap_err();
        assert!(
            e.to_string().starts_with("cut.png: the PNG data is broken"),
            "{e}"
        );
    }

    #[test]
    fn writers_refuse_mismatched_buffers() {
        let bad = RgbImage {
            width: 3,
            height: 3,
            data: vec![0; 5],
        };
        assert!(write_rgb_png(Vec::new(), &bad).is_err());
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.png");
        assert!(write_rgb_png_file(&p, &bad).is_err());
        assert!(!p.exists());
    }

    #[test]
    fn frames_read_as_grayscale_from_png_and_jpeg() {
        let mut g = GrayImage::new(4, 3, 9);
        g.set(3, 2, 250);
        let mut bytes = Vec::new();
        write_gray_png(&mut bytes, &g).unwrap();
        assert_eq!(parse_gray_image(&bytes, "g.png").unwrap(), g);
        // RGB is turned to BT.601 luma: (255, 0, 7) -> 0.299*255 + 0.114*7 = 77.0.
        let mut rgb = RgbImage::new(2, 1, [10, 20, 30]);
        rgb.set(1, 0, [255, 0, 7]);
        let mut bytes = Vec::new();
        write_rgb_png(&mut bytes, &rgb).unwrap();
        assert_eq!(
            parse_gray_image(&bytes, "c.png").unwrap().data,
            vec![18, 77]
        );
        // A 16-bit depth image is refused, naming what it is.
        let mut bytes = Vec::new();
        write_depth_png(&mut bytes, &DepthImage::empty(2, 2)).unwrap();
        let e = parse_gray_image(&bytes, "d.png").unwrap_err().to_string();
        assert!(
            e.starts_with(
                "d.png: 1-channel (greyscale) image with 16-bit samples (a depth image?)"
            ),
            "{e}"
        );
        // A JPEG (made with Pillow, quality 95): left half (x*16, y*32, 128),
        // right half white; luma within JPEG's error of the original.
        let jpg = include_bytes!("../tests/fixtures/frame_16x8.jpg");
        let img = parse_gray_image(jpg, "f.jpg").unwrap();
        assert_eq!((img.width, img.height), (16, 8));
        let mut worst = 0i32;
        for y in 0..8u32 {
            for x in 0..16u32 {
                let want = if x < 8 {
                    tagtwin_core::image::luma([(x * 16) as u8, (y * 32) as u8, 128])
                } else {
                    255
                };
                worst = worst.max((i32::from(img.get(x, y).unwrap()) - i32::from(want)).abs());
            }
        }
        assert!(worst <= 8, "worst luma error {worst}");
        // A truncated JPEG is an error, not a panic.
        let e = parse_gray_image(&jpg[..200], "t.jpg");
        assert!(
            e.is_err() || e.as_ref().is_ok_and(|i| i.width == 16),
            "{e:?}"
        );
        let e = parse_gray_image(b"\xff\xd8\xff\xe0garbage", "x.jpg")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.jpg: the JPEG data is broken"), "{e}");
    }

    #[test]
    fn a_header_claiming_a_huge_image_is_an_error_not_an_abort() {
        use std::io::Write as _;
        let chunk = |kind: &[u8], data: &[u8]| {
            let mut crc = flate2::Crc::new();
            crc.update(kind);
            crc.update(data);
            let mut out = (data.len() as u32).to_be_bytes().to_vec();
            out.extend_from_slice(kind);
            out.extend_from_slice(data);
            out.extend_from_slice(&crc.sum().to_be_bytes());
            out
        };
        let mut ihdr = Vec::new();
        ihdr.extend_from_slice(&200_000u32.to_be_bytes());
        ihdr.extend_from_slice(&200_000u32.to_be_bytes());
        ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        z.write_all(&[0u8; 100]).unwrap();
        let mut png = SIGNATURE.to_vec();
        png.extend(chunk(b"IHDR", &ihdr));
        png.extend(chunk(b"IDAT", &z.finish().unwrap()));
        png.extend(chunk(b"IEND", &[]));
        for e in [
            parse_gray_image(&png, "h.png").unwrap_err(),
            parse_rgb_png(&png, "h.png").unwrap_err(),
            parse_depth_png(&png, "h.png").unwrap_err(),
        ] {
            assert!(
                e.to_string()
                    .starts_with("h.png: the image claims 200000 x 200000 pixels"),
                "{e}"
            );
        }
    }
}
