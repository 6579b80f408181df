#!/usr/bin/env bash
# Runs each hostile-input reproduction of issue 8 against the `regolith` command under
# `ulimit -v 4000000` (about 4 GB of address space) and prints one row per case: the exit code,
# whether --out was created, and the first line of stderr. Every case should exit 1 with a
# one-line `error: ` message and leave no --out behind; the script exits 1 if any does not.
#
# Usage: scripts/hostile_inputs.sh [path/to/regolith [path/to/regolith-quant]]   (default:
# target/release/{regolith,regolith-quant}, built with cargo if missing)
set -u
cd "$(dirname "$0")/.."
BIN=${1:-target/release/regolith}
if [ ! -x "$BIN" ]; then
    cargo build --release -p regolith-runner >&2 || exit 2
fi
BIN=$(realpath "$BIN")
QUANT=${2:-target/release/regolith-quant}
if [ ! -x "$QUANT" ]; then
    cargo build --release -p regolith-quant >&2 || exit 2
fi
QUANT=$(realpath "$QUANT")
W=$(mktemp -d "${TMPDIR:-/tmp}/regolith-hostile.XXXXXX")
trap 'rm -rf "$W"' EXIT

# A user frame to start from: the exported sample (1024 x 1024).
"$BIN" run --geometry-only --repeat 1 --out "$W/sample" >/dev/null 2>&1 || { echo "cannot make the sample frame" >&2; exit 2; }
S="$W/sample/sample_input"

python3 - "$W" "$S/camera.json" <<'EOF'
import json, struct, sys, zlib
w = sys.argv[1]

def chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

def png(width, height, bit_depth, colour, idat, text=b""):
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, colour, 0, 0, 0)
    extra = chunk(b"tEXt", text) if text else b""
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + extra + chunk(b"IDAT", idat) + chunk(b"IEND", b"")

# 100 bytes whose header claims 100000 x 100000 RGB (30 GB decoded).
idat = zlib.compress(b"\x00" * 64, 9)
small = png(100000, 100000, 8, 2, idat, b"Comment\x00" + b"x" * (100 - 12 - len(png(1, 1, 8, 2, idat)) - 8))
assert len(small) == 100, len(small)
open(f"{w}/huge_header.png", "wb").write(small)

# A zlib bomb: 16-bit grey 30000 x 30000 of zeros (1.8 GB decoded) in under 2 MB.
width, height = 30000, 30000
row = b"\x00" * (1 + 2 * width)
c = zlib.compressobj(9)
parts = [c.compress(row * 100) for _ in range(height // 100)]
parts.append(c.flush())
open(f"{w}/bomb_depth.png", "wb").write(png(width, height, 16, 0, b"".join(parts)))

# A crafted ONNX: one 1x1 Conv whose weight initializer claims dims [2^32, 2^32, 1, 1] (the
# product wraps to 0 in 64 bits) with no data. Protobuf written by hand (no onnx package).
def varint(n):
    n &= (1 << 64) - 1
    out = b""
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out += bytes([b | 0x80])
        else:
            return out + bytes([b])

def field(num, wire, payload):
    key = varint(num << 3 | wire)
    if wire == 0:
        return key + varint(payload)
    return key + varint(len(payload)) + payload

def s_(num, text):
    return field(num, 2, text.encode() if isinstance(text, str) else text)

def value_info(name, dims):
    shape = b"".join(s_(1, field(1, 0, d)) for d in dims)
    tensor_type = field(1, 0, 1) + s_(2, shape)
    return s_(1, name) + s_(2, s_(1, tensor_type))

def attr_ints(name, ints):
    return s_(1, name) + b"".join(field(8, 0, v) for v in ints) + field(20, 0, 7)

node = (s_(1, "x") + s_(1, "w") + s_(2, "y") + s_(3, "c_big") + s_(4, "Conv")
        + s_(5, attr_ints("kernel_shape", [1, 1])) + s_(5, attr_ints("pads", [0, 0, 0, 0])))
init = b"".join(field(1, 0, d) for d in [1 << 32, 1 << 32, 1, 1]) + field(2, 0, 1) + s_(8, "w")
graph = (s_(1, node) + s_(2, "crafted") + s_(5, init)
         + s_(11, value_info("x", [1, 3, 8, 8])) + s_(12, value_info("y", [1, 4, 8, 8])))
model = field(1, 0, 7) + s_(8, s_(1, "") + field(2, 0, 13)) + s_(7, graph)
open(f"{w}/crafted_dims.onnx", "wb").write(model)

cam = json.load(open(sys.argv[2]))
for name, v in [("scale_big", 1e300), ("scale_small", 1e-300)]:
    c2 = dict(cam, depth_scale_mm=v)
    json.dump(c2, open(f"{w}/{name}.json", "w"))
EOF
printf 'generated: huge_header.png %s bytes, bomb_depth.png %s bytes\n' \
    "$(stat -c %s "$W/huge_header.png")" "$(stat -c %s "$W/bomb_depth.png")"

ONNX=$W/model.onnx
cp verify/data/unet8_semantic.onnx "$ONNX"
mkdir -p "$W/calib_bomb"
cp "$W/huge_header.png" "$W/calib_bomb/"
QUANT_IN=(--onnx "$ONNX" --calib verify/data/calib)

USER_FRAME=(--rgb "$S/rgb.png" --depth "$S/depth.png" --camera "$S/camera.json")
BAD=0
N=0
printf '%-50s %-3s %4s %-4s %s\n' "case" "ok" "exit" "out" "first line of stderr"
# case NAME OUT ARGS...: runs `regolith ARGS...` with --out OUT under the memory limit
# (`quant_case` the same for regolith-quant).
case_() {
    run_case "$BIN" "$@"
}
quant_case() {
    run_case "$QUANT" "$@"
}
run_case() {
    local bin=$1 name=$2 out=$3
    shift 3
    local err rc created
    err=$( (ulimit -v 4000000; timeout 120 "$bin" "$@" --out "$out") 2>&1 >/dev/null)
    rc=$?
    created=no
    if [ -e "$out" ] && [ "$out" != "$S" ] && [ "$out" != "$S/rgb.png" ] &&
        [ "$out" != "$ONNX" ] && [ "$out" != "$W/ds_label" ] && [ "$out" != "$W/small.mcap" ]; then created=yes; fi
    local lines
    lines=$(printf '%s\n' "$err" | grep -c .)
    N=$((N + 1))
    local ok=yes
    if [ "$rc" != 1 ] || [ "$created" = yes ] || [ "$lines" != 1 ] || [[ "$err" != error:* ]]; then
        BAD=$((BAD + 1))
        ok=NO
    fi
    printf '%-50s %-3s %4s %-4s %s\n' "$name" "$ok" "$rc" "$created" "$(printf '%s\n' "$err" | head -n1 | cut -c1-200)"
}

case_ "run --downscale 0 (user frame)" "$W/o1" run "${USER_FRAME[@]}" --downscale 0
case_ "run --downscale 32 (user frame)" "$W/o2" run "${USER_FRAME[@]}" --downscale 32
case_ "run --downscale 32 (sample)" "$W/o3" run --downscale 32
case_ "run --downscale 3 (user frame, 1024 px)" "$W/o4" run "${USER_FRAME[@]}" --downscale 3
case_ "dataset --count 1000000000000" "$W/o5" dataset --count 1000000000000
case_ "dataset --count usize::MAX" "$W/o6" dataset --count 18446744073709551615
case_ "dataset --world-size-m 1e9" "$W/o7" dataset --world-size-m 1e9
case_ "dataset --depth-noise-per-m2 nan" "$W/o8" dataset --depth-noise-per-m2 nan
case_ "dataset --workers 0" "$W/o9" dataset --workers 0
case_ "run --resolution-m 0.0015 --grid-m 2" "$W/o10" run --resolution-m 0.0015 --grid-m 2
case_ "run --grid-m 300 (3000 cells per side)" "$W/o11" run --grid-m 300
case_ "run camera depth_scale_mm 1e300" "$W/o12" run --rgb "$S/rgb.png" --depth "$S/depth.png" --camera "$W/scale_big.json"
case_ "run camera depth_scale_mm 1e-300" "$W/o13" run --rgb "$S/rgb.png" --depth "$S/depth.png" --camera "$W/scale_small.json"
case_ "run --noise-mm-at-1m nan" "$W/o14" run --noise-mm-at-1m nan
case_ "run --noise-mm-at-1m=-inf" "$W/o15" run --noise-mm-at-1m=-inf
case_ "run --t-soft-deg inf" "$W/o16" run --t-soft-deg inf
case_ "run --t-deg nan" "$W/o17" run --t-deg nan
case_ "run --grid-m nan" "$W/o18" run --grid-m nan
case_ "run --radius 0" "$W/o19" run --radius 0
case_ "run --out = folder of the inputs" "$S" run "${USER_FRAME[@]}"
case_ "run --out = the --rgb file" "$S/rgb.png" run "${USER_FRAME[@]}"
case_ "run --rgb: 100-byte PNG claiming 100000x100000" "$W/o20" run --rgb "$W/huge_header.png" --depth "$S/depth.png" --camera "$S/camera.json"
case_ "run --depth: zlib-bomb 16-bit PNG (30000x30000)" "$W/o21" run --rgb "$S/rgb.png" --depth "$W/bomb_depth.png" --camera "$S/camera.json"
case_ "run --rgb /dev/zero" "$W/o22" run --rgb /dev/zero --depth "$S/depth.png" --camera "$S/camera.json"
"$BIN" sim-bag --frames 2 --render-size 256 --working-size 256 --out "$W/small.mcap" >/dev/null 2>&1 ||
    { echo "cannot record the small bag" >&2; exit 2; }
BAG_LEN=$(stat -c %s "$W/small.mcap")
head -c $((BAG_LEN / 2)) "$W/small.mcap" >"$W/half.mcap"
head -c 100 /dev/urandom >"$W/noise.mcap"
case_ "bag /dev/zero" "$W/b1.mcap" bag /dev/zero
case_ "bag: truncated to half its length" "$W/b2.mcap" bag "$W/half.mcap"
case_ "bag: 100 random bytes" "$W/b3.mcap" bag "$W/noise.mcap"
case_ "bag --rgb-topic that the bag lacks" "$W/b4.mcap" bag "$W/small.mcap" --rgb-topic /nope
case_ "bag --out = the input bag" "$W/small.mcap" bag "$W/small.mcap"

# regolith eval: a dataset whose RGB frame is the 100-byte huge header, one whose label is,
# and hostile options around a valid 256x256 frame and the committed model.
mkdir -p "$W/ds_rgb/rgb" "$W/ds_label/rgb" "$W/ds_label/semantic"
cp "$W/huge_header.png" "$W/ds_rgb/rgb/0000.png"
cp verify/data/eval/0035.png "$W/ds_label/rgb/0000.png"
cp "$W/huge_header.png" "$W/ds_label/semantic/0000.png"
EVAL_MODEL=(--model tests/golden/unet8_semantic.rgm --onnx "$ONNX" --task semantic --quiet)
case_ "eval --data: RGB frame claiming 100000x100000" "$W/e1" eval --data "$W/ds_rgb" "${EVAL_MODEL[@]}"
case_ "eval --data: label claiming 100000x100000" "$W/e2" eval --data "$W/ds_label" "${EVAL_MODEL[@]}"
case_ "eval --model /dev/zero" "$W/e3" eval --data "$W/ds_label" --model /dev/zero --onnx "$ONNX" --task semantic
case_ "eval --onnx: crafted dims [2^32, 2^32, 1, 1]" "$W/e4" eval --data "$W/ds_label" --model tests/golden/unet8_semantic.rgm --onnx "$W/crafted_dims.onnx" --task semantic
case_ "eval --overlays 1000" "$W/e5" eval --data "$W/ds_label" "${EVAL_MODEL[@]}" --overlays 1000
case_ "eval --w-semantic nan" "$W/e6" eval --data "$W/ds_label" "${EVAL_MODEL[@]}" --w-semantic nan
case_ "eval --out = --data" "$W/ds_label" eval --data "$W/ds_label" "${EVAL_MODEL[@]}"

quant_case "quant --onnx: crafted dims [2^32, 2^32, 1, 1]" "$W/q1.rgm" --onnx "$W/crafted_dims.onnx" --calib verify/data/calib
quant_case "quant --onnx /dev/zero" "$W/q2.rgm" --onnx /dev/zero --calib verify/data/calib
quant_case "quant --out = --onnx" "$ONNX" "${QUANT_IN[@]}"
quant_case "quant --out foo.report.json" "$W/foo.report.json" "${QUANT_IN[@]}"
quant_case "quant --calib: 100-byte PNG claiming 100000^2" "$W/q3.rgm" --onnx "$ONNX" --calib "$W/calib_bomb"
if ! cmp -s "$ONNX" verify/data/unet8_semantic.onnx; then
    echo "the --out = --onnx case changed the model"
    BAD=$((BAD + 1))
fi

echo "$((N - BAD)) of $N cases exit 1 with one 'error: ' line and no --out"
[ "$BAD" = 0 ]
