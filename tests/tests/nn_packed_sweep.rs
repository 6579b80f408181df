//! A deterministic sweep across the tile paths of `conv2d_packed` against the reference
//! kernel `conv2d`, and across the paths of the transposed convolution (the random-shape
//! property tests against the f64 references are `verify/tests/nn_kernels.rs`). Here, not
//! in the core, because it needs heap buffers; in this light crate so that CI also runs it
//! in an `x86-64-v3` build and an AVX-512 VNNI build, whose tiles a default build never
//! compiles.

use regolith_core::nn::conv::{conv2d, Conv2d};
use regolith_core::nn::conv_tiled::{
    conv2d_packed, conv2d_packed_lanes, conv2d_packed_portable, PackedConv2d, TILE,
};
use regolith_core::nn::panel::{pack_conv_weights, packed_len};
use regolith_core::nn::requant::ChannelRequant;
use regolith_core::nn::tensor::{I32s, Layout, Shape, TensorMut, TensorRef};
use regolith_core::nn::upconv::{
    transpose_conv_2x2, transpose_conv_2x2_gather, transpose_conv_2x2_lanes,
    transpose_conv_2x2_portable, TransposeConv2x2,
};

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 33) as u32
    }
}

/// Random per-channel requantization constants (bias, Q31 multiplier, right shift).
struct Params {
    bias: Vec<i32>,
    mult: Vec<i32>,
    shift: Vec<i32>,
}

impl Params {
    fn draw(r: &mut Lcg, cout: usize) -> Params {
        let bias = (0..cout)
            .map(|_| (r.next() % 20001) as i32 - 10000)
            .collect();
        let mult = (0..cout)
            .map(|_| (1 << 30) + (r.next() >> 2) as i32)
            .collect();
        let shift = (0..cout).map(|_| -((r.next() % 12) as i32) - 6).collect();
        Params { bias, mult, shift }
    }

    fn requant(&self) -> ChannelRequant<'_> {
        ChannelRequant {
            bias: I32s::Native(&self.bias),
            multipliers: I32s::Native(&self.mult),
            shifts: I32s::Native(&self.shift),
            act_min: -128,
            act_max: 127,
        }
    }
}

/// The sweeps below test `conv2d_packed`'s tile of this build: it must be the one the
/// build's target features call for (the core picks it by `cfg`, the VNNI one through
/// `core/build.rs`), so that a CI step built for AVX2 or AVX-512 VNNI really tests that tile.
#[test]
fn the_build_runs_the_tile_of_its_target_features() {
    let want = if cfg!(all(
        target_arch = "x86_64",
        target_feature = "avx512vnni",
        target_feature = "avx512vl"
    )) {
        "avx512-vnni"
    } else if cfg!(all(target_arch = "x86_64", target_feature = "avx2")) {
        "avx2"
    } else if cfg!(target_arch = "x86_64") {
        "sse2"
    } else if cfg!(all(target_arch = "aarch64", target_feature = "dotprod")) {
        "neon-sdot"
    } else if cfg!(target_arch = "aarch64") {
        "neon"
    } else {
        TILE
    };
    assert_eq!(TILE, want);
    // Builds the test cannot tell from `cfg` (RISC-V vectors: core/build.rs reads the
    // flags) are told by CI which tile they must run.
    if let Ok(expected) = std::env::var("REGOLITH_EXPECT_TILE") {
        assert_eq!(TILE, expected);
    }
}

#[test]
fn packed_paths_equal_reference() {
    let mut r = Lcg(7);
    const MAXN: usize = 13 * 11 * 40;
    let mut checked = 0;
    for case in 0..400 {
        let k = [1, 3, 5, 7][case % 4];
        let (h, w) = (1 + r.next() as usize % 6, 1 + r.next() as usize % 13);
        let cin = 1 + r.next() as usize % if case % 7 == 0 { 300 } else { 20 };
        let cout = 1 + r.next() as usize % 19;
        let (extra_in, extra_out) = (r.next() as usize % 3, r.next() as usize % 3);
        let (si, so) = (cin + extra_in, cout + extra_out);
        if h * w * si > MAXN * 8 || k * k * cin * cout > 200_000 {
            continue;
        }
        let x: Vec<i8> = (0..h * w * si).map(|_| r.next() as i8).collect();
        let wts: Vec<i8> = (0..cout * k * k * cin)
            .map(|_| (r.next() as i8).max(-127))
            .collect();
        let params = Params::draw(&mut r, cout);
        let rq = params.requant();
        let zp = (r.next() % 256) as i32 - 128;
        let input = TensorRef {
            data: &x,
            layout: Layout::window(Shape::new(h, w, cin), si, extra_in.min(1)),
            zero_point: zp,
        };
        let ol = Layout::window(Shape::new(h, w, cout), so, extra_out.min(1));
        let mut want = vec![0x55i8; h * w * so];
        let oconv = Conv2d {
            kernel_size: k,
            weights: &wts,
            requant: rq,
        };
        fn out(data: &mut [i8], layout: Layout) -> TensorMut<'_> {
            TensorMut {
                data,
                layout,
                zero_point: -3,
            }
        }
        conv2d(&oconv, input, out(&mut want, ol)).unwrap();
        let mut packed = vec![0i8; packed_len(k, cin, cout).unwrap()];
        pack_conv_weights(&wts, k, cin, cout, &mut packed).unwrap();
        let pconv = PackedConv2d {
            kernel_size: k,
            weights: &packed,
            requant: rq,
        };
        for path in [conv2d_packed, conv2d_packed_portable, conv2d_packed_lanes] {
            let mut got = vec![0x55i8; h * w * so];
            path(&pconv, input, out(&mut got, ol)).unwrap();
            assert_eq!(
                got, want,
                "case {case}: k {k} {h}x{w} cin {cin} cout {cout}"
            );
        }
        checked += 1;
    }
    assert!(checked > 300, "{checked}");
}

#[test]
fn transposed_convolution_paths_agree() {
    let mut r = Lcg(11);
    let mut checked = 0;
    for case in 0..300 {
        let (h, w) = (1 + r.next() as usize % 7, 1 + r.next() as usize % 19);
        // Mostly shallow, some deep enough for several strips (and past the staged panel).
        let cin = 1 + r.next() as usize % [24, 24, 24, 600][case % 4];
        let cout = 1 + r.next() as usize % 21;
        let (extra_in, extra_out) = (r.next() as usize % 3, r.next() as usize % 3);
        let (si, so) = (cin + extra_in, cout + extra_out);
        if h * w * cin * cout > 400_000 {
            continue;
        }
        let x: Vec<i8> = (0..h * w * si).map(|_| r.next() as i8).collect();
        let wts: Vec<i8> = (0..cout * 4 * cin)
            .map(|_| (r.next() as i8).max(-127))
            .collect();
        let params = Params::draw(&mut r, cout);
        let up = TransposeConv2x2 {
            weights: &wts,
            requant: params.requant(),
        };
        let zp = (r.next() % 256) as i32 - 128;
        let input = TensorRef {
            data: &x,
            layout: Layout::window(Shape::new(h, w, cin), si, extra_in.min(1)),
            zero_point: zp,
        };
        let ol = Layout::window(Shape::new(2 * h, 2 * w, cout), so, extra_out.min(1));
        let n = 4 * h * w * so;
        let mut want = vec![0x55i8; n];
        transpose_conv_2x2_gather(
            &up,
            input,
            TensorMut {
                data: &mut want,
                layout: ol,
                zero_point: 5,
            },
        )
        .unwrap();
        for path in [
            transpose_conv_2x2,
            transpose_conv_2x2_portable,
            transpose_conv_2x2_lanes,
        ] {
            let mut got = vec![0x55i8; n];
            path(
                &up,
                input,
                TensorMut {
                    data: &mut got,
                    layout: ol,
                    zero_point: 5,
                },
            )
            .unwrap();
            assert_eq!(got, want, "case {case}: {h}x{w} cin {cin} cout {cout}");
        }
        checked += 1;
    }
    assert!(checked > 200, "{checked}");
}
