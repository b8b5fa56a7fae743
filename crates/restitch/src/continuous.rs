//! The continuous solve (crate docs, "Definition"): Gauss-Newton on the seam
//! blocks' unquantized endpoints, indices held, then the quantization of every block to its
//! solution.
//!
//! The normal equations `(J^T J) dz = -J^T r` of each iteration share one sparsity pattern (the
//! upper triangle: each block's endpoints with each other, and the endpoints every stitching
//! point's two footprints reach), so `lsq`'s symbolic sparse Cholesky (faer's AMD ordering,
//! sequential) runs once and is reused over the three channels and every iteration; only the
//! values are assembled again. Past [`MAX_FACTOR_BYTES`] or on a failed factorization the
//! continuous solve gives up with the reason, and the block refinement runs alone.

use std::collections::BTreeMap;

use bcn::bc6h::{Bc6hBlock, Endpoints, FitPolicy, Signedness, quantize};
use faer::sparse::{SparseColMat, Triplet};
use rayon::prelude::*;

use crate::error::{Error, ErrorKind, Result};
use crate::settings::RestitchSettings;
use crate::system::{DH_DU, SeamBlock, State, half_value, texel_bits};

/// The block and texel of a footprint texel, when it is in a seam block.
fn locate(state: &State, ids: &BlockIds, page: usize, t: u32) -> Option<(usize, usize)> {
    let ps = &state.pages[page];
    let (x, y) = (t as usize % ps.width, t as usize / ps.width);
    let id = *ids.0[page].get((y / 4) * ps.bw + x / 4)?;
    (id != usize::MAX).then_some((id, (y % 4) * 4 + x % 4))
}

/// The seam block of every block of every page (`usize::MAX` where none), the dense form of
/// `seam_blocks`' map: the assembly looks one up per footprint tap.
struct BlockIds(Vec<Vec<usize>>);

impl BlockIds {
    fn new(state: &State, ids: &BTreeMap<(usize, usize), usize>) -> Self {
        let mut dense: Vec<Vec<usize>> = state
            .pages
            .iter()
            .map(|ps| vec![usize::MAX; ps.bw * ps.height.div_ceil(4)])
            .collect();
        for (&(page, bi), &id) in ids {
            dense[page][bi] = id;
        }
        Self(dense)
    }
}

fn solve_err(n: usize, what: &str, e: String) -> Error {
    Error::new(
        ErrorKind::Solve,
        format!("{what} of the {n}-unknown re-stitch system failed: {e}"),
    )
}

/// The most memory one channel's Cholesky factor and its scratch may take (three channels
/// factorize at once). A level's seam blocks give a few thousand unknowns and a few MB; past
/// this the system is pathological, and the refinement alone is the better use of the time.
pub const MAX_FACTOR_BYTES: u64 = 1 << 30;

/// The sparsity pattern of the normal equations: the entries `(i, j)`, `i >= j`, of the lower
/// triangle (stored transposed, as the upper one), in ascending order, and where each row's
/// entries start (an entry's index in `keys` is its slot).
struct Pattern {
    keys: Vec<(usize, usize)>,
    /// Where row `i`'s entries start in `keys` (`n + 1` offsets).
    row_start: Vec<usize>,
}

impl Pattern {
    /// The slot of entry `(i, j)`, `i >= j`, which the pattern holds.
    fn slot(&self, i: usize, j: usize) -> usize {
        let row = &self.keys[self.row_start[i]..self.row_start[i + 1]];
        self.row_start[i]
            + row
                .binary_search_by(|&(_, col)| col.cmp(&j))
                .expect("the pattern holds every entry a row touches")
    }
}

/// The pattern, the same for every channel and iteration.
fn pattern(state: &State, blocks: &[SeamBlock], ids: &BlockIds, n: usize) -> Pattern {
    let mut pattern: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    let add_pair = |pattern: &mut BTreeMap<(usize, usize), usize>, i: usize, j: usize| {
        let key = if i >= j { (i, j) } else { (j, i) };
        let len = pattern.len();
        pattern.entry(key).or_insert(len);
    };
    for sb in blocks {
        for a in 0..2 * sb.regions {
            for b in 0..2 * sb.regions {
                add_pair(&mut pattern, sb.first + a, sb.first + b);
            }
        }
    }
    for p in state.points {
        let mut ks: Vec<usize> = Vec::new();
        for (page, fp) in [(p.page_a, &p.a), (p.page_b, &p.b)] {
            for &(t, _) in fp {
                if let Some((id, tt)) = locate(state, ids, page, t) {
                    let k = blocks[id].first + 2 * blocks[id].weights[tt].region as usize;
                    ks.extend([k, k + 1]);
                }
            }
        }
        for &a in &ks {
            for &b in &ks {
                add_pair(&mut pattern, a, b);
            }
        }
    }
    let keys: Vec<(usize, usize)> = pattern.keys().copied().collect();
    let mut row_start = vec![0usize; n + 1];
    for &(i, _) in &keys {
        row_start[i + 1] += 1;
    }
    for i in 0..n {
        row_start[i + 1] += row_start[i];
    }
    Pattern { keys, row_start }
}

/// The `n x n` matrix of the pattern with values `vals` (the upper triangle: `(i, j)` at row
/// `j`, column `i`).
fn build(n: usize, keys: &[(usize, usize)], vals: &[f64]) -> Result<SparseColMat<usize, f64>> {
    let triplets: Vec<Triplet<usize, usize, f64>> = keys
        .iter()
        .zip(vals)
        .map(|(&(i, j), &v)| Triplet::new(j, i, v))
        .collect();
    SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
        .map_err(|e| solve_err(n, "assembly", format!("{e:?}")))
}

/// The Gauss-Newton solve of the crate docs; returns the unquantized endpoints per channel,
/// indexed by unknown.
pub(crate) fn solve_continuous(
    state: &State,
    blocks: &[SeamBlock],
    ids: &BTreeMap<(usize, usize), usize>,
    n: usize,
    settings: &RestitchSettings,
) -> Result<[Vec<f64>; 3]> {
    let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; n]);
    for sb in blocks {
        let e = sb.original.unquantized_endpoints(Signedness::Unsigned);
        for r in 0..sb.regions {
            for end in 0..2 {
                for (c, uc) in u.iter_mut().enumerate() {
                    uc[sb.first + 2 * r + end] = f64::from(e[r][end][c]);
                }
            }
        }
    }
    let ids = &BlockIds::new(state, ids);
    let pattern = pattern(state, blocks, ids, n);
    let zero = build(n, &pattern.keys, &vec![1.0; pattern.keys.len()])?;
    let symbolic = lsq::Symbolic::new(zero.symbolic(), lsq::Ordering::Amd, 1, MAX_FACTOR_BYTES)
        .map_err(|e| solve_err(n, "Cholesky factorization", e.to_string()))?;
    for _ in 0..settings.iterations {
        let steps: Vec<Result<Vec<f64>>> = (0..3)
            .into_par_iter()
            .map(|c| gauss_newton_step(state, blocks, ids, &pattern, &symbolic, &u[c], c, settings))
            .collect();
        for (c, s) in steps.into_iter().enumerate() {
            u[c] = s?;
        }
    }
    Ok(u)
}

/// One Gauss-Newton iteration of channel `c` from the endpoints `uc`: the linearized rows
/// (seam, endpoint and source terms) into the normal equations, one numeric factorization on
/// the shared symbolic one, the step, clamped to `0..=0xFFFF`.
#[allow(clippy::too_many_arguments)]
fn gauss_newton_step(
    state: &State,
    blocks: &[SeamBlock],
    ids: &BlockIds,
    pattern: &Pattern,
    symbolic: &lsq::Symbolic,
    uc: &[f64],
    c: usize,
    settings: &RestitchSettings,
) -> Result<Vec<f64>> {
    let n = uc.len();
    let (le, ls) = (settings.endpoint_weight, settings.source_weight);
    let keys = &pattern.keys;
    // Unknown scaling g_k = d ln(1 + v_e) / du_k at the current endpoint.
    let mut g = vec![0.0f64; n];
    let mut ve = vec![0.0f64; n];
    for (k, (gk, vk)) in g.iter_mut().zip(ve.iter_mut()).enumerate() {
        let (v, s) = half_value(uc[k] * DH_DU - 0.5);
        *gk = (s * DH_DU / (1.0 + v)).max(1e-12);
        *vk = v;
    }
    // Per seam-block texel: value and d v / d u for its two endpoints.
    let texel = |sb: &SeamBlock, t: usize| -> (f64, usize, f64, f64) {
        let tw = sb.weights[t];
        let w = f64::from(tw.weight);
        let k = sb.first + 2 * tw.region as usize;
        let (v, s) = half_value(texel_bits(uc[k], uc[k + 1], w));
        let d = s * DH_DU / 64.0;
        (v, k, d * (64.0 - w), d * w)
    };
    let mut vals = vec![0.0f64; keys.len()];
    let mut rhs = vec![0.0f64; n];
    let mut add_row = |coef: &[(usize, f64)], r: f64| {
        for &(i, ci) in coef {
            rhs[i] -= ci * r;
            for &(j, cj) in coef {
                if i >= j {
                    vals[pattern.slot(i, j)] += ci * cj;
                }
            }
        }
    };
    for p in state.points {
        // The row's coefficients by unknown, each summed in tap order from zero (`0.0 + v`, as
        // the map's `or_insert(0.0) += v` did before: the same bits for a first `-0.0`).
        let mut coef: Vec<(usize, f64)> = Vec::new();
        let mut add = |k: usize, v: f64| match coef.iter_mut().find(|(key, _)| *key == k) {
            Some((_, sum)) => *sum += v,
            None => coef.push((k, 0.0 + v)),
        };
        let mut diff = 0.0f64;
        for (page, fp, sign) in [(p.page_a, &p.a, 1.0), (p.page_b, &p.b, -1.0)] {
            for &(t, w) in fp {
                match locate(state, ids, page, t) {
                    Some((id, tt)) => {
                        let (v, k, da, db) = texel(&blocks[id], tt);
                        diff += sign * w * v;
                        add(k, sign * w * da / g[k] / state.norm);
                        add(k + 1, sign * w * db / g[k + 1] / state.norm);
                    }
                    None => diff += sign * w * f64::from(state.pages[page].dec[t as usize][c]),
                }
            }
        }
        coef.sort_unstable_by_key(|&(k, _)| k);
        add_row(&coef, diff / state.norm);
    }
    for sb in blocks {
        for r in 0..sb.regions {
            for end in 0..2 {
                let k = sb.first + 2 * r + end;
                let res = le * (ve[k].ln_1p() - sb.original_logs[r][end][c]);
                add_row(&[(k, le)], res);
            }
        }
        let ps = &state.pages[sb.page];
        for t in 0..16 {
            let (x, y) = (sb.bx * 4 + t % 4, sb.by * 4 + t / 4);
            if x >= ps.width || y >= ps.height {
                continue;
            }
            let src = f64::from(ps.src[y * ps.width + x][c]);
            let (v, k, da, db) = texel(sb, t);
            let res = ls * (v.ln_1p() - src.ln_1p());
            let s = ls / (1.0 + v);
            add_row(&[(k, s * da / g[k]), (k + 1, s * db / g[k + 1])], res);
        }
    }
    let mat = build(n, keys, &vals)?;
    let rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| rhs[i]);
    let x = symbolic
        .solve(mat.as_ref(), &rhs)
        .map_err(|e| solve_err(n, "Cholesky factorization", e.to_string()))?
        .x;
    let mut out = uc.to_vec();
    // (`lsq` refuses a step that is not finite.)
    for (k, o) in out.iter_mut().enumerate() {
        *o = (*o + x[(k, 0)] / g[k]).clamp(0.0, 65535.0);
    }
    Ok(out)
}

/// Quantizes every seam block to its solved endpoints `u` (mode, partition and indices kept;
/// ranges and delta limits clamped with [`FitPolicy::Nearest`] where the exact fit fails) and
/// writes the ones that pack. Returns how many blocks needed clamping.
// Index loops mirror the `[region][end][channel]` layout.
#[allow(clippy::needless_range_loop)]
pub(crate) fn quantize_solution(
    state: &mut State,
    blocks: &mut [SeamBlock],
    u: &[Vec<f64>; 3],
) -> usize {
    let mut clamped = 0;
    for sb in blocks {
        let p = sb.original.mode.precision();
        let mut e: Endpoints = [[[0; 3]; 2]; 2];
        for r in 0..sb.regions {
            for end in 0..2 {
                for c in 0..3 {
                    let k = sb.first + 2 * r + end;
                    e[r][end][c] = quantize(u[c][k].round() as i32, p, Signedness::Unsigned);
                }
            }
        }
        let exact = Bc6hBlock::from_endpoints(
            sb.original.mode,
            sb.original.partition,
            &e,
            &sb.original.indices,
            Signedness::Unsigned,
            FitPolicy::Error,
        );
        let block = match exact {
            Ok(b) => b,
            Err(_) => {
                clamped += 1;
                sb.clamped = true;
                match Bc6hBlock::from_endpoints(
                    sb.original.mode,
                    sb.original.partition,
                    &e,
                    &sb.original.indices,
                    Signedness::Unsigned,
                    FitPolicy::Nearest,
                ) {
                    Ok(b) => b,
                    Err(_) => continue,
                }
            }
        };
        if let Ok(bytes) = block.pack() {
            sb.current = block;
            sb.current_bytes = bytes;
            state.write_block(sb.page, sb.bx, sb.by, &bytes);
        }
    }
    clamped
}
