//! Tests for `regolith_runner::picture`: colour maps, layout, unknown cells, the colour bar.

use regolith_io::png_io::{read_rgb_png, RgbImage};
use regolith_runner::picture::{
    draw_marker, field_to_picture, format_tick, picture_layout, render_picture, text_width,
    Colormap, Field, PictureSpec, UNKNOWN_GREYS,
};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("regolith-io-picture-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A 100x100 cost grid: a ramp from 0 (left) to 1 (right), an unknown disc, out-of-range corners.
fn cost_grid() -> Vec<f32> {
    let mut v = vec![0f32; 100 * 100];
    for r in 0..100 {
        for c in 0..100 {
            let dx = c as f32 - 70.0;
            let dy = r as f32 - 30.0;
            v[r * 100 + c] = if dx * dx + dy * dy < 150.0 {
                f32::NAN
            } else {
                c as f32 / 99.0
            };
        }
    }
    v[0] = -5.0;
    v[99] = 7.0;
    v
}

fn spec<'a>(ticks: &'a [f32], notes: &'a [&'a str]) -> PictureSpec<'a> {
    PictureSpec {
        title: "Cost grid (sample frame)",
        units: "cost",
        min: 0.0,
        max: 1.0,
        colormap: Colormap::CostGreenRed,
        ticks,
        scale: 4,
        unknown_label: "unknown",
        flip_vertical: false,
        notes,
    }
}

#[test]
fn colormaps_ends_and_clamping() {
    assert_eq!(Colormap::Viridis.rgb(0.0), [68, 1, 84]);
    assert_eq!(Colormap::Viridis.rgb(1.0), [253, 231, 37]);
    assert_eq!(Colormap::Turbo.rgb(0.0), [48, 18, 59]);
    let g = Colormap::CostGreenRed.rgb(0.0);
    let y = Colormap::CostGreenRed.rgb(0.5);
    let r = Colormap::CostGreenRed.rgb(1.0);
    assert!(g[1] > g[0] && g[1] > g[2], "green at 0: {g:?}");
    assert!(
        y[0] > 200 && y[1] > 200 && y[2] < 100,
        "yellow at 0.5: {y:?}"
    );
    assert!(r[0] > 200 && r[1] < 60, "red at 1: {r:?}");
    for cm in [Colormap::Viridis, Colormap::Turbo, Colormap::CostGreenRed] {
        assert_eq!(cm.rgb(-3.0), cm.rgb(0.0));
        assert_eq!(cm.rgb(9.0), cm.rgb(1.0));
        // No colour map produces the unknown greys.
        for i in 0..=1000 {
            let c = cm.rgb(i as f32 / 1000.0);
            assert!(!(c[0] == c[1] && c[1] == c[2]), "{cm:?} is grey at {i}");
        }
    }
}

#[test]
fn tick_labels_are_compact() {
    assert_eq!(format_tick(0.0), "0");
    assert_eq!(format_tick(-0.0), "0");
    assert_eq!(format_tick(0.25), "0.25");
    assert_eq!(format_tick(30.0), "30");
    assert_eq!(format_tick(1.0), "1");
    assert_eq!(format_tick(-1.5), "-1.5");
    assert_eq!(format_tick(0.1), "0.1");
    assert_eq!(format_tick(1500.0), "1500");
}

#[test]
fn cost_grid_picture() {
    let values = cost_grid();
    let field = Field {
        width: 100,
        height: 100,
        values: &values,
    };
    let ticks = [0.0, 0.25, 0.5, 0.75, 1.0];
    let notes = [
        "forward is up; rover at the centre (+)",
        "1 cell = 0.1 m, 100 x 100 cells",
    ];
    let spec = spec(&ticks, &notes);
    let mut img = render_picture(&field, &spec);
    let lay = picture_layout(&field, &spec);
    assert_eq!((img.width, img.height), (lay.width, lay.height));
    assert_eq!(img.data.len(), img.width * img.height * 3);

    let (fx, fy, fw, fh) = lay.field;
    assert_eq!((fw, fh), (400, 400));
    assert!(img.width > fx + fw + 40 && img.height > fy + fh + 2 * 12);
    assert_eq!(field_to_picture(&field, &spec, 0.0, 0.0), (fx, fy));

    // Corners: white margin.
    assert_eq!(img.get(0, 0), [255, 255, 255]);
    assert_eq!(img.get(img.width - 1, img.height - 1), [255, 255, 255]);

    // Cell (c, r) occupies pixels fx + 4c .. fx + 4c + 3.
    let cell = |img: &RgbImage, c: usize, r: usize| img.get(fx + 4 * c + 1, fy + 4 * r + 1);
    let cm = Colormap::CostGreenRed;
    assert_eq!(cell(&img, 50, 80), cm.rgb(50.0 / 99.0));
    assert_eq!(cell(&img, 0, 0), cm.rgb(0.0), "below min clamps");
    assert_eq!(cell(&img, 99, 0), cm.rgb(1.0), "above max clamps");
    // Unknown cell: one of the two checker greys.
    let u = cell(&img, 70, 30);
    assert!(UNKNOWN_GREYS.contains(&u), "unknown cell is {u:?}");
    // Both greys appear inside the unknown disc.
    let mut seen = [false; 2];
    for dy in 0..16 {
        for dx in 0..16 {
            let p = img.get(fx + 4 * 66 + dx, fy + 4 * 26 + dy);
            for (k, g) in UNKNOWN_GREYS.iter().enumerate() {
                seen[k] |= p == *g;
            }
        }
    }
    assert_eq!(seen, [true, true]);

    // Colour bar: max at the top, min at the bottom.
    let (bx, by, bw, bh) = lay.colour_bar;
    assert_eq!(img.get(bx + bw / 2, by), cm.rgb(1.0));
    assert_eq!(img.get(bx + bw / 2, by + bh - 1), cm.rgb(0.0));
    // Tick mark for 0.5 right of the bar, dark.
    let ty = by + ((bh - 1) as f32 * 0.5).round() as usize;
    let t = img.get(bx + bw + 2, ty);
    assert!(t[0] < 60 && t[1] < 60 && t[2] < 60, "tick mark is {t:?}");

    // Unknown swatch shows the greys.
    let (sx, sy, _, _) = lay.unknown_swatch.unwrap();
    assert!(UNKNOWN_GREYS.contains(&img.get(sx + 1, sy + 1)));

    // Title text is drawn in dark ink somewhere in the top band.
    let dark_in_title = (0..fy).any(|y| (0..img.width).any(|x| img.get(x, y)[0] < 60));
    assert!(dark_in_title);
    assert!(img.width >= 32 + text_width(spec.title, 2));

    // Rover marker at the grid centre.
    let (mx, my) = field_to_picture(&field, &spec, 50.0, 50.0);
    assert_eq!((mx, my), (fx + 200, fy + 200));
    draw_marker(&mut img, mx, my, [0, 120, 255]);
    assert_eq!(img.get(mx, my), [0, 120, 255]);
    assert_eq!(img.get(mx + 5, my), [0, 120, 255]);
    assert_eq!(img.get(mx + 1, my + 1), [0, 0, 0]);

    let p = tmp("cost_grid.png");
    img.save_png(&p).unwrap();
    let back = read_rgb_png(&p).unwrap();
    assert_eq!(back, img);
    println!("picture written to {}", p.display());
}

#[test]
fn flip_vertical_puts_row_zero_at_the_bottom() {
    let values = vec![0.0, 0.0, 1.0, 1.0]; // row 0 = 0, row 1 = 1
    let field = Field {
        width: 2,
        height: 2,
        values: &values,
    };
    let mut s = spec(&[], &[]);
    s.scale = 10;
    s.colormap = Colormap::Viridis;
    s.flip_vertical = true;
    let img = render_picture(&field, &s);
    let (fx, fy, _, fh) = picture_layout(&field, &s).field;
    assert_eq!(img.get(fx + 5, fy + 2), Colormap::Viridis.rgb(1.0));
    assert_eq!(img.get(fx + 5, fy + fh - 2), Colormap::Viridis.rgb(0.0));
    assert_eq!(field_to_picture(&field, &s, 0.0, 0.0), (fx, fy + fh));
    s.flip_vertical = false;
    let img = render_picture(&field, &s);
    assert_eq!(img.get(fx + 5, fy + 2), Colormap::Viridis.rgb(0.0));
}

#[test]
fn slope_map_picture_with_empty_optional_parts() {
    // A small field, no title/units/unknown/notes: still a valid picture with a bar.
    let values: Vec<f32> = (0..30 * 20).map(|i| (i % 30) as f32).collect();
    let field = Field {
        width: 30,
        height: 20,
        values: &values,
    };
    let s = PictureSpec {
        title: "",
        units: "",
        min: 0.0,
        max: 30.0,
        colormap: Colormap::Turbo,
        ticks: &[0.0, 10.0, 20.0, 30.0, 45.0],
        scale: 0,
        unknown_label: "",
        flip_vertical: false,
        notes: &[],
    };
    let img = render_picture(&field, &s);
    let lay = picture_layout(&field, &s);
    assert_eq!(lay.field, (16, 16, 30, 20));
    assert!(lay.unknown_swatch.is_none());
    assert!(lay.colour_bar.3 >= 128, "bar has a readable minimum height");
    assert_eq!((img.width, img.height), (lay.width, lay.height));

    // A nicer slope map for looking at.
    let mut v = vec![0f32; 120 * 90];
    for r in 0..90 {
        for c in 0..120 {
            let x = c as f32 / 119.0;
            let y = r as f32 / 89.0;
            v[r * 120 + c] = if r > 75 && c < 20 {
                f32::NAN
            } else {
                35.0 * (x * x + 0.5 * y) / 1.5 + 3.0 * (c as f32 * 0.3).sin()
            };
        }
    }
    let field = Field {
        width: 120,
        height: 90,
        values: &v,
    };
    let s = PictureSpec {
        title: "Slope map",
        units: "deg \u{b0}",
        min: 0.0,
        max: 30.0,
        colormap: Colormap::Viridis,
        ticks: &[0.0, 7.5, 15.0, 22.5, 30.0],
        scale: 3,
        unknown_label: "no data",
        flip_vertical: true,
        notes: &["forward is up", "values above 30 deg shown as 30"],
    };
    render_picture(&field, &s)
        .save_png(&tmp("slope_map.png"))
        .unwrap();
}
