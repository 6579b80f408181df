//! `regolith sim-bag`: a simulated traverse recorded as a rosbag2 (MCAP) camera bag, the input
//! `regolith bag` takes (the paper recorded its Unity runs to a bag the same way).
//!
//! One world (regolith-sim, the dataset scene of `--seed`), the rover driving straight ahead
//! at 0.1 m per frame with a slow yaw, frames at 10 Hz. Per frame: `rgb8` Image on
//! `/camera/color/image_raw`, `16UC1` depth (mm, registered to the colour camera) on
//! `/camera/depth/image_raw` stamped 3 ms later, CameraInfo (plumb_bob, no distortion) on
//! `/camera/color/camera_info`, and `odom -> base_link` on `/tf`; once, at the start,
//! `base_link -> camera_color_optical_frame` on `/tf_static`. Messages are logged 5 ms after
//! their stamp, in log-time order.

use regolith_bag::image::{depth16_image, rgb8_image};
use regolith_bag::messages::builtin_interfaces::Time;
use regolith_bag::messages::sensor_msgs::{CameraInfo, Image};
use regolith_bag::messages::std_msgs::Header;
use regolith_bag::messages::tf2_msgs::TFMessage;
use regolith_bag::qos::Durability;
use regolith_bag::tf::{transform_stamped, BASE_LINK};
use regolith_bag::write::{write_bag_atomic, BagWriter, Channel};
use regolith_bag::{BagError, BagErrorKind, BagOptions};
use regolith_sim::traverse::{render_pose, traverse_world, TraverseFrame, TraverseOptions};
use std::io::{Seek, Write};
use std::path::PathBuf;

/// Optical frame of the simulated camera.
pub const CAMERA_FRAME: &str = "camera_color_optical_frame";
/// The world frame of a recording (`odom -> base_link` on `/tf`).
pub const ODOM: &str = "odom";
/// First stamp of a recording, nanoseconds (2023-11-14).
pub const START_NS: u64 = 1_700_000_000_000_000_000;
const FRAME_PERIOD_NS: u64 = 100_000_000;
const DEPTH_DELAY_NS: u64 = 3_000_000;
const RECEIVE_DELAY_NS: u64 = 5_000_000;
/// Most frames one recording holds.
pub const MAX_FRAMES: u64 = 1000;

#[derive(clap::Args)]
pub struct SimBagArgs {
    /// Output bag (a single .mcap file, written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Frames to record, 1..=1000.
    #[arg(long, default_value_t = 10,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=MAX_FRAMES))]
    pub frames: usize,
    /// Scene seed (the world of the dataset scene with this seed).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Render resolution, square, a multiple of --working-size (factor 1..=16).
    #[arg(long, default_value_t = 1024,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(16..=4096))]
    pub render_size: usize,
    /// Image resolution written to the bag, square.
    #[arg(long, default_value_t = 256,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(16..=4096))]
    pub working_size: usize,
}

/// Where a recording writes the camera mounting `base_link -> camera`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mount {
    /// Fixed: on `/tf_static`, written with the `first` frame.
    Static { first: bool },
    /// Moving (a pan-tilt mast): on `/tf` with every frame.
    PerFrame,
}

/// The camera topics of a simulated recording (the input `regolith bag` takes).
#[derive(Clone, Copy)]
pub struct CameraChannels {
    rgb: Channel<Image>,
    depth: Channel<Image>,
    info: Channel<CameraInfo>,
    tf: Channel<TFMessage>,
    tf_static: Channel<TFMessage>,
}

impl CameraChannels {
    /// Adds the topics of [`BagOptions::default`] to `w`.
    pub fn add<W: Write + Seek>(w: &mut BagWriter<W>) -> Result<CameraChannels, BagError> {
        let topics = BagOptions::default();
        Ok(CameraChannels {
            rgb: w.add_topic::<Image>(&topics.rgb_topic, Durability::Volatile)?,
            depth: w.add_topic::<Image>(&topics.depth_topic, Durability::Volatile)?,
            info: w.add_topic::<CameraInfo>(&topics.camera_info_topic, Durability::Volatile)?,
            tf: w.add_topic::<TFMessage>(&topics.tf_topic, Durability::Volatile)?,
            tf_static: w
                .add_topic::<TFMessage>(&topics.tf_static_topic, Durability::TransientLocal)?,
        })
    }

    /// Writes one frame stamped `stamp_ns`: `odom -> base_link`, camera_info, RGB, and the
    /// depth 3 ms later. The camera mounting `base_link -> camera`: with
    /// [`Mount::Static`], once on `/tf_static` before the first frame; with
    /// [`Mount::PerFrame`], on `/tf` with every frame (in the same message as `odom ->
    /// base_link`), for a camera that moves on its mast.
    pub fn write_frame<W: Write + Seek>(
        &self,
        w: &mut BagWriter<W>,
        stamp_ns: u64,
        mount: Mount,
        f: &TraverseFrame,
    ) -> Result<(), BagError> {
        let err = |e: String| BagError::new(BagErrorKind::Process, e);
        let stamp = time(stamp_ns).map_err(err)?;
        let depth_stamp = time(stamp_ns + DEPTH_DELAY_NS).map_err(err)?;
        let cam = f.frame.camera.camera;
        let camera = transform_stamped(BASE_LINK, CAMERA_FRAME, stamp, &f.camera_to_base_link);
        if mount == (Mount::Static { first: true }) {
            w.write(
                self.tf_static,
                stamp_ns,
                &TFMessage {
                    transforms: vec![camera.clone()],
                },
            )?;
        }
        let odom = transform_stamped(ODOM, BASE_LINK, stamp, &f.base_link_to_world);
        let transforms = match mount {
            Mount::Static { .. } => vec![odom],
            Mount::PerFrame => vec![odom, camera],
        };
        let header = Header {
            stamp,
            frame_id: CAMERA_FRAME.to_string(),
        };
        let (wd, ht) = (f.frame.width as u32, f.frame.height as u32);
        let info = CameraInfo {
            header: header.clone(),
            height: ht,
            width: wd,
            distortion_model: "plumb_bob".to_string(),
            d: vec![0.0; 5],
            k: [cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                cam.fx, 0.0, cam.cx, 0.0, 0.0, cam.fy, cam.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
            binning_x: 0,
            binning_y: 0,
            roi: Default::default(),
        };
        let log = stamp_ns + RECEIVE_DELAY_NS;
        w.write(self.tf, log, &TFMessage { transforms })?;
        w.write(self.info, log, &info)?;
        w.write(
            self.rgb,
            log,
            &rgb8_image(header.clone(), wd, ht, f.frame.rgb.clone()),
        )?;
        let depth_header = Header {
            stamp: depth_stamp,
            frame_id: CAMERA_FRAME.to_string(),
        };
        w.write(
            self.depth,
            log + DEPTH_DELAY_NS,
            &depth16_image(depth_header, wd, ht, &f.frame.depth_mm),
        )
    }
}

pub fn time(ns: u64) -> Result<Time, String> {
    Time::from_nanos(ns)
        .ok_or_else(|| format!("stamp {ns} ns does not fit builtin_interfaces/Time"))
}

pub fn sim_bag(args: SimBagArgs) -> Result<(), String> {
    let k = args.render_size / args.working_size.max(1);
    if k == 0 || k > 16 || k * args.working_size != args.render_size {
        return Err(format!(
            "--working-size {} must divide --render-size {} with a factor 1..=16",
            args.working_size, args.render_size
        ));
    }
    let options = TraverseOptions {
        render_size: args.render_size,
        working_size: args.working_size,
        ..TraverseOptions::default()
    };
    eprintln!("regolith: generating the world of seed {}", args.seed);
    let world = traverse_world(args.seed, &options);
    write_bag_atomic(&args.out, |w| {
        let ch = CameraChannels::add(w)?;
        for i in 0..args.frames {
            let pose = (-8.0 + 0.1 * i as f64, 0.0, 0.5 * i as f64);
            let f = render_pose(&world, i, pose, &options);
            let mount = Mount::Static { first: i == 0 };
            ch.write_frame(w, START_NS + i as u64 * FRAME_PERIOD_NS, mount, &f)?;
        }
        Ok(())
    })
    .map_err(|e| e.to_string())?;
    eprintln!(
        "regolith: wrote {} frames to {}",
        args.frames,
        args.out.display()
    );
    Ok(())
}
