#!/usr/bin/env python3
"""Sums an insn_count block profile (`blocks=PATH`: `VADDR N_INSNS EXECUTIONS BYTES` per
block) per function of the guest binary, from its symbol table (`NM -n -S`, the cross
binutils' nm).

    python3 bench/qemu_insn/by_symbol.py PROFILE BINARY [NM] [TOP] [--blocks N]

Prints the TOP (default 25) functions by executed instructions, with their share, and with
`--blocks N` the N hottest blocks (address in the binary, instructions, executions). A block
is charged to the function whose symbol holds its first instruction, so inlined code counts
in its caller. qemu-user loads a position-independent executable at a bias: the script takes
the page-aligned bias under which the most executed blocks' first instruction bytes equal
the binary's bytes at that address (printed), so no address has to be known in advance.
"""
import bisect
import collections
import struct
import subprocess
import sys


def load_segments(binary):
    """(vaddr, file offset, file size) of each PT_LOAD segment, and the file's bytes."""
    data = open(binary, "rb").read()
    if data[:4] != b"\x7fELF":
        sys.exit(f"{binary}: not an ELF file")
    wide, big = data[4] == 2, data[5] == 2
    e = ">" if big else "<"
    if wide:
        phoff, = struct.unpack_from(e + "Q", data, 0x20)
        phentsize, phnum = struct.unpack_from(e + "HH", data, 0x36)
    else:
        phoff, = struct.unpack_from(e + "I", data, 0x1C)
        phentsize, phnum = struct.unpack_from(e + "HH", data, 0x2A)
    segs = []
    for i in range(phnum):
        at = phoff + i * phentsize
        if wide:
            p_type, _, p_offset, p_vaddr, _, p_filesz = struct.unpack_from(e + "IIQQQQ", data, at)
        else:
            p_type, p_offset, p_vaddr, _, p_filesz = struct.unpack_from(e + "IIIII", data, at)
        if p_type == 1:
            segs.append((p_vaddr, p_offset, p_filesz))
    return segs, data


def bytes_at(segs, data, vaddr, n):
    for v, off, size in segs:
        if v <= vaddr and vaddr + n <= v + size:
            return data[off + vaddr - v: off + vaddr - v + n]
    return None


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    show_blocks = 0
    if "--blocks" in sys.argv:
        i = sys.argv.index("--blocks")
        show_blocks = int(sys.argv[i + 1])
        args.remove(sys.argv[i + 1])
    if len(args) < 2:
        sys.exit(__doc__)
    profile, binary = args[0], args[1]
    nm = args[2] if len(args) > 2 else "nm"
    top = int(args[3]) if len(args) > 3 else 25
    syms = []
    for line in subprocess.run([nm, "-n", "-S", "-C", binary], capture_output=True, text=True,
                               check=True).stdout.splitlines():
        parts = line.split(None, 3)
        if len(parts) == 4 and parts[2] in ("t", "T", "w", "W"):
            syms.append((int(parts[0], 16), int(parts[1], 16), parts[3]))
    syms.sort()
    addrs = [a for a, _, _ in syms]

    def function(addr):
        """The sized function holding `addr`, or None."""
        i = bisect.bisect_right(addrs, addr) - 1
        if i >= 0 and addr < syms[i][0] + syms[i][1]:
            return syms[i][2]
        return None

    rows = []
    for line in open(profile):
        if line.startswith("#"):
            print(line.strip(), file=sys.stderr)
            continue
        vaddr, n, execs, first = line.split()
        rows.append((int(vaddr, 16), int(n), int(execs), bytes.fromhex(first) if first != "-" else b""))
    total = sum(n * e for _, n, e, _ in rows)
    segs, data = load_segments(binary)
    hot = sorted(rows, key=lambda r: -r[1] * r[2])[:64]
    text = [(v, size) for v, _, size in segs]

    def matches(bias):
        return sum(n * e for a, n, e, b in hot
                   if b and bytes_at(segs, data, a - bias, len(b)) == b)

    candidates = {(a - v - o) & ~0xFFF for a, _, _, _ in hot[:4] for v, size in text
                  for o in range(0, size, 0x1000) if a - v - o >= 0 and o <= a - v}
    candidates = sorted(c for c in candidates if c >= 0)[:100000] or [0]
    # The likeliest biases first (qemu-user's usual ones), then every page that places a hot
    # block inside a segment.
    best = max([0, 0x40000000, 0x4000000000, 0x555555554000] + candidates, key=matches)
    print(f"load bias {best:#x}: the first bytes of {100 * matches(best) / max(1, sum(n * e for _, n, e, _ in hot)):.1f} % "
          "of the hottest blocks' instructions match the binary")
    per = collections.Counter()
    for a, n, e, _ in rows:
        per[function(a - best) or "(outside the binary's functions)"] += n * e
    print(f"{total:>15,}  100.0 %  (all)")
    for name, count in per.most_common(top):
        print(f"{count:>15,} {100 * count / max(total, 1):6.1f} %  {name}")
    for a, n, e, _ in hot[:show_blocks]:
        print(f"block {a - best:#x}: {n} instructions x {e:,} = {n * e:,}")


if __name__ == "__main__":
    main()
