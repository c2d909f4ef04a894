//! OpenCV's predefined dictionaries: bits, rendering and decoding.

use crate::dictionaries::DICTIONARIES;
use tagtwin_core::GrayImage;

/// What can go wrong with a dictionary or a marker id.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum MarkerError {
    /// No predefined dictionary of that name.
    #[error("unknown marker dictionary {name:?}; valid names: {valid}")]
    UnknownDictionary {
        /// The name asked for.
        name: String,
        /// All valid names, comma separated.
        valid: String,
    },
    /// The id is not in the dictionary.
    #[error("marker id {id} is not in {dictionary} (ids 0..{count})")]
    UnknownId {
        /// The id asked for.
        id: usize,
        /// The dictionary's name.
        dictionary: &'static str,
        /// Number of markers in the dictionary.
        count: usize,
    },
    /// A bit grid of the wrong size.
    #[error("{got} bits given, {dictionary} markers have {want}")]
    BitCount {
        /// Bits given.
        got: usize,
        /// `n * n`.
        want: usize,
        /// The dictionary's name.
        dictionary: &'static str,
    },
}

/// One of OpenCV's predefined marker dictionaries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dictionary {
    name: &'static str,
    size: usize,
    max_correction_bits: usize,
    codes: &'static [u64],
}

/// A decoded bit grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Decoded {
    /// Marker id.
    pub id: usize,
    /// Quarter turns clockwise that take the observed grid to the marker's
    /// own orientation (0..4).
    pub rotation: usize,
    /// Bits that differ from the marker after that rotation.
    pub hamming: u32,
}

impl Dictionary {
    /// The dictionary OpenCV calls `name` (e.g. `DICT_4X4_50`,
    /// `DICT_APRILTAG_36h11`; the `DICT_` prefix is optional and case is
    /// ignored).
    pub fn named(name: &str) -> Result<Self, MarkerError> {
        let want = name.trim().to_ascii_uppercase();
        let want = want.strip_prefix("DICT_").unwrap_or(&want).to_string();
        DICTIONARIES
            .iter()
            .find(|d| d.0[5..].eq_ignore_ascii_case(&want))
            .map(
                |&(name, size, max_correction_bits, count, codes)| Dictionary {
                    name,
                    size,
                    max_correction_bits,
                    codes: &codes[..count],
                },
            )
            .ok_or_else(|| MarkerError::UnknownDictionary {
                name: name.to_string(),
                valid: Self::names().collect::<Vec<_>>().join(", "),
            })
    }

    /// Names of all predefined dictionaries, in OpenCV's enum order.
    pub fn names() -> impl Iterator<Item = &'static str> {
        DICTIONARIES.iter().map(|d| d.0)
    }

    /// OpenCV's name of this dictionary.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Marker size `n`: the inner grid is `n x n` bits.
    pub fn marker_size(&self) -> usize {
        self.size
    }

    /// Number of markers.
    pub fn len(&self) -> usize {
        self.codes.len()
    }

    /// Always false (every predefined dictionary has markers).
    pub fn is_empty(&self) -> bool {
        self.codes.is_empty()
    }

    /// OpenCV's `maxCorrectionBits` of this dictionary.
    pub fn max_correction_bits(&self) -> usize {
        self.max_correction_bits
    }

    /// The inner `n x n` bits of marker `id`, row-major from the top left,
    /// `true` = white.
    pub fn marker_bits(&self, id: usize) -> Result<Vec<bool>, MarkerError> {
        let code = self.code(id)?;
        let nn = self.size * self.size;
        Ok((0..nn).map(|k| (code >> (nn - 1 - k)) & 1 == 1).collect())
    }

    fn code(&self, id: usize) -> Result<u64, MarkerError> {
        self.codes.get(id).copied().ok_or(MarkerError::UnknownId {
            id,
            dictionary: self.name,
            count: self.codes.len(),
        })
    }

    /// The marker image as `cv2.aruco.generateImageMarker(dict, id,
    /// (n + 2 border_bits) px_per_cell, borderBits=border_bits)` draws it:
    /// black (0) border cells, bits white (255) or black.
    pub fn render_marker(
        &self,
        id: usize,
        px_per_cell: u32,
        border_bits: u32,
    ) -> Result<GrayImage, MarkerError> {
        let bits = self.marker_bits(id)?;
        let n = self.size as u32;
        let cells = n + 2 * border_bits;
        let side = cells * px_per_cell;
        let mut img = GrayImage::new(side, side, 0);
        for y in 0..side {
            for x in 0..side {
                let (cx, cy) = (x / px_per_cell, y / px_per_cell);
                let inside = (border_bits..border_bits + n).contains(&cx)
                    && (border_bits..border_bits + n).contains(&cy);
                if inside {
                    let k = ((cy - border_bits) * n + (cx - border_bits)) as usize;
                    if bits[k] {
                        img.set(x, y, 255);
                    }
                }
            }
        }
        Ok(img)
    }

    /// Decode an `n x n` grid (row-major, `true` = white) with error
    /// correction up to the dictionary's `maxCorrectionBits`.
    pub fn decode(&self, bits: &[bool]) -> Result<Option<Decoded>, MarkerError> {
        self.decode_within(bits, self.max_correction_bits as u32)
    }

    /// Decode an `n x n` grid accepting at most `max_hamming` wrong bits
    /// (OpenCV's detector uses `maxCorrectionBits * errorCorrectionRate`,
    /// rate 0.6 by default). The closest marker over the four rotations
    /// wins; ties go to the lower id, then the lower rotation.
    pub fn decode_within(
        &self,
        bits: &[bool],
        max_hamming: u32,
    ) -> Result<Option<Decoded>, MarkerError> {
        let nn = self.size * self.size;
        if bits.len() != nn {
            return Err(MarkerError::BitCount {
                got: bits.len(),
                want: nn,
                dictionary: self.name,
            });
        }
        let code = bits.iter().fold(0u64, |acc, &b| (acc << 1) | u64::from(b));
        Ok(self.decode_code(code, max_hamming))
    }

    /// [`Dictionary::decode_within`] on a packed grid (bit `r n + c` from the
    /// most significant of the `n * n` used bits).
    pub fn decode_code(&self, code: u64, max_hamming: u32) -> Option<Decoded> {
        let mut rotated = [code; 4];
        for r in 1..4 {
            rotated[r] = rotate_cw(rotated[r - 1], self.size);
        }
        let mut best: Option<Decoded> = None;
        for (id, &c) in self.codes.iter().enumerate() {
            for (rotation, &obs) in rotated.iter().enumerate() {
                let hamming = (c ^ obs).count_ones();
                if hamming <= max_hamming && best.is_none_or(|b| hamming < b.hamming) {
                    best = Some(Decoded {
                        id,
                        rotation,
                        hamming,
                    });
                    if hamming == 0 {
                        return best;
                    }
                }
            }
        }
        best
    }
}

/// Rotate a packed `n x n` grid a quarter turn clockwise:
/// `new[r][c] = old[n - 1 - c][r]`.
pub(crate) fn rotate_cw(code: u64, n: usize) -> u64 {
    let nn = n * n;
    let bit = |r: usize, c: usize| (code >> (nn - 1 - (r * n + c))) & 1;
    let mut out = 0u64;
    for r in 0..n {
        for c in 0..n {
            out = (out << 1) | bit(n - 1 - c, r);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn all_names_resolve_and_unknown_lists_them() {
        for name in Dictionary::names() {
            let d = Dictionary::named(name).unwrap();
            assert_eq!(d.name(), name);
        }
        assert_eq!(Dictionary::named("4x4_250").unwrap().len(), 250);
        let err = Dictionary::named("DICT_3X3_9").unwrap_err().to_string();
        assert!(err.contains("DICT_APRILTAG_36h11"), "{err}");
    }

    #[test]
    fn sizes_match_opencv() {
        let d = Dictionary::named("DICT_APRILTAG_36h11").unwrap();
        assert_eq!(
            (d.marker_size(), d.len(), d.max_correction_bits()),
            (6, 587, 5)
        );
        let d = Dictionary::named("DICT_ARUCO_ORIGINAL").unwrap();
        assert_eq!(
            (d.marker_size(), d.len(), d.max_correction_bits()),
            (5, 1024, 1)
        );
    }

    #[test]
    fn every_marker_decodes_in_every_rotation_with_corrections() {
        for name in Dictionary::names() {
            let d = Dictionary::named(name).unwrap();
            let n = d.marker_size();
            for id in 0..d.len() {
                let code = d.code(id).unwrap();
                let mut obs = code;
                for turn in 0..4 {
                    // `obs` is the marker turned `turn` quarter turns
                    // counter-clockwise; one clockwise turn per step undoes it.
                    let got = d.decode_code(obs, 0).unwrap();
                    // Rotationally symmetric markers match at more than one
                    // rotation: check that the reported one undoes the turn.
                    let mut back = obs;
                    for _ in 0..got.rotation {
                        back = rotate_cw(back, n);
                    }
                    assert_eq!(
                        (got.id, back, got.hamming),
                        (id, code, 0),
                        "{name} {id} {turn}"
                    );
                    obs = rotate_cw(rotate_cw(rotate_cw(obs, n), n), n);
                }
                let flips = d.max_correction_bits() as u32;
                let mut noisy = code;
                for k in 0..flips as usize {
                    noisy ^= 1 << ((k * 7 + id) % (n * n));
                }
                let got = d.decode_code(noisy, flips).unwrap();
                assert!(got.hamming <= (noisy ^ code).count_ones());
                // DICT_ARUCO_ORIGINAL has pairs closer than 2 maxCorrectionBits + 1
                // (counting rotations), so a corrected bit can be ambiguous there.
                if name != "DICT_ARUCO_ORIGINAL" {
                    assert_eq!(got.id, id, "{name} id {id}");
                }
            }
        }
    }
}
