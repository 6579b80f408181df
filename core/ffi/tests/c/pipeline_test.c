/*
 * The hybrid pipeline through the C interface: builds a golden frame of
 * tests/src/pipeline.rs (the same closed-form integer formulas; SMALL, or FULL with the
 * shipped 256x256 model), runs it through
 * regolith_process with the golden configuration, computes the same digest line as the
 * Rust golden test and compares it with the expected line given on the command line.
 * Then the error paths: a wrong buffer length, a misaligned and a null pointer, an
 * uninitialised pipeline, overlapping buffers, and a byte flipped in the model blob
 * between two frames (the integrity error), then restored (the digest comes back).
 *
 * The flipped byte simulates an upset in caller memory: the Rust side holds the blob only
 * through the pointer it was given at regolith_pipeline_init and re-reads it for the
 * per-frame CRC check. Writing a live blob is outside the interface's contract; this test
 * does it on purpose, to show the upset is detected and nothing is output.
 *
 * Usage: pipeline_test MODEL.rgm "EXPECTED GOLDEN LINE" [small|full]   (default small)
 * Exit status 0 when every check passes.
 */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "regolith.h"

/* The cases of tests/src/pipeline.rs (Spec SMALL and FULL). */
typedef struct {
    const char *name;
    uint32_t width, height, focal_px, horizon_row, pillar_u0, pillar_u1;
} spec;
static const spec SMALL = {"pipeline_hybrid", 32, 32, 28, 4, 11, 19};
static const spec FULL = {"pipeline_shipped", 256, 256, 222, 40, 100, 150};
static spec S;
#define W S.width
#define H S.height
#define CAMERA_HEIGHT_MM 800u
#define PILLAR_MM 1800u
#define MAX_RANGE_MM 30000u
#define DEPTH_SEED UINT64_C(0x5EEDDEE7)
#define RGB_SEED UINT64_C(0x5EED0C0B)
#define DROPOUT_MOD 29u

static int failures = 0;

#define CHECK(cond, ...)                                 \
    do {                                                 \
        if (!(cond)) {                                   \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__); \
            fprintf(stderr, __VA_ARGS__);                \
            fprintf(stderr, "\n");                       \
            failures++;                                  \
        }                                                \
    } while (0)

static uint64_t splitmix64(uint64_t x) {
    uint64_t z = x + UINT64_C(0x9E3779B97F4A7C15);
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

static uint64_t pixel_hash(uint64_t seed, uint32_t u, uint32_t v) {
    return splitmix64(seed ^ (((uint64_t)v << 32) | u));
}

static uint16_t depth_at(uint32_t u, uint32_t v) {
    uint64_t x = pixel_hash(DEPTH_SEED, u, v);
    uint32_t rows, floor_mm, d;
    if (v <= S.horizon_row || x % DROPOUT_MOD == 0) return 0;
    rows = v - S.horizon_row;
    floor_mm = (S.focal_px * CAMERA_HEIGHT_MM + rows / 2) / rows;
    if (u >= S.pillar_u0 && u <= S.pillar_u1 && floor_mm > PILLAR_MM) {
        d = PILLAR_MM;
    } else if (floor_mm > MAX_RANGE_MM) {
        return 0;
    } else {
        d = floor_mm;
    }
    return (uint16_t)(d + (uint32_t)((x >> 32) % 7) - 3);
}

static void make_frame(uint8_t *rgb, uint16_t *depth) {
    uint32_t u, v;
    for (v = 0; v < H; v++) {
        for (u = 0; u < W; u++) {
            uint64_t x = pixel_hash(RGB_SEED, u, v);
            uint8_t *p = rgb + 3 * (v * W + u);
            p[0] = (uint8_t)((u * 8 + v * 3) & 0xff);
            p[1] = (uint8_t)(x >> 24);
            p[2] = (uint8_t)((((u ^ v) * 9) + ((uint32_t)x & 31)) & 0xff);
            depth[v * W + u] = depth_at(u, v);
        }
    }
}

/* FNV-1a 64 over little-endian bytes, as regolith_core::checksum::Fnv1a. */
typedef struct { uint64_t h; } fnv;
static void fnv_init(fnv *f) { f->h = UINT64_C(0xcbf29ce484222325); }
static void fnv_byte(fnv *f, uint8_t b) { f->h = (f->h ^ b) * UINT64_C(0x100000001b3); }
static void fnv_u16(fnv *f, uint16_t x) { fnv_byte(f, (uint8_t)x); fnv_byte(f, (uint8_t)(x >> 8)); }
static void fnv_u32(fnv *f, uint32_t x) { fnv_u16(f, (uint16_t)x); fnv_u16(f, (uint16_t)(x >> 16)); }
static uint64_t hash_u16(const uint16_t *x, size_t n) {
    fnv f; size_t i; fnv_init(&f);
    for (i = 0; i < n; i++) fnv_u16(&f, x[i]);
    return f.h;
}

typedef struct {
    RegolithSizes s;
    void *scratch;
    uint8_t *labels;
    uint16_t *confidence, *slope, *grids;
    uint32_t *cells;
    RegolithBuffers b;
} buffers;

static void alloc_buffers(buffers *x, const RegolithSizes *s) {
    x->s = *s;
    /* calloc: initialised memory, as the header requires; malloc alignment >= 8. */
    x->scratch = calloc(s->scratch_bytes, 1);
    x->labels = calloc(s->labels_len, 1);
    x->confidence = calloc(s->confidence_len, 2);
    x->slope = calloc(s->pixel_slope_cost_len, 2);
    x->cells = calloc(s->pixel_cells_len, 4);
    x->grids = calloc(s->grids_len, 2);
    if (!x->scratch || !x->labels || !x->confidence || !x->slope || !x->cells || !x->grids) {
        fprintf(stderr, "out of memory\n");
        exit(2);
    }
    x->b.scratch = x->scratch;
    x->b.scratch_bytes = s->scratch_bytes;
    x->b.labels = x->labels;
    x->b.labels_len = s->labels_len;
    x->b.confidence = x->confidence;
    x->b.confidence_len = s->confidence_len;
    x->b.pixel_slope_cost = x->slope;
    x->b.pixel_slope_cost_len = s->pixel_slope_cost_len;
    x->b.pixel_cells = x->cells;
    x->b.pixel_cells_len = s->pixel_cells_len;
    x->b.grids = x->grids;
    x->b.grids_len = s->grids_len;
}

static void digest_line(char *out, size_t n, const uint8_t *rgb, const uint16_t *depth,
                        const buffers *x, const RegolithReport *r) {
    static const char *layers[REGOLITH_GRID_LAYERS] = {"semantic", "roughness", "appearance",
                                                       "geometry", "hybrid"};
    fnv in, lab, cel;
    size_t i, k, len;
    uint64_t other = 0;
    fnv_init(&in);
    for (i = 0; i < 3 * W * H; i++) fnv_byte(&in, rgb[i]);
    for (i = 0; i < W * H; i++) fnv_u16(&in, depth[i]);
    fnv_init(&lab);
    for (i = 0; i < x->s.labels_len; i++) fnv_byte(&lab, x->labels[i]);
    fnv_init(&cel);
    for (i = 0; i < x->s.pixel_cells_len; i++) fnv_u32(&cel, x->cells[i]);
    len = (size_t)snprintf(out, n,
                           "GOLDEN %s input=%016" PRIx64 " labels=%016" PRIx64
                           " confidence=%016" PRIx64 " slope_cost=%016" PRIx64
                           " pixel_cells=%016" PRIx64,
                           S.name, in.h, lab.h, hash_u16(x->confidence, x->s.confidence_len),
                           hash_u16(x->slope, x->s.pixel_slope_cost_len), cel.h);
    for (k = 0; k < REGOLITH_GRID_LAYERS; k++) {
        len += (size_t)snprintf(out + len, n - len, " %s=%016" PRIx64, layers[k],
                                hash_u16(x->grids + k * x->s.cells, x->s.cells));
    }
    for (k = 4; k < REGOLITH_MAX_CLASSES; k++) other += r->semantic_pixels[k] + r->roughness_pixels[k];
    snprintf(out + len, n - len,
             " integrity_checked=%u valid_points=%" PRIu32 " known_normals=%" PRIu32
             " points_in_grid=%" PRIu32 " known_cells=%" PRIu32 "/%" PRIu32 "/%" PRIu32
             "/%" PRIu32 "/%" PRIu32 " semantic_pixels=%" PRIu32 "/%" PRIu32 "/%" PRIu32
             "/%" PRIu32 " roughness_pixels=%" PRIu32 "/%" PRIu32 "/%" PRIu32 "/%" PRIu32
             " other_classes=%" PRIu64,
             (unsigned)r->integrity_checked, r->valid_points, r->known_normals,
             r->points_in_grid, r->known_cells[0], r->known_cells[1], r->known_cells[2],
             r->known_cells[3], r->known_cells[4], r->semantic_pixels[0],
             r->semantic_pixels[1], r->semantic_pixels[2], r->semantic_pixels[3],
             r->roughness_pixels[0], r->roughness_pixels[1], r->roughness_pixels[2],
             r->roughness_pixels[3], other);
}

static uint8_t *read_file(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    uint8_t *buf;
    long n;
    if (!f) return NULL;
    if (fseek(f, 0, SEEK_END) != 0 || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        return NULL;
    }
    buf = malloc((size_t)n + 1);
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    fclose(f);
    *len = (size_t)n;
    return buf;
}

static void golden_config(RegolithConfig *c, const uint8_t *model, size_t model_len) {
    const int32_t one = 1 << 30;
    const int32_t rot[9] = {0, 0, one, -one, 0, 0, 0, -one, 0};
    RegolithStatus st = regolith_config_default(c);
    CHECK(st == REGOLITH_STATUS_OK, "config_default: %d", (int)st);
    c->width = (uint16_t)W;
    c->height = (uint16_t)H;
    c->fx_q16 = (int32_t)(S.focal_px << 16);
    c->fy_q16 = (int32_t)(S.focal_px << 16);
    c->cx_q16 = (int32_t)(S.width << 15) - (1 << 15);
    c->cy_q16 = (int32_t)(S.horizon_row << 16);
    memcpy(c->rotation_q30, rot, sizeof rot);
    c->translation_mm[0] = 0;
    c->translation_mm[1] = 0;
    c->translation_mm[2] = (int32_t)CAMERA_HEIGHT_MM;
    c->grid_cells_x = 80;
    c->grid_cells_y = 40;
    c->grid_resolution_mm = 100;
    c->grid_aggregation = REGOLITH_AGGREGATION_MAX;
    c->one_sided = REGOLITH_ONE_SIDED_USE_KNOWN;
    c->models = REGOLITH_MODELS_MULTITASK;
    c->multitask_model.data = model;
    c->multitask_model.len = model_len;
}

int main(int argc, char **argv) {
    static RegolithPipeline pipeline, never_initialised, vetoed;
    RegolithConfig cfg;
    RegolithSizes sizes;
    RegolithErrorDetail err;
    RegolithReport report;
    RegolithFrame frame;
    RegolithStatus st;
    buffers x, y;
    RegolithConfig vcfg;
    size_t i, counts[256] = {0}, changed = 0;
    unsigned char *has_class;
    uint16_t top = 0;
    uint8_t *rgb;
    uint16_t *depth_store, *depth;
    uint8_t *model;
    size_t model_len = 0, flip;
    char line[1024];

    if (argc < 3 || argc > 4) {
        fprintf(stderr, "usage: %s MODEL.rgm EXPECTED_LINE [small|full]\n", argv[0]);
        return 2;
    }
    S = (argc == 4 && strcmp(argv[3], "full") == 0) ? FULL : SMALL;
    rgb = malloc(3 * W * H);
    depth_store = malloc(2 * (W * H + 1));
    depth = depth_store;
    if (!rgb || !depth_store) return 2;
    model = read_file(argv[1], &model_len);
    if (!model) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 2;
    }
    make_frame(rgb, depth);
    frame.rgb = rgb;
    frame.rgb_len = 3 * W * H;
    frame.depth = depth;
    frame.depth_len = W * H;

    golden_config(&cfg, model, model_len);
    st = regolith_sizes(&cfg, &sizes, &err);
    CHECK(st == REGOLITH_STATUS_OK, "sizes: %d %s", (int)st, err.message);
    if (st != REGOLITH_STATUS_OK) return 1;
    CHECK(sizes.pixels == W * H && sizes.rgb_len == 3 * W * H && sizes.cells == 80 * 40 &&
              sizes.total_working_bytes <= (size_t)4 << 20,
          "sizes: pixels %zu cells %zu", sizes.pixels, sizes.cells);
    CHECK(sizes.grids_len == REGOLITH_GRID_LAYERS * sizes.cells, "grids_len %zu", sizes.grids_len);
    CHECK(sizes.total_working_bytes == sizes.scratch_bytes + sizes.labels_bytes +
                                           sizes.confidence_bytes + sizes.pixel_slope_cost_bytes +
                                           sizes.pixel_cells_bytes + sizes.grids_bytes,
          "total_working_bytes %zu", sizes.total_working_bytes);
    printf("sizes: scratch %zu bytes (arena %zu), total working %zu bytes, pipeline storage %zu bytes\n",
           sizes.scratch_bytes, sizes.arena_bytes, sizes.total_working_bytes, sizeof pipeline);
    alloc_buffers(&x, &sizes);

    st = regolith_pipeline_init(&cfg, &pipeline, &err);
    CHECK(st == REGOLITH_STATUS_OK, "init: %d %s", (int)st, err.message);
    if (st != REGOLITH_STATUS_OK) return 1;

    /* 1. The golden frame: the same digest as the Rust golden test. */
    st = regolith_process(&pipeline, &frame, &x.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_OK, "process: %d %s", (int)st, err.message);
    digest_line(line, sizeof line, rgb, depth, &x, &report);
    printf("%s\n", line);
    CHECK(strcmp(line, argv[2]) == 0, "digest differs from the Rust golden line:\n  got  %s\n  want %s",
          line, argv[2]);

    /* 1b. The class veto on the frame's most frequent semantic class (in the grid), any
     * confidence, any share (Q15 1): every cell holding a pixel of that class costs 1.0 in
     * c_A and c_H, every other cell and every other layer is unchanged. The expectation
     * comes from the veto-off outputs above, not from the library's veto. */
    for (i = 0; i < sizes.pixels; i++)
        if (x.cells[i] != 0xFFFFFFFFu) counts[x.labels[i]]++;
    for (i = 1; i < 256; i++)
        if (counts[i] > counts[top]) top = (uint16_t)i;
    has_class = calloc(sizes.cells, 1);
    if (!has_class) return 2;
    for (i = 0; i < sizes.pixels; i++)
        if (x.cells[i] != 0xFFFFFFFFu && x.labels[i] == top) has_class[x.cells[i]] = 1;
    CHECK(cfg.class_veto_class == REGOLITH_CLASS_VETO_OFF, "default veto %u", cfg.class_veto_class);
    vcfg = cfg;
    vcfg.class_veto_class = top;
    vcfg.class_veto_confidence_q15 = 1;
    vcfg.class_veto_share_q15 = 1;
    alloc_buffers(&y, &sizes);
    st = regolith_pipeline_init(&vcfg, &vetoed, &err);
    CHECK(st == REGOLITH_STATUS_OK, "veto init: %d %s", (int)st, err.message);
    st = regolith_process(&vetoed, &frame, &y.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_OK, "veto process: %d %s", (int)st, err.message);
    for (i = 0; i < REGOLITH_GRID_LAYERS * sizes.cells; i++) {
        size_t layer = i / sizes.cells, c = i % sizes.cells;
        int vetoed_layer = layer == 2 || layer == 4; /* c_A, c_H */
        uint16_t want = (vetoed_layer && has_class[c]) ? 32768 : x.grids[i];
        CHECK(y.grids[i] == want, "veto: layer %zu cell %zu: %u, want %u", layer, c,
              (unsigned)y.grids[i], (unsigned)want);
        changed += y.grids[i] != x.grids[i];
    }
    CHECK(changed > 0, "the class veto changed no cell");
    printf("class veto on class %u: %zu cells raised to 1.0\n", (unsigned)top, changed);
    regolith_pipeline_release(&vetoed);
    vcfg.class_veto_class = 4;
    st = regolith_pipeline_init(&vcfg, &vetoed, &err);
    CHECK(st == REGOLITH_STATUS_CONFIG, "veto class 4: status %d", (int)st);
    vcfg.class_veto_class = top;
    vcfg.class_veto_share_q15 = 0;
    st = regolith_pipeline_init(&vcfg, &vetoed, &err);
    CHECK(st == REGOLITH_STATUS_CONFIG_FIELD, "veto share 0: status %d", (int)st);
    free(has_class);

    /* 2. A wrong buffer length is refused, naming the buffer and both lengths. */
    x.b.labels_len = sizes.labels_len - 1;
    st = regolith_process(&pipeline, &frame, &x.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_BUFFER_LENGTH && err.buffer == REGOLITH_BUFFER_KIND_LABELS &&
              err.expected == sizes.labels_len && err.actual == sizes.labels_len - 1,
          "short labels: status %d buffer %d expected %zu actual %zu", (int)st, (int)err.buffer,
          err.expected, err.actual);
    x.b.labels_len = sizes.labels_len;
    x.b.scratch_bytes = sizes.scratch_bytes - 1;
    st = regolith_process(&pipeline, &frame, &x.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_BUFFER_LENGTH && err.buffer == REGOLITH_BUFFER_KIND_SCRATCH,
          "short scratch: status %d buffer %d", (int)st, (int)err.buffer);
    x.b.scratch_bytes = sizes.scratch_bytes;

    /* 3. Misaligned and null pointers, overlapping buffers, an uninitialised pipeline. */
    frame.depth = (const uint16_t *)((const uint8_t *)depth_store + 1);
    st = regolith_process(&pipeline, &frame, &x.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_MISALIGNED && err.buffer == REGOLITH_BUFFER_KIND_DEPTH,
          "misaligned depth: status %d buffer %d", (int)st, (int)err.buffer);
    frame.depth = NULL;
    st = regolith_process(&pipeline, &frame, &x.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_NULL_POINTER && err.buffer == REGOLITH_BUFFER_KIND_DEPTH,
          "null depth: status %d buffer %d", (int)st, (int)err.buffer);
    frame.depth = depth;
    x.b.pixel_slope_cost = x.confidence;
    st = regolith_process(&pipeline, &frame, &x.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_OVERLAP, "overlap: status %d", (int)st);
    x.b.pixel_slope_cost = x.slope;
    st = regolith_process(&never_initialised, &frame, &x.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_NOT_INITIALISED, "uninitialised: status %d", (int)st);
    cfg.grid_aggregation = 7;
    st = regolith_pipeline_init(&cfg, &never_initialised, &err);
    CHECK(st == REGOLITH_STATUS_CONFIG_FIELD, "aggregation 7: status %d", (int)st);
    cfg.grid_aggregation = REGOLITH_AGGREGATION_MAX;
    cfg.w_s_q15 = 1;
    st = regolith_pipeline_init(&cfg, &never_initialised, &err);
    CHECK(st == REGOLITH_STATUS_CONFIG, "weights 1 + w_R: status %d", (int)st);
    cfg.w_s_q15 = (uint16_t)(32768 - cfg.w_r_q15);

    /* 4. A byte flipped in the blob between two frames: the CRC re-check refuses the frame
     * (integrity error, the multitask slot, the two CRCs differ) and writes no output. */
    flip = model_len / 2;
    model[flip] ^= 0x10;
    memset(&report, 0xA5, sizeof report);
    st = regolith_process(&pipeline, &frame, &x.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_INTEGRITY && err.model == REGOLITH_MODEL_SLOT_MULTITASK &&
              err.stored_crc != err.computed_crc,
          "flipped byte: status %d model %d crc %08x/%08x", (int)st, (int)err.model,
          (unsigned)err.stored_crc, (unsigned)err.computed_crc);
    CHECK(report.valid_points == 0xA5A5A5A5u, "report written on an integrity error");
    printf("flipped byte %zu: status %d (%s): %s\n", flip, (int)st, regolith_error_message((uint32_t)st),
           err.message);
    model[flip] ^= 0x10;
    memset(x.grids, 0, sizes.grids_bytes);
    st = regolith_process(&pipeline, &frame, &x.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_OK, "restored: %d %s", (int)st, err.message);
    digest_line(line, sizeof line, rgb, depth, &x, &report);
    CHECK(strcmp(line, argv[2]) == 0, "digest after restoring the byte differs:\n  got  %s", line);

    /* 5. Released storage is refused. */
    regolith_pipeline_release(&pipeline);
    st = regolith_process(&pipeline, &frame, &x.b, &report, &err);
    CHECK(st == REGOLITH_STATUS_NOT_INITIALISED, "released: status %d", (int)st);
    CHECK(strcmp(regolith_error_message(9999), "unknown status code") == 0, "unknown code message");

    if (failures) {
        fprintf(stderr, "%d check(s) FAILED\n", failures);
        return 1;
    }
    printf("C interface: golden digest and every error path OK\n");
    return 0;
}
