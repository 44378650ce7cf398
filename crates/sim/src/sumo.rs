//! The SUMO simulator over TraCI: launch on a free port, connect with retries and a
//! deadline, read the road from SUMO, reuse the process between episodes with `load`,
//! and run each step as one message — [moveToXY ego][moveToXY each pedestrian][step] —
//! answered by one response (statuses in order, then the subscription results).

use crate::config::{EgoConfig, SimConfig, SumoConfig};
use crate::network::{build_network, sumo_home, write_routes};
use crate::simulator::{EpisodeStart, SimError, Simulator, StepReport};
use crate::traci::{self, Connection, SubscriptionResult, Value, VAR_COLLIDING_VEHICLES_IDS};
use crosswalk_base::process::{current_core, free_port, pin_current_thread, port_in_use, ProcessGuard};
use crosswalk_base::world::{Ego, Lane, Pedestrian, Road, Vehicle};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use traci_rs::constants as c;
use traci_rs::storage::Storage;

/// Where SUMO runs relative to the client, reported with every speed figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    pub pinned_core: Option<usize>,
}

impl std::fmt::Display for Placement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.pinned_core {
            Some(core) => write!(f, "SUMO and client pinned to core {core}"),
            None => write!(f, "SUMO and client unpinned"),
        }
    }
}

pub(super) const EGO: &str = "ego";
/// sumo-gui's one view.
const GUI_VIEW: &str = "View #0";
/// sumo-gui's window, pixels: wide enough for the road around the ego at `gui_zoom`.
const GUI_WINDOW: &str = "1200,700";
const EGO_VARS: [u8; 4] = [c::VAR_POSITION, c::VAR_SPEED, c::VAR_ANGLE, c::VAR_LANE_INDEX];
const CONTEXT_VARS: [u8; 6] = [c::VAR_POSITION, c::VAR_SPEED, c::VAR_ANGLE, c::VAR_LANE_INDEX, c::VAR_LENGTH, c::VAR_WIDTH];
pub(super) const CONTEXT_RANGE: f64 = 100.0;

pub struct SumoSim {
    conn: Connection,
    guard: ProcessGuard,
    road: Road,
    dir: tempfile::TempDir,
    net: PathBuf,
    /// SUMO's sublane model is on (a network file given, not the repository's road).
    sublane: bool,
    /// Route files of vehicles beside the ego, loaded with each episode.
    route_files: Vec<PathBuf>,
    cfg: SumoConfig,
    ego_cfg: EgoConfig,
    step_length: f64,
    gui: bool,
    pub placement: Placement,
    pub version: String,
    pub port: u16,
    ped_angles: Vec<f64>,
    msg: Storage,
    /// With --gui: when the episode's first step ran, and the simulated time since, so that
    /// steps are paced to `gui_speed` × real time.
    paced: Option<(Instant, f64)>,
    /// This episode's screenshot (`gui_screenshot`) is taken.
    shot: bool,
}

/// A vehicle as SUMO's own getters report it: footprint centre, m, and speed, m/s.
#[derive(Debug, Clone, PartialEq)]
pub struct SumoVehicle {
    pub id: String,
    pub x: f64,
    pub y: f64,
    pub speed: f64,
}

pub(super) fn sumo_angle(heading: f64) -> f64 {
    // SUMO: degrees, 0 = north, clockwise; ours: radians, 0 = east, counter-clockwise.
    (90.0 - heading.to_degrees()).rem_euclid(360.0)
}

pub(super) fn heading_from_sumo(angle: f64) -> f64 {
    (90.0 - angle).to_radians()
}

/// The configured port (refused when taken), or a free one for 0.
fn pick_port(configured: u16) -> Result<u16, SimError> {
    if configured == 0 {
        return free_port().map_err(|e| SimError::Io(format!("no free port on 127.0.0.1: {e}")));
    }
    if port_in_use(configured) {
        return Err(SimError::PortInUse { port: configured });
    }
    Ok(configured)
}

/// Why SUMO accepted no connection (with its log's tail), and whether it lost a race for
/// its port (it exited, and its log says the port was taken).
fn start_failure(
    guard: &mut ProcessGuard,
    binary: &str,
    port: u16,
    log: &Path,
    e: &dyn std::fmt::Display,
    connect_timeout: f64,
) -> (SimError, bool) {
    let exited = guard.exited();
    let tail = guard.log_tail(2000);
    let port_race = exited.is_some() && (tail.contains("in use") || tail.contains("bind"));
    let message = match exited {
        Some(status) => format!("{binary} exited ({status}) before accepting a connection on port {port}"),
        None => format!("no TraCI connection on port {port} within {connect_timeout} s: {e}"),
    };
    (SimError::Start { message, log: log.display().to_string(), tail }, port_race)
}

impl SumoSim {
    /// Launch SUMO (or sumo-gui) on the network built from `net_dir`.
    pub fn launch(config: &SimConfig, net_dir: &Path, gui: bool) -> Result<SumoSim, SimError> {
        let cfg = config.sumo.clone();
        let binary = if gui { cfg.gui_binary.clone() } else { cfg.binary.clone() };
        let dir = tempfile::Builder::new()
            .prefix("crosswalk-sumo-")
            .tempdir()
            .map_err(|e| SimError::Io(format!("cannot create a work folder for SUMO: {e}")))?;
        let netconvert = crate::network::netconvert_beside(&binary);
        // A binary that does not exist is reported as such, before netconvert is tried.
        if which(&binary).is_none() {
            return Err(SimError::NotFound { binary });
        }
        let net = build_network(net_dir, dir.path(), &netconvert)?;
        let sublane = net_dir.is_file();
        let pin = (cfg.pin_same_core && !gui).then(|| cfg.pin_core.or_else(current_core)).flatten();
        if let Some(core) = pin {
            pin_current_thread(core);
        }
        // The first network load needs a routes file; the real one comes with each episode.
        // An empty one: the network's edges are not known yet (a network of many edges has
        // no `road`).
        let routes = dir.path().join("episode.rou.xml");
        std::fs::write(&routes, "<routes/>\n").map_err(|e| SimError::Io(format!("cannot write {}: {e}", routes.display())))?;
        let step_length = config.step_length;
        let attempts = if cfg.port == 0 { 3 } else { 1 };
        let mut last_err = None;
        for attempt in 0..attempts {
            let port = pick_port(cfg.port)?;
            let log = dir.path().join(format!("sumo-{attempt}.log"));
            let mut cmd = Command::new(&binary);
            cmd.env("SUMO_HOME", sumo_home());
            cmd.args(base_args(&net, &routes, &[], 0, step_length, sublane));
            cmd.arg("--remote-port").arg(port.to_string());
            if gui {
                cmd.args(["--start", "--quit-on-end", "--window-size", GUI_WINDOW, "--delay", &cfg.gui_delay_ms.to_string()]);
            }
            let mut guard = ProcessGuard::spawn(cmd, &binary, &log, pin).map_err(|e| match e.kind() {
                std::io::ErrorKind::NotFound => SimError::NotFound { binary: binary.clone() },
                _ => SimError::Io(format!("cannot start {binary}: {e}")),
            })?;
            let deadline = Instant::now() + Duration::from_secs_f64(cfg.connect_timeout);
            let io_timeout = Duration::from_secs_f64(cfg.io_timeout);
            match Connection::connect(port, deadline, io_timeout, || guard.exited().is_none()) {
                Ok(conn) => {
                    let mut sim = SumoSim {
                        conn,
                        guard,
                        road: Road::of_lanes("", 0.0, vec![]),
                        dir,
                        net,
                        sublane,
                        route_files: config.route_files.clone(),
                        cfg,
                        ego_cfg: config.ego.clone(),
                        step_length,
                        gui,
                        placement: Placement { pinned_core: pin },
                        version: String::new(),
                        port,
                        ped_angles: vec![],
                        paced: None,
                        shot: false,
                        msg: Storage::new(),
                    };
                    sim.version = sim.query_version()?;
                    sim.road = sim.query_road(config.ego_edge.as_deref())?;
                    if sim.sublane {
                        sim.road = crate::route::Network::read(&sim.net)?.road_in_frame(sim.road)?;
                    }
                    return Ok(sim);
                }
                Err(e) => {
                    let (err, port_race) = start_failure(&mut guard, &binary, port, &log, &e, cfg.connect_timeout);
                    last_err = Some(err);
                    // Someone took the port between our check and SUMO's bind: try another.
                    if !port_race {
                        break;
                    }
                }
            }
        }
        Err(last_err.unwrap_or_else(|| SimError::Io("SUMO did not start".into())))
    }

    pub fn pid(&self) -> u32 {
        self.guard.pid()
    }

    fn lost(&mut self, context: &str, e: std::io::Error) -> SimError {
        // Give a dying SUMO a moment to be reaped so its status shows.
        std::thread::sleep(Duration::from_millis(20));
        let status = self.guard.exited().map(|s| format!(" (SUMO {s})")).unwrap_or_default();
        SimError::Disconnected {
            context: context.into(),
            message: format!("{e}{status}"),
            log: self.guard.log_path.display().to_string(),
            tail: self.guard.log_tail(1500),
        }
    }

    fn send(&mut self, context: &str) -> Result<Storage, SimError> {
        let msg = std::mem::take(&mut self.msg);
        let r = self.conn.exchange(&msg);
        self.msg = msg;
        self.msg.reset();
        r.map_err(|e| self.lost(context, e))
    }

    /// sumo-gui's view follows the ego at `gui_zoom`, so that the ego and a pedestrian
    /// near it are more than a few pixels. A view the binary declines (a `gui_binary`
    /// without one) stays as it is: the episode runs on.
    fn follow_ego(&mut self) -> Result<(), SimError> {
        traci::push_command(&mut self.msg, c::CMD_SET_GUI_VARIABLE, &traci::set_string(c::VAR_TRACK_VEHICLE, GUI_VIEW, EGO));
        traci::push_command(&mut self.msg, c::CMD_SET_GUI_VARIABLE, &traci::set_double(c::VAR_VIEW_ZOOM, GUI_VIEW, self.cfg.gui_zoom));
        let mut r = self.send("sumo-gui view")?;
        for context in ["sumo-gui: follow the ego", "sumo-gui: zoom"] {
            // Err only when the reply is malformed; a declined command is Ok(Err).
            let _declined = traci::read_status(&mut r, c::CMD_SET_GUI_VARIABLE).map_err(Self::protocol(context))?;
        }
        Ok(())
    }

    /// sumo-gui saves its view into `gui_screenshot` (at the end of the next step).
    fn screenshot(&mut self) -> Result<(), SimError> {
        self.shot = true;
        let file = self.cfg.gui_screenshot.clone();
        traci::push_command(&mut self.msg, c::CMD_SET_GUI_VARIABLE, &traci::screenshot(GUI_VIEW, &file));
        let mut r = self.send("sumo-gui screenshot")?;
        Self::status(&mut r, c::CMD_SET_GUI_VARIABLE, "sumo-gui screenshot")
    }

    fn protocol(context: &str) -> impl Fn(traci::TraciError) -> SimError + '_ {
        move |e| SimError::Protocol { context: context.into(), message: e.to_string() }
    }

    fn query_version(&mut self) -> Result<String, SimError> {
        self.msg.reset();
        traci::push_command(&mut self.msg, c::CMD_GETVERSION, &Storage::new());
        let mut r = self.send("version query")?;
        let p = Self::protocol("version query");
        traci::read_status(&mut r, c::CMD_GETVERSION)
            .map_err(&p)?
            .map_err(|m| SimError::Command { context: "version".into(), message: m.0 })?;
        traci::read_result_header(&mut r).map_err(&p)?;
        let api = r.read_i32().map_err(&p)?;
        let v = r.read_string().map_err(&p)?;
        Ok(format!("{v} (TraCI API {api})"))
    }

    /// Read lanes (shape, width, allowed classes) of the ego's edge from SUMO.
    fn query_road(&mut self, ego_edge: Option<&str>) -> Result<Road, SimError> {
        let ctx = "road geometry query";
        let p = Self::protocol(ctx);
        self.msg.reset();
        traci::push_command(&mut self.msg, c::CMD_GET_EDGE_VARIABLE, &traci::get_var(c::TRACI_ID_LIST, ""));
        let mut r = self.send(ctx)?;
        traci::read_status(&mut r, c::CMD_GET_EDGE_VARIABLE)
            .map_err(&p)?
            .map_err(|m| SimError::Command { context: ctx.into(), message: m.0 })?;
        traci::read_result_header(&mut r).map_err(&p)?;
        r.read_u8().map_err(&p)?;
        r.read_string().map_err(&p)?;
        let edges = match traci::read_value(&mut r).map_err(&p)? {
            Value::StringList(l) => l.into_iter().filter(|e| !e.starts_with(':')).collect::<Vec<_>>(),
            other => return Err(SimError::Protocol { context: ctx.into(), message: format!("edge list was {other:?}") }),
        };
        let (edge, onward) = crate::network::ego_route(&edges, ego_edge)?;
        let edge = &edge;
        // The edge's lanes, from SUMO's list of all lanes ("<edge>_<index>").
        traci::push_command(&mut self.msg, c::CMD_GET_LANE_VARIABLE, &traci::get_var(c::TRACI_ID_LIST, ""));
        let mut r = self.send(ctx)?;
        Self::status(&mut r, c::CMD_GET_LANE_VARIABLE, ctx)?;
        traci::read_result_header(&mut r).map_err(&p)?;
        r.read_u8().map_err(&p)?;
        r.read_string().map_err(&p)?;
        let prefix = format!("{edge}_");
        let mut indices: Vec<i32> = match traci::read_value(&mut r).map_err(&p)? {
            Value::StringList(l) => l.iter().filter_map(|id| id.strip_prefix(&prefix)?.parse().ok()).collect(),
            other => return Err(SimError::Protocol { context: ctx.into(), message: format!("lane list was {other:?}") }),
        };
        indices.sort();
        let vars = [c::VAR_SHAPE, c::VAR_WIDTH, c::LANE_ALLOWED, c::VAR_LENGTH];
        for i in &indices {
            for v in vars {
                traci::push_command(&mut self.msg, c::CMD_GET_LANE_VARIABLE, &traci::get_var(v, &format!("{edge}_{i}")));
            }
        }
        let mut r = self.send(ctx)?;
        let mut lanes = Vec::new();
        let mut length = 0.0;
        for &i in &indices {
            let mut values = Vec::new();
            for _ in vars {
                Self::status(&mut r, c::CMD_GET_LANE_VARIABLE, ctx)?;
                traci::read_result_header(&mut r).map_err(&p)?;
                r.read_u8().map_err(&p)?;
                r.read_string().map_err(&p)?;
                values.push(traci::read_value(&mut r).map_err(&p)?);
            }
            let (Value::Polygon(shape), Value::Double(width), Value::StringList(allowed), Value::Double(len)) =
                (&values[0], &values[1], &values[2], &values[3])
            else {
                return Err(SimError::Protocol { context: ctx.into(), message: format!("unexpected lane values {values:?}") });
            };
            let y = shape.iter().map(|p| p.1).sum::<f64>() / shape.len().max(1) as f64;
            length = *len;
            lanes.push(Lane { index: i, y_center: y, width: *width, sidewalk: allowed.len() == 1 && allowed[0] == "pedestrian" });
        }
        let road = Road { onward, ..Road::of_lanes(edge, length, lanes) };
        if road.road_lanes().count() == 0 {
            return Err(SimError::Command { context: ctx.into(), message: format!("edge {edge} has no road lanes") });
        }
        Ok(road)
    }

    /// Every vehicle SUMO itself holds now, with its footprint centre and speed, asked
    /// through TraCI's own getters (not the step's subscriptions): what sumo-gui draws and
    /// SUMO's traffic reacts to.
    pub fn sumo_vehicles(&mut self) -> Result<Vec<SumoVehicle>, SimError> {
        let ctx = "vehicle list query";
        let p = Self::protocol(ctx);
        self.msg.reset();
        traci::push_command(&mut self.msg, c::CMD_GET_VEHICLE_VARIABLE, &traci::get_var(c::TRACI_ID_LIST, ""));
        let mut r = self.send(ctx)?;
        Self::status(&mut r, c::CMD_GET_VEHICLE_VARIABLE, ctx)?;
        traci::read_result_header(&mut r).map_err(&p)?;
        r.read_u8().map_err(&p)?;
        r.read_string().map_err(&p)?;
        let Value::StringList(ids) = traci::read_value(&mut r).map_err(&p)? else {
            return Err(SimError::Protocol { context: ctx.into(), message: "the vehicle list is not a string list".into() });
        };
        let vars = [c::VAR_POSITION, c::VAR_ANGLE, c::VAR_LENGTH, c::VAR_SPEED];
        for id in &ids {
            for v in vars {
                traci::push_command(&mut self.msg, c::CMD_GET_VEHICLE_VARIABLE, &traci::get_var(v, id));
            }
        }
        let mut r = self.send(ctx)?;
        let mut out = Vec::new();
        for id in ids {
            let mut values = Vec::new();
            for _ in vars {
                Self::status(&mut r, c::CMD_GET_VEHICLE_VARIABLE, ctx)?;
                traci::read_result_header(&mut r).map_err(&p)?;
                r.read_u8().map_err(&p)?;
                r.read_string().map_err(&p)?;
                values.push(traci::read_value(&mut r).map_err(&p)?);
            }
            let (Value::Pos(x, y), Value::Double(angle), Value::Double(length), Value::Double(speed)) =
                (&values[0], &values[1], &values[2], &values[3])
            else {
                return Err(SimError::Protocol { context: ctx.into(), message: format!("unexpected vehicle values {values:?}") });
            };
            let h = heading_from_sumo(*angle);
            out.push(SumoVehicle { id, x: x - h.cos() * length / 2.0, y: y - h.sin() * length / 2.0, speed: *speed });
        }
        Ok(out)
    }

    fn status(r: &mut Storage, id: u8, context: &str) -> Result<(), SimError> {
        traci::read_status(r, id).map_err(Self::protocol(context))?.map_err(|m| SimError::Command { context: context.into(), message: m.0 })
    }
}

/// SUMO's arguments for a load. `sublane`: SUMO's sublane model (0.5 m), so that vehicles
/// stand where they are across a lane (a user's network, whose lanes may be wide; the
/// repository's road does without, as it was measured).
pub(super) fn base_args(net: &Path, routes: &Path, extra: &[PathBuf], seed: u64, step_length: f64, sublane: bool) -> Vec<String> {
    let files: Vec<String> = std::iter::once(routes).chain(extra.iter().map(PathBuf::as_path)).map(|p| p.display().to_string()).collect();
    let mut args = vec![
        "--net-file".into(),
        net.display().to_string(),
        "--route-files".into(),
        files.join(","),
        "--seed".into(),
        seed.to_string(),
        "--step-length".into(),
        format!("{step_length}"),
        "--no-step-log".into(),
        "true".into(),
        "--collision.action".into(),
        "warn".into(),
        "--collision.mingap-factor".into(),
        "0".into(),
        "--time-to-teleport".into(),
        "-1".into(),
        "--pedestrian.model".into(),
        "striping".into(),
    ];
    if sublane {
        args.extend(["--lateral-resolution".into(), "0.5".into()]);
    }
    args
}

/// Find a program on PATH (or an explicit path).
pub fn which(binary: &str) -> Option<PathBuf> {
    let p = Path::new(binary);
    if p.components().count() > 1 {
        return p.is_file().then(|| p.to_path_buf());
    }
    std::env::var_os("PATH").and_then(|paths| std::env::split_paths(&paths).map(|d| d.join(binary)).find(|f| f.is_file()))
}

impl Simulator for SumoSim {
    fn road(&self) -> &Road {
        &self.road
    }

    fn describe(&self) -> String {
        format!("{}, {}{}", self.version, self.placement, if self.gui { ", gui" } else { "" })
    }

    fn version(&self) -> String {
        self.version.clone()
    }

    fn start_episode(&mut self, start: &EpisodeStart) -> Result<(), SimError> {
        let routes = write_routes(self.dir.path(), &self.road, &self.ego_cfg, start)?;
        let mut args = base_args(&self.net, &routes, &self.route_files, start.seed, self.step_length, self.sublane);
        if self.gui {
            args.extend(["--start".into(), "--quit-on-end".into(), "--delay".into(), self.cfg.gui_delay_ms.to_string()]);
        }
        self.msg.reset();
        traci::push_command(&mut self.msg, c::CMD_LOAD, &traci::load_args(&args));
        let mut r = self.send("load")?;
        Self::status(&mut r, c::CMD_LOAD, "load")?;
        // The ego and the persons depart at time 0 and exist after the first step.
        traci::push_command(&mut self.msg, c::CMD_SIMSTEP, &traci::sim_step());
        let mut r = self.send("first step")?;
        Self::status(&mut r, c::CMD_SIMSTEP, "first step")?;
        // Subscriptions are lost on load and renewed here.
        traci::push_command(&mut self.msg, c::CMD_SUBSCRIBE_VEHICLE_VARIABLE, &traci::subscribe_vars(EGO, &EGO_VARS));
        traci::push_command(
            &mut self.msg,
            c::CMD_SUBSCRIBE_VEHICLE_CONTEXT,
            &traci::subscribe_context(EGO, c::CMD_GET_VEHICLE_VARIABLE, CONTEXT_RANGE, &CONTEXT_VARS),
        );
        traci::push_command(&mut self.msg, c::CMD_SUBSCRIBE_SIM_VARIABLE, &traci::subscribe_vars("", &[VAR_COLLIDING_VEHICLES_IDS]));
        traci::push_command(&mut self.msg, c::CMD_SET_VEHICLE_VARIABLE, &traci::set_int(c::VAR_SPEEDSETMODE, EGO, 0));
        traci::push_command(&mut self.msg, c::CMD_SET_VEHICLE_VARIABLE, &traci::set_int(c::VAR_LANECHANGE_MODE, EGO, 0));
        let mut r = self.send("subscriptions")?;
        let ctx = "ego subscription (did the ego depart?)";
        for id in [c::CMD_SUBSCRIBE_VEHICLE_VARIABLE, c::CMD_SUBSCRIBE_VEHICLE_CONTEXT, c::CMD_SUBSCRIBE_SIM_VARIABLE] {
            Self::status(&mut r, id, ctx)?;
            // Skip the subscription's first result block.
            let len = r.read_u8().map_err(Self::protocol(ctx))? as usize;
            let skip = if len == 0 { r.read_i32().map_err(Self::protocol(ctx))? as usize - 5 } else { len - 1 };
            for _ in 0..skip {
                r.read_u8().map_err(Self::protocol(ctx))?;
            }
        }
        Self::status(&mut r, c::CMD_SET_VEHICLE_VARIABLE, "ego speed mode")?;
        Self::status(&mut r, c::CMD_SET_VEHICLE_VARIABLE, "ego lane change mode")?;
        self.ped_angles = vec![0.0; start.pedestrians.len()];
        self.paced = self.gui.then(|| (Instant::now(), 0.0));
        self.shot = false;
        if self.gui && self.cfg.gui_zoom > 0.0 {
            self.follow_ego()?;
        }
        Ok(())
    }

    fn step(&mut self, ego: &Ego, pedestrians: &[Pedestrian]) -> Result<StepReport, SimError> {
        // sumo-gui under TraCI runs as fast as the client steps it: pace it so that a
        // person can watch (sumo-gui's own delay only adds to this).
        let mut shot_due = false;
        if let Some((t0, sim)) = &mut self.paced {
            *sim += self.step_length;
            shot_due = !self.shot && !self.cfg.gui_screenshot.is_empty() && *sim >= self.cfg.gui_screenshot_at;
            if self.cfg.gui_speed > 0.0 {
                let due = Duration::from_secs_f64(*sim / self.cfg.gui_speed);
                if let Some(wait) = due.checked_sub(t0.elapsed()) {
                    std::thread::sleep(wait);
                }
            }
        }
        if shot_due {
            self.screenshot()?;
        }
        let path = self.road.path.as_ref();
        let (front, heading) = crate::simulator::ego_front(path, ego);
        let lane = self.road.nearest_road_lane(ego.y).map_or(-1, |l| l.index);
        let edge = self.road.edge.clone();
        traci::push_command(
            &mut self.msg,
            c::CMD_SET_VEHICLE_VARIABLE,
            &traci::move_to_xy(EGO, &edge, Some(lane), front.0, front.1, sumo_angle(heading), 2),
        );
        if self.ped_angles.len() < pedestrians.len() {
            self.ped_angles.resize(pedestrians.len(), 0.0);
        }
        for (p, angle) in pedestrians.iter().zip(self.ped_angles.iter_mut()) {
            let (x, y, walking) = crate::simulator::pedestrian_in_world(path, p);
            if let Some(a) = walking {
                *angle = sumo_angle(a);
            }
            traci::push_command(&mut self.msg, c::CMD_SET_PERSON_VARIABLE, &traci::move_to_xy(&p.id, &edge, None, x, y, *angle, 2));
        }
        traci::push_command(&mut self.msg, c::CMD_SIMSTEP, &traci::sim_step());
        let mut r = self.send("step")?;
        // One status per command, in order; an error does not stop the later ones.
        Self::status(&mut r, c::CMD_SET_VEHICLE_VARIABLE, "moveToXY of the ego")?;
        for p in pedestrians {
            traci::read_status(&mut r, c::CMD_SET_PERSON_VARIABLE)
                .map_err(Self::protocol("step"))?
                .map_err(|m| SimError::Command { context: format!("moveToXY of pedestrian {}", p.id), message: m.0 })?;
        }
        Self::status(&mut r, c::CMD_SIMSTEP, "step")?;
        let subs = traci::read_subscriptions(&mut r).map_err(Self::protocol("step results"))?;
        Ok(step_report(subs, ego.length)?.in_frame(self.road.path.as_ref()))
    }
}

/// The step's subscription results as a report: the ego's rear-axle position and lane
/// (SUMO reports the front), the colliding vehicles, and the other vehicles in range
/// (sorted by id; the scenario's parked vehicles left out).
fn step_report(subs: Vec<SubscriptionResult>, ego_length: f64) -> Result<StepReport, SimError> {
    let mut report = StepReport { ego_lane: i32::MIN, ..StepReport::default() };
    let mut saw_ego = false;
    for s in subs {
        match s {
            SubscriptionResult::Variables { response: c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, object, values } if object == EGO => {
                saw_ego = true;
                let mut angle = 90.0;
                let mut pos = (0.0, 0.0);
                for (var, v) in values {
                    match (var, v) {
                        (c::VAR_POSITION, Value::Pos(x, y)) => pos = (x, y),
                        (c::VAR_ANGLE, Value::Double(a)) => angle = a,
                        (c::VAR_LANE_INDEX, Value::Int(l)) => report.ego_lane = l,
                        _ => {}
                    }
                }
                let h = heading_from_sumo(angle);
                report.ego_xy = (pos.0 - h.cos() * ego_length / 2.0, pos.1 - h.sin() * ego_length / 2.0);
            }
            SubscriptionResult::Variables { response: c::RESPONSE_SUBSCRIBE_SIM_VARIABLE, values, .. } => {
                for (var, v) in values {
                    if let (VAR_COLLIDING_VEHICLES_IDS, Value::StringList(ids)) = (var, v) {
                        report.colliding = ids;
                    }
                }
            }
            SubscriptionResult::Context { objects, .. } => {
                // parked vehicles are the scenario's, reported as such
                let others = objects.into_iter().filter(|(id, _)| id != EGO && !id.starts_with(crate::simulator::PARKED_PREFIX));
                report.vehicles.extend(others.map(|(id, values)| vehicle(id, values)));
            }
            _ => {}
        }
    }
    if !saw_ego {
        return Err(SimError::Command { context: "step".into(), message: "SUMO no longer reports the ego vehicle".into() });
    }
    report.vehicles.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(report)
}

/// A vehicle from its context subscription's values, placed at its centre (SUMO reports
/// the front).
fn vehicle(id: String, values: Vec<(u8, Value)>) -> Vehicle {
    let mut v = Vehicle { id, x: 0.0, y: 0.0, heading: 0.0, speed: 0.0, lane: -1, length: 5.0, width: 1.8 };
    let mut front = (0.0, 0.0);
    for (var, val) in values {
        match (var, val) {
            (c::VAR_POSITION, Value::Pos(x, y)) => front = (x, y),
            (c::VAR_SPEED, Value::Double(s)) => v.speed = s,
            (c::VAR_ANGLE, Value::Double(a)) => v.heading = heading_from_sumo(a),
            (c::VAR_LANE_INDEX, Value::Int(l)) => v.lane = l,
            (c::VAR_LENGTH, Value::Double(l)) => v.length = l,
            (c::VAR_WIDTH, Value::Double(w)) => v.width = w,
            _ => {}
        }
    }
    v.x = front.0 - v.heading.cos() * v.length / 2.0;
    v.y = front.1 - v.heading.sin() * v.length / 2.0;
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_convert_both_ways() {
        assert!((sumo_angle(0.0) - 90.0).abs() < 1e-12);
        assert!((sumo_angle(std::f64::consts::FRAC_PI_2) - 0.0).abs() < 1e-12);
        for h in [-0.3, 0.0, 0.2, 1.0] {
            assert!((heading_from_sumo(sumo_angle(h)) - h).abs() < 1e-9);
        }
    }
}
