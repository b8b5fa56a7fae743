//! Prints Markdown tables of BVH build time and ray throughput on the procedural benchmark room
//! (584k triangles): per build preset, and for the default preset on 1 and 2 threads, unsorted
//! against sorted batches, with obvhs's own traversal as a baseline.
//!
//! `cargo run --release -p trace --example throughput > crates/trace/QUALITY.md`
//!
//! The side-by-side benchmark against Embree (`benches/embree/run.sh`) uses three more modes:
//!
//! ```text
//!   throughput dump FILE                              triangles and rays to FILE (KILNRAYS v1)
//!   throughput bench FILE THREADS REPEATS RESULTS     trace FILE's rays, print one line per query
//!   throughput compare RESULTS_A RESULTS_B FILE       count the hits that differ
//! ```
//!
//! The file layout is documented in `benches/embree/embree_bench.c` (and asserted by
//! [`read_rays`]); `bench` prints `kiln closest|occluded THREADS WALL_MRAYS_PER_S
//! CPU_MRAYS_PER_CPU_S HITS` like the Embree harness, each the least-CPU of REPEATS runs, with
//! each of THREADS threads tracing one contiguous share of the rays.
//!
//! Each time is the best of `REPEATS` runs. Because the development machine is shared, the
//! tables report CPU time (from `/proc/thread-self/schedstat`, summed over the worker threads)
//! as well as wall time: rays per CPU-second is the load-independent number.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use glam::{Vec3, Vec3A};
use obvhs::{cwbvh::builder::build_cwbvh_from_tris, ray::RayHit, triangle::Triangle};
use rayon::prelude::*;
use trace::{
    BatchOrder, BuildQuality, Hit, Ray, Scene, accept_all,
    procedural::{RoomScene, shadow_rays, surface_rays},
};

const RAYS: usize = 100_000;
const REPEATS: usize = 3;
/// Shadow rays stop just short of their target.
const SHADOW_T_MAX: f32 = 1.0 - 1e-4;

fn best_of<T>(mut run: impl FnMut() -> T) -> (Duration, T) {
    let mut best = Duration::MAX;
    let mut result = None;
    for _ in 0..REPEATS {
        let start = Instant::now();
        let r = run();
        best = best.min(start.elapsed());
        result = Some(r);
    }
    (best, result.expect("REPEATS > 0"))
}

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

/// Wall time and summed CPU time of the best (least CPU) of `REPEATS` runs of `run` on a pool
/// of `threads`, where `run` is given a CPU-time accumulator to add its tasks' time to.
fn measure(threads: usize, run: impl Fn(&AtomicU64) + Sync) -> (Duration, Duration) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let mut best = (Duration::MAX, Duration::MAX);
    for _ in 0..REPEATS {
        let cpu = AtomicU64::new(0);
        let start = Instant::now();
        pool.install(|| run(&cpu));
        let wall = start.elapsed();
        let cpu = Duration::from_nanos(cpu.load(Ordering::Relaxed));
        if cpu < best.1 {
            best = (wall, cpu);
        }
    }
    best
}

/// Runs `f` and adds the CPU time it took on this thread to `acc`.
fn timed<T>(acc: &AtomicU64, f: impl FnOnce() -> T) -> T {
    let start = thread_cpu_ns();
    let r = f();
    acc.fetch_add(thread_cpu_ns().saturating_sub(start), Ordering::Relaxed);
    r
}

/// Closest hits for all rays on `threads` threads, 4 batch calls per thread: (wall, CPU, hits).
fn closest(
    scene: &Scene,
    rays: &[Ray],
    threads: usize,
    order: BatchOrder,
) -> (Duration, Duration, usize) {
    let chunk = rays.len().div_ceil(threads * 4);
    let out = std::sync::Mutex::new(vec![None; rays.len()]);
    let (wall, cpu) = measure(threads, |acc| {
        let mut o = out.lock().expect("lock");
        rays.par_chunks(chunk)
            .zip(o.par_chunks_mut(chunk))
            .for_each(|(r, o)| {
                timed(acc, || {
                    scene.closest_hit_batch(r, f32::INFINITY, accept_all, order, o)
                })
                .expect("lengths");
            });
    });
    let hits = out
        .into_inner()
        .expect("lock")
        .iter()
        .filter(|h| h.is_some())
        .count();
    (wall, cpu, hits)
}

/// Occlusion for all shadow rays, as [`closest`].
fn occluded(
    scene: &Scene,
    rays: &[Ray],
    threads: usize,
    order: BatchOrder,
) -> (Duration, Duration, usize) {
    let chunk = rays.len().div_ceil(threads * 4);
    let out = std::sync::Mutex::new(vec![false; rays.len()]);
    let (wall, cpu) = measure(threads, |acc| {
        let mut o = out.lock().expect("lock");
        rays.par_chunks(chunk)
            .zip(o.par_chunks_mut(chunk))
            .for_each(|(r, o)| {
                timed(acc, || {
                    scene.occluded_batch(r, SHADOW_T_MAX, accept_all, order, o)
                })
                .expect("lengths");
            });
    });
    let hits = out
        .into_inner()
        .expect("lock")
        .iter()
        .filter(|&&h| h)
        .count();
    (wall, cpu, hits)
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
            return write_rays(path, &benchmark_input()).unwrap_or_else(|e| panic!("{path}: {e}"));
        }
        ["bench", path, threads, repeats, results] => {
            let parse = |s: &str| s.parse::<usize>().expect("a count");
            return bench(path, parse(threads).max(1), parse(repeats).max(1), results);
        }
        ["compare", a, b, input] => return compare(a, b, input),
        [] => {}
        _ => panic!(
            "usage: throughput [dump FILE | bench FILE THREADS REPEATS RESULTS | compare A B FILE]"
        ),
    }
    let (gen_time, tris) = best_of(|| RoomScene::benchmark().triangles());
    let gi = surface_rays(&tris, RAYS, 1);
    let shadow = shadow_rays(
        &tris,
        RAYS,
        Vec3::new(-3.0, 7.5, -3.0),
        Vec3::new(3.0, 7.9, 3.0),
        2,
    );
    println!("# trace: build and throughput\n");
    println!(
        "Generated by `cargo run --release -p trace --example throughput > crates/trace/QUALITY.md`."
    );
    println!(
        "Scene: `RoomScene::benchmark()`, {} triangles (generated in {:.0} ms). {} incoherent GI rays \
         (uniform points of uniformly chosen triangles, uniform hemisphere directions, random order) \
         and {} shadow rays (surface points to an area light under the ceiling, `t_max = 1 - 1e-4`). \
         Throughput rows take the least-CPU of {REPEATS} runs, build and baseline rows the mean, measured on a shared, heavily loaded 2-core machine: the CPU-time columns (`/proc/thread-self/schedstat`) are the comparable ones; wall-time columns show what the load allowed.\n",
        tris.len(),
        gen_time.as_secs_f64() * 1e3,
        gi.len(),
        shadow.len()
    );

    println!("## Build presets (1 thread)\n");
    println!(
        "| preset | build CPU (s) | kept | dropped | nodes | leaf refs | depth | closest hit Mrays/CPU-s | shadow Mrays/CPU-s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (name, quality) in BuildQuality::all() {
        let build_cpu = AtomicU64::new(0);
        let (_, scene) =
            best_of(|| timed(&build_cpu, || Scene::build(&tris, quality).expect("builds")));
        let build = Duration::from_nanos(build_cpu.load(Ordering::Relaxed) / REPEATS as u64);
        scene.validate().expect("valid");
        let s = scene.stats();
        let (_, tc, _) = closest(&scene, &gi, 1, BatchOrder::Input);
        let (_, ts, _) = occluded(&scene, &shadow, 1, BatchOrder::Input);
        println!(
            "| {name} | {:.2} | {} | {} | {} | {} | {} | {:.3} | {:.3} |",
            build.as_secs_f64(),
            s.kept_triangles,
            s.dropped_degenerate + s.dropped_non_finite,
            s.nodes,
            s.references,
            s.max_depth,
            mrays(gi.len(), tc),
            mrays(shadow.len(), ts)
        );
    }

    let scene = Scene::build(&tris, BuildQuality::default()).expect("builds");
    println!("\n## Threads and ray order (default preset)\n");
    println!(
        "Sorted: each batch call sorts its rays by direction octant and origin Morton code (sort time included).\n"
    );
    println!("| query | threads | order | Mrays per CPU-s | Mrays/s wall | hits |");
    println!("|---|---|---|---|---|---|");
    for threads in [1, 2] {
        for order in [BatchOrder::Input, BatchOrder::Sorted] {
            let (wall, cpu, hits) = closest(&scene, &gi, threads, order);
            println!(
                "| closest hit | {threads} | {order:?} | {:.3} | {:.3} | {hits} |",
                mrays(gi.len(), cpu),
                mrays(gi.len(), wall)
            );
        }
    }
    for threads in [1, 2] {
        for order in [BatchOrder::Input, BatchOrder::Sorted] {
            let (wall, cpu, hits) = occluded(&scene, &shadow, threads, order);
            println!(
                "| occluded | {threads} | {order:?} | {:.3} | {:.3} | {hits} |",
                mrays(shadow.len(), cpu),
                mrays(shadow.len(), wall)
            );
        }
    }

    // Baseline: obvhs's own traversal (fixed t >= 1e-4 box clip) and Moller-Trumbore triangle
    // test, over triangles copied into BVH order like ours, same BVH parameters.
    let kept: Vec<Triangle> = tris
        .iter()
        .filter(|t| {
            t.iter().all(|v| v.is_finite())
                && (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero() != Vec3::ZERO
        })
        .map(|t| Triangle {
            v0: t[0].into(),
            v1: t[1].into(),
            v2: t[2].into(),
        })
        .collect();
    let bvh = build_cwbvh_from_tris(
        &kept,
        BuildQuality::default().params(),
        &mut Duration::default(),
    );
    let ordered: Vec<Triangle> = bvh
        .primitive_indices
        .iter()
        .map(|&i| kept[i as usize])
        .collect();
    let to_obvhs = |r: &Ray, t_max: f32| {
        obvhs::ray::Ray::new(
            Vec3A::from(r.origin),
            Vec3A::from(r.direction),
            r.t_min,
            t_max,
        )
    };
    let acc = AtomicU64::new(0);
    let (_, hits_c) = best_of(|| {
        timed(&acc, || {
            gi.iter()
                .filter(|r| {
                    let mut hit = RayHit::none();
                    bvh.ray_traverse(to_obvhs(r, f32::INFINITY), &mut hit, |ray, i| {
                        ordered[i].intersect(ray)
                    })
                })
                .count()
        })
    });
    let tc = Duration::from_nanos(acc.swap(0, Ordering::Relaxed) / REPEATS as u64);
    let (_, hits_s) = best_of(|| {
        timed(&acc, || {
            shadow
                .iter()
                .filter(|r| {
                    !bvh.ray_traverse_miss(to_obvhs(r, SHADOW_T_MAX), |ray, i| {
                        ordered[i].intersect(ray)
                    })
                })
                .count()
        })
    });
    let ts = Duration::from_nanos(acc.load(Ordering::Relaxed) / REPEATS as u64);
    println!(
        "\n## Baseline: obvhs `ray_traverse` / `ray_traverse_miss` with `Triangle::intersect` (1 thread, input order)\n"
    );
    println!(
        "Not watertight, and clips boxes at `t >= 1e-4`; shown to price this crate's robust node and triangle tests.\n"
    );
    println!("| query | Mrays per CPU-s | hits |");
    println!("|---|---|---|");
    println!("| closest hit | {:.3} | {hits_c} |", mrays(gi.len(), tc));
    println!("| occluded | {:.3} | {hits_s} |", mrays(shadow.len(), ts));
}
