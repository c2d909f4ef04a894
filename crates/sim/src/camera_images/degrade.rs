//! What the sensor does to the cast samples: finding the pixels with
//! detail (edges), growing them by the motion blur, and the defocus blur.

/// Pixels that differ from a 4-neighbour by surface or by more than
/// `levels`.
pub(super) fn edges(value: &[f32], id: &[u32], w: usize, h: usize, levels: f32) -> Vec<bool> {
    let mut edge = vec![false; w * h];
    let differ = |a: usize, b: usize| id[a] != id[b] || (value[a] - value[b]).abs() > levels;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if x + 1 < w && differ(i, i + 1) {
                edge[i] = true;
                edge[i + 1] = true;
            }
            if y + 1 < h && differ(i, i + w) {
                edge[i] = true;
                edge[i + w] = true;
            }
        }
    }
    edge
}

/// `mask` grown by `r` pixels (a square), rows then columns.
pub(super) fn dilate(mask: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    let mut rows = vec![false; w * h];
    for y in 0..h {
        let (line, out) = (&mask[y * w..(y + 1) * w], &mut rows[y * w..(y + 1) * w]);
        for x in (0..w).filter(|&x| line[x]) {
            out[x.saturating_sub(r)..(x + r + 1).min(w)].fill(true);
        }
    }
    let mut out = vec![false; w * h];
    for y in 0..h {
        let dst = &mut out[y * w..(y + 1) * w];
        for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
            for (o, m) in dst.iter_mut().zip(&rows[yy * w..(yy + 1) * w]) {
                *o |= *m;
            }
        }
    }
    out
}

/// A separable Gaussian blur of `sigma` pixels (radius 3 sigma), borders
/// clamped.
pub(super) fn gaussian_blur(img: &mut [f32], w: usize, h: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as usize;
    let mut k: Vec<f32> = (0..=2 * r)
        .map(|i| {
            let d = i as f64 - r as f64;
            (-d * d / (2.0 * sigma * sigma)).exp() as f32
        })
        .collect();
    let sum: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= sum);
    // Rows: through a copy padded with the edge values.
    let mut padded = vec![0f32; w + 2 * r];
    let mut tmp = vec![0f32; w * h];
    for y in 0..h {
        let row = &img[y * w..(y + 1) * w];
        padded[..r].fill(row[0]);
        padded[r..r + w].copy_from_slice(row);
        padded[r + w..].fill(row[w - 1]);
        for (x, out) in tmp[y * w..(y + 1) * w].iter_mut().enumerate() {
            *out = k.iter().zip(&padded[x..]).map(|(a, b)| a * b).sum();
        }
    }
    // Columns: whole rows at a time.
    for y in 0..h {
        let out = &mut img[y * w..(y + 1) * w];
        out.fill(0.0);
        for (j, kv) in k.iter().enumerate() {
            let yy = (y + j).saturating_sub(r).min(h - 1);
            for (o, t) in out.iter_mut().zip(&tmp[yy * w..(yy + 1) * w]) {
                *o += kv * t;
            }
        }
    }
}
