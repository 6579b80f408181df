//! `run_bag`: read a camera bag, pair RGB and depth, hand each pair to the caller's frame
//! function (the pipeline) and write its grids and overlays to an output bag.

use crate::error::{BagError, BagErrorKind};
use crate::image::{depth_mm, rgb8_image, rgb_pixels, ImageError};
use crate::messages::builtin_interfaces::Time;
use crate::messages::geometry_msgs::{Point, Pose, Quaternion};
use crate::messages::nav_msgs::{MapMetaData, OccupancyGrid};
use crate::messages::sensor_msgs::{CameraInfo, Image};
use crate::messages::std_msgs::Header;
use crate::messages::tf2_msgs::TFMessage;
use crate::qos::Durability;
use crate::read::InputBag;
use crate::sync::pair_frames;
use crate::tf::{TfBuffer, BASE_LINK};
use crate::write::write_bag_atomic;
use regolith_io::pose::HostCamera;
use std::path::Path;

/// Where to read and what to pair.
#[derive(Clone, Debug)]
pub struct BagOptions {
    pub rgb_topic: String,
    pub depth_topic: String,
    pub camera_info_topic: String,
    pub tf_topic: String,
    pub tf_static_topic: String,
    /// Largest RGB-depth stamp difference of a pair, nanoseconds.
    pub slop_ns: u64,
    /// Largest input bag read, bytes.
    pub max_bag_bytes: u64,
    /// A fixed frame (e.g. `odom`) to give each frame's `base_link` pose in, from tf;
    /// [`PairedFrame::world_pose`] is `None` without it.
    pub world_frame: Option<String>,
}

impl Default for BagOptions {
    fn default() -> Self {
        BagOptions {
            rgb_topic: "/camera/color/image_raw".to_string(),
            depth_topic: "/camera/depth/image_raw".to_string(),
            camera_info_topic: "/camera/color/camera_info".to_string(),
            tf_topic: "/tf".to_string(),
            tf_static_topic: "/tf_static".to_string(),
            slop_ns: 20_000_000,
            max_bag_bytes: 4 << 30,
            world_frame: None,
        }
    }
}

/// One RGB-D pair, decoded, with its camera.
#[derive(Clone, Debug)]
pub struct PairedFrame {
    /// Position among the written frames, from 0.
    pub index: usize,
    /// The RGB header (its stamp and optical frame).
    pub header: Header,
    /// Stamp of the depth partner.
    pub depth_stamp: Time,
    /// Receive time of the RGB message, nanoseconds (the output's log time).
    pub log_time: u64,
    /// `H x W x 3`.
    pub rgb: Vec<u8>,
    /// `H x W` millimetres, 0 = invalid.
    pub depth_mm: Vec<u16>,
    /// Intrinsics from CameraInfo K, size from CameraInfo, pose from tf.
    pub camera: HostCamera,
    /// `base_link` in [`BagOptions::world_frame`] at the RGB stamp, from tf: `(x m, y m,
    /// heading deg)`, the heading of `base_link`'s +x projected on the frame's xy plane.
    pub world_pose: Option<(f64, f64, f64)>,
}

/// The grid layers a frame function returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Layer {
    Hybrid,
    Semantic,
    Roughness,
    Appearance,
    Geometry,
}

impl Layer {
    pub const ALL: [Layer; 5] = [
        Layer::Hybrid,
        Layer::Semantic,
        Layer::Roughness,
        Layer::Appearance,
        Layer::Geometry,
    ];

    /// Short name: `hybrid`, `semantic`, ...
    pub fn name(self) -> &'static str {
        match self {
            Layer::Hybrid => "hybrid",
            Layer::Semantic => "semantic",
            Layer::Roughness => "roughness",
            Layer::Appearance => "appearance",
            Layer::Geometry => "geometry",
        }
    }

    /// Output topic, `/regolith/<name>_grid`.
    pub fn topic(self) -> String {
        format!("/regolith/{}_grid", self.name())
    }
}

/// Topic of the world map ([`FrameLayers::world`]).
pub const WORLD_MAP_TOPIC: &str = "/regolith/map";

/// Cost of unknown cells in the layers given to [`run_bag`] (the core's `Cost::UNKNOWN`).
pub const COST_UNKNOWN: u16 = 0xFFFF;
/// Q15 cost of 1.0.
pub const COST_ONE: u32 = 32768;

/// The OccupancyGrid value of a Q15 cost: `round(cost * 100)` with ties up, computed exactly
/// as `(q * 100 + 16384) / 32768`; unknown is -1; a cost above 1.0 (not produced by the core)
/// is written as 100.
pub fn occupancy_value(q15: u16) -> i8 {
    if q15 == COST_UNKNOWN {
        return -1;
    }
    let v = (u32::from(q15) * 100 + COST_ONE / 2) / COST_ONE;
    v.min(100) as i8
}

/// The robot-centric grid every layer of a frame shares.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridShape {
    pub cells_x: u32,
    pub cells_y: u32,
    pub resolution_m: f64,
}

impl GridShape {
    /// Corner of cell (0, 0) in `base_link`: the grid is centred on it.
    pub fn origin_m(&self) -> [f64; 2] {
        [
            -(self.cells_x as f64) * self.resolution_m / 2.0,
            -(self.cells_y as f64) * self.resolution_m / 2.0,
        ]
    }
}

/// An RGB picture to publish with the grids (e.g. the semantic overlay).
#[derive(Clone, Debug)]
pub struct Overlay {
    /// Topic suffix: written on `/regolith/<name>`.
    pub name: String,
    pub width: u32,
    pub height: u32,
    /// `H x W x 3`.
    pub rgb: Vec<u8>,
}

/// What the frame function gives back.
#[derive(Clone, Debug)]
pub struct FrameLayers {
    pub grid: GridShape,
    /// Q15 costs (`COST_UNKNOWN` = unknown), row-major, row along +y, column along +x.
    pub layers: Vec<(Layer, Vec<u16>)>,
    pub overlays: Vec<Overlay>,
    /// A world-fixed map to write on `/regolith/map` in [`BagOptions::world_frame`].
    pub world: Option<WorldGrid>,
}

/// A world-fixed cost map (e.g. the grids accumulated with the tf poses).
#[derive(Clone, Debug, PartialEq)]
pub struct WorldGrid {
    pub cells_x: u32,
    pub cells_y: u32,
    pub resolution_m: f64,
    /// Corner of cell (0, 0) in the world frame, metres.
    pub origin_m: [f64; 2],
    /// Q15 costs (`COST_UNKNOWN` = unknown), row-major, row along +y.
    pub costs: Vec<u16>,
}

/// The OccupancyGrid of a world map.
pub fn world_occupancy_grid(header: Header, g: &WorldGrid) -> OccupancyGrid {
    OccupancyGrid {
        header,
        info: MapMetaData {
            map_load_time: Time::default(),
            resolution: g.resolution_m as f32,
            width: g.cells_x,
            height: g.cells_y,
            origin: Pose {
                position: Point {
                    x: g.origin_m[0],
                    y: g.origin_m[1],
                    z: 0.0,
                },
                orientation: Quaternion::IDENTITY,
            },
        },
        data: g.costs.iter().map(|&c| occupancy_value(c)).collect(),
    }
}

/// `base_link`'s planar pose in `world_frame` from tf at `at_ns`: the chain `base_link ->
/// world_frame` maps `p_w = R p_b + t`, so the origin is `t` and `base_link`'s +x is R's first
/// column.
pub fn planar_pose(
    tf: &TfBuffer,
    world_frame: &str,
    at_ns: u64,
) -> Result<(f64, f64, f64), String> {
    let t = tf.lookup_to(BASE_LINK, world_frame, at_ns)?;
    let r = t.rotation;
    Ok((
        t.translation_m[0],
        t.translation_m[1],
        r[1][0].atan2(r[0][0]).to_degrees(),
    ))
}

/// What a run did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagReport {
    pub rgb_frames: usize,
    pub depth_frames: usize,
    pub pairs: usize,
    /// Topics written, in order.
    pub topics: Vec<String>,
}

/// A header stamp in nanoseconds (0 when it is negative or malformed).
pub fn stamp_ns(h: &Header) -> u64 {
    h.stamp.to_nanos().unwrap_or(0)
}

fn image_error(bag: &Path, topic: &str, i: usize, e: ImageError) -> BagError {
    let kind = match e {
        ImageError::UnknownEncoding { .. } => BagErrorKind::UnknownEncoding,
        ImageError::WrongSize(_) => BagErrorKind::WrongSize,
    };
    BagError::new(kind, format!("{}: {topic}, frame {i}: {e}", bag.display()))
}

/// The camera of a frame from a CameraInfo (K and size) and the tf chain to `base_link`; on
/// failure the kind (`NoCameraInfo` or `NoTransform`) and a sentence naming the bad value.
pub fn frame_camera(
    info: &CameraInfo,
    tf: &TfBuffer,
    frame: &Header,
) -> Result<HostCamera, (BagErrorKind, String)> {
    let k = info.k;
    let (fx, fy, cx, cy) = (k[0], k[4], k[2], k[5]);
    if ![fx, fy, cx, cy].iter().all(|v| v.is_finite()) || fx <= 0.0 || fy <= 0.0 {
        return Err((
            BagErrorKind::NoCameraInfo,
            format!("no usable camera_info: K has fx {fx}, fy {fy}, cx {cx}, cy {cy}"),
        ));
    }
    let pose = tf.lookup(&frame.frame_id, stamp_ns(frame)).map_err(|e| {
        (
            BagErrorKind::NoTransform,
            format!("no transform for camera frame '{}': {e}", frame.frame_id),
        )
    })?;
    Ok(HostCamera {
        width: info.width as usize,
        height: info.height as usize,
        fx,
        fy,
        cx,
        cy,
        camera_to_base_link: pose,
    })
}

/// [`frame_camera`] with the bag (and for camera_info, the topic) named in the error.
fn camera_of(
    bag: &Path,
    opts: &BagOptions,
    info: &CameraInfo,
    tf: &TfBuffer,
    frame: &Header,
) -> Result<HostCamera, BagError> {
    frame_camera(info, tf, frame).map_err(|(kind, msg)| {
        let line = match kind {
            BagErrorKind::NoCameraInfo => {
                format!("{}: {}: {msg}", bag.display(), opts.camera_info_topic)
            }
            _ => format!("{}: {msg}", bag.display()),
        };
        BagError::new(kind, line)
    })
}

/// The OccupancyGrid message of one layer.
pub fn occupancy_grid(header: Header, grid: &GridShape, costs: &[u16]) -> OccupancyGrid {
    let [ox, oy] = grid.origin_m();
    OccupancyGrid {
        header,
        info: MapMetaData {
            map_load_time: Time::default(),
            resolution: grid.resolution_m as f32,
            width: grid.cells_x,
            height: grid.cells_y,
            origin: Pose {
                position: Point {
                    x: ox,
                    y: oy,
                    z: 0.0,
                },
                orientation: Quaternion::IDENTITY,
            },
        },
        data: costs.iter().map(|&c| occupancy_value(c)).collect(),
    }
}

/// Reads `input`, pairs RGB and depth, calls `frame` on each pair in time order and writes
/// `output` (atomically) with one OccupancyGrid per returned layer on `/regolith/<layer>_grid`
/// (frame `base_link`, stamp of the RGB frame) and each overlay as an rgb8 Image on
/// `/regolith/<name>` (the camera's frame). Everything that can be checked before the first
/// frame (topics, types, encodings, camera_info, the first transform) is checked before the
/// output is started.
pub fn run_bag(
    input: &Path,
    output: &Path,
    opts: &BagOptions,
    frame: &mut dyn FnMut(&PairedFrame) -> Result<FrameLayers, String>,
) -> Result<BagReport, BagError> {
    let keep = [
        opts.rgb_topic.as_str(),
        opts.depth_topic.as_str(),
        opts.camera_info_topic.as_str(),
        opts.tf_topic.as_str(),
        opts.tf_static_topic.as_str(),
    ];
    let bag = InputBag::open(input, opts.max_bag_bytes, &keep)?;
    let rgb = bag.messages::<Image>(&opts.rgb_topic, "RGB images")?;
    let depth = bag.messages::<Image>(&opts.depth_topic, "depth images")?;
    let infos = bag.messages::<CameraInfo>(&opts.camera_info_topic, "camera_info")?;
    let mut tf = TfBuffer::default();
    for (topic, is_static) in [(&opts.tf_static_topic, true), (&opts.tf_topic, false)] {
        if !bag.has_topic(topic) {
            continue;
        }
        for (_, m) in bag.messages::<TFMessage>(topic, "transforms")? {
            for t in m.transforms {
                if is_static {
                    tf.add_static(t);
                } else {
                    tf.add_dynamic(t);
                }
            }
        }
    }
    if infos.is_empty() {
        return Err(BagError::new(
            BagErrorKind::NoCameraInfo,
            format!(
                "{}: no camera_info on {}",
                input.display(),
                opts.camera_info_topic
            ),
        ));
    }
    let rgb_stamps: Vec<u64> = rgb.iter().map(|(_, m)| stamp_ns(&m.header)).collect();
    let depth_stamps: Vec<u64> = depth.iter().map(|(_, m)| stamp_ns(&m.header)).collect();
    let pairs = pair_frames(&rgb_stamps, &depth_stamps, opts.slop_ns);
    if pairs.is_empty() {
        return Err(BagError::new(
            BagErrorKind::NoPairs,
            format!(
                "{}: no RGB frame on {} has a depth frame on {} within {} ms ({} RGB, {} depth)",
                input.display(),
                opts.rgb_topic,
                opts.depth_topic,
                opts.slop_ns as f64 / 1e6,
                rgb.len(),
                depth.len()
            ),
        ));
    }
    // The camera_info in force for an RGB message: the last one received at or before it,
    // else the first.
    let info_for = |log_time: u64| -> &CameraInfo {
        infos
            .iter()
            .rev()
            .find(|(t, _)| *t <= log_time)
            .map(|(_, i)| i)
            .unwrap_or(&infos[0].1)
    };
    let decode = |index: usize, rgb_i: usize, depth_i: usize| -> Result<PairedFrame, BagError> {
        let (log_time, rgb_msg) = &rgb[rgb_i];
        let (_, depth_msg) = &depth[depth_i];
        let rgb_px =
            rgb_pixels(rgb_msg).map_err(|e| image_error(input, &opts.rgb_topic, rgb_i, e))?;
        let depth_px =
            depth_mm(depth_msg).map_err(|e| image_error(input, &opts.depth_topic, depth_i, e))?;
        let info = info_for(*log_time);
        let sizes = [
            (rgb_msg.width, rgb_msg.height),
            (depth_msg.width, depth_msg.height),
            (info.width, info.height),
        ];
        if sizes[1] != sizes[0] || sizes[2] != sizes[0] {
            return Err(BagError::new(
                BagErrorKind::WrongSize,
                format!(
                    "{}: frame of the wrong size: RGB {} frame {rgb_i} is {}x{}, depth {} frame \
                     {depth_i} is {}x{}, camera_info {} says {}x{} (depth must be registered to \
                     the colour camera)",
                    input.display(),
                    opts.rgb_topic,
                    sizes[0].0,
                    sizes[0].1,
                    opts.depth_topic,
                    sizes[1].0,
                    sizes[1].1,
                    opts.camera_info_topic,
                    sizes[2].0,
                    sizes[2].1
                ),
            ));
        }
        let camera = camera_of(input, opts, info, &tf, &rgb_msg.header)?;
        let world_pose = match &opts.world_frame {
            Some(frame) => Some(planar_pose(&tf, frame, stamp_ns(&rgb_msg.header)).map_err(
                |e| {
                    BagError::new(
                        BagErrorKind::NoTransform,
                        format!(
                            "{}: pose in '{frame}' of frame {rgb_i}: {e}",
                            input.display()
                        ),
                    )
                },
            )?),
            None => None,
        };
        Ok(PairedFrame {
            index,
            header: rgb_msg.header.clone(),
            depth_stamp: depth_msg.header.stamp,
            log_time: *log_time,
            rgb: rgb_px,
            depth_mm: depth_px,
            camera,
            world_pose,
        })
    };
    // Checked before the output file is created.
    let first = decode(0, pairs[0].rgb, pairs[0].depth)?;
    let mut topics: Vec<String> = Vec::new();
    write_bag_atomic(output, |w| {
        let mut grid_channels = Vec::new();
        let mut overlay_channels: Vec<(String, crate::write::Channel<Image>)> = Vec::new();
        let mut map_channel: Option<crate::write::Channel<OccupancyGrid>> = None;
        let mut pending = Some(first);
        for (index, pair) in pairs.iter().enumerate() {
            let f = match pending.take() {
                Some(f) => f,
                None => decode(index, pair.rgb, pair.depth)?,
            };
            let layers = frame(&f).map_err(|e| {
                BagError::new(
                    BagErrorKind::Process,
                    format!(
                        "{}: frame {index} (stamp {}.{:09}): {e}",
                        input.display(),
                        f.header.stamp.sec,
                        f.header.stamp.nanosec
                    ),
                )
            })?;
            let cells = layers.grid.cells_x as usize * layers.grid.cells_y as usize;
            let grid_header = Header {
                stamp: f.header.stamp,
                frame_id: BASE_LINK.to_string(),
            };
            for (layer, costs) in &layers.layers {
                if costs.len() != cells {
                    return Err(BagError::new(
                        BagErrorKind::Process,
                        format!(
                            "frame {index}: {} layer has {} cells, grid has {cells}",
                            layer.name(),
                            costs.len()
                        ),
                    ));
                }
                let ch = match grid_channels.iter().find(|(l, _)| l == layer) {
                    Some((_, ch)) => *ch,
                    None => {
                        let ch =
                            w.add_topic::<OccupancyGrid>(&layer.topic(), Durability::Volatile)?;
                        grid_channels.push((*layer, ch));
                        topics.push(layer.topic());
                        ch
                    }
                };
                w.write(
                    ch,
                    f.log_time,
                    &occupancy_grid(grid_header.clone(), &layers.grid, costs),
                )?;
            }
            if let Some(g) = &layers.world {
                let frame_id = opts.world_frame.clone().unwrap_or_default();
                let ch = match map_channel {
                    Some(ch) => ch,
                    None => {
                        let ch =
                            w.add_topic::<OccupancyGrid>(WORLD_MAP_TOPIC, Durability::Volatile)?;
                        map_channel = Some(ch);
                        topics.push(WORLD_MAP_TOPIC.to_string());
                        ch
                    }
                };
                if g.costs.len() != g.cells_x as usize * g.cells_y as usize {
                    return Err(BagError::new(
                        BagErrorKind::Process,
                        format!(
                            "frame {index}: world map has {} cells for {}x{}",
                            g.costs.len(),
                            g.cells_x,
                            g.cells_y
                        ),
                    ));
                }
                let header = Header {
                    stamp: f.header.stamp,
                    frame_id,
                };
                w.write(ch, f.log_time, &world_occupancy_grid(header, g))?;
            }
            for o in layers.overlays {
                let topic = format!("/regolith/{}", o.name);
                let ch = match overlay_channels.iter().find(|(t, _)| *t == topic) {
                    Some((_, ch)) => *ch,
                    None => {
                        let ch = w.add_topic::<Image>(&topic, Durability::Volatile)?;
                        overlay_channels.push((topic.clone(), ch));
                        topics.push(topic.clone());
                        ch
                    }
                };
                if o.rgb.len() != o.width as usize * o.height as usize * 3 {
                    return Err(BagError::new(
                        BagErrorKind::Process,
                        format!(
                            "frame {index}: overlay {} has {} bytes for {}x{}",
                            o.name,
                            o.rgb.len(),
                            o.width,
                            o.height
                        ),
                    ));
                }
                w.write(
                    ch,
                    f.log_time,
                    &rgb8_image(f.header.clone(), o.width, o.height, o.rgb),
                )?;
            }
        }
        Ok(())
    })?;
    Ok(BagReport {
        rgb_frames: rgb.len(),
        depth_frames: depth.len(),
        pairs: pairs.len(),
        topics,
    })
}
