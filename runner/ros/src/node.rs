//! The node: DDS subscriptions and publishers (ros2-client on RustDDS), the receive loop,
//! pairing, one frame function call per pair, five OccupancyGrids out.
//!
//! QoS (what ROS 2 users expect):
//! * images and camera_info: best effort, volatile, keep last `queue`: matches both the
//!   sensor-data profile (best effort) and reliable camera drivers;
//! * `/tf_static`: reliable, transient local, keep last 100 (tf2_ros' static listener), so a
//!   node started after the static broadcaster still gets the camera mount;
//! * `/tf`: reliable, volatile, keep last 100 (tf2_ros' listener);
//! * grids, and the world map on `/regolith/map` (`world_frame`): reliable, transient
//!   local, keep last 1 (like a map server): RViz's map display (reliable, transient local)
//!   and plain volatile subscribers both match;
//! * overlays (`overlays`): reliable, volatile, keep last 1: reliable and best-effort image
//!   viewers both match, and with keep last 1 a slow viewer costs a replaced sample, never a
//!   queue.
//!
//! Every queue is bounded: the DDS readers keep the last `queue` samples (a frame the node
//! was too busy to take is replaced there and shows up as a gap in the publisher's sequence
//! numbers, counted as dropped), the pairer holds `queue` per side, and tf keeps the newest
//! [`TF_KEEP`] dynamic links per child frame (so a moving rover's pose is looked up at each
//! frame's stamp). Under the readers, RustDDS's topic cache keeps up to 64 samples per topic
//! (its default resource limit; ros2-client 0.12's QosProfile cannot lower it), and each
//! writer cleans its history every 6 s whatever its keep-last depth, which bounds the node's
//! memory at about 64 images per image topic plus 6 s of what it published (measured:
//! README).

use crate::latency::Latency;
use crate::pairing::Pairer;
use regolith_bag::image::{depth_mm, rgb8_image, rgb_pixels};
use regolith_bag::messages::builtin_interfaces::Time;
use regolith_bag::messages::nav_msgs::OccupancyGrid;
use regolith_bag::messages::sensor_msgs::{CameraInfo, Image};
use regolith_bag::messages::std_msgs::Header;
use regolith_bag::messages::tf2_msgs::TFMessage;
use regolith_bag::tf::{TfBuffer, BASE_LINK};
use regolith_bag::{
    frame_camera, occupancy_grid, planar_pose, stamp_ns, world_occupancy_grid, FrameLayers, Layer,
    PairedFrame, WORLD_MAP_TOPIC,
};
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, ContextOptions, Gid, MessageTypeName, Name, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Largest ROS 2 domain id (ROS 2 maps 0..=232 to UDP ports on Linux).
pub const MAX_DOMAIN_ID: u16 = 232;
/// Publishers whose sequence numbers are tracked (a new one beyond this resets the table).
const MAX_TRACKED_PUBLISHERS: usize = 64;
/// How long the loop sleeps in `poll` before it looks at the stop flag again.
const POLL_TIMEOUT: Duration = Duration::from_millis(100);

/// What to subscribe to and how to pair.
#[derive(Clone, Debug)]
pub struct NodeConfig {
    pub rgb_topic: String,
    pub depth_topic: String,
    pub camera_info_topic: String,
    pub tf_topic: String,
    pub tf_static_topic: String,
    /// Largest RGB-depth stamp difference of a pair, nanoseconds.
    pub slop_ns: u64,
    /// Depth of every bounded queue (DDS reader caches, pairing queues).
    pub queue: usize,
    pub domain_id: u16,
    /// Also publish the semantic and roughness overlays (sensor_msgs/Image rgb8) that the
    /// frame function returns, on `/regolith/<name>` (names in [`OVERLAY_NAMES`]).
    pub overlays: bool,
    /// Fixed tf frame (e.g. `odom`) of the world map: each frame's `base_link` pose in it at
    /// the RGB stamp goes to the frame function ([`PairedFrame::world_pose`]), and the map it
    /// returns ([`FrameLayers::world`]) is published on `/regolith/map` in this frame.
    pub world_frame: Option<String>,
    /// A stats line through `log` this often while the counts change (None: only at exit).
    pub stats_every: Option<Duration>,
}

/// The overlays published with `overlays` (topic `/regolith/<name>`).
pub const OVERLAY_NAMES: [&str; 2] = ["semantic_overlay", "roughness_overlay"];

impl Default for NodeConfig {
    fn default() -> Self {
        NodeConfig {
            rgb_topic: "/camera/color/image_raw".to_string(),
            depth_topic: "/camera/depth/image_raw".to_string(),
            camera_info_topic: "/camera/color/camera_info".to_string(),
            tf_topic: "/tf".to_string(),
            tf_static_topic: "/tf_static".to_string(),
            slop_ns: 20_000_000,
            queue: 4,
            domain_id: 0,
            overlays: false,
            world_frame: None,
            stats_every: Some(Duration::from_secs(10)),
        }
    }
}

/// The domain from `ROS_DOMAIN_ID` (unset or empty: 0), as ROS 2 reads it.
pub fn domain_from_env(value: Option<&str>) -> Result<u16, String> {
    match value.map(str::trim) {
        None | Some("") => Ok(0),
        Some(s) => match s.parse::<u16>() {
            Ok(d) if d <= MAX_DOMAIN_ID => Ok(d),
            _ => Err(format!(
                "ROS_DOMAIN_ID '{s}' is not a domain id 0..={MAX_DOMAIN_ID}"
            )),
        },
    }
}

/// Counts of one run of the node.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeStats {
    pub rgb_received: u64,
    pub depth_received: u64,
    pub pairs: u64,
    /// Frames whose five grids were published.
    pub published: u64,
    /// Pairs refused with a log line (encoding, size, camera_info, transform, pipeline).
    pub bad_frames: u64,
    /// Image samples lost before the node took them (sequence-number gaps per publisher).
    pub dropped_in_dds: u64,
    /// Images dropped by the pairer (no partner in time, or its queue full).
    pub dropped_unpaired: u64,
    /// Images waiting in the pairer for a partner (now, or at exit).
    pub waiting: u64,
    /// Receive (the pair complete) -> last message of the frame published, per published
    /// frame.
    pub latency: Latency,
}

impl NodeStats {
    /// One summary line (its wording is parsed by runner/ros/tests/cyclone_check.py).
    pub fn line(&self) -> String {
        format!(
            "{} RGB, {} depth received; {} pairs, {} published, {} bad frames; dropped: {} in DDS \
             (sequence gaps), {} unpaired; {} waiting to pair; latency receive->publish mean \
             {:.1} ms, p95 {:.0} ms, max {:.1} ms",
            self.rgb_received,
            self.depth_received,
            self.pairs,
            self.published,
            self.bad_frames,
            self.dropped_in_dds,
            self.dropped_unpaired,
            self.waiting,
            self.latency.mean_ms(),
            self.latency.quantile_ms(0.95),
            self.latency.max_ms
        )
    }

    /// The counts without the latency figures (to see whether anything happened).
    fn counts(&self) -> [u64; 8] {
        [
            self.rgb_received,
            self.depth_received,
            self.pairs,
            self.published,
            self.bad_frames,
            self.dropped_in_dds,
            self.dropped_unpaired,
            self.waiting,
        ]
    }
}

/// Counts samples missing between consecutive sequence numbers of each publisher.
#[derive(Default)]
struct GapCounter {
    last: HashMap<Gid, i64>,
}

impl GapCounter {
    fn missing(&mut self, publisher: Gid, seq: i64) -> u64 {
        if self.last.len() >= MAX_TRACKED_PUBLISHERS && !self.last.contains_key(&publisher) {
            self.last.clear();
        }
        let gap = match self.last.get(&publisher) {
            Some(&prev) if seq > prev + 1 => (seq - prev - 1) as u64,
            _ => 0,
        };
        self.last.insert(publisher, seq);
        gap
    }
}

pub(crate) fn ros_name(topic: &str) -> Result<Name, String> {
    Name::parse(topic).map_err(|e| format!("topic '{topic}' is not a ROS 2 name: {e:?}"))
}

/// `pkg/msg/Type` (the message's TYPE_NAME) as ros2-client's type name.
pub(crate) fn type_name(full: &str) -> MessageTypeName {
    let pkg = full.split('/').next().unwrap_or_default();
    let ty = full.rsplit('/').next().unwrap_or_default();
    MessageTypeName::new(pkg, ty)
}

fn stamp_text(t: &Time) -> String {
    format!("{}.{:09}", t.sec, t.nanosec)
}

/// A publisher of `M` on `topic` with `qos`.
fn publisher<M: regolith_bag::messages::RosMessage>(
    node: &mut ros2_client::Node,
    topic: &str,
    qos: &QosProfile,
) -> Result<Publisher<M>, String> {
    let t = node
        .create_topic(&ros_name(topic)?, type_name(M::TYPE_NAME), qos)
        .map_err(|e| format!("{topic}: cannot create the topic: {e:?}"))?;
    node.create_publisher::<M>(&t, Some(qos.clone()))
        .map_err(|e| format!("{topic}: cannot publish: {e:?}"))
}

/// Dynamic tf links kept per child frame (tf2_ros' listener depth): a frame's world pose
/// is the last link at or before its stamp among these.
pub const TF_KEEP: usize = 100;

/// An image taken off a subscription, with when it was taken.
struct Received {
    image: Image,
    at: Instant,
}

/// The PairedFrame of a pair, or the line saying why not.
fn decode(
    cfg: &NodeConfig,
    index: usize,
    rgb: &Received,
    depth: &Received,
    info: Option<&CameraInfo>,
    tf: &TfBuffer,
) -> Result<PairedFrame, String> {
    let r = &rgb.image;
    let d = &depth.image;
    let rgb_px = rgb_pixels(r).map_err(|e| format!("{}: {e}", cfg.rgb_topic))?;
    let depth_px = depth_mm(d).map_err(|e| format!("{}: {e}", cfg.depth_topic))?;
    let Some(info) = info else {
        return Err(format!(
            "no camera_info received yet on {}",
            cfg.camera_info_topic
        ));
    };
    if (d.width, d.height) != (r.width, r.height)
        || (info.width, info.height) != (r.width, r.height)
    {
        return Err(format!(
            "frame of the wrong size: RGB {}x{}, depth {}x{}, camera_info {}x{} (depth must be \
             registered to the colour camera)",
            r.width, r.height, d.width, d.height, info.width, info.height
        ));
    }
    let camera = frame_camera(info, tf, &r.header).map_err(|(_, msg)| msg)?;
    // No transform to the world frame yet: the frame's grids are still published, it is
    // just not folded into the map (the caller says so).
    let world_pose = cfg
        .world_frame
        .as_deref()
        .and_then(|w| planar_pose(tf, w, stamp_ns(&r.header)).ok());
    Ok(PairedFrame {
        index,
        header: r.header.clone(),
        depth_stamp: d.header.stamp,
        log_time: 0,
        rgb: rgb_px,
        depth_mm: depth_px,
        camera,
        world_pose,
    })
}

/// Drains a subscription (mio registrations are edge-triggered), handing each sample on.
fn drain<M: 'static + serde::de::DeserializeOwned>(
    sub: &Subscription<M>,
    topic: &str,
    log: &mut dyn FnMut(&str),
    mut each: impl FnMut(M, &ros2_client::MessageInfo),
) {
    loop {
        match sub.take() {
            Ok(Some((m, info))) => each(m, &info),
            Ok(None) => break,
            Err(e) => log(&format!("{topic}: sample refused: {e}")),
        }
    }
}

/// Runs the node until `stop` is set: subscribes, pairs, calls `frame` on each pair and
/// publishes its layers on `/regolith/<layer>_grid`. A bad frame gets one line through `log`
/// and nothing is published for it; the node goes on. Returns the counts.
pub fn run_node(
    cfg: &NodeConfig,
    stop: &AtomicBool,
    frame: &mut dyn FnMut(&PairedFrame) -> Result<FrameLayers, String>,
    log: &mut dyn FnMut(&str),
) -> Result<NodeStats, String> {
    let ctx = Context::with_options(ContextOptions::new().domain_id(cfg.domain_id))
        .map_err(|e| format!("cannot join DDS domain {}: {e:?}", cfg.domain_id))?;
    let mut node = ctx
        .new_node(
            NodeName::new("/", "regolith_node").map_err(|e| format!("{e:?}"))?,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| format!("cannot create the node: {e:?}"))?;
    let depth = cfg.queue.max(1);
    let sensor_qos = QosProfile::subscription_default().history(History::KeepLast { depth });
    let tf_static_qos = QosProfile::subscription_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 100 });
    let tf_qos = QosProfile::subscription_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .history(History::KeepLast { depth: 100 });
    let grid_qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(50)))
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 });

    let subscribe = |topic: &str, ty: &str, qos: &QosProfile| -> Result<_, String> {
        let t = node
            .create_topic(&ros_name(topic)?, type_name(ty), qos)
            .map_err(|e| format!("{topic}: cannot create the topic: {e:?}"))?;
        Ok(t)
    };
    use regolith_bag::messages::RosMessage;
    let rgb_t = subscribe(&cfg.rgb_topic, Image::TYPE_NAME, &sensor_qos)?;
    let depth_t = subscribe(&cfg.depth_topic, Image::TYPE_NAME, &sensor_qos)?;
    let info_t = subscribe(&cfg.camera_info_topic, CameraInfo::TYPE_NAME, &sensor_qos)?;
    let tfs_t = subscribe(&cfg.tf_static_topic, TFMessage::TYPE_NAME, &tf_static_qos)?;
    let tf_t = subscribe(&cfg.tf_topic, TFMessage::TYPE_NAME, &tf_qos)?;
    let sub_err = |e| format!("cannot subscribe: {e:?}");
    let mut rgb_sub = node
        .create_subscription::<Image>(&rgb_t, Some(sensor_qos.clone()))
        .map_err(sub_err)?;
    let mut depth_sub = node
        .create_subscription::<Image>(&depth_t, Some(sensor_qos.clone()))
        .map_err(sub_err)?;
    let mut info_sub = node
        .create_subscription::<CameraInfo>(&info_t, Some(sensor_qos.clone()))
        .map_err(sub_err)?;
    let mut tfs_sub = node
        .create_subscription::<TFMessage>(&tfs_t, Some(tf_static_qos.clone()))
        .map_err(sub_err)?;
    let mut tf_sub = node
        .create_subscription::<TFMessage>(&tf_t, Some(tf_qos.clone()))
        .map_err(sub_err)?;
    let mut grid_pubs: Vec<(Layer, Publisher<OccupancyGrid>)> = Vec::new();
    for layer in Layer::ALL {
        let p = publisher::<OccupancyGrid>(&mut node, &layer.topic(), &grid_qos)?;
        grid_pubs.push((layer, p));
    }
    let map_pub = match &cfg.world_frame {
        Some(_) => Some(publisher::<OccupancyGrid>(
            &mut node,
            WORLD_MAP_TOPIC,
            &grid_qos,
        )?),
        None => None,
    };
    let overlay_qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(50)))
        .history(History::KeepLast { depth: 1 });
    let mut overlay_pubs: Vec<(&str, Publisher<Image>)> = Vec::new();
    for name in OVERLAY_NAMES.into_iter().filter(|_| cfg.overlays) {
        let p = publisher::<Image>(&mut node, &format!("/regolith/{name}"), &overlay_qos)?;
        overlay_pubs.push((name, p));
    }

    let mut poll = Poll::new().map_err(|e| format!("poll: {e}"))?;
    let reg = poll.registry();
    let reg_err = |e: std::io::Error| format!("poll register: {e}");
    reg.register(&mut rgb_sub, Token(0), Interest::READABLE)
        .map_err(reg_err)?;
    reg.register(&mut depth_sub, Token(1), Interest::READABLE)
        .map_err(reg_err)?;
    reg.register(&mut info_sub, Token(2), Interest::READABLE)
        .map_err(reg_err)?;
    reg.register(&mut tfs_sub, Token(3), Interest::READABLE)
        .map_err(reg_err)?;
    reg.register(&mut tf_sub, Token(4), Interest::READABLE)
        .map_err(reg_err)?;
    let mut events = Events::with_capacity(16);

    let mut stats = NodeStats::default();
    let mut pairer: Pairer<Received> = Pairer::new(cfg.queue, cfg.slop_ns);
    let mut gaps = GapCounter::default();
    let mut tf = TfBuffer::default();
    let mut info: Option<CameraInfo> = None;
    let mut unpaired_seen = 0u64;
    let mut pose_missing = false;
    let mut last_stats = (Instant::now(), stats.counts());
    while !stop.load(Ordering::Relaxed) {
        if let Err(e) = poll.poll(&mut events, Some(POLL_TIMEOUT)) {
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(format!("poll: {e}"));
            }
            continue;
        }
        // Every source is drained on any wake-up: cheap, and no edge is ever missed.
        drain(&tfs_sub, &cfg.tf_static_topic, log, |m, _| {
            for t in m.transforms {
                tf.add_static(t);
            }
        });
        drain(&tf_sub, &cfg.tf_topic, log, |m, _| {
            for t in m.transforms {
                tf.push_dynamic(t, TF_KEEP);
            }
        });
        drain(&info_sub, &cfg.camera_info_topic, log, |m, _| {
            info = Some(m)
        });
        drain(&rgb_sub, &cfg.rgb_topic, log, |m, mi| {
            stats.rgb_received += 1;
            stats.dropped_in_dds += gaps.missing(mi.publisher_gid(), mi.sequence_number());
            let s = stamp_ns(&m.header);
            pairer.push_rgb(
                s,
                Received {
                    image: m,
                    at: Instant::now(),
                },
            );
        });
        drain(&depth_sub, &cfg.depth_topic, log, |m, mi| {
            stats.depth_received += 1;
            stats.dropped_in_dds += gaps.missing(mi.publisher_gid(), mi.sequence_number());
            let s = stamp_ns(&m.header);
            pairer.push_depth(
                s,
                Received {
                    image: m,
                    at: Instant::now(),
                },
            );
        });
        while let Some((rgb, depth)) = pairer.next_pair() {
            let index = stats.pairs as usize;
            stats.pairs += 1;
            let received = rgb.at.max(depth.at);
            let stamp = stamp_text(&rgb.image.header.stamp);
            let layers = decode(cfg, index, &rgb, &depth, info.as_ref(), &tf).and_then(|f| {
                if let Some(w) = &cfg.world_frame {
                    // One line when the pose goes missing and one when it is back, not one
                    // per frame.
                    let missing = f.world_pose.is_none();
                    if missing != pose_missing {
                        pose_missing = missing;
                        log(&if missing {
                            format!(
                                "frame {index} (RGB stamp {stamp}): no base_link pose in '{w}' from tf: \
                                 not folded into the world map (until one arrives)"
                            )
                        } else {
                            format!("frame {index} (RGB stamp {stamp}): base_link pose in '{w}' found")
                        });
                    }
                }
                frame(&f).map_err(|e| format!("pipeline: {e}"))
            });
            let layers = match layers {
                Ok(l) => l,
                Err(e) => {
                    stats.bad_frames += 1;
                    log(&format!(
                        "frame {index} (RGB stamp {stamp}) skipped, nothing published: {e}"
                    ));
                    continue;
                }
            };
            let header = Header {
                stamp: rgb.image.header.stamp,
                frame_id: BASE_LINK.to_string(),
            };
            let mut ok = true;
            for (layer, costs) in &layers.layers {
                let Some((_, p)) = grid_pubs.iter().find(|(l, _)| l == layer) else {
                    continue;
                };
                let msg = occupancy_grid(header.clone(), &layers.grid, costs);
                if let Err(e) = p.publish(msg) {
                    ok = false;
                    log(&format!(
                        "frame {index} (RGB stamp {stamp}): {}: publish failed: {e:?}",
                        layer.topic()
                    ));
                }
            }
            let mut mapped = false;
            if let (Some(g), Some(p), Some(w)) = (&layers.world, &map_pub, &cfg.world_frame) {
                let h = Header {
                    stamp: rgb.image.header.stamp,
                    frame_id: w.clone(),
                };
                match p.publish(world_occupancy_grid(h, g)) {
                    Ok(()) => mapped = true,
                    Err(e) => {
                        ok = false;
                        log(&format!(
                            "frame {index} (RGB stamp {stamp}): {WORLD_MAP_TOPIC}: publish \
                             failed: {e:?}"
                        ));
                    }
                }
            }
            let mut overlays = 0;
            for o in layers.overlays {
                let Some((name, p)) = overlay_pubs.iter().find(|(n, _)| *n == o.name) else {
                    continue;
                };
                if o.rgb.len() != o.width as usize * o.height as usize * 3 {
                    ok = false;
                    log(&format!(
                        "frame {index} (RGB stamp {stamp}): overlay {name} has {} bytes for \
                         {}x{}",
                        o.rgb.len(),
                        o.width,
                        o.height
                    ));
                    continue;
                }
                // The RGB frame's header: the overlay is that picture, in its camera frame.
                match p.publish(rgb8_image(
                    rgb.image.header.clone(),
                    o.width,
                    o.height,
                    o.rgb,
                )) {
                    Ok(()) => overlays += 1,
                    Err(e) => {
                        ok = false;
                        log(&format!(
                            "frame {index} (RGB stamp {stamp}): /regolith/{name}: publish \
                             failed: {e:?}"
                        ));
                    }
                }
            }
            if ok {
                let ms = received.elapsed().as_secs_f64() * 1e3;
                stats.published += 1;
                stats.latency.record(ms);
                log(&format!(
                    "frame {index} (RGB stamp {stamp}): published {} grids{}{}, {ms:.1} ms \
                     after receipt",
                    layers.layers.len(),
                    if overlays > 0 {
                        format!(" and {overlays} overlays")
                    } else {
                        String::new()
                    },
                    if mapped { " and the world map" } else { "" }
                ));
            }
        }
        let unpaired = pairer.dropped_rgb + pairer.dropped_depth;
        if unpaired > unpaired_seen {
            log(&format!(
                "{} image(s) dropped without a partner within the slop (RGB {}, depth {} so far)",
                unpaired - unpaired_seen,
                pairer.dropped_rgb,
                pairer.dropped_depth
            ));
            unpaired_seen = unpaired;
        }
        stats.dropped_unpaired = unpaired;
        let (r, d) = pairer.queued();
        stats.waiting = (r + d) as u64;
        if let Some(every) = cfg.stats_every {
            if last_stats.0.elapsed() >= every {
                let counts = stats.counts();
                if counts != last_stats.1 {
                    log(&format!("stats: {}", stats.line()));
                }
                last_stats = (Instant::now(), counts);
            }
        }
    }
    // Readers and writers first, then the node, then the context: RustDDS then tells the
    // peers that this participant has left.
    drop((
        rgb_sub,
        depth_sub,
        info_sub,
        tfs_sub,
        tf_sub,
        grid_pubs,
        overlay_pubs,
    ));
    drop(node);
    drop(ctx);
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_id_like_ros2() {
        assert_eq!(domain_from_env(None), Ok(0));
        assert_eq!(domain_from_env(Some("")), Ok(0));
        assert_eq!(domain_from_env(Some("42")), Ok(42));
        assert_eq!(domain_from_env(Some("232")), Ok(232));
        assert!(domain_from_env(Some("233")).is_err());
        assert!(domain_from_env(Some("-1")).is_err());
        assert!(domain_from_env(Some("x")).is_err());
    }

    #[test]
    fn type_names_split_into_package_and_type() {
        assert_eq!(
            type_name("sensor_msgs/msg/Image").dds_msg_type(),
            "sensor_msgs::msg::dds_::Image_"
        );
        assert_eq!(
            type_name("nav_msgs/msg/OccupancyGrid").dds_msg_type(),
            "nav_msgs::msg::dds_::OccupancyGrid_"
        );
    }

    #[test]
    fn the_stats_line_has_the_wording_the_cyclone_check_parses() {
        let mut s = NodeStats {
            rgb_received: 7,
            depth_received: 6,
            pairs: 5,
            published: 4,
            bad_frames: 1,
            dropped_in_dds: 3,
            dropped_unpaired: 2,
            waiting: 1,
            ..NodeStats::default()
        };
        s.latency.record(100.25);
        s.latency.record(300.4);
        assert_eq!(
            s.line(),
            "7 RGB, 6 depth received; 5 pairs, 4 published, 1 bad frames; dropped: 3 in DDS \
             (sequence gaps), 2 unpaired; 1 waiting to pair; latency receive->publish mean \
             200.3 ms, p95 300 ms, max 300.4 ms"
        );
    }

    #[test]
    fn topic_names_are_checked() {
        assert!(ros_name("/camera/color/image_raw").is_ok());
        assert!(ros_name("/bad topic").is_err());
    }
}
