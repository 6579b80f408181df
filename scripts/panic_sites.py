#!/usr/bin/env python3
"""Lists the panic call sites left in a linked binary, from its disassembly.

Usage: panic_sites.py DISASSEMBLY   (the output of `llvm-objdump -d -C --no-show-raw-insn`)

The panic family is every function from which core::panicking::panic_fmt (where every panic
ends) can be reached. A site is a branch from a function outside `core::` to a member of
that family. Prints one line per function holding sites, then `TOTAL: <sites> sites in
<functions> functions`; exits 0 whatever the count (the caller decides).
"""
import re
import sys
from collections import defaultdict

HEADER = re.compile(r"^[0-9a-f]+ <(.+)>:$")
TARGET = re.compile(r"(?:^|\s)(?:0x)?[0-9a-f]+ <([^>+]+)>")
HASH = re.compile(r"::h[0-9a-f]{16}$")
ROOTS = (
    "core::panicking::panic_fmt",
    "core::panicking::panic_nounwind_fmt",
    "__rustc::rust_begin_unwind",
    "rust_begin_unwind",
)


def main(path):
    calls = defaultdict(list)  # function -> [target, ...] (one entry per branch)
    fn = None
    with open(path, errors="replace") as f:
        for line in f:
            m = HEADER.match(line.strip())
            if m:
                if m.group(1).startswith("$"):
                    continue  # ARM mapping symbol ($t code, $d data): same function
                fn = HASH.sub("", m.group(1))
                calls.setdefault(fn, [])
                continue
            if fn is None or "\t" not in line:
                continue
            t = TARGET.search(line.split("\t", 2)[-1])
            target = HASH.sub("", t.group(1)) if t else None
            if target and target != fn:
                calls[fn].append(target)
    family = {f for f in calls if f.startswith(ROOTS)}
    changed = True
    while changed:  # callers of the family join it (bounded by the function count)
        changed = False
        for f, ts in calls.items():
            if f not in family and any(t in family for t in ts):
                family.add(f)
                changed = True
    holders = {}
    for f, ts in calls.items():
        if f.startswith("core::"):
            continue
        sites = [t for t in ts if t in family and t.startswith("core::")]
        if sites:
            holders[f] = sites
    total = 0
    for f in sorted(holders):
        kinds = defaultdict(int)
        for t in holders[f]:
            kinds[t] += 1
        total += len(holders[f])
        detail = ", ".join(f"{n}x {t}" for t, n in sorted(kinds.items()))
        print(f"{len(holders[f]):4d}  {f}\n        -> {detail}")
    print(f"TOTAL: {total} sites in {len(holders)} functions")


if __name__ == "__main__":
    main(sys.argv[1])
