//! How the pair meets the sun's shadow edge (issue 12, step 2): bakes the floor-and-wall level
//! of `baked::shadow_edge_page` (the wall's shadow covers x < 1/16) and prints one row of floor
//! texels across the edge, for `lights = "exact"` and `lights = "sh"`: the direction's angle
//! from the sun, C_amb, C_dir and the pair's value at the normal against E_N. Writes the same
//! as a picture to `crates/lightmap/penumbra.svg`. Then, on a sun-lit open floor whose
//! irradiance is analytic for every normal, the pair's error over the hemisphere of normals and
//! at the normal, for both settings.
//!
//! `cargo run --release -p lightmap --example penumbra`

#[path = "baked/mod.rs"]
mod baked;

use lightmap::{Lights, ProjectSettings, Projected};
use std::fmt::Write;

fn main() {
    let edge = baked::shadow_edge_page(256);
    let (frame, page) = (&edge.frame, &edge.page);
    let run = |lights| {
        lightmap::project_with_lights(
            &page.sh,
            Some(&page.irradiance),
            Some(&page.light),
            frame,
            &ProjectSettings {
                lights,
                ..ProjectSettings::default_settings()
            },
        )
        .expect("the page projects")
    };
    let (exact, sh) = (run(Lights::Exact), run(Lights::Sh));
    // The row of floor texels nearest z = 0, from the lit side into the shadow.
    let mut row: Vec<(f32, usize)> = (0..frame.texels())
        .filter_map(|t| {
            let (x, z) = edge.floor_xz[t]?;
            (frame.valid[t] && (z - 1.0 / 16.0).abs() < 1e-3).then_some((x, t))
        })
        .collect();
    row.sort_by(|a, b| b.0.total_cmp(&a.0));
    println!(
        "{:>7} {:>6} | {:>9} {:>7} {:>7} {:>8} | {:>9} {:>7} {:>7} {:>8}",
        "x",
        "E_N",
        "exact deg",
        "C_amb",
        "C_dir",
        "I(N)/E_N",
        "sh deg",
        "C_amb",
        "C_dir",
        "I(N)/E_N"
    );
    let columns = |p: &Projected, t: usize| {
        let n = frame.normals[t];
        let v = p.texel(t).expect("in the page").eval(n)[1];
        (
            p.direction[t].angle_between(edge.sun).to_degrees(),
            p.ambient[t][1],
            p.directional[t][1],
            v / page.irradiance[3 * t + 1],
        )
    };
    let mut points = Vec::new();
    for &(x, t) in &row {
        let e = page.irradiance[3 * t + 1];
        let a = columns(&exact, t);
        let b = columns(&sh, t);
        println!(
            "{x:7.3} {e:6.3} | {:9.2} {:7.3} {:7.3} {:8.5} | {:9.2} {:7.3} {:7.3} {:8.5}",
            a.0, a.1, a.2, a.3, b.0, b.1, b.2, b.3
        );
        points.push((x, e, a, b));
    }
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/penumbra.svg");
    std::fs::write(path, svg(&points)).expect("the picture is written");
    println!("wrote {path}");
    sun_quad_errors();
}

type Row = (f32, f32, (f32, f32, f32, f32), (f32, f32, f32, f32));

/// One curve of a plot: its name, colour and (x, value) points.
type Series<'a> = (&'a str, &'a str, Vec<(f32, f32)>);

/// Two stacked plots over x: the direction's angle from the sun (exact, sh) and the value at
/// the normal with the two terms (exact).
fn svg(points: &[Row]) -> String {
    let (w, h, pad) = (720.0f32, 220.0f32, 40.0f32);
    let x_of = |x: f32| pad + (x + 2.0) / 4.0 * (w - 2.0 * pad);
    let mut s = String::new();
    let _ = write!(
        s,
        "<svg xmlns='http://www.w3.org/2000/svg' width='{w}' height='{}' font-family='sans-serif' \
         font-size='11'><rect width='100%' height='100%' fill='white'/>",
        2.0 * h
    );
    let mut plot = |top: f32, title: &str, max: f32, series: &[Series]| {
        let y_of = |v: f32| top + h - pad / 2.0 - v / max * (h - 1.5 * pad);
        let _ = write!(
            s,
            "<text x='{pad}' y='{}'>{title}</text><line x1='{pad}' x2='{}' y1='{}' y2='{}' \
             stroke='black'/><line x1='{}' x2='{}' y1='{}' y2='{}' stroke='#999' \
             stroke-dasharray='4'/><text x='{}' y='{}'>x = 1/16: shadow edge (wall at x = -2)</text>",
            top + 14.0,
            w - pad,
            y_of(0.0),
            y_of(0.0),
            x_of(0.0),
            x_of(0.0),
            top + 20.0,
            y_of(0.0),
            x_of(0.0) + 4.0,
            top + 32.0
        );
        for (i, (name, colour, pts)) in series.iter().enumerate() {
            let d: Vec<String> = pts
                .iter()
                .map(|&(x, v)| format!("{:.1},{:.1}", x_of(x), y_of(v)))
                .collect();
            let _ = write!(
                s,
                "<polyline fill='none' stroke='{colour}' stroke-width='1.5' points='{}'/>\
                 <text x='{}' y='{}' fill='{colour}'>{name}</text>",
                d.join(" "),
                w - pad - 200.0,
                top + 14.0 + 13.0 * i as f32
            );
        }
        let _ = write!(
            s,
            "<text x='{}' y='{}'>{max}</text>",
            pad - 30.0,
            y_of(max) + 4.0
        );
    };
    let pick = |f: &dyn Fn(&Row) -> f32| -> Vec<(f32, f32)> {
        points.iter().map(|p| (p.0, f(p))).collect()
    };
    plot(
        0.0,
        "direction: degrees from the sun",
        90.0,
        &[
            ("lights = exact", "#c0392b", pick(&|p| p.2.0)),
            ("lights = sh", "#2471a3", pick(&|p| p.3.0)),
        ],
    );
    plot(
        h,
        "exact: value at the normal (= E_N), C_amb, C_dir (green channel)",
        2.5,
        &[
            ("E_N", "#000000", pick(&|p| p.1)),
            ("C_amb", "#27ae60", pick(&|p| p.2.1)),
            ("C_dir", "#8e44ad", pick(&|p| p.2.2)),
        ],
    );
    s.push_str("</svg>\n");
    s
}

/// The quad under a sun at 60 degrees with a uniform sky over the open floor (E_sun = 2, L_sky =
/// 0.05, the scene of the tests): the true irradiance is analytic for every normal n of the
/// upper hemisphere, E(n) = E_sun max(n . s, 0) + pi L_sky (1 + n . Y) / 2 (a hemisphere of sky
/// seen at angle theta gives pi L (1 + cos theta) / 2). Prints the pair's relative RMS error
/// against it over the hemisphere of normals (a normal-mapped surface's view), and at the
/// texel's own normal, for both settings, with the projection's time.
fn sun_quad_errors() {
    let (e_sun, l_sky) = (2.0f32, 0.05f32);
    let mut b = scene::procedural::open_quad(8);
    let a = 60f32.to_radians();
    let sun = glam::Vec3::new(a.sin(), a.cos(), 0.0);
    baked::add_sun(&mut b, e_sun, sun);
    let (frame, page) = baked::baked_page(&b, bake::Sky::Constant([l_sky; 3]), 256);
    let truth = |n: glam::Vec3| {
        e_sun * n.dot(sun).max(0.0) + std::f32::consts::PI * l_sky * (1.0 + n.y) / 2.0
    };
    println!("\nsun at 60 degrees over an open floor, 256 samples: pair against the analytic E");
    println!(
        "{:>8} | {:>14} | {:>14} | {:>9}",
        "lights", "hemisphere RMS", "at the normal", "seconds"
    );
    for lights in [Lights::Exact, Lights::Sh] {
        let start = std::time::Instant::now();
        let out = lightmap::project_with_lights(
            &page.sh,
            Some(&page.irradiance),
            Some(&page.light),
            &frame,
            &ProjectSettings {
                lights,
                ..ProjectSettings::default_settings()
            },
        )
        .expect("the page projects");
        let seconds = start.elapsed().as_secs_f64();
        let (mut num, mut den, mut worst) = (0.0f64, 0.0f64, 0.0f64);
        for t in (0..frame.texels()).filter(|&t| frame.valid[t]) {
            let texel = out.texel(t).expect("in the page");
            for n in sh::metrics::hemisphere_grid(frame.normals[t], 32) {
                let e = f64::from(truth(n));
                num += (f64::from(texel.eval(n)[1]) - e).powi(2);
                den += e * e;
            }
            let n = frame.normals[t];
            let e = f64::from(truth(n));
            worst = worst.max((f64::from(texel.eval(n)[1]) / e - 1.0).abs());
        }
        println!(
            "{:>8} | {:>13.3}% | {:>13.3}% | {seconds:9.4}",
            lights.as_str(),
            100.0 * (num / den).sqrt(),
            100.0 * worst
        );
    }
}
