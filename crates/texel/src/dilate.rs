//! Dilation: filling texels without a value from the valid texels around them.

use crate::raster::UNCOVERED;

/// Fills up to `rings` rings of texels around the valid ones, and returns how many were filled.
///
/// `values` holds `channels` floats per texel (row-major, `width * height` texels); `valid`
/// marks texels that hold a value; `chart` is each texel's chart ([`UNCOVERED`] for none).
///
/// Each ring, every texel that is not valid takes the mean of its valid 8-neighbours:
/// - a covered texel (it has a chart, but its value was rejected, e.g. inside geometry) only
///   from neighbours of its own chart, so light never leaks across charts;
/// - an uncovered texel from the chart that most of its valid neighbours belong to (ties: lowest
///   chart id), and it joins that chart.
///
/// A ring reads only the state before it (Jacobi order), so the result does not depend on the
/// scan order and is bit-identical on every run.
pub fn dilate(
    values: &mut [f32],
    channels: usize,
    width: u32,
    height: u32,
    valid: &mut [bool],
    chart: &mut [u32],
    rings: u32,
) -> usize {
    let (w, h) = (width as i64, height as i64);
    let n = (width * height) as usize;
    assert!(
        values.len() == n * channels && valid.len() == n && chart.len() == n,
        "dilate: buffer sizes do not match {width}x{height}x{channels}"
    );
    let mut filled = 0;
    for _ in 0..rings {
        let mut updates: Vec<(usize, u32, Vec<f32>)> = Vec::new();
        for t in 0..n {
            if valid[t] {
                continue;
            }
            let (x, y) = ((t as i64) % w, (t as i64) / w);
            let mut neighbours = [usize::MAX; 8];
            let mut k = 0;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if (dx, dy) != (0, 0) && nx >= 0 && ny >= 0 && nx < w && ny < h {
                        let u = (ny * w + nx) as usize;
                        if valid[u] {
                            neighbours[k] = u;
                            k += 1;
                        }
                    }
                }
            }
            let neighbours = &neighbours[..k];
            if neighbours.is_empty() {
                continue;
            }
            let target = if chart[t] != UNCOVERED {
                chart[t]
            } else {
                // Majority chart; ties go to the lowest id.
                let mut best = (0usize, UNCOVERED);
                for &u in neighbours {
                    let c = chart[u];
                    let count = neighbours.iter().filter(|&&v| chart[v] == c).count();
                    if count > best.0 || (count == best.0 && c < best.1) {
                        best = (count, c);
                    }
                }
                best.1
            };
            let from: Vec<usize> = neighbours
                .iter()
                .copied()
                .filter(|&u| chart[u] == target)
                .collect();
            if from.is_empty() {
                continue;
            }
            let mut mean = vec![0.0f64; channels];
            for &u in &from {
                for c in 0..channels {
                    mean[c] += values[u * channels + c] as f64;
                }
            }
            updates.push((
                t,
                target,
                mean.iter()
                    .map(|v| (v / from.len() as f64) as f32)
                    .collect(),
            ));
        }
        if updates.is_empty() {
            break;
        }
        filled += updates.len();
        for (t, c, v) in updates {
            values[t * channels..(t + 1) * channels].copy_from_slice(&v);
            valid[t] = true;
            chart[t] = c;
        }
    }
    filled
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A single valid texel in the middle of a 5x5 page: one ring fills its 8 neighbours with its
    /// value, two rings fill the page.
    #[test]
    fn rings_grow_from_valid_texels() {
        let mut values = vec![0.0; 25];
        let mut valid = vec![false; 25];
        let mut chart = vec![UNCOVERED; 25];
        values[12] = 3.0;
        valid[12] = true;
        chart[12] = 7;
        assert_eq!(
            dilate(
                &mut values,
                1,
                5,
                5,
                &mut valid.clone(),
                &mut chart.clone(),
                1
            ),
            8
        );
        let filled = dilate(&mut values, 1, 5, 5, &mut valid, &mut chart, 2);
        assert_eq!(filled, 24);
        assert!(values.iter().all(|&v| v == 3.0));
        assert!(chart.iter().all(|&c| c == 7));
    }

    /// An invalid texel of chart 1 between a valid texel of chart 0 and one of chart 1 takes only
    /// chart 1's value: light does not leak across charts.
    #[test]
    fn invalid_texels_fill_from_their_own_chart() {
        let mut values = vec![10.0, 0.0, 2.0];
        let mut valid = vec![true, false, true];
        let mut chart = vec![0, 1, 1];
        dilate(&mut values, 1, 3, 1, &mut valid, &mut chart, 1);
        assert_eq!(values[1], 2.0);
        assert_eq!(chart[1], 1);
    }

    /// An uncovered texel between charts joins the majority (ties: lowest id) and averages it.
    #[test]
    fn uncovered_texels_join_the_majority_chart() {
        // Row: [c2=4] [c2=6] [ ] [c1=1]  -> the gap has neighbours of chart 2 (one) and 1 (one):
        // tie, chart 1 wins by lower id.
        let mut values = vec![4.0, 6.0, 0.0, 1.0];
        let mut valid = vec![true, true, false, true];
        let mut chart = vec![2, 2, UNCOVERED, 1];
        dilate(&mut values, 1, 4, 1, &mut valid, &mut chart, 1);
        assert_eq!((chart[2], values[2]), (1, 1.0));
    }
}
