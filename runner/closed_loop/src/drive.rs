//! One closed-loop traverse. Per step: perceive at the current pose (the caller's closure:
//! render and run the pipeline, or anything giving a robot-centric grid), fold the grid
//! into the world map, rebuild the traversal field, plan from the rover's cell to the goal
//! and drive [`LoopConfig::step_m`] along the plan. Ground truth counts every entry into a
//! hazard along the driven line (sampled every 2 cm).
//!
//! The rover's own cell is always planned from, even when the map marks it blocked (it is
//! there already; if that was a hazard, the entry was counted when it drove in). The run
//! ends when the rover is within `goal_tolerance_m` of the goal, when the planner finds no
//! path (or its open list fills), or after the step budget.

use crate::nearest_view::NearestView;
use crate::scenario::Scenario;
use crate::truth::{truth_costs, Hazard, Truth};
use regolith_core::angle::Angle;
use regolith_core::cost::Cost;
use regolith_core::global_map::{GlobalMap, GlobalMapConfig, Pose2};
use regolith_core::grid::GridConfig;
use regolith_core::planner::astar::{plan, OpenList};
use regolith_core::planner::traversal::build_field;
use regolith_core::planner::{PlanError, PlannerConfig, BLOCKED};
use std::sync::Mutex;
use std::time::Instant;

/// Open-list capacity of the host runs (24 MiB): enough for a full search of the default
/// 400 x 400 map; a flight build sizes it for its own map.
pub const OPEN_CAPACITY: usize = 1 << 20;

/// The one open list, in a static: constant-initialised, so it never passes through a
/// stack (a `Box::new` of it would build 24 MiB on the stack first in a debug build).
static OPEN: Mutex<OpenList<OPEN_CAPACITY>> = Mutex::new(OpenList::new());

/// Most turns in place in a row ([`LoopConfig::turn_look_deg`]): a look that shows a hazard
/// can turn the plan again, and a quarter turn each way covers the sides.
pub const MAX_LOOKS: u8 = 3;

/// Path cells nearer the rover than this do not call for a near-field look
/// ([`LoopConfig::near_look`]), metres: they lie under its body (0.3 m half-width), where no
/// mast view reaches.
pub const NEAR_LOOK_MIN_M: f64 = 0.3;

/// Where a near-field look points ([`LoopConfig::near_look_aim`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NearAim {
    /// Toward the end of the step.
    StepEnd,
    /// Toward the centroid of the step's never-seen cells (beyond [`NEAR_LOOK_MIN_M`]): on
    /// a step that bends, the ground it has not seen, which the step's end may lie outside
    /// the image of (45 deg wide).
    Unseen,
}

/// Most near-field looks in one step ([`LoopConfig::near_looks_per_step`]).
pub const MAX_NEAR_LOOKS: u8 = 4;

/// A further near-field look in the same step must face at least this far, degrees, from
/// every look before it (the image is 45 deg wide: a closer one sees mostly the same ground).
pub const NEAR_LOOK_APART_DEG: f64 = 20.0;

/// Which frame the perception is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Look {
    /// The mast camera at its travel tilt, facing the rover's heading.
    Mast,
    /// The near-field look ([`LoopConfig::near_look`]): the mast panned to the pose's yaw
    /// and tilted down to see the ground just ahead of the wheels.
    Near,
}

/// Parameters of a traverse.
#[derive(Debug, Clone, Copy)]
pub struct LoopConfig {
    /// Distance driven per step, metres.
    pub step_m: f64,
    /// The goal counts as reached within this distance, metres.
    pub goal_tolerance_m: f64,
    /// Step budget: this many times the straight distance in steps, plus 10.
    pub budget_factor: f64,
    /// Goal approach: while the goal cell is mapped blocked, the rover drives toward the
    /// open cell nearest the goal within this distance of it (re-imaging the goal on the
    /// way, so a hazard mapped there by mistake can clear); the run ends `GoalBlocked` only
    /// when no such cell is left or the rover stands on it. 0: end at once.
    pub goal_approach_m: f64,
    /// Look before a turn: when the plan leaves the rover's heading by more than this many
    /// degrees, the step turns the rover in place to face it (the next frame sees where it
    /// will drive) instead of driving; at most [`MAX_LOOKS`] such steps in a row (then it
    /// drives: no dithering between two directions). 180 or more: never.
    pub turn_look_deg: f64,
    /// Near-field look: when the step about to be driven crosses a map cell never seen
    /// (beyond [`NEAR_LOOK_MIN_M`] of the rover, within the step), the mast pans toward the
    /// step ([`LoopConfig::near_look_aim`]) and tilts down for one more frame
    /// ([`Look::Near`]), folded into the map like any other, and the step replans before it
    /// drives; at most [`LoopConfig::near_looks_per_step`] per step. It is how a rover with
    /// one mast camera sees the ground just ahead of its wheels at the start
    /// and after a turn, which the travel tilt's image starts beyond. Off in
    /// [`LoopConfig::for_bounds`] (a perception without a near view ignores it); `regolith sim`
    /// turns it on by default (`--near-look 60`, the measured default).
    pub near_look: bool,
    /// How a near-field look's grid is folded: `false`, by the map's update rule like any
    /// view (the newest wins); `true`, as a second opinion that only raises cells
    /// ([`GlobalMap::raise`]: it adds hazards and fills never-seen cells, never lowers a
    /// cost the travel view left). `regolith sim --near-look-fold update|raise`.
    pub near_look_raises: bool,
    /// Where the near-field look points. `regolith sim --near-look-aim end|unseen`.
    pub near_look_aim: NearAim,
    /// Near-field looks per step, at most (1..=[`MAX_NEAR_LOOKS`]): after a look the step is
    /// replanned, and when the new step still crosses never-seen ground in a direction no
    /// look of this step faced (by [`NEAR_LOOK_APART_DEG`]), the mast looks again. A plan
    /// that bends around what one look showed can run through ground beside it that nothing
    /// has seen. `regolith sim --near-looks N`.
    pub near_looks_per_step: u8,
    /// Near-field look on ground seen only from far: with `Some(r)`, a step cell (beyond
    /// [`NEAR_LOOK_MIN_M`]) that no view has seen from within `r` metres ([`NearestView`])
    /// calls for a near look as a never-seen one does (the heads are coarse far away, and
    /// the rover is about to drive there). `None`: only never-seen cells. `regolith sim
    /// --near-look-recheck M`.
    pub near_look_recheck_m: Option<f64>,
    /// The robot-centric grid the perception returns.
    pub grid: GridConfig,
    /// World map (its hold rule and lethal threshold).
    pub map: GlobalMapConfig,
    /// Planner.
    pub planner: PlannerConfig,
}

impl LoopConfig {
    /// 1 m steps, 0.5 m tolerance, budget 3x, goal approach 2 m, no look before turns (it
    /// gained nothing in the measurement: the ground within 1.65 m stays unseen after a
    /// turn in place), the default local grid, a map covering
    /// `bounds` at 0.1 m, hazards held for 3 clear views, lethal 0.9, k = 10, unknown 0.5,
    /// inflation 0.3 m (the rover's half-width at 0.1 m cells: 3 cells).
    pub fn for_bounds(bounds: (f64, f64, f64, f64)) -> LoopConfig {
        let (x0, x1, y0, y1) = bounds;
        let res_mm = 100u16;
        let cells = |a: f64, b: f64| (((b - a) * 1000.0) / res_mm as f64).ceil() as u16;
        let planner = PlannerConfig {
            inflation_cells: 3,
            ..PlannerConfig::DEFAULT
        };
        LoopConfig {
            step_m: 1.0,
            goal_tolerance_m: 0.5,
            budget_factor: 3.0,
            goal_approach_m: 2.0,
            turn_look_deg: 180.0,
            near_look: false,
            near_look_raises: false,
            near_look_aim: NearAim::StepEnd,
            near_looks_per_step: 1,
            near_look_recheck_m: None,
            grid: GridConfig::DEFAULT,
            map: GlobalMapConfig {
                cells_x: cells(x0, x1),
                cells_y: cells(y0, y1),
                resolution_mm: res_mm,
                origin_x_mm: (x0 * 1000.0).floor() as i64,
                origin_y_mm: (y0 * 1000.0).floor() as i64,
                lethal: planner.lethal,
                hold_frames: 3,
            },
            planner,
        }
    }
}

/// How a traverse ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    /// Within tolerance of the goal.
    Goal,
    /// The planner found every route blocked.
    NoPath,
    /// The goal cell itself was mapped as blocked.
    GoalBlocked,
    /// The open list filled.
    OpenListFull,
    /// Step budget spent.
    Budget,
}

impl EndReason {
    /// Its name in reports.
    pub fn name(self) -> &'static str {
        match self {
            EndReason::Goal => "goal",
            EndReason::NoPath => "no_path",
            EndReason::GoalBlocked => "goal_blocked",
            EndReason::OpenListFull => "open_list_full",
            EndReason::Budget => "budget",
        }
    }
}

/// The map and plan after one step (for the paper's Fig. 4 sequence).
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Step number (1 = after the first frame).
    pub step: usize,
    /// The world map then.
    pub map: Vec<Cost>,
    /// The plan made then (cells).
    pub plan: Vec<u32>,
    /// The driven path so far.
    pub driven: Vec<(f64, f64)>,
}

/// One entry into a hazard, with what the rover's map said there when it drove in: the
/// diagnosis of a failure (never seen, seen as cheap, or mapped as a hazard and cut through).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    /// Step whose drive entered.
    pub step: usize,
    /// Where, metres.
    pub at: (f64, f64),
    /// What was entered.
    pub hazard: Hazard,
    /// The world map's cost of that cell after the step's update ([`Cost::UNKNOWN`] if never
    /// seen); `None` off the map.
    pub map_cost: Option<Cost>,
    /// The rover's distance from the entry when the step's frame was taken, metres.
    pub range_m: f64,
    /// The nearest any of the primary camera's views had seen the entered cell from before
    /// the rover drove in, metres ([`NearestView`]); `None` if never seen or off the map.
    pub nearest_view_m: Option<f64>,
}

/// What one step perceives: the primary camera's robot-centric grid and, optionally, a
/// secondary camera's (e.g. a hazard camera), folded into never-seen map cells only
/// ([`GlobalMap::fill_unknown`]). Both laid out as [`LoopConfig::grid`].
#[derive(Debug, Clone, PartialEq)]
pub struct Views {
    /// The primary view (folded by the map's update rule).
    pub primary: Vec<Cost>,
    /// The secondary view, if any.
    pub fill: Option<Vec<Cost>>,
}

impl From<Vec<Cost>> for Views {
    fn from(primary: Vec<Cost>) -> Views {
        Views {
            primary,
            fill: None,
        }
    }
}

/// Everything one traverse produced.
#[derive(Debug, Clone)]
pub struct Traverse {
    /// How it ended.
    pub end: EndReason,
    /// Frames perceived (= steps).
    pub frames: usize,
    /// Steps that turned in place to look before a turn ([`LoopConfig::turn_look_deg`]).
    pub turns_in_place: usize,
    /// Near-field looks taken ([`LoopConfig::near_look`]; each is one of the `frames`).
    pub near_looks: usize,
    /// Every entry into a hazard, in driving order.
    pub entries: Vec<Entry>,
    /// Positions driven through, start first.
    pub driven: Vec<(f64, f64)>,
    /// Length driven, metres.
    pub driven_m: f64,
    /// The oracle's path (cells) and its length, metres.
    pub oracle: Vec<u32>,
    /// Length of the oracle's path, metres.
    pub oracle_m: f64,
    /// The final world map.
    pub map: Vec<Cost>,
    /// Snapshots at the requested steps.
    pub snapshots: Vec<Snapshot>,
    /// Wall-clock milliseconds: perception (all frames), planning (all steps).
    pub perception_ms: f64,
    /// Planning time, all steps.
    pub planning_ms: f64,
}

impl Traverse {
    /// Entries into each hazard type, [`Hazard::ALL`] order (counted from the log).
    pub fn hazard_entries(&self) -> [u32; 3] {
        Hazard::ALL.map(|h| self.entries.iter().filter(|e| e.hazard == h).count() as u32)
    }
}

/// A* between two world points on `costs`; `None` when blocked. Returns the cells and the
/// path's length in metres.
pub fn plan_on(
    cfg: &LoopConfig,
    costs: &[Cost],
    from: (f64, f64),
    to: (f64, f64),
) -> Result<(Vec<u32>, f64), EndReason> {
    let m = &cfg.map;
    let n = m.cells();
    let mut field = vec![0u16; n];
    build_field(&cfg.planner, m.cells_x, m.cells_y, costs, &mut field)
        .map_err(|_| EndReason::NoPath)?;
    let at =
        |p: (f64, f64)| m.cell_at((p.0 * 1000.0).round() as i64, (p.1 * 1000.0).round() as i64);
    let (Some(s), Some(t)) = (at(from), at(to)) else {
        return Err(EndReason::NoPath);
    };
    field[s as usize] = field[s as usize].min(Cost::ONE.0);
    if field[t as usize] == BLOCKED {
        return Err(EndReason::GoalBlocked);
    }
    let mut g = vec![0u64; n];
    let mut state = vec![0u8; n];
    let mut path = vec![0u32; n];
    // A poisoned lock only means another thread panicked mid-search; plan() clears the list.
    let mut open = OPEN.lock().unwrap_or_else(|e| e.into_inner());
    let planned = plan(
        &cfg.planner,
        m.cells_x,
        m.cells_y,
        &field,
        s,
        t,
        &mut g,
        &mut state,
        &mut open,
        &mut path,
    );
    drop(open);
    match planned {
        Ok(p) => {
            path.truncate(p.cells);
            let res = m.resolution_mm as f64 / 1000.0;
            let len = path
                .windows(2)
                .map(|w| {
                    let d = (w[1] as i64 - w[0] as i64).unsigned_abs();
                    if d == 1 || d == m.cells_x as u64 {
                        res
                    } else {
                        res * std::f64::consts::SQRT_2
                    }
                })
                .sum();
            Ok((path, len))
        }
        Err(PlanError::OpenListFull { .. }) => Err(EndReason::OpenListFull),
        Err(PlanError::GoalBlocked) => Err(EndReason::GoalBlocked),
        Err(_) => Err(EndReason::NoPath),
    }
}

/// The open cell (not blocked on `costs` after inflation) nearest `goal` within
/// `radius_m` of it, as world metres (its centre); `None` when every cell there is blocked.
/// Ties go to the lower cell index.
pub fn approach_target(
    cfg: &LoopConfig,
    costs: &[Cost],
    goal: (f64, f64),
    radius_m: f64,
) -> Option<(f64, f64)> {
    let m = &cfg.map;
    let mut field = vec![0u16; m.cells()];
    build_field(&cfg.planner, m.cells_x, m.cells_y, costs, &mut field).ok()?;
    let res = m.resolution_mm as f64 / 1000.0;
    let reach = (radius_m / res).ceil() as i64;
    let g = m.cell_at(
        (goal.0 * 1000.0).round() as i64,
        (goal.1 * 1000.0).round() as i64,
    )?;
    let (gc, gr) = (g as i64 % m.cells_x as i64, g as i64 / m.cells_x as i64);
    let mut best: Option<(f64, u32)> = None;
    for r in (gr - reach).max(0)..=(gr + reach).min(m.cells_y as i64 - 1) {
        for c in (gc - reach).max(0)..=(gc + reach).min(m.cells_x as i64 - 1) {
            let cell = (r * m.cells_x as i64 + c) as u32;
            if field[cell as usize] == BLOCKED {
                continue;
            }
            let (cx, cy) = m.cell_centre(cell);
            let d = (cx as f64 / 1000.0 - goal.0).hypot(cy as f64 / 1000.0 - goal.1);
            if d <= radius_m && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, cell));
            }
        }
    }
    best.map(|(_, cell)| {
        let (cx, cy) = m.cell_centre(cell);
        (cx as f64 / 1000.0, cy as f64 / 1000.0)
    })
}

/// The plan of a step whose goal is mapped blocked ([`LoopConfig::goal_approach_m`]): to
/// the open cell nearest the goal; once there, stand and re-image (a plan of the rover's cell
/// alone) for up to the map's `hold_frames` steps, since that is how many clear views a
/// hazard mapped there by mistake needs to be forgotten; then `GoalBlocked`.
fn approach(
    cfg: &LoopConfig,
    costs: &[Cost],
    at: (f64, f64),
    goal: (f64, f64),
    stalled: &mut u8,
) -> Result<(Vec<u32>, f64), EndReason> {
    let target =
        approach_target(cfg, costs, goal, cfg.goal_approach_m).ok_or(EndReason::GoalBlocked)?;
    let res = cfg.map.resolution_mm as f64 / 1000.0;
    if (target.0 - at.0).hypot(target.1 - at.1) > res {
        *stalled = 0;
        // No way there either: the goal stays the reason (a full open list is reported).
        return plan_on(cfg, costs, at, target).map_err(|e| match e {
            EndReason::OpenListFull => e,
            _ => EndReason::GoalBlocked,
        });
    }
    *stalled = stalled.saturating_add(1);
    if *stalled > cfg.map.hold_frames {
        return Err(EndReason::GoalBlocked);
    }
    let m = &cfg.map;
    let here = m
        .cell_at(
            (at.0 * 1000.0).round() as i64,
            (at.1 * 1000.0).round() as i64,
        )
        .ok_or(EndReason::NoPath)?;
    Ok((vec![here], 0.0))
}

/// The step's plan: to the goal, or by the goal approach when the goal is mapped blocked
/// (`stalled` counts the approach's standing steps; reset when the goal is open).
fn plan_step(
    cfg: &LoopConfig,
    costs: &[Cost],
    at: (f64, f64),
    goal: (f64, f64),
    stalled: &mut u8,
) -> Result<(Vec<u32>, f64), EndReason> {
    let planned = plan_on(cfg, costs, at, goal);
    if matches!(planned, Err(EndReason::GoalBlocked)) && cfg.goal_approach_m > 0.0 {
        return approach(cfg, costs, at, goal, stalled);
    }
    *stalled = 0;
    planned
}

/// Where a near-field look should face ([`LoopConfig::near_look`]), degrees, when a cell the
/// step along `path` crosses, beyond [`NEAR_LOOK_MIN_M`] of the rover at `at`, was never
/// seen (or, with [`LoopConfig::near_look_recheck_m`], never seen from within that range by
/// `nearest`): toward the step's end or the centroid of those cells
/// ([`LoopConfig::near_look_aim`]); `None` when the step crosses only (well) seen ground.
pub fn near_look_heading(
    cfg: &LoopConfig,
    costs: &[Cost],
    nearest: &NearestView,
    path: &[u32],
    at: (f64, f64),
) -> Option<f64> {
    let seen_far = |c: u32| {
        cfg.near_look_recheck_m
            .is_some_and(|r| nearest.range_m(c).is_none_or(|d| d > r))
    };
    let (mut unseen, mut sum) = (0usize, (0.0, 0.0));
    let mut end = None;
    let mut left = cfg.step_m;
    let mut from = at;
    for &c in path.iter().skip(1) {
        let (cx, cy) = cfg.map.cell_centre(c);
        let p = (cx as f64 / 1000.0, cy as f64 / 1000.0);
        let d = (p.0 - from.0).hypot(p.1 - from.1);
        if d > left + 1e-9 {
            break;
        }
        left -= d;
        from = p;
        end = Some(p);
        let r = (p.0 - at.0).hypot(p.1 - at.1);
        if r >= NEAR_LOOK_MIN_M && (!costs[c as usize].is_known() || seen_far(c)) {
            unseen += 1;
            sum = (sum.0 + p.0, sum.1 + p.1);
        }
    }
    if unseen == 0 {
        return None;
    }
    let (ex, ey) = match cfg.near_look_aim {
        NearAim::StepEnd => end?,
        NearAim::Unseen => (sum.0 / unseen as f64, sum.1 / unseen as f64),
    };
    Some((ey - at.1).atan2(ex - at.0).to_degrees())
}

/// The core's pose of a simulator pose `(x m, y m, yaw deg)`: mm, and the heading as a
/// binary angle.
pub fn pose2((x, y, yaw): (f64, f64, f64)) -> Pose2 {
    Pose2 {
        x_mm: (x * 1000.0).round() as i64,
        y_mm: (y * 1000.0).round() as i64,
        yaw: Angle((yaw.rem_euclid(360.0) / 360.0 * 4_294_967_296.0).round() as u64 as u32),
    }
}

/// The oracle: the same planner on the true costs ([`truth_costs`]), start to goal.
pub fn oracle(true_costs: &[Cost], cfg: &LoopConfig, s: &Scenario) -> Option<(Vec<u32>, f64)> {
    plan_on(cfg, true_costs, (s.start.0, s.start.1), s.goal).ok()
}

/// The true costs of `truth` on the map of `cfg`.
pub fn oracle_costs(truth: &dyn Truth, cfg: &LoopConfig) -> Vec<Cost> {
    truth_costs(truth, &cfg.map)
}

/// What a step leaves for an observer (e.g. a recording): after the map update and the plan,
/// before the rover moves.
#[derive(Debug, Clone, Copy)]
pub struct StepRecord<'a> {
    /// Step number (1 = the first frame).
    pub step: usize,
    /// Which view of the step: a step with near-field looks has a record per view, the
    /// travel frame's ([`Look::Mast`]) and then each look's ([`Look::Near`]), in order.
    pub look: Look,
    /// The pose the frame was seen from, `(x m, y m, yaw deg)`.
    pub pose: (f64, f64, f64),
    /// The robot-centric grid folded in.
    pub local: &'a [Cost],
    /// The world map after the update.
    pub map: &'a [Cost],
    /// The plan made (map cells, rover first); empty when there was none.
    pub plan: &'a [u32],
}

/// Runs one traverse. `perceive(step, (x, y, yaw_deg), look)` returns the robot-centric grids
/// ([`Views`]) of the frames seen at that pose (the yaw is the camera's: the heading for
/// [`Look::Mast`], the pan for [`Look::Near`]). `snapshot_at` lists steps
/// whose map and plan are kept. The oracle path is passed in (see [`oracle`]).
pub fn drive(
    truth: &dyn Truth,
    cfg: &LoopConfig,
    scenario: &Scenario,
    oracle_path: (Vec<u32>, f64),
    snapshot_at: &[usize],
    perceive: &mut dyn FnMut(usize, (f64, f64, f64), Look) -> Result<Views, String>,
) -> Result<Traverse, String> {
    let mut ignore = |_: &StepRecord<'_>| Ok(());
    drive_observed(
        truth,
        cfg,
        scenario,
        oracle_path,
        snapshot_at,
        perceive,
        &mut ignore,
    )
}

/// Folds one step's views into the world map seen from `pose`: the primary by the map's
/// update rule (or, with `raise`, only raising cells), the secondary into never-seen cells
/// only.
fn fold(
    map: &mut GlobalMap<'_>,
    nearest: &mut NearestView,
    cfg: &LoopConfig,
    views: &Views,
    pose: (f64, f64, f64),
    raise: bool,
) -> Result<(), String> {
    let pose = pose2(pose);
    nearest.note(&cfg.grid, &views.primary, &pose)?;
    let folded = if raise {
        map.raise(&cfg.grid, &views.primary, &pose)
    } else {
        map.update(&cfg.grid, &views.primary, &pose)
    };
    folded.map_err(|e| format!("map update rejected: {e:?}"))?;
    if let Some(fill) = &views.fill {
        map.fill_unknown(&cfg.grid, fill, &pose)
            .map_err(|e| format!("map fill rejected: {e:?}"))?;
    }
    Ok(())
}

/// The cells of a step's plan, rover first; empty when there was none.
fn plan_cells(planned: &Result<(Vec<u32>, f64), EndReason>) -> &[u32] {
    planned.as_ref().map_or(&[], |(p, _)| p.as_slice())
}

/// [`drive`], calling `observe` once per view (once per step, twice with a near-field look;
/// an error from it ends the traverse with it).
pub fn drive_observed(
    truth: &dyn Truth,
    cfg: &LoopConfig,
    scenario: &Scenario,
    oracle_path: (Vec<u32>, f64),
    snapshot_at: &[usize],
    perceive: &mut dyn FnMut(usize, (f64, f64, f64), Look) -> Result<Views, String>,
    observe: &mut dyn FnMut(&StepRecord<'_>) -> Result<(), String>,
) -> Result<Traverse, String> {
    let n = cfg.map.cells();
    let mut costs = vec![Cost::UNKNOWN; n];
    let mut hold = vec![0u8; n];
    let mut map = GlobalMap::new(cfg.map, &mut costs, &mut hold)
        .map_err(|e| format!("world map rejected: {e:?}"))?;
    let mut nearest = NearestView::new(cfg.map);
    let budget = (cfg.budget_factor * scenario.straight_m() / cfg.step_m).ceil() as usize + 10;
    let (mut x, mut y, mut yaw) = scenario.start;
    let mut driven = vec![(x, y)];
    let mut driven_m = 0.0;
    let mut entries = Vec::new();
    let mut inside = truth.hazard_at(x, y);
    let mut snapshots = Vec::new();
    let (mut perception_ms, mut planning_ms) = (0.0, 0.0);
    let mut frames = 0;
    let mut end = EndReason::Budget;
    // Steps spent standing at the goal approach's end, re-imaging a goal mapped blocked.
    let mut stalled = 0u8;
    // Turns in place in a row, and in all; near-field looks.
    let (mut looks, mut turns, mut near_looks) = (0u8, 0usize, 0usize);
    for step in 1..=budget {
        if (scenario.goal.0 - x).hypot(scenario.goal.1 - y) <= cfg.goal_tolerance_m {
            end = EndReason::Goal;
            break;
        }
        let t0 = Instant::now();
        let views = perceive(step, (x, y, yaw), Look::Mast)?;
        perception_ms += t0.elapsed().as_secs_f64() * 1e3;
        frames += 1;
        let mut seen_pose = (x, y, yaw);
        fold(&mut map, &mut nearest, cfg, &views, seen_pose, false)?;
        let mut local = views.primary;
        let t1 = Instant::now();
        let stalled_before = stalled;
        let mut planned = plan_step(cfg, map.costs(), (x, y), scenario.goal, &mut stalled);
        planning_ms += t1.elapsed().as_secs_f64() * 1e3;
        // Near-field looks: while the step crosses never-seen ground in a new direction.
        let mut look = Look::Mast;
        let mut faced = [0.0f64; MAX_NEAR_LOOKS as usize];
        let looks_allowed = cfg.near_looks_per_step.clamp(1, MAX_NEAR_LOOKS) as usize;
        for k in 0..looks_allowed {
            let pan = match (&planned, cfg.near_look) {
                (Ok((p, _)), true) => near_look_heading(cfg, map.costs(), &nearest, p, (x, y)),
                _ => None,
            };
            let Some(pan) = pan else { break };
            let apart = |h: &f64| ((pan - h + 180.0).rem_euclid(360.0) - 180.0).abs();
            if faced[..k].iter().any(|h| apart(h) < NEAR_LOOK_APART_DEG) {
                break;
            }
            faced[k] = pan;
            // The previous view's record first: what the map and plan were before this look.
            observe(&StepRecord {
                step,
                look,
                pose: seen_pose,
                local: &local,
                map: map.costs(),
                plan: plan_cells(&planned),
            })?;
            let t0 = Instant::now();
            let views = perceive(step, (x, y, pan), Look::Near)?;
            perception_ms += t0.elapsed().as_secs_f64() * 1e3;
            frames += 1;
            near_looks += 1;
            seen_pose = (x, y, pan);
            fold(
                &mut map,
                &mut nearest,
                cfg,
                &views,
                seen_pose,
                cfg.near_look_raises,
            )?;
            local = views.primary;
            look = Look::Near;
            let t1 = Instant::now();
            // The same step planned again: the approach's standing count is not advanced twice.
            stalled = stalled_before;
            planned = plan_step(cfg, map.costs(), (x, y), scenario.goal, &mut stalled);
            planning_ms += t1.elapsed().as_secs_f64() * 1e3;
        }
        let plan = plan_cells(&planned);
        observe(&StepRecord {
            step,
            look,
            pose: seen_pose,
            local: &local,
            map: map.costs(),
            plan,
        })?;
        let path = match planned {
            Ok((p, _)) => p,
            Err(reason) => {
                end = reason;
                break;
            }
        };
        if snapshot_at.contains(&step) {
            snapshots.push(Snapshot {
                step,
                map: map.costs().to_vec(),
                plan: path.clone(),
                driven: driven.clone(),
            });
        }
        // Look before a turn: face where the plan goes (its first cell half a metre or more
        // away) and see it from here first.
        let ahead = path
            .iter()
            .skip(1)
            .map(|&c| cfg.map.cell_centre(c))
            .find(|&(cx, cy)| (cx as f64 / 1000.0 - x).hypot(cy as f64 / 1000.0 - y) >= 0.5);
        if let (Some((cx, cy)), true) = (ahead, looks < MAX_LOOKS) {
            let heading = (cy as f64 / 1000.0 - y)
                .atan2(cx as f64 / 1000.0 - x)
                .to_degrees();
            // The turn, wrapped to [-180, 180).
            let turn = (heading - yaw + 180.0).rem_euclid(360.0) - 180.0;
            if turn.abs() > cfg.turn_look_deg {
                yaw = heading;
                looks += 1;
                turns += 1;
                driven.push((x, y));
                continue;
            }
        }
        looks = 0;
        // Drive step_m along the plan (cell centres after the rover's own cell).
        let seen_from = (x, y);
        let mut left = cfg.step_m;
        for &c in path.iter().skip(1) {
            let (cx, cy) = cfg.map.cell_centre(c);
            let (tx, ty) = (cx as f64 / 1000.0, cy as f64 / 1000.0);
            let d = (tx - x).hypot(ty - y);
            if d <= 1e-9 {
                continue;
            }
            let go = d.min(left);
            let (ux, uy) = ((tx - x) / d, (ty - y) / d);
            // Ground truth along the segment, every 2 cm.
            let samples = (go / 0.02).ceil().max(1.0) as usize;
            for k in 1..=samples {
                let f = go * k as f64 / samples as f64;
                let h = truth.hazard_at(x + ux * f, y + uy * f);
                if let Some(h) = h {
                    if inside != Some(h) {
                        let (ex, ey) = (x + ux * f, y + uy * f);
                        let cell = cfg
                            .map
                            .cell_at((ex * 1000.0).round() as i64, (ey * 1000.0).round() as i64);
                        entries.push(Entry {
                            step,
                            at: (ex, ey),
                            hazard: h,
                            map_cost: cell.map(|c| map.costs()[c as usize]),
                            range_m: (ex - seen_from.0).hypot(ey - seen_from.1),
                            nearest_view_m: cell.and_then(|c| nearest.range_m(c)),
                        });
                    }
                }
                inside = h;
            }
            x += ux * go;
            y += uy * go;
            yaw = uy.atan2(ux).to_degrees();
            driven_m += go;
            left -= go;
            if left <= 1e-9 {
                break;
            }
        }
        driven.push((x, y));
    }
    if end == EndReason::Budget
        && (scenario.goal.0 - x).hypot(scenario.goal.1 - y) <= cfg.goal_tolerance_m
    {
        end = EndReason::Goal;
    }
    Ok(Traverse {
        end,
        frames,
        turns_in_place: turns,
        near_looks,
        entries,
        driven,
        driven_m,
        oracle: oracle_path.0,
        oracle_m: oracle_path.1,
        map: map.costs().to_vec(),
        snapshots,
        perception_ms,
        planning_ms,
    })
}
