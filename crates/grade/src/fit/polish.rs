//! The polish: the fitted lattice quantized to the storage format, then each entry moved to the
//! stored value that lowers the error most, measured on the pairs (module docs of `fit`).

use super::{CENTRE, System, stencil_get, unrgb24};
use crate::model::{Storage, axis_cell, blend, code_coordinate, output_code};

/// The distinct (source, target) pixels with their counts, grouped by the source's cell.
pub(super) struct Samples {
    source: Vec<[u8; 3]>,
    target: Vec<[u8; 3]>,
    count: Vec<u64>,
    /// Samples of cell `c` are `cell_start[c]..cell_start[c + 1]`; cell `(i, j, k)` is
    /// `i + (N - 1) (j + (N - 1) k)`.
    cell_start: Vec<usize>,
    /// Per code: the cell and fraction along an axis ([`axis_cell`] of code / 255).
    axis: Vec<(usize, f32)>,
}

impl Samples {
    pub(super) fn new(unique: &[(u64, u64)], n: usize) -> Self {
        let axis: Vec<(usize, f32)> = (0..=255u8)
            .map(|c| axis_cell(code_coordinate(c), n))
            .collect();
        let cells = (n - 1) * (n - 1) * (n - 1);
        let cell_of = |src: [u8; 3]| {
            let [i, j, k] = src.map(|c| axis[usize::from(c)].0);
            i + (n - 1) * (j + (n - 1) * k)
        };
        // Stable counting sort by cell (the key order within a cell keeps it deterministic).
        let mut cell_start = vec![0usize; cells + 1];
        for &(k, _) in unique {
            cell_start[cell_of(unrgb24(k >> 24)) + 1] += 1;
        }
        for c in 0..cells {
            cell_start[c + 1] += cell_start[c];
        }
        let mut next = cell_start.clone();
        let mut order = vec![0usize; unique.len()];
        for (i, &(k, _)) in unique.iter().enumerate() {
            let c = cell_of(unrgb24(k >> 24));
            order[next[c]] = i;
            next[c] += 1;
        }
        Self {
            source: order.iter().map(|&i| unrgb24(unique[i].0 >> 24)).collect(),
            target: order
                .iter()
                .map(|&i| unrgb24(unique[i].0 & 0xff_ffff))
                .collect(),
            count: order.iter().map(|&i| unique[i].1).collect(),
            cell_start,
            axis,
        }
    }
}

/// What the polish of one channel did.
pub(super) struct Polished {
    /// The objective after rounding and after polishing.
    pub before: f64,
    pub after: f64,
    pub moves: u64,
    pub sweeps: u32,
}

/// The polish of one channel (module docs): coordinate descent over the storage codes on the
/// game's own error, `sum_p (round(255 v_p) - t_p)^2` in codes squared, plus `255^2` times the
/// regularization `q^T R q - 2 B_R^T q`.
// Samples are parallel arrays (source, target, count, out) indexed together.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
pub(super) fn polish_channel(
    sys: &System,
    samples: &Samples,
    storage: Storage,
    codes: &mut [i32],
    c: usize,
    neighbours: &[Vec<(usize, usize)>],
    max_sweeps: u32,
) -> Polished {
    let n = sys.n;
    let n3 = n * n * n;
    let cn = n - 1;
    let scale = 255.0f64 * 255.0;
    let mut q: Vec<f32> = codes.iter().map(|&k| storage.value(k)).collect();
    // Each entry stays within one code of its rounding.
    let start: Vec<i32> = codes.to_vec();
    // Gradient of the regularization: g = R q - B_R.
    let mut g: Vec<f64> = (0..n3)
        .map(|e| {
            neighbours[e]
                .iter()
                .map(|&(s, f)| stencil_get(&sys.reg, e, s, f) * f64::from(q[f]))
                .sum::<f64>()
                - sys.reg_b[e][c]
        })
        .collect();
    let reg_objective = |q: &[f32], g: &[f64]| -> f64 {
        (0..n3)
            .map(|e| f64::from(q[e]) * (g[e] - sys.reg_b[e][c]))
            .sum::<f64>()
            * scale
    };
    // The output code of sample `s` given the channel's values `q`, with entry `e` at `v`.
    let corner_base = |cell: usize| {
        let (i, j, k) = (cell % cn, (cell / cn) % cn, cell / (cn * cn));
        i + n * (j + n * k)
    };
    let corner_index = |base: usize, k: usize| base + (k & 1) + n * (((k >> 1) & 1) + n * (k >> 2));
    let output = |s: usize, corners: &[f32; 8]| -> u8 {
        let f = samples.source[s].map(|v| samples.axis[usize::from(v)].1);
        output_code(blend(f, *corners))
    };
    let mut out: Vec<u8> = vec![0; samples.source.len()];
    let mut data_objective = 0u64;
    for cell in 0..cn * cn * cn {
        let base = corner_base(cell);
        let corners: [f32; 8] = std::array::from_fn(|k| q[corner_index(base, k)]);
        for s in samples.cell_start[cell]..samples.cell_start[cell + 1] {
            out[s] = output(s, &corners);
            let d = u64::from(out[s].abs_diff(samples.target[s][c]));
            data_objective += samples.count[s] * d * d;
        }
    }
    let before = data_objective as f64 + reg_objective(&q, &g);
    // The cells that contain entry e: (x - dx, y - dy, z - dz) for d in {0, 1}^3.
    let cells_of = |e: usize| {
        let (x, y, z) = (e % n, (e / n) % n, e / (n * n));
        let mut cells = [usize::MAX; 8];
        for (k, cell) in cells.iter_mut().enumerate() {
            let (dx, dy, dz) = (k & 1, (k >> 1) & 1, k >> 2);
            if x >= dx && y >= dy && z >= dz && x - dx < cn && y - dy < cn && z - dz < cn {
                *cell = (x - dx) + cn * ((y - dy) + cn * (z - dz));
            }
        }
        cells
    };
    let mut moves = 0u64;
    let mut sweeps = 0u32;
    // After the first sweep, only entries near a move can find one.
    let mut dirty = vec![true; n3];
    while sweeps < max_sweeps {
        sweeps += 1;
        let mut moved = false;
        let mut next_dirty = vec![false; n3];
        for e in 0..n3 {
            if !dirty[e] {
                continue;
            }
            let cells = cells_of(e);
            for step in [1, -1] {
                let k = codes[e] + step;
                if !storage.is_valid_code(k) || (k - start[e]).abs() > 1 {
                    continue;
                }
                let v = storage.value(k);
                let d = f64::from(v) - f64::from(q[e]);
                let d_reg = scale * (2.0 * d * g[e] + d * d * sys.reg[e][CENTRE]);
                let mut d_data = 0i64;
                for &cell in cells.iter().filter(|&&cell| cell != usize::MAX) {
                    let base = corner_base(cell);
                    let corners: [f32; 8] = std::array::from_fn(|k| {
                        let i = corner_index(base, k);
                        if i == e { v } else { q[i] }
                    });
                    for s in samples.cell_start[cell]..samples.cell_start[cell + 1] {
                        let t = i64::from(samples.target[s][c]);
                        let new = i64::from(output(s, &corners)) - t;
                        let old = i64::from(out[s]) - t;
                        d_data += samples.count[s] as i64 * (new * new - old * old);
                    }
                }
                // Keep strict improvements only (the data part is an exact integer).
                if (d_data as f64) + d_reg < -1e-9 {
                    codes[e] = k;
                    q[e] = v;
                    for &(s, f) in &neighbours[e] {
                        g[f] += stencil_get(&sys.reg, e, s, f) * d;
                    }
                    for &cell in cells.iter().filter(|&&cell| cell != usize::MAX) {
                        let base = corner_base(cell);
                        let corners: [f32; 8] = std::array::from_fn(|k| q[corner_index(base, k)]);
                        for s in samples.cell_start[cell]..samples.cell_start[cell + 1] {
                            out[s] = output(s, &corners);
                        }
                    }
                    moves += 1;
                    moved = true;
                    for &(_, f) in &neighbours[e] {
                        next_dirty[f] = true;
                        dirty[f] = true;
                    }
                    break;
                }
            }
        }
        if !moved {
            break;
        }
        dirty = next_dirty;
    }
    let mut data_after = 0u64;
    for s in 0..out.len() {
        let d = u64::from(out[s].abs_diff(samples.target[s][c]));
        data_after += samples.count[s] * d * d;
    }
    let after = data_after as f64 + reg_objective(&q, &g);
    Polished {
        before,
        after,
        moves,
        sweeps,
    }
}
