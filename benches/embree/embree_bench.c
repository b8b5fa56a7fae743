/*
 * Side-by-side tracer benchmark, Embree side (issue 13).
 *
 * Reads the triangles and rays that `cargo run --release -p trace --example side_by_side -- dump
 * FILE` writes, builds an Embree 3 scene (RTC_BUILD_QUALITY_HIGH, one triangle geometry, the
 * triangles in input order so that Embree's primID is Kiln's triangle index), and times
 * rtcIntersect1 on the GI rays and rtcOccluded1 on the shadow rays, on 1..N threads of its own
 * (pthreads; each thread traces one contiguous share of the rays, as the Kiln side does).
 *
 *   embree_bench FILE THREADS REPEATS RESULTS
 *
 * prints, per query, one line
 *
 *   embree closest|occluded THREADS WALL_MRAYS_PER_S CPU_MRAYS_PER_CPU_S HITS
 *
 * (the least-CPU of REPEATS runs; CPU time is CLOCK_THREAD_CPUTIME_ID summed over the tracing
 * threads), and writes RESULTS: per GI ray the hit distance (f32, +inf on a miss) and the
 * triangle (u32, 0xffffffff on a miss), then per shadow ray one byte (1 = occluded); all
 * little-endian. The Kiln side writes the same file layout, so the two can be compared.
 *
 * File layout of FILE (little-endian, asserted by the reader below):
 *
 *   offset  size   field
 *   0       8      magic "KILNRAYS"
 *   8       4      u32 version = 1
 *   12      4      u32 triangle count T
 *   16      4      u32 GI ray count G
 *   20      4      u32 shadow ray count S
 *   24      4      f32 t_max of the shadow rays (GI rays use +inf)
 *   28      4      u32 zero
 *   32      36 T   triangles: v0, v1, v2 as 9 f32
 *   ...     28 G   GI rays: origin xyz, direction xyz, t_min as 7 f32
 *   ...     28 S   shadow rays: the same
 */
#define _GNU_SOURCE
#include <embree3/rtcore.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct {
    float ox, oy, oz, dx, dy, dz, t_min;
} Ray7;

typedef struct {
    RTCScene scene;
    const Ray7 *rays;
    size_t begin, end;
    float t_max;
    int occluded;
    float *t_out;
    uint32_t *tri_out;
    uint8_t *occ_out;
    double cpu_s;
} Job;

static double now_s(clockid_t clock) {
    struct timespec ts;
    clock_gettime(clock, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void *run_job(void *arg) {
    Job *job = (Job *)arg;
    double start = now_s(CLOCK_THREAD_CPUTIME_ID);
    struct RTCIntersectContext context;
    for (size_t i = job->begin; i < job->end; ++i) {
        const Ray7 *r = &job->rays[i];
        rtcInitIntersectContext(&context);
        if (job->occluded) {
            struct RTCRay ray;
            ray.org_x = r->ox; ray.org_y = r->oy; ray.org_z = r->oz;
            ray.dir_x = r->dx; ray.dir_y = r->dy; ray.dir_z = r->dz;
            ray.tnear = r->t_min; ray.tfar = job->t_max;
            ray.mask = 0xffffffffu; ray.flags = 0; ray.time = 0.0f; ray.id = 0;
            rtcOccluded1(job->scene, &context, &ray);
            job->occ_out[i] = ray.tfar < 0.0f; /* Embree sets tfar = -inf on a hit */
        } else {
            struct RTCRayHit rh;
            rh.ray.org_x = r->ox; rh.ray.org_y = r->oy; rh.ray.org_z = r->oz;
            rh.ray.dir_x = r->dx; rh.ray.dir_y = r->dy; rh.ray.dir_z = r->dz;
            rh.ray.tnear = r->t_min; rh.ray.tfar = job->t_max;
            rh.ray.mask = 0xffffffffu; rh.ray.flags = 0; rh.ray.time = 0.0f; rh.ray.id = 0;
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(job->scene, &context, &rh);
            if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
                job->t_out[i] = INFINITY;
                job->tri_out[i] = 0xffffffffu;
            } else {
                job->t_out[i] = rh.ray.tfar;
                job->tri_out[i] = rh.hit.primID;
            }
        }
    }
    job->cpu_s = now_s(CLOCK_THREAD_CPUTIME_ID) - start;
    return NULL;
}

static void *read_exact(FILE *f, size_t bytes, const char *what) {
    void *p = malloc(bytes ? bytes : 1);
    if (!p || fread(p, 1, bytes, f) != bytes) {
        fprintf(stderr, "embree_bench: the file ends inside the %s (expected %zu bytes)\n", what, bytes);
        exit(1);
    }
    return p;
}

/* Runs one query over all rays on `threads` threads; returns (wall, cpu) of one run. */
static void run_once(RTCScene scene, const Ray7 *rays, size_t n, int threads, float t_max,
                     int occluded, float *t_out, uint32_t *tri_out, uint8_t *occ_out,
                     double *wall, double *cpu) {
    pthread_t tid[64];
    Job jobs[64];
    double start = now_s(CLOCK_MONOTONIC);
    for (int k = 0; k < threads; ++k) {
        jobs[k] = (Job){scene, rays, n * (size_t)k / (size_t)threads,
                        n * (size_t)(k + 1) / (size_t)threads, t_max, occluded,
                        t_out, tri_out, occ_out, 0.0};
        pthread_create(&tid[k], NULL, run_job, &jobs[k]);
    }
    *cpu = 0.0;
    for (int k = 0; k < threads; ++k) {
        pthread_join(tid[k], NULL);
        *cpu += jobs[k].cpu_s;
    }
    *wall = now_s(CLOCK_MONOTONIC) - start;
}

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: embree_bench FILE THREADS REPEATS RESULTS\n");
        return 2;
    }
    int threads = atoi(argv[2]), repeats = atoi(argv[3]);
    if (threads < 1 || threads > 64 || repeats < 1) {
        fprintf(stderr, "embree_bench: THREADS must be 1..64 and REPEATS >= 1\n");
        return 2;
    }
    FILE *f = fopen(argv[1], "rb");
    if (!f) {
        perror(argv[1]);
        return 1;
    }
    unsigned char header[32];
    if (fread(header, 1, 32, f) != 32 || memcmp(header, "KILNRAYS", 8) != 0) {
        fprintf(stderr, "embree_bench: %s is not a KILNRAYS file\n", argv[1]);
        return 1;
    }
    uint32_t version, tri_count, gi_count, shadow_count;
    float shadow_t_max;
    memcpy(&version, header + 8, 4);
    memcpy(&tri_count, header + 12, 4);
    memcpy(&gi_count, header + 16, 4);
    memcpy(&shadow_count, header + 20, 4);
    memcpy(&shadow_t_max, header + 24, 4);
    if (version != 1) {
        fprintf(stderr, "embree_bench: version %u, this harness reads version 1\n", version);
        return 1;
    }
    float *vertices = read_exact(f, (size_t)tri_count * 36, "triangles");
    Ray7 *gi = read_exact(f, (size_t)gi_count * sizeof(Ray7), "GI rays");
    Ray7 *shadow = read_exact(f, (size_t)shadow_count * sizeof(Ray7), "shadow rays");
    fclose(f);
    _Static_assert(sizeof(Ray7) == 28, "a ray is 7 f32");

    RTCDevice device = rtcNewDevice(NULL);
    RTCScene scene = rtcNewScene(device);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_HIGH);
    float *vb = rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                        3 * sizeof(float), (size_t)tri_count * 3);
    uint32_t *ib = rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                           3 * sizeof(uint32_t), tri_count);
    memcpy(vb, vertices, (size_t)tri_count * 36);
    for (uint32_t i = 0; i < 3 * tri_count; ++i) ib[i] = i;
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
    double build_start = now_s(CLOCK_MONOTONIC);
    rtcCommitScene(scene);
    fprintf(stderr, "embree: %u triangles built in %.2f s (wall)\n", tri_count,
            now_s(CLOCK_MONOTONIC) - build_start);

    float *t_out = malloc((size_t)gi_count * 4 + 4);
    uint32_t *tri_out = malloc((size_t)gi_count * 4 + 4);
    uint8_t *occ_out = malloc((size_t)shadow_count + 1);
    for (int query = 0; query < 2; ++query) {
        double best_wall = 0.0, best_cpu = INFINITY;
        size_t n = query ? shadow_count : gi_count;
        for (int r = 0; r < repeats; ++r) {
            double wall, cpu;
            run_once(scene, query ? shadow : gi, n, threads, query ? shadow_t_max : INFINITY,
                     query, t_out, tri_out, occ_out, &wall, &cpu);
            if (cpu < best_cpu) {
                best_cpu = cpu;
                best_wall = wall;
            }
        }
        size_t hits = 0;
        for (size_t i = 0; i < n; ++i) hits += query ? occ_out[i] : (tri_out[i] != 0xffffffffu);
        printf("embree %s %d %.4f %.4f %zu\n", query ? "occluded" : "closest", threads,
               (double)n / best_wall / 1e6, (double)n / best_cpu / 1e6, hits);
    }
    FILE *out = fopen(argv[4], "wb");
    if (!out) {
        perror(argv[4]);
        return 1;
    }
    for (uint32_t i = 0; i < gi_count; ++i) {
        fwrite(&t_out[i], 4, 1, out);
        fwrite(&tri_out[i], 4, 1, out);
    }
    fwrite(occ_out, 1, shadow_count, out);
    fclose(out);
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
    return 0;
}
