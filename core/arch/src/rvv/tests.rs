use super::*;

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 33) as u32
    }
    fn below(&mut self, n: usize) -> usize {
        self.next() as usize % n
    }
}

/// A whole problem: input, weights and outputs with their layouts.
struct Case {
    input: [i8; 1200],
    panel: [i8; 4000],
    height: usize,
    width: usize,
    channels: usize,
    stride: usize,
    offset: usize,
    k: usize,
    zp: i8,
    rq: Requant,
    out_stride: usize,
    out_offset: usize,
    out_channels: usize,
}

impl Case {
    fn draw(r: &mut Lcg) -> Case {
        let k = [1, 3, 3, 5][r.below(4)];
        let channels = 1 + r.below(9);
        let offset = r.below(3);
        let stride = channels + offset + r.below(3);
        let height = 1 + r.below(7);
        let width = 1 + r.below(45 / height.max(1)).min(40);
        let mut input = [0i8; 1200];
        for v in input.iter_mut() {
            *v = r.next() as i8;
        }
        let mut panel = [0i8; 4000];
        for v in panel.iter_mut() {
            *v = (r.next() % 256) as i8;
        }
        // Edge values now and then.
        if r.below(4) == 0 {
            input.fill(-128);
            panel.fill(-128);
        }
        let right = |r: &mut Lcg| 1 + r.below(20) as u32;
        let mut rq = Requant::default();
        for n in 0..CHANNELS {
            rq.bias[n] = (r.next() % 200001) as i32 - 100000;
            let left = r.below(3) as u32;
            rq.pow[n] = 1 << left;
            rq.multiplier[n] = (1 << 30) + (r.next() >> 2) as i32;
            let rr = if left > 0 { 0 } else { right(r) };
            rq.half[n] = if rr == 0 { 0 } else { 1i64 << (rr + 30) };
            rq.neg[n] = if rr == 0 { 0 } else { -(1i64 << 31) };
            rq.shift[n] = 31 + rr;
        }
        rq.zero_point = r.below(256) as i32 - 128;
        rq.act_min = -128 + r.below(20) as i32;
        rq.act_max = 127 - r.below(20) as i32;
        let out_channels = 1 + r.below(CHANNELS);
        let out_offset = r.below(3);
        Case {
            input,
            panel,
            height,
            width,
            channels,
            stride,
            offset,
            k,
            zp: r.next() as i8,
            rq,
            out_stride: out_channels + out_offset + r.below(4),
            out_offset,
            out_channels,
        }
    }

    fn conv(&self) -> Conv<'_> {
        let pixels = self.height * self.width;
        Conv {
            input: &self.input[..(pixels - 1) * self.stride + self.offset + self.channels],
            stride: self.stride,
            offset: self.offset,
            height: self.height,
            width: self.width,
            channels: self.channels,
            zero_point: self.zp,
            kernel_size: self.k,
            panel: &self.panel[..packed_block_len(self.k, self.channels).unwrap()],
        }
    }

    fn output<'b>(&self, data: &'b mut [i8]) -> Output<'b> {
        Output {
            data,
            stride: self.out_stride,
            offset: self.out_offset,
            channels: self.out_channels,
        }
    }

    fn out_len(&self) -> usize {
        (self.height * self.width - 1) * self.out_stride + self.out_offset + self.out_channels
    }

    /// The block by definition: taps one by one, then the requantization formula.
    #[cfg_attr(not(all(target_arch = "riscv64", regolith_rvv)), allow(dead_code))]
    fn reference(&self, out: &mut [i8]) {
        let (k, pad) = (self.k, self.k / 2);
        let padded = self.channels + self.channels % 2;
        let ppr = k * padded / 2;
        for oy in 0..self.height {
            for ox in 0..self.width {
                let mut acc = [0i32; CHANNELS];
                for ky in 0..k {
                    for kx in 0..k {
                        let (iy, ix) = (oy + ky, ox + kx);
                        if iy < pad || ix < pad || iy - pad >= self.height || ix - pad >= self.width
                        {
                            continue;
                        }
                        let px = (iy - pad) * self.width + ix - pad;
                        for c in 0..self.channels {
                            let x = self.input[px * self.stride + self.offset + c] as i32
                                - self.zp as i32;
                            let t = kx * padded + c;
                            for (n, a) in acc.iter_mut().enumerate() {
                                let w = self.panel[((ky * ppr + t / 2) * CHANNELS + n) * 2 + t % 2];
                                *a += x * w as i32;
                            }
                        }
                    }
                }
                let p = oy * self.width + ox;
                for n in 0..self.out_channels {
                    let rq = &self.rq;
                    let x = acc[n].wrapping_add(rq.bias[n]).wrapping_mul(rq.pow[n]);
                    let t = (x as i64) * rq.multiplier[n] as i64 + (1 << 30);
                    let u = t + rq.half[n] + if t < 0 { rq.neg[n] } else { 0 };
                    let v = ((u >> rq.shift[n]) as i32).wrapping_add(rq.zero_point);
                    out[p * self.out_stride + self.out_offset + n] =
                        v.max(rq.act_min).min(rq.act_max) as i8;
                }
            }
        }
    }
}

#[test]
fn check_accepts_exact_lengths_and_refuses_short_or_odd_ones() {
    let mut r = Lcg(7);
    for _ in 0..200 {
        let case = Case::draw(&mut r);
        let mut out = [0i8; 2000];
        let n = case.out_len();
        let c = case.conv();
        assert_eq!(
            check(&c, &case.output(&mut out[..n])),
            Some(case.height * case.width)
        );
        assert_eq!(
            check(&c, &case.output(&mut out[..n - 1])),
            None,
            "output one byte short"
        );
        let short_in = Conv {
            input: &c.input[..c.input.len() - 1],
            ..c
        };
        assert_eq!(
            check(&short_in, &case.output(&mut out[..n])),
            None,
            "input one byte short"
        );
        let short_w = Conv {
            panel: &c.panel[..c.panel.len() - 1],
            ..c
        };
        assert_eq!(
            check(&short_w, &case.output(&mut out[..n])),
            None,
            "panel one byte short"
        );
        let even = Conv {
            kernel_size: c.kernel_size + 1,
            ..c
        };
        assert_eq!(
            check(&even, &case.output(&mut out[..n])),
            None,
            "even kernel"
        );
    }
    let wide = Output {
        data: &mut [],
        stride: 1,
        offset: 0,
        channels: CHANNELS + 1,
    };
    let c = Case::draw(&mut r);
    assert_eq!(check(&c.conv(), &wide), None, "more than 8 channels");
}

#[test]
fn packed_block_len_matches_the_panel_layout() {
    // k rows of k * padded / 2 pairs of 16 bytes.
    assert_eq!(packed_block_len(3, 3), Some(3 * 3 * 2 * 16));
    assert_eq!(packed_block_len(3, 4), Some(3 * 3 * 2 * 16));
    assert_eq!(packed_block_len(1, 1), Some(16));
    assert_eq!(packed_block_len(usize::MAX, 2), None);
}

/// Against the definition over random shapes, layouts, borders (every pixel of the small
/// images is near one), odd channel counts and partial blocks; the bytes around each
/// output are checked untouched.
#[cfg(all(target_arch = "riscv64", regolith_rvv))]
#[test]
fn conv_block_equals_the_definition() {
    let mut r = Lcg(0x5eed);
    for case_no in 0..600 {
        let case = Case::draw(&mut r);
        let n = case.out_len();
        let fill = (case_no % 251) as i8;
        let mut want = [fill; 2000];
        let mut got = [fill; 2000];
        case.reference(&mut want[..n]);
        assert_eq!(
            conv_block(&case.conv(), &case.rq, case.output(&mut got[..n])),
            Some(())
        );
        assert_eq!(
            got[..],
            want[..],
            "case {case_no}: {}x{} k {} c {}",
            case.height,
            case.width,
            case.k,
            case.channels
        );
    }
}
