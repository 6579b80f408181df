# Parameters of `regolith ros` (node /regolith_node), `regolith bag` and `regolith run`,
# in the ROS 2 parameter-file layout: pass it with `--params regolith_node.yaml`.
# Every value here is the built-in default (runner/tests/params_file.rs checks that this
# file parses to exactly the core's constants). Leave out what you do not change.
# Nested maps and dotted names are the same key (`grid: {cells_x: 100}` = `grid.cells_x: 100`).
# A `/**` (all nodes) section applies first; this node's own section overrides it.
# Unknown keys, wrong types and out-of-range values are errors naming the key and line.
regolith_node:
  ros__parameters:
    slope_cost:
      t_soft_deg: 30.0     # Equation 1: slopes up to t_soft cost 0 (0 < t_soft < t)
      t_deg: 70.0          # Equation 1: slopes from t on cost 1 (t <= 90 degrees)
    normals:
      radius_px: 2         # normal window radius r, window (2r+1)^2 pixels, 1..=7 (adaptive: the largest)
      min_neighbours: 13   # fewest valid points for a normal, 3..=(2r+1)^2 at the smallest r (default: more than half)
      unit_depth_mm: 0     # adaptive window r = clamp(round(sqrt(z/Z1 * fx/1000)), min_radius_px, radius_px); 0 = fixed
      min_radius_px: 2     # smallest radius of the adaptive window, 1..=radius_px (unused when fixed)
    weights:
      semantic: 0.7        # w_S of c_A = w_S c_sem + (1 - w_S) c_rough, 0..=1 (rounded to Q15)
      appearance: 0.5      # w_A of c_H = w_A c_A + (1 - w_A) c_G, 0..=1 (rounded to Q15)
    one_sided: strict      # c_H of a cell only one side saw: strict (unknown) or use_known
    grid:                  # square or not, centred on base_link, frame_id base_link
      cells_x: 100         # cells along x (forward), 1..=65535, cells_x * cells_y <= 4194304
      cells_y: 100         # cells along y (left)
      resolution_m: 0.1    # cell side, metres, whole millimetres (0.001..=65.535)
      aggregation: mean    # per-cell rule: mean or max
    reduction:             # cost = 1 - r[class] * confidence; each r in 0..=1, four values
      semantic: [0.8, 0.7, 0.5, 0.0]     # Table 1: soil, bedrock, sand, big rock
      roughness: [0.85, 0.6, 0.4, 0.1]   # Table 2: LV0, LV1, LV2, LV3
    integrity_period: 1    # re-check the model blobs' CRC every this many frames, 1..=1000000
    class_veto:            # cells where >= share of the pixels are class at confidence >= confidence cost 1.0 in c_A and c_H
      class: sand          # soil, bedrock, sand, big_rock, or off (the paper's map); the measured default (README)
      confidence: 0.8      # least head confidence of a hit, (0, 1] (rounded to Q15)
      share: 0.5           # least share of a cell's pixels that are hits, (0, 1] (rounded to Q15)
    semantic_veto:         # cells whose c_sem reaches threshold cost at least floor in c_A and c_H
      threshold: 0.9       # (0, 1] or off (the paper's map); 0.9 keeps big rock (c_sem 1.0) forbidden, the measured default (README)
      floor: 1.0           # least cost of a vetoed cell, (0, 1]; 1.0 forbids it
    # The node's own (regolith ros; regolith bag uses the topics and slop_ms; flags override):
    rgb_topic: /camera/color/image_raw           # sensor_msgs/Image, rgb8 or bgr8
    depth_topic: /camera/depth/image_raw         # sensor_msgs/Image, 16UC1 mm or 32FC1 m
    camera_info_topic: /camera/color/camera_info # sensor_msgs/CameraInfo of the colour camera
    slop_ms: 20.0          # largest RGB-depth stamp difference of a pair, ms, 0..=10000
    queue: 4               # depth of every bounded queue (DDS reader caches, pairing), 1..=64
    world_map:             # regolith ros / bag: the hybrid grids folded in at base_link's pose from tf, on /regolith/map
      frame: ""            # fixed tf frame of the map, e.g. odom; "" = no world map
      size_m: 40.0         # square side, metres, (0, 409.6], at the grid's resolution
      hold_frames: 3       # clear views before a seen hazard (cost >= 0.9) is forgotten, 0..=255
      # origin: [-20.0, -20.0]  # lower-left corner in the frame, metres (unset: centred on the first pose)
