#!/usr/bin/env bash
# Checks that every crate's `rust-version` is true as far as this machine can tell.
#
#   (a) every workspace member declares a rust-version (inherited or its own);
#   (b) no crate in a member's normal dependency closure (Cargo.lock as committed) declares a
#       newer rust-version than the member does;
#   (c) the toolchain running this is at least as new as every declared rust-version;
#   (d) clippy's `incompatible_msrv` lint (std APIs stabilised after a member's rust-version);
#   (e) the proof that counts for the flight crate: regolith-core is built with the toolchain
#       its rust-version names (installed with rustup, minimal profile), with and without
#       `defmt`. The host crates declare the running toolchain's version, so the ordinary
#       build is their proof.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

cargo metadata --format-version 1 --locked >target/msrv-metadata.json
python3 - target/msrv-metadata.json "$(rustc -V | awk '{print $2}')" <<'PY'
import json, sys

meta = json.load(open(sys.argv[1]))
toolchain = tuple(int(x) for x in sys.argv[2].split("-")[0].split("."))
pkgs = {p["id"]: p for p in meta["packages"]}
nodes = {n["id"]: n for n in meta["resolve"]["nodes"]}


def ver(s):
    parts = [int(x) for x in s.split(".")]
    return tuple(parts + [0] * (3 - len(parts)))


def show(v):
    return ".".join(str(x) for x in v)


failed = False
for wid in meta["workspace_members"]:
    p = pkgs[wid]
    if not p.get("rust_version"):
        print(f"FAIL {p['name']}: no rust-version declared")
        failed = True
        continue
    own = ver(p["rust_version"])
    seen, stack = set(), [wid]
    while stack:
        i = stack.pop()
        if i in seen:
            continue
        seen.add(i)
        for d in nodes[i]["deps"]:
            if any(k["kind"] is None for k in d["dep_kinds"]):
                stack.append(d["pkg"])
    worst, who = (0, 0, 0), "-"
    for i in seen - {wid}:
        rv = pkgs[i].get("rust_version")
        if rv and ver(rv) > worst:
            worst, who = ver(rv), f"{pkgs[i]['name']} {pkgs[i]['version']}"
    ok = worst <= own and own <= toolchain
    failed |= not ok
    print(f"{'ok  ' if ok else 'FAIL'} {p['name']:<16} rust-version {show(own):<7}"
          f" newest dependency requirement {show(worst):<7} ({who}); toolchain {show(toolchain)}")
sys.exit(1 if failed else 0)
PY
cargo clippy --workspace --all-targets --quiet -- -A clippy::all -D clippy::incompatible_msrv
core_msrv=$(python3 -c 'import json,sys; m=json.load(open(sys.argv[1])); print(next(p["rust_version"] for p in m["packages"] if p["name"] == "regolith-core"))' target/msrv-metadata.json)
case "$core_msrv" in *.*.*) ;; *) core_msrv="$core_msrv.0" ;; esac
rustup toolchain list | grep -q "^$core_msrv-" ||
    rustup toolchain install "$core_msrv" --profile minimal
for features in "" "--features defmt"; do
    echo "regolith-core with rustc $core_msrv ${features:-(default features)}"
    # shellcheck disable=SC2086
    CARGO_TARGET_DIR=target/msrv cargo "+$core_msrv" build --locked -p regolith-core $features --quiet
done
echo "msrv_check: ok"
