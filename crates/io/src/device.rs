//! device.toml: the reader's `[reader]` table and one `[[antenna]]` table
//! per port (docs/FORMATS.md, "device.toml").
//!
//! Every key is optional and defaults as in [`ReaderConfig::default`] and
//! [`Antenna::default`]; unknown keys are an error (a misspelt key would
//! otherwise be silently ignored). `phase_sign` is `1`, `-1`, `+1.0`,
//! `-1.0` or `"auto"`. A file with no `[[antenna]]` table gives one default
//! antenna: port 1 at the device origin, boresight along +z of `D`.
//! Duplicate ports and rotations whose norm is far from 1 are errors.
//! `[[phase_offset]]` tables (port, frequency_hz, offset_rad, sigma_rad)
//! give the reader's known phase offset per channel; a channel listed twice
//! is an error.

use std::io::{Read as IoRead, Write};
use std::path::Path;

use serde::Deserialize;
use tagtwin_core::{Antenna, Device, PhaseOffset, PhaseSign, ReaderConfig};
use toml::Spanned;

use crate::atomic::write_atomic;
use crate::error::IoError;
use crate::geom::{QUAT_HINT, pose, txyz, xyzw};
use crate::input::{read_all, read_input, text};
use crate::ranges;
use crate::tomlx;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DeviceToml {
    #[serde(default)]
    reader: Option<ReaderToml>,
    #[serde(default)]
    antenna: Vec<AntennaToml>,
    #[serde(default)]
    phase_offset: Vec<PhaseOffsetToml>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PhaseOffsetToml {
    port: Option<Spanned<u32>>,
    frequency_hz: Spanned<f64>,
    offset_rad: Spanned<f64>,
    sigma_rad: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ReaderToml {
    phase_period_rad: Option<Spanned<f64>>,
    phase_sign: Option<Spanned<toml::Value>>,
    frequency_hz: Option<Spanned<f64>>,
    tx_power_dbm: Option<Spanned<f64>>,
    time_offset_s: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AntennaToml {
    port: Option<Spanned<u32>>,
    translation: Option<Spanned<[f64; 3]>>,
    rotation: Option<Spanned<[f64; 4]>>,
    gain_dbi: Option<Spanned<f64>>,
    beamwidth_deg: Option<Spanned<f64>>,
}

/// Read device.toml from `r`; `name` is used in error messages.
pub fn read_device(r: impl IoRead, name: &str) -> Result<Device, IoError> {
    parse_device(&read_all(r, name)?, name)
}

/// Read a device.toml file.
pub fn read_device_file(path: impl AsRef<Path>) -> Result<Device, IoError> {
    let path = path.as_ref();
    parse_device(&read_input(path)?, &path.display().to_string())
}

const HINT: &str = "see docs/FORMATS.md: [reader] takes phase_period_rad, phase_sign, frequency_hz, tx_power_dbm, time_offset_s; [[antenna]] takes port, translation, rotation, gain_dbi, beamwidth_deg; [[phase_offset]] takes port, frequency_hz, offset_rad, sigma_rad";

/// Parse device.toml from bytes.
pub fn parse_device(bytes: &[u8], name: &str) -> Result<Device, IoError> {
    let text = match text(bytes, name) {
        Ok(t) => t,
        // An empty device file is all defaults.
        Err(IoError::Empty { .. }) => "",
        Err(e) => return Err(e),
    };
    let raw: DeviceToml =
        toml::from_str(text).map_err(|e| tomlx::de_error(name, text, &e, HINT))?;
    let mut reader = ReaderConfig::default();
    if let Some(r) = raw.reader {
        if let Some(p) = r.phase_period_rad {
            reader.phase_period_rad = ranged(name, text, &p, &ranges::PHASE_PERIOD_RAD)?;
        }
        if let Some(s) = r.phase_sign {
            reader.phase_sign = phase_sign(s.get_ref()).ok_or_else(|| {
                tomlx::at(name, text, Some(s.span()), format!("phase_sign {} is not 1, -1 or \"auto\". Fix: write phase_sign = 1 (phase grows with distance), -1, or \"auto\"", s.get_ref()))
            })?;
        }
        if let Some(f) = r.frequency_hz {
            reader.frequency_hz = ranged(name, text, &f, &ranges::FREQUENCY_HZ)?;
        }
        if let Some(v) = r.tx_power_dbm {
            reader.tx_power_dbm = ranged(name, text, &v, &ranges::TX_POWER_DBM)?;
        }
        if let Some(v) = r.time_offset_s {
            reader.time_offset_s = ranged(name, text, &v, &ranges::TIME_S)?;
        }
    }
    let mut antennas: Vec<Antenna> = Vec::with_capacity(raw.antenna.len());
    let mut port_spans = Vec::new();
    for (k, a) in raw.antenna.into_iter().enumerate() {
        let def = Antenna::default();
        let (port, span) = match a.port {
            Some(p) => (*p.get_ref(), Some(p.span())),
            None => ((k + 1) as u32, None),
        };
        if port == 0 {
            return Err(tomlx::at(
                name,
                text,
                span,
                "antenna port 0: ports are numbered from 1. Fix: write port = 1 (as in reads.csv's antenna column)",
            ));
        }
        if let Some(j) = antennas.iter().position(|x| x.port == port) {
            let first = port_spans
                .get(j)
                .cloned()
                .flatten()
                .map(|s: std::ops::Range<usize>| crate::input::line_col(text, s.start).0);
            let where_first = first
                .map(|l| format!(" (first on line {l})"))
                .unwrap_or_default();
            return Err(tomlx::at(
                name,
                text,
                span,
                format!(
                    "antenna port {port} is listed twice{where_first}. Fix: give each [[antenna]] a different port"
                ),
            ));
        }
        let t = match &a.translation {
            Some(v) => {
                for x in v.get_ref() {
                    ranges::DEVICE_OFFSET_M.check(*x).map_err(|m| {
                        tomlx::at(
                            name,
                            text,
                            Some(v.span()),
                            format!("translation: {m}. Fix: {}", ranges::DEVICE_OFFSET_M.hint),
                        )
                    })?;
                }
                *v.get_ref()
            }
            None => [0.0; 3],
        };
        let (q, qspan) = match &a.rotation {
            Some(r) => (*r.get_ref(), Some(r.span())),
            None => ([0.0, 0.0, 0.0, 1.0], None),
        };
        let p = pose(t, q)
            .map_err(|m| tomlx::at(name, text, qspan, format!("{m}. Fix: {QUAT_HINT}")))?;
        let beamwidth_deg = match a.beamwidth_deg {
            Some(b)
                if !(b.get_ref().is_finite() && *b.get_ref() > 0.0 && *b.get_ref() <= 360.0) =>
            {
                return Err(tomlx::at(
                    name,
                    text,
                    Some(b.span()),
                    "beamwidth_deg must be in (0, 360]. Fix: write the half-power beamwidth in degrees, e.g. 70.0",
                ));
            }
            Some(b) => *b.get_ref(),
            None => def.beamwidth_deg,
        };
        antennas.push(Antenna {
            port,
            device_from_antenna: p,
            gain_dbi: match &a.gain_dbi {
                Some(g) => ranged(name, text, g, &ranges::GAIN_DBI)?,
                None => def.gain_dbi,
            },
            beamwidth_deg,
        });
        port_spans.push(span);
    }
    if antennas.is_empty() {
        antennas.push(Antenna::default());
    }
    reader.phase_offsets = phase_offsets(raw.phase_offset, name, text)?;
    Ok(Device { reader, antennas })
}

/// The `[[phase_offset]]` tables, checked.
fn phase_offsets(
    raw: Vec<PhaseOffsetToml>,
    name: &str,
    text: &str,
) -> Result<Vec<PhaseOffset>, IoError> {
    let mut out: Vec<PhaseOffset> = Vec::with_capacity(raw.len());
    for o in raw {
        let port = o.port.as_ref().map_or(1, |p| *p.get_ref());
        let pspan = o.port.as_ref().map(|p| p.span());
        if port == 0 {
            return Err(tomlx::at(
                name,
                text,
                pspan,
                "phase_offset port 0: ports are numbered from 1. Fix: write port = 1",
            ));
        }
        let f = ranged(name, text, &o.frequency_hz, &ranges::FREQUENCY_HZ)?;
        let c = ranged(name, text, &o.offset_rad, &ranges::OFFSET_RAD)?;
        let sigma_rad = match &o.sigma_rad {
            Some(v) if !(v.get_ref().is_finite() && *v.get_ref() >= 0.0) => {
                return Err(tomlx::at(
                    name,
                    text,
                    Some(v.span()),
                    "phase_offset sigma_rad must be a non-negative number of radians",
                ));
            }
            Some(v) => Some(ranged(name, text, v, &ranges::OFFSET_RAD)?),
            None => None,
        };
        let entry = PhaseOffset {
            port,
            frequency_hz: f,
            offset_rad: c,
            sigma_rad,
        };
        if out.iter().any(|e| e.port == port && e.khz() == entry.khz()) {
            return Err(tomlx::at(
                name,
                text,
                Some(o.frequency_hz.span()),
                format!(
                    "phase_offset for port {port} at {f} Hz is listed twice (channels are matched within 1 kHz). Fix: keep one"
                ),
            ));
        }
        out.push(entry);
    }
    Ok(out)
}

/// A TOML number checked against its physical range, the error at its
/// line and column (`key: message. Fix: ...`).
fn ranged(name: &str, text: &str, v: &Spanned<f64>, r: &ranges::Range) -> Result<f64, IoError> {
    let key = key_before(text, v.span().start);
    r.check(*v.get_ref()).map_err(|m| {
        tomlx::at(
            name,
            text,
            Some(v.span()),
            format!("{key}{m}. Fix: {}", r.hint),
        )
    })
}

/// `"key: "` for the `key = value` whose value starts at byte `start`
/// (empty when the line does not read so).
fn key_before(text: &str, start: usize) -> String {
    let line = text.get(..start).unwrap_or("");
    let line = line.rsplit('\n').next().unwrap_or("");
    match line.trim_end().strip_suffix('=') {
        Some(k) if !k.trim().is_empty() => format!("{}: ", k.trim()),
        _ => String::new(),
    }
}

fn phase_sign(v: &toml::Value) -> Option<PhaseSign> {
    match v {
        toml::Value::Integer(1) => Some(PhaseSign::Positive),
        toml::Value::Integer(-1) => Some(PhaseSign::Negative),
        toml::Value::Float(f) if *f == 1.0 => Some(PhaseSign::Positive),
        toml::Value::Float(f) if *f == -1.0 => Some(PhaseSign::Negative),
        toml::Value::String(s) if s.eq_ignore_ascii_case("auto") => Some(PhaseSign::Auto),
        _ => None,
    }
}

/// Write device.toml in the format [`read_device`] reads.
pub fn write_device(mut w: impl Write, device: &Device) -> std::io::Result<()> {
    let r = &device.reader;
    let sign = match r.phase_sign {
        PhaseSign::Positive => "1".to_string(),
        PhaseSign::Negative => "-1".to_string(),
        PhaseSign::Auto => "\"auto\"".to_string(),
    };
    writeln!(w, "[reader]")?;
    writeln!(w, "phase_period_rad = {}", tomlx::float(r.phase_period_rad))?;
    writeln!(w, "phase_sign = {sign}")?;
    writeln!(w, "frequency_hz = {}", tomlx::float(r.frequency_hz))?;
    writeln!(w, "tx_power_dbm = {}", tomlx::float(r.tx_power_dbm))?;
    writeln!(w, "time_offset_s = {}", tomlx::float(r.time_offset_s))?;
    for a in &device.antennas {
        writeln!(w)?;
        writeln!(w, "[[antenna]]")?;
        writeln!(w, "port = {}", a.port)?;
        writeln!(
            w,
            "translation = {}",
            tomlx::array(&txyz(&a.device_from_antenna))
        )?;
        writeln!(
            w,
            "rotation = {}",
            tomlx::array(&xyzw(&a.device_from_antenna.rotation))
        )?;
        writeln!(w, "gain_dbi = {}", tomlx::float(a.gain_dbi))?;
        writeln!(w, "beamwidth_deg = {}", tomlx::float(a.beamwidth_deg))?;
    }
    write_phase_offsets(&mut w, &r.phase_offsets)?;
    w.flush()
}

/// The `[[phase_offset]]` tables of device.toml (also a file of their own
/// that `read_device` reads, every other key at its default).
pub fn write_phase_offsets(mut w: impl Write, offsets: &[PhaseOffset]) -> std::io::Result<()> {
    for o in offsets {
        writeln!(w)?;
        writeln!(w, "[[phase_offset]]")?;
        writeln!(w, "port = {}", o.port)?;
        writeln!(w, "frequency_hz = {}", tomlx::float(o.frequency_hz))?;
        writeln!(w, "offset_rad = {}", tomlx::float(o.offset_rad))?;
        if let Some(s) = o.sigma_rad {
            writeln!(w, "sigma_rad = {}", tomlx::float(s))?;
        }
    }
    Ok(())
}

/// Write a file of `[[phase_offset]]` tables atomically (what `localize`
/// writes when it estimated the offsets; `--phase-offsets` reads it back).
pub fn write_phase_offsets_file(
    path: impl AsRef<Path>,
    offsets: &[PhaseOffset],
) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| {
        let mut w = w;
        writeln!(
            w,
            "# The reader's phase offset per channel (port, carrier), estimated jointly over every tag of a scan by tagtwin localize; defined up to one constant. Paste into device.toml or pass with --phase-offsets."
        )?;
        write_phase_offsets(&mut w, offsets)?;
        w.flush()
    })
}

/// Write a device.toml file atomically.
pub fn write_device_file(path: impl AsRef<Path>, device: &Device) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_device(w, device))
}
