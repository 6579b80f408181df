/*
 * insn_count: a QEMU TCG plugin that counts executed guest instructions.
 *
 * Each translation block gets an inline add of its instruction count (no helper call per
 * block: the count runs at TCG speed); the total is written at exit, to the file named by
 * the `out=PATH` argument or else to stderr, as one line `insns N`. With `rvv=on` (RISC-V
 * guests) a second counter takes the RISC-V vector instructions of each block (OP-V except
 * vsetvl/vsetvli/vsetivli, and the vector loads and stores), written as `vector_insns N`,
 * so that a cost model can price them apart from the scalar ones. With `blocks=PATH` it
 * also writes one line `VADDR N_INSNS EXECUTIONS BYTES` (hex address; BYTES, hex, the first
 * instruction's bytes in memory order, so a reader can find where a position-independent
 * binary was loaded) per translated block to
 * PATH, a profile that `bench/qemu_insn/by_symbol.py` sums per function of the guest
 * binary (where a kernel spends its instructions, for targets without perf or callgrind).
 *
 *   cc -shared -fPIC -O2 -fvisibility=hidden -o libinsn_count.so insn_count.c
 *   qemu-ppc -cpu 750 -plugin ./libinsn_count.so,out=count.txt ./program
 *   qemu-riscv64 -cpu rv64,v=true,vlen=512 -plugin ./libinsn_count.so,rvv=on ./program
 *
 * Debian's qemu-user accepts -plugin but ships neither plugins nor the API header
 * (qemu-plugin.h), so the few declarations used are written out below from QEMU's documented
 * plugin API, version 1 (QEMU_PLUGIN_VERSION of QEMU 5.x - 7.x; Debian 12 ships 7.2).
 * QEMU checks the exported qemu_plugin_version against the range it supports and refuses
 * the plugin with a message if a future QEMU drops version 1.
 *
 * The count is exact for a single-threaded guest (the adds are not atomic) and counts a
 * block's instructions once it is entered, so an exception in the middle of a block (rare
 * in user mode: a fault or a syscall ends the block anyway) over-counts by the remainder.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

/* --- the plugin API declarations this file needs (QEMU_PLUGIN_VERSION 1) --- */
typedef uint64_t qemu_plugin_id_t;

typedef struct qemu_info_t {
    const char *target_name;
    struct {
        int min;
        int cur;
    } version;
    bool system_emulation;
    union {
        struct {
            int smp_vcpus;
            int max_vcpus;
        } system;
    };
} qemu_info_t;

struct qemu_plugin_tb;
struct qemu_plugin_insn;

enum qemu_plugin_op {
    QEMU_PLUGIN_INLINE_ADD_U64,
};

typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);

void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
void qemu_plugin_register_vcpu_tb_exec_inline(struct qemu_plugin_tb *tb, enum qemu_plugin_op op,
                                              void *ptr, uint64_t imm);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
uint64_t qemu_plugin_tb_vaddr(const struct qemu_plugin_tb *tb);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
const void *qemu_plugin_insn_data(const struct qemu_plugin_insn *insn);
size_t qemu_plugin_insn_size(const struct qemu_plugin_insn *insn);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void *userdata);
/* --- end of the API declarations --- */

EXPORT int qemu_plugin_version = 1;

static uint64_t insns;
static uint64_t vector_insns;
static bool rvv;
static char out_path[4096];
static char blocks_path[4096];

/* One translated block of the profile; its count is bumped inline like the total. */
struct block {
    uint64_t vaddr;
    uint8_t first[4];
    size_t first_len;
    uint64_t n_insns;
    uint64_t executions;
};
static struct block **blocks;
static size_t n_blocks, cap_blocks;

/* A new profile entry, or NULL when memory runs out (the profile is then incomplete and
 * says so at exit; the total count is unaffected). */
static struct block *new_block(uint64_t vaddr, uint64_t n)
{
    if (n_blocks == cap_blocks) {
        size_t cap = cap_blocks ? 2 * cap_blocks : 4096;
        struct block **grown = realloc(blocks, cap * sizeof *grown);
        if (!grown) {
            return NULL;
        }
        blocks = grown;
        cap_blocks = cap;
    }
    struct block *b = calloc(1, sizeof *b);
    if (!b) {
        return NULL;
    }
    b->vaddr = vaddr;
    b->n_insns = n;
    blocks[n_blocks++] = b;
    return b;
}
static bool blocks_lost;

/*
 * Whether a 32-bit RISC-V instruction is a vector instruction (RVV 1.0 encoding): major
 * opcode OP-V (0x57) except funct3 = 7 (the vsetvl family, scalar configuration), or
 * LOAD-FP / STORE-FP (0x07 / 0x27) with a vector width field (0, 5, 6, 7; 1-4 are the scalar
 * FP loads and stores).
 */
static bool is_rvv(uint32_t insn)
{
    uint32_t opcode = insn & 0x7f, funct3 = (insn >> 12) & 7;
    if (opcode == 0x57) {
        return funct3 != 7;
    }
    if (opcode == 0x07 || opcode == 0x27) {
        return funct3 == 0 || funct3 >= 5;
    }
    return false;
}

static void tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    size_t n = qemu_plugin_tb_n_insns(tb);
    qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &insns, n);
    if (blocks_path[0]) {
        struct block *b = new_block(qemu_plugin_tb_vaddr(tb), n);
        if (b && n) {
            const struct qemu_plugin_insn *first = qemu_plugin_tb_get_insn(tb, 0);
            size_t len = qemu_plugin_insn_size(first);
            b->first_len = len < sizeof b->first ? len : sizeof b->first;
            memcpy(b->first, qemu_plugin_insn_data(first), b->first_len);
        }
        if (b) {
            qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64,
                                                     &b->executions, 1);
        } else {
            blocks_lost = true;
        }
    }
    if (!rvv) {
        return;
    }
    uint64_t v = 0;
    for (size_t i = 0; i < n; i++) {
        const struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        if (qemu_plugin_insn_size(insn) == 4) {
            /* RISC-V instructions are little-endian 16-bit parcels. */
            const uint8_t *b = qemu_plugin_insn_data(insn);
            v += is_rvv((uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 |
                        (uint32_t)b[3] << 24);
        }
    }
    if (v) {
        qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &vector_insns, v);
    }
}

static void at_exit(qemu_plugin_id_t id, void *userdata)
{
    (void)id;
    (void)userdata;
    FILE *f = out_path[0] ? fopen(out_path, "w") : NULL;
    fprintf(f ? f : stderr, "insns %llu\n", (unsigned long long)insns);
    if (rvv) {
        fprintf(f ? f : stderr, "vector_insns %llu\n", (unsigned long long)vector_insns);
    }
    if (f) {
        fclose(f);
    }
    if (blocks_path[0]) {
        FILE *p = fopen(blocks_path, "w");
        if (!p) {
            fprintf(stderr, "insn_count: cannot write %s\n", blocks_path);
            return;
        }
        for (size_t i = 0; i < n_blocks; i++) {
            const struct block *b = blocks[i];
            if (b->executions) {
                fprintf(p, "%llx %llu %llu ", (unsigned long long)b->vaddr,
                        (unsigned long long)b->n_insns, (unsigned long long)b->executions);
                for (size_t j = 0; j < b->first_len; j++) {
                    fprintf(p, "%02x", b->first[j]);
                }
                fprintf(p, "%s\n", b->first_len ? "" : "-");
            }
        }
        if (blocks_lost) {
            fprintf(p, "# incomplete: out of memory for the profile\n");
        }
        fclose(p);
    }
}

EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv)
{
    if (info->system_emulation) {
        fprintf(stderr, "insn_count: user-mode (qemu-ARCH) only\n");
        return 1;
    }
    for (int i = 0; i < argc; i++) {
        if (strncmp(argv[i], "out=", 4) == 0 && strlen(argv[i] + 4) < sizeof out_path) {
            strcpy(out_path, argv[i] + 4);
        } else if (strncmp(argv[i], "blocks=", 7) == 0 && strlen(argv[i] + 7) < sizeof blocks_path) {
            strcpy(blocks_path, argv[i] + 7);
        } else if (strcmp(argv[i], "rvv=on") == 0) {
            rvv = true;
        } else {
            fprintf(stderr, "insn_count: unknown argument %s (out=PATH, blocks=PATH, rvv=on)\n", argv[i]);
            return 1;
        }
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, tb_trans);
    qemu_plugin_register_atexit_cb(id, at_exit, NULL);
    return 0;
}
