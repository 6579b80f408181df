//! The RISC-V vector (RVV 1.0) convolution of `regolith-core`, as one safe function in
//! builds that enable the vector extension: `conv_block`, one block of 8 output
//! channels of an int8 `k x k` convolution, written in assembly; its argument checks
//! ([`check`]) build on every target.
//!
//! Why assembly: stable Rust has no RVV intrinsics, and LLVM's auto-vectoriser vectorises
//! the portable tile only over its 8 channels (a quarter of a 512-bit register of `i32`),
//! never over pixels (0.73 instructions per MAC for UNet-8 under QEMU, `bench/flight_cpu.sh`).
//!
//! Method (vectors over output pixels). A chunk is `vl` consecutive output pixels in
//! row-major order (it may span rows), `vl` as `vsetvli` grants (`VLEN / 16` at most: 32
//! on a 512-bit X280). Its 8 channel sums are 8 `i32` vector groups (`e32, m2`), zeroed,
//! then for each tap `(ky, kx, c)`:
//! - the tap's input bytes of the `vl` pixels are one strided load (`vlse8`, stride the
//!   input's pixel stride: consecutive output pixels read consecutive input pixels, also
//!   across a row end), widened less the zero point (`vwsub.vx`, exact in `i16`);
//! - a mask keeps the lanes whose input pixel `(oy + ky - pad, ox + kx - pad)` is inside
//!   the image; the others are the zero-point padding of the oracle, i.e. add nothing, and
//!   masked-off lanes are neither loaded nor accumulated;
//! - each channel's weight is one scalar load and one `vwmacc.vx` (`i16 x i16 -> i32`
//!   multiply-accumulate, exact: `|x - zp| <= 255`, `|w| <= 128`, and `|sum| < 2^31` for
//!   every layer regolith-core packs).
//!
//! Then the sums are requantized in vectors, per channel the same operations as
//! regolith-core's `LaneRequant::apply` (bias, wrapping left-shift factor, the `i64`
//! product with the Q31 multiplier by `vwmul.vx`, one add and arithmetic shift for both
//! roundings, zero point, clamp), narrowed to int8 and stored with one strided store per
//! channel. Per tap pair and 8 channels: 2 loads, 2 widenings, 16 scalar weight loads, 16
//! `vwmacc`, 2 `vsetvli` and 4 loop instructions for `16 vl` multiply-accumulates.
//!
//! Safety argument. `conv_block` exists only when this crate is compiled for `riscv64`
//! with the vector extension (`cfg(regolith_rvv)`, set by `build.rs` from the same flags
//! that make cargo compile every crate of the build for that target), so the instructions
//! are part of the target the program is built for. It checks every argument before the
//! assembly runs (lengths with checked arithmetic; `None` and nothing written otherwise),
//! and the assembly then touches only:
//! - the parameter block on the caller's stack (`ld`);
//! - weight bytes `panel[((ky * pairs_per_row + j) * 8 + n) * 2 + r]`, below
//!   `k * pairs_per_row * 16 <= panel.len()` ([`packed_block_len`]);
//! - input bytes of active lanes only: the lane of output pixel `p = oy * width + ox` is
//!   active for tap `(ky, kx, c)` only when `iy = oy + ky - pad` and `ix = ox + kx - pad`
//!   are inside the image, and it reads `input[(iy * width + ix) * stride + offset + c]`
//!   with `c < channels`, in bounds by the check of `input.len()`. Inactive lanes are
//!   masked off: RVV 1.0 (chapter 7, "Vector Loads and Stores") raises no exception for
//!   them and leaves their destination elements to the mask policy, and no result depends
//!   on them. Their addresses (formed with wrapping integer arithmetic) lie at most
//!   `(pad * width + pad) * stride` bytes before the first or after the last input pixel;
//!   as chapter 9 lets an implementation access memory for a masked load before the mask is
//!   known, the input should live in ordinary memory, as a caller's arena does, not next to
//!   device registers;
//! - output bytes `out[p * out_stride + out_offset + n]` for the chunk's pixels `p <
//!   height * width` and `n < out_channels <= 8`, in bounds by the check of `out.len()`,
//!   written through the `&mut` slice the function holds.
//!
//! It changes only the registers it declares clobbered (vector registers, `vl` and `vtype`,
//! which the compiler treats as unknown after inline assembly) and keeps the stack.

/// Output channels of one block: the packed panel's width in regolith-core (`nn::panel::NR`).
pub const CHANNELS: usize = 8;

/// Largest kernel side [`conv_block`] takes.
pub const MAX_KERNEL: usize = 15;

/// One block of [`CHANNELS`] output channels of a stride-1 `k x k` convolution with
/// `(k - 1) / 2` padding by the input zero point, as regolith-core's packed kernels compute
/// it.
#[derive(Debug, Clone, Copy)]
pub struct Conv<'a> {
    /// Input bytes: pixel `(y, x)`, channel `c` at `(y * width + x) * stride + offset + c`.
    pub input: &'a [i8],
    /// Bytes from one input pixel to the next.
    pub stride: usize,
    /// Offset of channel 0 in a pixel.
    pub offset: usize,
    /// Image height, the same for input and output.
    pub height: usize,
    /// Image width, the same for input and output.
    pub width: usize,
    /// Input channels.
    pub channels: usize,
    /// Input zero point.
    pub zero_point: i8,
    /// Kernel side `k`: odd, `1..=MAX_KERNEL`.
    pub kernel_size: usize,
    /// This block's packed weights ([`packed_block_len`] bytes): `k` kernel rows of
    /// `k * padded_channels / 2` tap pairs, a pair [`CHANNELS`] x 2 bytes channel-major
    /// (regolith-core's `nn::panel` layout).
    pub panel: &'a [i8],
}

/// Folded requantization constants of the block's channels (regolith-core's
/// `LaneRequant`): `v = ((((acc + bias) * pow) as i64 * multiplier + 2^30 + half + (t < 0 ?
/// neg : 0)) >> shift) as i32 + zero_point`, clamped to `[act_min, act_max]`, all wrapping.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Requant {
    /// Bias per channel.
    pub bias: [i32; CHANNELS],
    /// Left-shift factor `2^left` per channel (a wrapping multiply).
    pub pow: [i32; CHANNELS],
    /// Q31 multiplier per channel.
    pub multiplier: [i32; CHANNELS],
    /// Rounding term per channel.
    pub half: [i64; CHANNELS],
    /// Added when the product is negative (`-2^31` or 0).
    pub neg: [i64; CHANNELS],
    /// Final arithmetic shift per channel (`31..=62`; the low 6 bits are used).
    pub shift: [u32; CHANNELS],
    /// Output zero point (added wrapping).
    pub zero_point: i32,
    /// Lower clamp.
    pub act_min: i32,
    /// Upper clamp.
    pub act_max: i32,
}

/// Where the block's outputs go: pixel `p`, channel `n` at `p * stride + offset + n`.
#[derive(Debug)]
pub struct Output<'a> {
    /// Output bytes.
    pub data: &'a mut [i8],
    /// Bytes from one output pixel to the next.
    pub stride: usize,
    /// Offset of the block's channel 0 in a pixel.
    pub offset: usize,
    /// Channels stored, `1..=CHANNELS` (the block's first ones).
    pub channels: usize,
}

/// Bytes of one block's packed weights for a `k x k` kernel over `channels` inputs, or
/// `None` on overflow.
pub const fn packed_block_len(kernel_size: usize, channels: usize) -> Option<usize> {
    let Some(padded) = channels.checked_next_multiple_of(2) else {
        return None;
    };
    let Some(pairs) = kernel_size.checked_mul(padded / 2) else {
        return None;
    };
    let Some(rows) = kernel_size.checked_mul(pairs) else {
        return None;
    };
    rows.checked_mul(CHANNELS * 2)
}

/// The argument checks of [`conv_block`], on every target (so that they are tested on the
/// host too): the pixel count if the arguments are consistent.
pub fn check(c: &Conv<'_>, out: &Output<'_>) -> Option<usize> {
    let k = c.kernel_size;
    if k % 2 == 0 || k > MAX_KERNEL || c.channels == 0 || c.height == 0 || c.width == 0 {
        return None;
    }
    if out.channels == 0 || out.channels > CHANNELS {
        return None;
    }
    // Lane coordinates are `u32` (with the padding added), pixel counts too.
    let limit = (u32::MAX / 2) as usize;
    let pixels = c.height.checked_mul(c.width)?;
    if pixels > limit {
        return None;
    }
    let last_in = (pixels - 1)
        .checked_mul(c.stride)?
        .checked_add(c.offset)?
        .checked_add(c.channels)?;
    let last_out = (pixels - 1)
        .checked_mul(out.stride)?
        .checked_add(out.offset)?
        .checked_add(out.channels)?;
    let panel = packed_block_len(k, c.channels)?;
    // The assembly's address steps must not overflow either.
    c.width.checked_mul(c.stride)?.checked_mul(k)?;
    if last_in > c.input.len() || last_out > out.data.len() || panel > c.panel.len() {
        return None;
    }
    Some(pixels)
}

#[cfg(all(target_arch = "riscv64", regolith_rvv))]
pub use imp::conv_block;

#[cfg(all(target_arch = "riscv64", regolith_rvv))]
mod imp {
    use super::{check, Conv, Output, Requant, CHANNELS};
    use core::mem::offset_of;

    /// The assembly's parameter block (every field one 64-bit load).
    #[repr(C)]
    struct Frame {
        p0: u64,
        /// Address of lane 0's input for tap `(0, 0, 0)` (wrapping; may lie outside).
        x_row0: u64,
        panel: u64,
        /// Address of lane 0's channel 0 output.
        out0: u64,
        stride: u64,
        /// `width * stride`: one kernel row down.
        row_step: u64,
        /// Weight bytes of one kernel row: `pairs_per_row * 16`.
        w_row_step: u64,
        /// Weight bytes of one kernel column: `padded_channels * 8`.
        w_kx_step: u64,
        pad: u64,
        width: u64,
        height: u64,
        /// `channels / 2` full tap pairs per kernel position, and whether one tap is left.
        pairs: u64,
        odd: u64,
        zero_point: i64,
        out_stride: u64,
        out_channels: u64,
        out_zero_point: i64,
        act_min: i64,
        act_max: i64,
        bias: [i64; CHANNELS],
        pow: [i64; CHANNELS],
        multiplier: [i64; CHANNELS],
        half: [i64; CHANNELS],
        neg: [i64; CHANNELS],
        shift: [i64; CHANNELS],
    }

    /// The multiply-accumulates of one tap into the 8 channel sums (`v16, v18, ..,
    /// v30`), the tap's widened inputs in `$x`, its weights at byte `$r`, `$r + 2`, .. of
    /// the pair at `t2`.
    macro_rules! taps8 {
        ($x:literal, $r0:literal, $r1:literal, $r2:literal, $r3:literal, $r4:literal, $r5:literal, $r6:literal, $r7:literal) => {
            concat!(
                "lb t0, ",
                $r0,
                "(t2)\n",
                "vwmacc.vx v16, t0, ",
                $x,
                ", v0.t\n",
                "lb t0, ",
                $r1,
                "(t2)\n",
                "vwmacc.vx v18, t0, ",
                $x,
                ", v0.t\n",
                "lb t0, ",
                $r2,
                "(t2)\n",
                "vwmacc.vx v20, t0, ",
                $x,
                ", v0.t\n",
                "lb t0, ",
                $r3,
                "(t2)\n",
                "vwmacc.vx v22, t0, ",
                $x,
                ", v0.t\n",
                "lb t0, ",
                $r4,
                "(t2)\n",
                "vwmacc.vx v24, t0, ",
                $x,
                ", v0.t\n",
                "lb t0, ",
                $r5,
                "(t2)\n",
                "vwmacc.vx v26, t0, ",
                $x,
                ", v0.t\n",
                "lb t0, ",
                $r6,
                "(t2)\n",
                "vwmacc.vx v28, t0, ",
                $x,
                ", v0.t\n",
                "lb t0, ",
                $r7,
                "(t2)\n",
                "vwmacc.vx v30, t0, ",
                $x,
                ", v0.t\n",
            )
        };
    }

    /// Requantizes channel `$n` (sums in `$acc`) and stores it at `s3` (then `s3 += 1`),
    /// unless `$n >= out_channels` (`t4`), which ends the block (label 9).
    macro_rules! requant {
        ($acc:literal, $n:literal) => {
            concat!(
                "li t0, ",
                $n,
                "\n",
                "bge t0, t4, 9f\n",
                "vsetvli zero, zero, e32, m2, ta, ma\n",
                "ld t0, {o_bias}+8*",
                $n,
                "(a0)\n",
                "vadd.vx v8, ",
                $acc,
                ", t0\n",
                "ld t0, {o_pow}+8*",
                $n,
                "(a0)\n",
                "vmul.vx v8, v8, t0\n",
                "ld t0, {o_mult}+8*",
                $n,
                "(a0)\n",
                "vwmul.vx v12, v8, t0\n",
                "vsetvli zero, zero, e64, m4, ta, ma\n",
                "vadd.vx v12, v12, a3\n",
                "vsra.vx v4, v12, a4\n",
                "ld t0, {o_neg}+8*",
                $n,
                "(a0)\n",
                "vand.vx v4, v4, t0\n",
                "vadd.vv v12, v12, v4\n",
                "ld t0, {o_half}+8*",
                $n,
                "(a0)\n",
                "vadd.vx v12, v12, t0\n",
                "ld t0, {o_shift}+8*",
                $n,
                "(a0)\n",
                "vsra.vx v12, v12, t0\n",
                "vsetvli zero, zero, e32, m2, ta, ma\n",
                "vnsrl.wi v8, v12, 0\n",
                "vadd.vx v8, v8, t5\n",
                "vmax.vx v8, v8, t6\n",
                "vmin.vx v8, v8, a2\n",
                "vsetvli zero, zero, e16, m1, ta, ma\n",
                "vnsrl.wi v10, v8, 0\n",
                "vsetvli zero, zero, e8, mf2, ta, ma\n",
                "vnsrl.wi v11, v10, 0\n",
                "vsse8.v v11, (s3), t3\n",
                "addi s3, s3, 1\n",
            )
        };
    }

    /// Computes the block ([`super::Conv`]) into `out`: `None`, with nothing written, when
    /// the arguments are inconsistent ([`super::check`]). See the module doc.
    pub fn conv_block(c: &Conv<'_>, rq: &Requant, out: Output<'_>) -> Option<()> {
        let pixels = check(c, &out)?;
        let pad = c.kernel_size / 2;
        let padded = c.channels + c.channels % 2;
        let pairs_per_row = c.kernel_size * padded / 2;
        let wide = |v: [i32; CHANNELS]| v.map(i64::from);
        let mut f = Frame {
            p0: 0,
            x_row0: 0,
            panel: c.panel.as_ptr() as u64,
            out0: 0,
            stride: c.stride as u64,
            row_step: (c.width * c.stride) as u64,
            w_row_step: (pairs_per_row * 16) as u64,
            w_kx_step: (padded * 8) as u64,
            pad: pad as u64,
            width: c.width as u64,
            height: c.height as u64,
            pairs: (c.channels / 2) as u64,
            odd: (c.channels % 2) as u64,
            zero_point: c.zero_point.into(),
            out_stride: out.stride as u64,
            out_channels: out.channels as u64,
            out_zero_point: rq.zero_point.into(),
            act_min: rq.act_min.into(),
            act_max: rq.act_max.into(),
            bias: wide(rq.bias),
            pow: wide(rq.pow),
            multiplier: wide(rq.multiplier),
            half: rq.half,
            neg: rq.neg,
            shift: rq.shift.map(i64::from),
        };
        let x = c.input.as_ptr() as usize;
        let o = out.data.as_mut_ptr() as usize;
        // Input pixel of lane 0 for tap (0, 0): `p0 - pad * width - pad` (may be negative).
        let back = pad * c.width + pad;
        let mut p0 = 0;
        while p0 < pixels {
            f.p0 = p0 as u64;
            f.x_row0 = x
                .wrapping_add(p0.wrapping_sub(back).wrapping_mul(c.stride))
                .wrapping_add(c.offset) as u64;
            f.out0 = o.wrapping_add(p0 * out.stride + out.offset) as u64;
            let mut vl = pixels - p0;
            // SAFETY: see the module doc: the arguments passed `check`, the frame holds
            // addresses derived from the slices `c.input`, `c.panel` and `out.data` (the
            // latter held mutably here), and the assembly accesses only the bytes the doc
            // lists; it declares every register it changes.
            unsafe {
                core::arch::asm!(
                    "vsetvli a1, a1, e32, m2, ta, mu",
                    "ld t0, {o_p0}(a0)",
                    "ld a7, {o_width}(a0)",
                    "ld s2, {o_height}(a0)",
                    "ld a5, {o_stride}(a0)",
                    "ld a6, {o_zp}(a0)",
                    "ld s4, {o_row_step}(a0)",
                    "ld s5, {o_w_row_step}(a0)",
                    "ld s6, {o_w_kx_step}(a0)",
                    "ld s7, {o_pairs}(a0)",
                    "ld s8, {o_pad}(a0)",
                    "ld s9, {o_odd}(a0)",
                    // Lane coordinates: v4 = ox, v6 = oy.
                    "vid.v v4",
                    "vadd.vx v4, v4, t0",
                    "vdivu.vx v6, v4, a7",
                    "vremu.vx v4, v4, a7",
                    "vmv.v.i v16, 0",
                    "vmv.v.i v18, 0",
                    "vmv.v.i v20, 0",
                    "vmv.v.i v22, 0",
                    "vmv.v.i v24, 0",
                    "vmv.v.i v26, 0",
                    "vmv.v.i v28, 0",
                    "vmv.v.i v30, 0",
                    "ld a2, {o_x_row0}(a0)",
                    "ld a3, {o_panel}(a0)",
                    // a4 = dy = ky - pad.
                    "neg a4, s8",
                    "2:",
                    "mv t4, a2",
                    "mv t5, a3",
                    // t6 = dx = kx - pad.
                    "neg t6, s8",
                    "3:",
                    // v0: lanes whose input pixel (oy + dy, ox + dx) is inside the image.
                    "vsetvli zero, zero, e32, m2, ta, mu",
                    "vadd.vx v12, v4, t6",
                    "vmsltu.vx v1, v12, a7",
                    "vadd.vx v12, v6, a4",
                    "vmsltu.vx v2, v12, s2",
                    "vmand.mm v0, v1, v2",
                    "mv t1, t4",
                    "mv t2, t5",
                    "mv t3, s7",
                    "beqz t3, 5f",
                    "4:",
                    "vsetvli zero, zero, e8, mf2, ta, mu",
                    "vlse8.v v10, (t1), a5, v0.t",
                    "addi s3, t1, 1",
                    "vlse8.v v11, (s3), a5, v0.t",
                    "vwsub.vx v8, v10, a6",
                    "vwsub.vx v9, v11, a6",
                    "vsetvli zero, zero, e16, m1, ta, mu",
                    taps8!("v8", "0", "2", "4", "6", "8", "10", "12", "14"),
                    taps8!("v9", "1", "3", "5", "7", "9", "11", "13", "15"),
                    "addi t1, t1, 2",
                    "addi t2, t2, 16",
                    "addi t3, t3, -1",
                    "bnez t3, 4b",
                    "5:",
                    "beqz s9, 6f",
                    "vsetvli zero, zero, e8, mf2, ta, mu",
                    "vlse8.v v10, (t1), a5, v0.t",
                    "vwsub.vx v8, v10, a6",
                    "vsetvli zero, zero, e16, m1, ta, mu",
                    taps8!("v8", "0", "2", "4", "6", "8", "10", "12", "14"),
                    "6:",
                    "add t4, t4, a5",
                    "add t5, t5, s6",
                    "addi t6, t6, 1",
                    "ble t6, s8, 3b",
                    "add a2, a2, s4",
                    "add a3, a3, s5",
                    "addi a4, a4, 1",
                    "ble a4, s8, 2b",
                    // Requantize and store the channels.
                    "ld s3, {o_out0}(a0)",
                    "ld t3, {o_out_stride}(a0)",
                    "ld t4, {o_out_channels}(a0)",
                    "ld t5, {o_out_zp}(a0)",
                    "ld t6, {o_act_min}(a0)",
                    "ld a2, {o_act_max}(a0)",
                    "li a3, 1073741824",
                    "li a4, 63",
                    requant!("v16", "0"),
                    requant!("v18", "1"),
                    requant!("v20", "2"),
                    requant!("v22", "3"),
                    requant!("v24", "4"),
                    requant!("v26", "5"),
                    requant!("v28", "6"),
                    requant!("v30", "7"),
                    "9:",
                    o_p0 = const offset_of!(Frame, p0),
                    o_x_row0 = const offset_of!(Frame, x_row0),
                    o_panel = const offset_of!(Frame, panel),
                    o_out0 = const offset_of!(Frame, out0),
                    o_stride = const offset_of!(Frame, stride),
                    o_row_step = const offset_of!(Frame, row_step),
                    o_w_row_step = const offset_of!(Frame, w_row_step),
                    o_w_kx_step = const offset_of!(Frame, w_kx_step),
                    o_pad = const offset_of!(Frame, pad),
                    o_width = const offset_of!(Frame, width),
                    o_height = const offset_of!(Frame, height),
                    o_pairs = const offset_of!(Frame, pairs),
                    o_odd = const offset_of!(Frame, odd),
                    o_zp = const offset_of!(Frame, zero_point),
                    o_out_stride = const offset_of!(Frame, out_stride),
                    o_out_channels = const offset_of!(Frame, out_channels),
                    o_out_zp = const offset_of!(Frame, out_zero_point),
                    o_act_min = const offset_of!(Frame, act_min),
                    o_act_max = const offset_of!(Frame, act_max),
                    o_bias = const offset_of!(Frame, bias),
                    o_pow = const offset_of!(Frame, pow),
                    o_mult = const offset_of!(Frame, multiplier),
                    o_half = const offset_of!(Frame, half),
                    o_neg = const offset_of!(Frame, neg),
                    o_shift = const offset_of!(Frame, shift),
                    in("a0") &f as *const Frame,
                    inout("a1") vl,
                    out("a2") _, out("a3") _, out("a4") _, out("a5") _, out("a6") _, out("a7") _,
                    out("t0") _, out("t1") _, out("t2") _, out("t3") _, out("t4") _, out("t5") _,
                    out("t6") _,
                    out("s2") _, out("s3") _, out("s4") _, out("s5") _, out("s6") _, out("s7") _,
                    out("s8") _, out("s9") _,
                    out("v0") _, out("v1") _, out("v2") _, out("v3") _, out("v4") _, out("v5") _,
                    out("v6") _, out("v7") _, out("v8") _, out("v9") _, out("v10") _,
                    out("v11") _, out("v12") _, out("v13") _, out("v14") _, out("v15") _,
                    out("v16") _, out("v17") _, out("v18") _, out("v19") _, out("v20") _,
                    out("v21") _, out("v22") _, out("v23") _, out("v24") _, out("v25") _,
                    out("v26") _, out("v27") _, out("v28") _, out("v29") _, out("v30") _,
                    out("v31") _,
                    options(nostack),
                );
            }
            // `vsetvli` grants at least 1 lane for a positive request.
            p0 += vl.max(1);
        }
        Some(())
    }
}

#[cfg(test)]
mod tests;
