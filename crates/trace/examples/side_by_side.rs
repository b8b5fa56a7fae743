//! The Kiln half of the side-by-side tracer benchmark against Embree (`benches/embree/run.sh`,
//! issue 13): the same triangles and rays as `throughput`, written to a file that the Embree
//! harness reads, traced here with the same thread split as there.
//!
//! Three modes:
//!
//! ```text
//!   side_by_side dump FILE                              triangles and rays to FILE (KILNRAYS v1)
//!   side_by_side bench FILE THREADS REPEATS RESULTS     trace FILE's rays, print one line per query
//!   side_by_side compare RESULTS_A RESULTS_B FILE       count the hits that differ
//! ```
//!
//! The file layout is documented in `benches/embree/embree_bench.c` (and asserted by
//! [`read_rays`]); `bench` prints `kiln closest|occluded THREADS WALL_MRAYS_PER_S
//! CPU_MRAYS_PER_CPU_S HITS` like the Embree harness, each the least-CPU of REPEATS runs, with
//! each of THREADS threads tracing one contiguous share of the rays.
//!
//! Only `trace`'s public query API is used, so `run.sh` can build this file against an older
//! revision of the crate for the "before" column.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use glam::Vec3;
use trace::{
    BatchOrder, BuildQuality, Hit, Ray, Scene, accept_all,
    procedural::{RoomScene, shadow_rays, surface_rays},
};

/// Rays of each kind, as in `throughput`.
const RAYS: usize = 100_000;
/// Shadow rays stop just short of their target.
const SHADOW_T_MAX: f32 = 1.0 - 1e-4;

fn mrays(rays: usize, time: Duration) -> f64 {
    rays as f64 / time.as_secs_f64() / 1e6
}

/// CPU time this thread has run, in nanoseconds (0 where `/proc` is unavailable).
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// Runs `f` and adds the CPU time it took on this thread to `acc`.
fn timed<T>(acc: &AtomicU64, f: impl FnOnce() -> T) -> T {
    let start = thread_cpu_ns();
    let r = f();
    acc.fetch_add(thread_cpu_ns().saturating_sub(start), Ordering::Relaxed);
    r
}

/// The benchmark's input: the triangles and the two ray sets.
struct RayFile {
    triangles: Vec<[Vec3; 3]>,
    gi: Vec<Ray>,
    shadow: Vec<Ray>,
    shadow_t_max: f32,
}

/// The benchmark input of this example's tables: `RoomScene::benchmark()` and its rays.
fn benchmark_input() -> RayFile {
    let triangles = RoomScene::benchmark().triangles();
    let gi = surface_rays(&triangles, RAYS, 1);
    let shadow = shadow_rays(
        &triangles,
        RAYS,
        Vec3::new(-3.0, 7.5, -3.0),
        Vec3::new(3.0, 7.9, 3.0),
        2,
    );
    RayFile {
        triangles,
        gi,
        shadow,
        shadow_t_max: SHADOW_T_MAX,
    }
}

/// KILNRAYS version 1: a 32-byte header (magic, version, counts, shadow `t_max`), then the
/// triangles as 9 `f32` and the rays as 7 `f32` (origin, direction, `t_min`), little-endian.
const MAGIC: &[u8; 8] = b"KILNRAYS";

fn write_rays(path: &str, input: &RayFile) -> std::io::Result<()> {
    let mut bytes = Vec::with_capacity(32 + 36 * input.triangles.len() + 56 * RAYS);
    bytes.extend_from_slice(MAGIC);
    for n in [1, input.triangles.len(), input.gi.len(), input.shadow.len()] {
        bytes.extend_from_slice(&u32::try_from(n).expect("fits").to_le_bytes());
    }
    bytes.extend_from_slice(&input.shadow_t_max.to_le_bytes());
    bytes.extend_from_slice(&0u32.to_le_bytes());
    assert_eq!(bytes.len(), 32, "the header is 32 bytes");
    for t in &input.triangles {
        for v in t {
            for c in v.to_array() {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    for r in input.gi.iter().chain(&input.shadow) {
        for c in r
            .origin
            .to_array()
            .into_iter()
            .chain(r.direction.to_array())
        {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
        bytes.extend_from_slice(&r.t_min.to_le_bytes());
    }
    std::fs::write(path, bytes)
}

/// Reads a KILNRAYS file written by [`write_rays`], checking the magic, version and length.
fn read_rays(path: &str) -> RayFile {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert!(
        bytes.len() >= 32 && &bytes[..8] == MAGIC,
        "{path}: not a KILNRAYS file"
    );
    let word = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().expect("4 bytes"));
    assert_eq!(word(8), 1, "{path}: KILNRAYS version");
    let (tris, gi, shadow) = (word(12) as usize, word(16) as usize, word(20) as usize);
    assert_eq!(
        bytes.len(),
        32 + 36 * tris + 28 * (gi + shadow),
        "{path}: length"
    );
    let f = |k: usize| f32::from_le_bytes(bytes[32 + 4 * k..36 + 4 * k].try_into().expect("4"));
    let v = |k: usize| Vec3::new(f(k), f(k + 1), f(k + 2));
    let triangles = (0..tris)
        .map(|t| [v(9 * t), v(9 * t + 3), v(9 * t + 6)])
        .collect();
    let ray = |i: usize| {
        let k = 9 * tris + 7 * i;
        Ray::new(v(k), v(k + 3)).with_t_min(f(k + 6))
    };
    RayFile {
        triangles,
        gi: (0..gi).map(ray).collect(),
        shadow: (gi..gi + shadow).map(ray).collect(),
        shadow_t_max: f32::from_le_bytes(bytes[24..28].try_into().expect("4")),
    }
}

/// Runs `work(begin, end)` over `0..n` split into `threads` contiguous shares on scoped
/// threads: (wall, summed thread CPU) of the least-CPU of `repeats` runs.
fn split_run(
    n: usize,
    threads: usize,
    repeats: usize,
    work: impl Fn(usize, usize) + Sync,
) -> (Duration, Duration) {
    let mut best = (Duration::MAX, Duration::MAX);
    for _ in 0..repeats {
        let cpu = AtomicU64::new(0);
        let start = Instant::now();
        std::thread::scope(|s| {
            for k in 0..threads {
                let (work, cpu) = (&work, &cpu);
                s.spawn(move || timed(cpu, || work(n * k / threads, n * (k + 1) / threads)));
            }
        });
        let wall = start.elapsed();
        let cpu = Duration::from_nanos(cpu.load(Ordering::Relaxed));
        if cpu < best.1 {
            best = (wall, cpu);
        }
    }
    best
}

/// The `bench` mode: see the module doc.
fn bench(path: &str, threads: usize, repeats: usize, results: &str) {
    let input = read_rays(path);
    let scene = Scene::build(&input.triangles, BuildQuality::default()).expect("builds");
    let hits: Vec<std::sync::Mutex<Option<Hit>>> = input
        .gi
        .iter()
        .map(|_| std::sync::Mutex::new(None))
        .collect();
    let (wall, cpu) = split_run(input.gi.len(), threads, repeats, |begin, end| {
        let mut out = vec![None; end - begin];
        scene
            .closest_hit_batch(
                &input.gi[begin..end],
                f32::INFINITY,
                accept_all,
                BatchOrder::Input,
                &mut out,
            )
            .expect("lengths");
        for (slot, hit) in hits[begin..end].iter().zip(out) {
            *slot.lock().expect("lock") = hit;
        }
    });
    let hits: Vec<Option<Hit>> = hits
        .into_iter()
        .map(|h| h.into_inner().expect("lock"))
        .collect();
    let n = input.gi.len();
    println!(
        "kiln closest {threads} {:.4} {:.4} {}",
        mrays(n, wall),
        mrays(n, cpu),
        hits.iter().flatten().count()
    );
    let occluded: Vec<std::sync::atomic::AtomicBool> = input
        .shadow
        .iter()
        .map(|_| std::sync::atomic::AtomicBool::new(false))
        .collect();
    let (wall, cpu) = split_run(input.shadow.len(), threads, repeats, |begin, end| {
        let mut out = vec![false; end - begin];
        scene
            .occluded_batch(
                &input.shadow[begin..end],
                input.shadow_t_max,
                accept_all,
                BatchOrder::Input,
                &mut out,
            )
            .expect("lengths");
        for (slot, o) in occluded[begin..end].iter().zip(out) {
            slot.store(o, Ordering::Relaxed);
        }
    });
    let n = input.shadow.len();
    let occluded: Vec<bool> = occluded.iter().map(|o| o.load(Ordering::Relaxed)).collect();
    println!(
        "kiln occluded {threads} {:.4} {:.4} {}",
        mrays(n, wall),
        mrays(n, cpu),
        occluded.iter().filter(|&&o| o).count()
    );
    let mut bytes = Vec::with_capacity(8 * hits.len() + occluded.len());
    for h in &hits {
        let (t, tri) = h.map_or((f32::INFINITY, u32::MAX), |h| (h.t, h.triangle));
        bytes.extend_from_slice(&t.to_le_bytes());
        bytes.extend_from_slice(&tri.to_le_bytes());
    }
    bytes.extend(occluded.iter().map(|&o| u8::from(o)));
    std::fs::write(results, bytes).unwrap_or_else(|e| panic!("{results}: {e}"));
}

/// The `compare` mode: prints how many closest hits differ in triangle, in distance (bits,
/// and beyond 1e-4 relative), and how many occlusion answers differ.
fn compare(a: &str, b: &str, input: &str) {
    let input = read_rays(input);
    let (a, b) = (
        std::fs::read(a).expect("results a"),
        std::fs::read(b).expect("results b"),
    );
    let (gi, shadow) = (input.gi.len(), input.shadow.len());
    assert!(
        a.len() == 8 * gi + shadow && b.len() == a.len(),
        "result lengths"
    );
    let word = |x: &[u8], i: usize| u32::from_le_bytes(x[i..i + 4].try_into().expect("4"));
    let (mut triangle, mut bits, mut far, mut occluded) = (0, 0, 0, 0);
    for i in 0..gi {
        let (ta, tb) = (
            f32::from_bits(word(&a, 8 * i)),
            f32::from_bits(word(&b, 8 * i)),
        );
        triangle += usize::from(word(&a, 8 * i + 4) != word(&b, 8 * i + 4));
        bits += usize::from(ta.to_bits() != tb.to_bits());
        far += usize::from(!(ta == tb || (ta - tb).abs() <= 1e-4 * ta.abs().max(1.0)));
    }
    for i in 0..shadow {
        occluded += usize::from(a[8 * gi + i] != b[8 * gi + i]);
    }
    println!(
        "closest: {triangle} of {gi} differ in triangle, {bits} in t (bits), {far} by more than 1e-4 relative; occluded: {occluded} of {shadow} differ"
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>()[..] {
        ["dump", path] => {
            write_rays(path, &benchmark_input()).unwrap_or_else(|e| panic!("{path}: {e}"));
        }
        ["bench", path, threads, repeats, results] => {
            let parse = |s: &str| s.parse::<usize>().expect("a count");
            bench(path, parse(threads).max(1), parse(repeats).max(1), results);
        }
        ["compare", a, b, input] => compare(a, b, input),
        _ => panic!(
            "usage: side_by_side dump FILE | bench FILE THREADS REPEATS RESULTS | compare A B FILE"
        ),
    }
}
