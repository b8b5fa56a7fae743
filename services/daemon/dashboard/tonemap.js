// Half floats to numbers and HDR values to 8-bit sRGB codes: the viewer's whole colour
// pipeline, written out so that a test can apply the same arithmetic to the EXR layer
// (scripts/dashboard/test_dashboard.py mirrors it).
//
//   v' = v * 2^exposure                     (v not finite or below 0: 0)
//   aces:     t = v'(2.51 v' + 0.03) / (v'(2.43 v' + 0.59) + 0.14)   (Narkowicz 2015 fit)
//   reinhard: t = v' / (1 + v')
//   linear:   t = v'
//   s = t <= 0.0031308 ? 12.92 t : 1.055 t^(1/2.4) - 0.055          (sRGB), clamped to [0, 1]
//   code = floor(255 s + 0.5)
//
// Unit vectors (the direction layer) skip all of it: code = floor(255 clamp(0.5 v + 0.5) + 0.5).

/** binary16 bit pattern -> number, for all 65,536 patterns. */
export const HALF = (() => {
  const t = new Float32Array(65536);
  for (let h = 0; h < 65536; h++) {
    const s = h & 0x8000 ? -1 : 1;
    const e = (h >> 10) & 0x1f;
    const m = h & 0x3ff;
    if (e === 0) t[h] = s * m * 2 ** -24;
    else if (e === 31) t[h] = m ? NaN : s * Infinity;
    else t[h] = s * (1 + m / 1024) * 2 ** (e - 15);
  }
  return t;
})();

export const OPERATORS = {
  aces: (v) => (v * (2.51 * v + 0.03)) / (v * (2.43 * v + 0.59) + 0.14),
  reinhard: (v) => v / (1 + v),
  linear: (v) => v,
};

function srgb(t) {
  const s = t <= 0.0031308 ? 12.92 * t : 1.055 * t ** (1 / 2.4) - 0.055;
  return s < 0 ? 0 : s > 1 ? 1 : s;
}

/**
 * A 4096-entry table is not exact enough for a pixel test, so codes are computed per sample;
 * `toneMapper(op, exposure)` returns v -> code.
 */
export function toneMapper(op, exposure) {
  const f = OPERATORS[op] || OPERATORS.aces;
  const k = 2 ** exposure;
  return (v) => {
    if (!(v > 0) || !Number.isFinite(v)) return 0;
    return Math.floor(255 * srgb(f(v * k)) + 0.5);
  };
}

/** A unit vector component -> code. */
export function unitCode(v) {
  if (!Number.isFinite(v)) return 0;
  const s = 0.5 * v + 0.5;
  return Math.floor(255 * (s < 0 ? 0 : s > 1 ? 1 : s) + 0.5);
}

/** Heat ramp (dark blue, purple, orange, yellow) at t in [0, 1] -> [r, g, b]. */
const RAMP = [
  [13, 8, 135], [126, 3, 168], [204, 71, 120], [248, 149, 64], [240, 249, 33],
];
export function heat(t) {
  const x = (t < 0 ? 0 : t > 1 ? 1 : t) * (RAMP.length - 1);
  const i = Math.min(RAMP.length - 2, Math.floor(x));
  const f = x - i;
  return RAMP[i].map((a, c) => Math.round(a + (RAMP[i + 1][c] - a) * f));
}

/** The seam error overlays' fixed log ramp: relative errors from 0.1% (invisible) to 100%. */
export const SEAM_RAMP = [1e-3, 1];

/** A seam error (relative, > 0) -> its place on the heat ramp, in [0, 1]. */
export function seamHeat(v) {
  const [lo, hi] = SEAM_RAMP;
  const t = Math.log10(v / lo) / Math.log10(hi / lo);
  return t < 0 ? 0 : t > 1 ? 1 : t;
}

/** The ramp as a CSS gradient, for legends. */
export const RAMP_CSS = `linear-gradient(90deg, ${RAMP.map((c) => `rgb(${c})`).join(', ')})`;
