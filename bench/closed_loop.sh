#!/usr/bin/env bash
# Closed-loop traverses (issue 13's measurement): `regolith sim` in the three modes side by
# side on the same scenes, then optional hybrid variants, and one markdown table.
#   bash bench/closed_loop.sh OUT [SCENES] [SEED] [RENDER]        (defaults 50 7 512)
#   REGOLITH=BIN VARIANTS="name1:--flags..;name2:--flags.." SHARDS=2 bash bench/closed_loop.sh OUT ...
# Each variant is a hybrid run with extra `regolith sim` flags (e.g. `--params FILE`,
# `--cost-weight 20`; a later `--mode` wins). Runs are sequential; SHARDS=N (default 1) runs
# each as N `--shard K/N` processes side by side on this machine, joined by `regolith
# sim-merge`, as a cluster would (runner/closed_loop/README.md). BASE="--flags" is put
# before every run's own flags (`BASE=` for the built-in defaults).
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(realpath -m "$1")
scenes=${2:-50}
seed=${3:-7}
render=${4:-512}
mkdir -p "$out"
# REGOLITH=path uses that binary (e.g. a copy, while the tree changes under a long run).
if [ -n "${REGOLITH:-}" ]; then
  bin=$(realpath "$REGOLITH")
else
  cargo build -q --release --workspace --bins
  bin=target/release/regolith
fi
machine="$(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
shards=${SHARDS:-1}
base=${BASE:-}
runs=("hybrid:--mode hybrid" "geometry:--mode geometry" "appearance:--mode appearance")
IFS=';' read -r -a extra <<<"${VARIANTS:-}"
for v in "${extra[@]}"; do [ -n "$v" ] && runs+=("$v"); done
for r in "${runs[@]}"; do
  name=${r%%:*}
  flags=${r#*:}
  if [ ! -f "$out/$name/summary.json" ]; then
    echo "== $name ($flags)"
    if [ "$shards" -le 1 ]; then
      # shellcheck disable=SC2086
      "$bin" sim --scenes "$scenes" --seed "$seed" --render-size "$render" --out "$out/$name" $base $flags --quiet
    else
      pids=()
      for ((k = 0; k < shards; k++)); do
        # shellcheck disable=SC2086
        "$bin" sim --scenes "$scenes" --seed "$seed" --render-size "$render" --out "$out/$name.shard$k" \
          --shard "$k/$shards" $base $flags --quiet > "$out/$name.shard$k.log" 2>&1 &
        pids+=($!)
      done
      for p in "${pids[@]}"; do wait "$p"; done
      parts=()
      for ((k = 0; k < shards; k++)); do parts+=("$out/$name.shard$k"); done
      "$bin" sim-merge --out "$out/$name" "${parts[@]}"
      for ((k = 0; k < shards; k++)); do
        mkdir -p "$out/$name/pictures"
        cp -r "$out/$name.shard$k/pictures/." "$out/$name/pictures/" 2>/dev/null || true
        rm -rf "$out/$name.shard$k" "$out/$name.shard$k.log"
      done
    fi
  fi
done
python3 - "$out" "$machine" "$base" "${runs[@]}" <<'PY'
import json, sys
out, machine, base, runs = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
rows = ["| run | flags | scenes | success | reached | hazard entries (rock / sand / slope) | path / oracle, median | frames | ms per frame (render / pipeline / plan) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
for r in runs:
    name, flags = r.split(":", 1)
    s = json.load(open(f"{out}/{name}/summary.json"))
    h, t = s["hazard_entries"], s["time_per_frame_ms"]
    med = s["path_length_ratio_to_oracle"]["median"]
    flags = (base + " " + flags).strip()
    rows.append(f"| {name} | `{flags.strip()}` | {s['scenes']} (+{len(s['scenes_skipped'])} skipped) | "
                f"{100*s['success_rate']:.0f} % | {100*s['reached_rate']:.0f} % | "
                f"{s['hazard_entries_total']} ({h['big_rock']} / {h['sand']} / {h['slope']}) | "
                f"{med:.3f} | {s['frames_processed']} | {t['render']:.0f} / {t['perception']:.0f} / {t['planning']:.1f} |"
                if med is not None else f"| {name} | `{flags.strip()}` | {s['scenes']} | {100*s['success_rate']:.0f} % | {100*s['reached_rate']:.0f} % | {s['hazard_entries_total']} | - | {s['frames_processed']} | - |")
text = f"machine: {machine}\n\n" + "\n".join(rows) + "\n"
open(f"{out}/table.md", "w").write(text)
print(text)
PY
