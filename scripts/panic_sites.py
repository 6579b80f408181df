#!/usr/bin/env python3
"""Lists the panic call sites left in a linked binary, from its disassembly.

Usage: panic_sites.py DISASSEMBLY   (the output of `llvm-objdump -d -C -l --no-show-raw-insn`)

The panic family is every function from which core::panicking::panic_fmt (where every panic
ends) can be reached. A site is a branch from a function outside `core::` to a member of
that family. Prints one line per function holding sites, then `TOTAL: <sites> sites in
<functions> functions`; exits 0 whatever the count (the caller decides). With line tables
(`-l`, a build with debug info) each site also names the last source line outside the
Rust standard library before it: where the panic was inlined from.
"""
import re
import sys
from collections import defaultdict

HEADER = re.compile(r"^[0-9a-f]+ <(.+)>:$")
TARGET = re.compile(r"(?:^|\s)(?:0x)?[0-9a-f]+ <([^>+]+)>")
SOURCE = re.compile(r"^; (/\S+\.rs):(\d+)")
HASH = re.compile(r"::h[0-9a-f]{16}$")
ROOTS = (
    "core::panicking::panic_fmt",
    "core::panicking::panic_nounwind_fmt",
    "__rustc::rust_begin_unwind",
    "rust_begin_unwind",
)


def readable(name):
    """A symbol name with legacy-mangling escapes that the demangler left ($LT$ ..) undone."""
    name = HASH.sub("", name)
    if name.startswith("_$"):
        name = name[1:]
    for a, b in (("$LT$", "<"), ("$GT$", ">"), ("$u20$", " "), ("$C$", ","), ("$RF$", "&"), ("..", "::")):
        name = name.replace(a, b)
    return name


def is_core(name):
    """Whether a function comes from the core library (`core::..`, `<core::.. as ..>::..`)."""
    return name.lstrip("<&").startswith("core::")


def main(path):
    calls = defaultdict(list)  # function -> [target, ...] (one entry per branch)
    where = defaultdict(list)  # function -> [(target, source line), ...]
    fn = None
    src = "?"
    with open(path, errors="replace") as f:
        for line in f:
            sm = SOURCE.match(line)
            if sm:
                if "/rustc/" not in sm.group(1) and "/library/" not in sm.group(1):
                    src = f"{sm.group(1)}:{sm.group(2)}"
                continue
            m = HEADER.match(line.strip())
            if m:
                if m.group(1).startswith("$"):
                    continue  # ARM mapping symbol ($t code, $d data): same function
                fn = readable(m.group(1))
                calls.setdefault(fn, [])
                continue
            if fn is None or "\t" not in line:
                continue
            t = TARGET.search(line.split("\t", 2)[-1])
            target = readable(t.group(1)) if t else None
            if target and target != fn:
                calls[fn].append(target)
                where[fn].append((target, src))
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
        if is_core(f):
            continue
        sites = [(t, at) for t, at in where[f] if t in family and is_core(t)]
        if sites:
            holders[f] = sites
    total = 0
    for f in sorted(holders):
        kinds = defaultdict(int)
        for site in holders[f]:
            kinds[site] += 1
        total += len(holders[f])
        print(f"{len(holders[f]):4d}  {f}")
        for (t, at), n in sorted(kinds.items()):
            print(f"        {n}x {t}  (after {at})")
    print(f"TOTAL: {total} sites in {len(holders)} functions")


if __name__ == "__main__":
    main(sys.argv[1])
