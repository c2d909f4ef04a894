//! The contour stage of [`super`]: the dark components of the threshold
//! mask, labelled by runs of pixels, and the outer boundary of each kept
//! one.

/// 8-neighbour offsets, clockwise as seen in the image (y down), from east.
pub(super) const DIRS: [(isize, isize); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// A horizontal run of dark pixels, `x0..=x1` on row `y`.
#[derive(Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
}

/// The root of run `i` (path halving). Roots are the smallest run index of
/// their set, so the first run in raster order.
fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

/// Outer boundaries (pixel centres, clockwise in the image) of the dark
/// 8-connected components whose bounding box has a side of at least
/// `min_extent` pixels, in the raster order of their first pixels.
///
/// The components are labelled by their runs (one pass over the rows,
/// union-find of runs that touch diagonally or directly), not pixel by
/// pixel; only the components kept are traced, on the mask itself (a dark
/// 8-neighbour of a component's pixel is the same component).
pub(super) fn outer_contours(
    dark: &[u8],
    w: usize,
    h: usize,
    min_extent: f64,
) -> Vec<Vec<[i32; 2]>> {
    outer_contours_with(dark, w, h, min_extent, &mut RunScratch::default())
}

/// The buffers of [`outer_contours_with`].
#[derive(Default)]
pub(super) struct RunScratch {
    runs: Vec<Run>,
    parent: Vec<u32>,
    bbox: Vec<[u32; 4]>,
    edges: Vec<u32>,
}

/// [`outer_contours`] with its run buffers in `scratch`.
pub(super) fn outer_contours_with(
    dark: &[u8],
    w: usize,
    h: usize,
    min_extent: f64,
    scratch: &mut RunScratch,
) -> Vec<Vec<[i32; 2]>> {
    let RunScratch {
        runs,
        parent,
        bbox,
        edges,
    } = scratch;
    runs.clear();
    parent.clear();
    let mut prev = 0..0;
    edges.clear();
    edges.resize(w + 1, 0);
    for y in 0..h {
        let row = &dark[y * w..(y + 1) * w];
        let first = runs.len();
        // Where the row changes between bright and dark, without a branch
        // per pixel (a noisy mask has many short runs): starts and ends
        // alternate, the row bright on both sides.
        let mut n = 0;
        let mut before = 0u8;
        // Eight pixels at a time where they all equal the one before
        // (bright or dark stretches), one at a time elsewhere.
        let mut x = 0;
        for chunk in row.chunks_exact(8) {
            let word = u64::from_le_bytes(chunk.try_into().unwrap_or([0; 8]));
            if word != u64::from(before) * 0x0101_0101_0101_0101 {
                for (k, &v) in chunk.iter().enumerate() {
                    edges[n] = (x + k) as u32;
                    n += usize::from(v != before);
                    before = v;
                }
            }
            x += 8;
        }
        for &v in &row[x..] {
            edges[n] = x as u32;
            n += usize::from(v != before);
            before = v;
            x += 1;
        }
        if before != 0 {
            edges[n] = w as u32;
            n += 1;
        }
        for pair in edges[..n].chunks_exact(2) {
            runs.push(Run {
                y: y as u32,
                x0: pair[0],
                x1: pair[1] - 1,
            });
        }
        parent.extend(first as u32..runs.len() as u32);
        // Runs of the row above that overlap one of ours, widened by one
        // pixel each way (8-connectivity); both lists are sorted by x.
        let mut j = prev.start;
        for i in first..runs.len() {
            let c = runs[i];
            while j < prev.end && runs[j].x1 + 1 < c.x0 {
                j += 1;
            }
            // The root of run i, kept through its unions (a root is the
            // smallest index of its set).
            let mut root = i as u32;
            let mut k = j;
            while k < prev.end && runs[k].x0 <= c.x1 + 1 {
                let a = find(parent, k as u32);
                if a < root {
                    parent[root as usize] = a;
                    root = a;
                } else if a > root {
                    parent[a as usize] = root;
                }
                k += 1;
            }
        }
        prev = first..runs.len();
    }
    // Bounding box per root.
    bbox.clear();
    bbox.resize(runs.len(), [u32::MAX, u32::MAX, 0, 0]);
    for (i, r) in runs.iter().enumerate() {
        let root = find(parent, i as u32) as usize;
        let b = &mut bbox[root];
        b[0] = b[0].min(r.x0);
        b[1] = b[1].min(r.y);
        b[2] = b[2].max(r.x1);
        b[3] = b[3].max(r.y);
    }
    let mut contours = Vec::new();
    for (i, r) in runs.iter().enumerate() {
        if parent[i] != i as u32 {
            continue;
        }
        let [xmin, ymin, xmax, ymax] = bbox[i].map(|v| v as usize);
        let extent = (xmax - xmin).max(ymax - ymin) as f64;
        // Components touching the image border cannot be whole markers.
        if extent < min_extent || xmin == 0 || ymin == 0 || xmax == w - 1 || ymax == h - 1 {
            continue;
        }
        contours.push(trace(dark, w, r.y as usize * w + r.x0 as usize));
    }
    contours
}

/// Moore-neighbour tracing of the outer boundary of the dark component
/// whose first pixel in raster order is `start` (a component that does
/// not touch the image border, so every neighbour looked at is inside).
fn trace(dark: &[u8], w: usize, start: usize) -> Vec<[i32; 2]> {
    trace_where(w, dark.len() / w, start, |i| dark[i] != 0)
}

/// [`trace`] of the component of the pixels (raster index) for which
/// `member` holds.
pub(super) fn trace_where(
    w: usize,
    h: usize,
    start: usize,
    member: impl Fn(usize) -> bool,
) -> Vec<[i32; 2]> {
    let inside = |x: isize, y: isize| {
        x >= 0 && y >= 0 && x < w as isize && y < h as isize && member(y as usize * w + x as usize)
    };
    let (sx, sy) = ((start % w) as isize, (start / w) as isize);
    let mut out = vec![[sx as i32, sy as i32]];
    let (mut x, mut y) = (sx, sy);
    let mut dir = 0usize; // arrived moving east: west, north-west, north, north-east are outside
    let mut first_dir = None;
    let limit = 4 * (w + h) * 4;
    for _ in 0..limit {
        let mut moved = None;
        for k in 0..8 {
            let d = (dir + 5 + k) % 8;
            let (dx, dy) = DIRS[d];
            if inside(x + dx, y + dy) {
                moved = Some(d);
                break;
            }
        }
        let Some(d) = moved else {
            break; // a single pixel
        };
        if x == sx && y == sy {
            match first_dir {
                None => first_dir = Some(d),
                Some(f) if f == d => {
                    out.pop();
                    break;
                }
                Some(_) => {}
            }
        }
        x += DIRS[d].0;
        y += DIRS[d].1;
        dir = d;
        out.push([x as i32, y as i32]);
    }
    out
}
