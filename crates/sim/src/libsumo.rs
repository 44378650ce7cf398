//! SUMO in this process: SUMO's C++ library (libsumocpp) through the shim build.rs
//! compiles (`libsumo_shim.cpp`), opened at run time, so that a crosswalk that never picks
//! this backend never loads SUMO. The same operations as the TraCI backend — `load` for each
//! episode, moveToXY of the ego and the pedestrians, a step, the ego's, its context's and
//! the colliding vehicles' subscriptions — as direct calls, with no socket. SUMO's library
//! holds one simulation per process: a second one here is refused.

use crate::config::{EgoConfig, SimConfig};
use crate::network::{build_network, write_routes};
use crate::simulator::{EpisodeStart, SimError, Simulator, StepReport};
use crate::sumo::{base_args, heading_from_sumo, sumo_angle, CONTEXT_RANGE, EGO};
use crosswalk_base::process::{current_core, pin_current_thread};
use crosswalk_base::world::{Ego, Lane, Pedestrian, Road, Vehicle};
use std::ffi::{c_char, c_int, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// Added to every load: SUMO's warnings (emergency braking of the driven ego, …) would go
/// to this process's stderr; the TraCI backend keeps them in SUMO's log file.
const QUIET: [&str; 2] = ["--no-warnings", "true"];

/// The one simulation this process may hold.
static IN_USE: AtomicBool = AtomicBool::new(false);

type TextFn = unsafe extern "C" fn(*mut c_char, usize, *mut c_char, usize) -> c_int;
/// `cw_read(skip, ego4, rows, cap, nrows, ids, idslen, colliding, collen, err, errlen)`.
type ReadFn = unsafe extern "C" fn(
    *const c_char,
    *mut f64,
    *mut f64,
    usize,
    *mut usize,
    *mut c_char,
    usize,
    *mut c_char,
    usize,
    *mut c_char,
    usize,
) -> c_int;

/// Numbers per vehicle row of `cw_read`: x y speed angle lane length width.
const ROW: usize = 7;

/// The shim's functions (C ABI, see libsumo_shim.cpp), with the library kept open.
struct Api {
    _lib: libloading::Library,
    version: TextFn,
    load: unsafe extern "C" fn(c_int, *const *const c_char, *mut c_char, usize) -> c_int,
    step: unsafe extern "C" fn(*mut c_char, usize) -> c_int,
    setup_ego: unsafe extern "C" fn(f64, *mut c_char, usize) -> c_int,
    move_vehicle: unsafe extern "C" fn(*const c_char, *const c_char, c_int, f64, f64, f64, c_int, *mut c_char, usize) -> c_int,
    move_person: unsafe extern "C" fn(*const c_char, *const c_char, f64, f64, f64, c_int, *mut c_char, usize) -> c_int,
    read: ReadFn,
    lanes: TextFn,
    close: unsafe extern "C" fn(*mut c_char, usize) -> c_int,
}

/// Why this program has no libsumo backend, or None when it has one.
pub fn missing() -> Option<crate::shim::ShimError> {
    crate::shim::libsumo_shim().err()
}

/// The shim when this program has the libsumo backend, else the error that says why.
pub fn available() -> Result<PathBuf, SimError> {
    crate::shim::libsumo_shim().map_err(|why| SimError::Io(format!("{why}; use --sim traci")))
}

impl Api {
    fn open() -> Result<Api, SimError> {
        let shim = available()?;
        let unavailable =
            |e: libloading::Error| SimError::Io(format!("cannot open the libsumo shim {}: {e}; use --sim traci", shim.display()));
        // SAFETY: the shim is ours, built by build.rs against the installed libsumocpp; its
        // functions have the C signatures declared here (libsumo_shim.cpp).
        unsafe {
            let lib = libloading::Library::new(&shim).map_err(unavailable)?;
            macro_rules! f {
                ($name:literal) => {
                    *lib.get(concat!($name, "\0").as_bytes()).map_err(unavailable)?
                };
            }
            Ok(Api {
                version: f!("cw_version"),
                load: f!("cw_load"),
                step: f!("cw_step"),
                setup_ego: f!("cw_setup_ego"),
                move_vehicle: f!("cw_move_vehicle"),
                move_person: f!("cw_move_person"),
                read: f!("cw_read"),
                lanes: f!("cw_lanes"),
                close: f!("cw_close"),
                _lib: lib,
            })
        }
    }
}

pub struct LibsumoSim {
    api: Api,
    road: Road,
    dir: tempfile::TempDir,
    net: PathBuf,
    /// SUMO's sublane model is on (a network file given, not the repository's road).
    sublane: bool,
    /// Route files of vehicles beside the ego, loaded with each episode.
    route_files: Vec<PathBuf>,
    ego_cfg: EgoConfig,
    step_length: f64,
    pinned_core: Option<usize>,
    version: String,
    ped_angles: Vec<f64>,
    err: Vec<u8>,
    text: Vec<u8>,
    /// The road's edge, the ego's id and the parked vehicles' id prefix (they are the
    /// scenario's, reported as such, not as traffic) as C strings, made once.
    edge_c: CString,
    ego_c: CString,
    parked_c: CString,
    /// What `cw_read` fills: the vehicles' rows, their ids, the colliding ids.
    rows: Vec<f64>,
    ids: Vec<u8>,
    crashed: Vec<u8>,
    trace: Option<Trace>,
}

/// A log of the calls made into SUMO's library, for a peer to replay the same run
/// (`crosswalk bench sim --trace DIR`; scripts/bench-peers). In DIR: `road.net.xml`, each
/// episode's routes as `episode-N.rou.xml`, and `calls.tsv`, a call a line, fields split
/// by tabs: `load ARGS...` (files named relative to DIR), `step` (a step whose state is
/// not read), `subscribe RANGE` (the ego's, its context's and the colliding vehicles'
/// subscriptions, and the ego's speed and lane-change modes), `vehicle ID EDGE LANE X Y
/// ANGLE KEEP` and `person ID EDGE X Y ANGLE KEEP` (moveToXY), `stepread` (a step and the
/// reads of the three subscriptions).
struct Trace {
    dir: PathBuf,
    calls: std::io::BufWriter<std::fs::File>,
    episodes: usize,
}

impl Trace {
    fn line(&mut self, fields: std::fmt::Arguments) {
        use std::io::Write as _;
        let _ = self.calls.write_fmt(fields);
        let _ = self.calls.write_all(b"\n");
    }
}

/// A C string of an id or a path (SUMO's never hold a NUL).
fn c(s: &str) -> CString {
    CString::new(s.replace('\0', "")).unwrap_or_default()
}

impl LibsumoSim {
    pub fn launch(config: &SimConfig, net_dir: &Path) -> Result<LibsumoSim, SimError> {
        let api = Api::open()?;
        if IN_USE.swap(true, Ordering::SeqCst) {
            return Err(SimError::Io("SUMO's library holds one simulation per process, and this one has it already".into()));
        }
        let dir = tempfile::Builder::new()
            .prefix("crosswalk-libsumo-")
            .tempdir()
            .map_err(|e| SimError::Io(format!("cannot create a work folder for SUMO: {e}")))?;
        let cfg = &config.sumo;
        let netconvert = crate::network::netconvert_beside(&cfg.binary);
        let net = build_network(net_dir, dir.path(), &netconvert)?;
        let pinned_core = cfg.pin_same_core.then(|| cfg.pin_core.or_else(current_core)).flatten();
        if let Some(core) = pinned_core {
            pin_current_thread(core);
        }
        let mut sim = LibsumoSim {
            api,
            road: Road::of_lanes("", 0.0, vec![]),
            dir,
            net,
            sublane: net_dir.is_file(),
            route_files: config.route_files.clone(),
            ego_cfg: config.ego.clone(),
            step_length: config.step_length,
            pinned_core,
            version: String::new(),
            ped_angles: vec![],
            err: vec![0; 4096],
            text: vec![0; 1 << 16],
            edge_c: CString::default(),
            ego_c: c(EGO),
            parked_c: c(crate::simulator::PARKED_PREFIX),
            rows: vec![0.0; ROW * 64],
            ids: vec![0; 4096],
            crashed: vec![0; 1024],
            trace: None,
        };
        let routes = sim.dir.path().join("episode.rou.xml");
        std::fs::write(&routes, "<routes/>\n").map_err(|e| SimError::Io(format!("cannot write {}: {e}", routes.display())))?;
        let args = base_args(&sim.net, &routes, &[], 0, sim.step_length, sim.sublane);
        sim.load(&args, "the network")?;
        let version = sim.text_call("version", sim.api.version)?;
        sim.version = version.replace(" (TraCI API ", " (libsumo, API ");
        sim.road = sim.query_road(config.ego_edge.as_deref())?;
        if sim.sublane {
            sim.road =
                crate::route::Network::read(&sim.net)?.road_in_frame(std::mem::replace(&mut sim.road, Road::of_lanes("", 0.0, vec![])))?;
        }
        sim.edge_c = c(&sim.road.edge);
        Ok(sim)
    }

    /// From now on, log every call into SUMO's library in `dir` (see [`Trace`]).
    pub fn trace_into(&mut self, dir: &Path) -> Result<(), SimError> {
        let io = |what: &Path, e: std::io::Error| SimError::Io(format!("cannot write the trace {}: {e}", what.display()));
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let net = dir.join("road.net.xml");
        std::fs::copy(&self.net, &net).map_err(|e| io(&net, e))?;
        let path = dir.join("calls.tsv");
        let calls = std::fs::File::create(&path).map_err(|e| io(&path, e))?;
        self.trace = Some(Trace { dir: dir.to_path_buf(), calls: std::io::BufWriter::new(calls), episodes: 0 });
        Ok(())
    }

    /// The args of a load as the trace names them: its files relative to the trace folder.
    fn trace_load(&mut self, args: &[String], routes: &Path) -> Result<(), SimError> {
        let Some(t) = self.trace.as_mut() else { return Ok(()) };
        t.episodes += 1;
        let name = format!("episode-{}.rou.xml", t.episodes);
        std::fs::copy(routes, t.dir.join(&name)).map_err(|e| SimError::Io(format!("cannot write the trace: {e}")))?;
        let (net, routes) = (self.net.display().to_string(), routes.display().to_string());
        let args: Vec<&str> = args
            .iter()
            .map(|a| {
                if *a == net {
                    "road.net.xml"
                } else if *a == routes {
                    name.as_str()
                } else {
                    a.as_str()
                }
            })
            .collect();
        t.line(format_args!("load\t{}\t{}", args.join("\t"), QUIET.join("\t")));
        Ok(())
    }

    fn error(&self, context: &str) -> SimError {
        let message = CStr::from_bytes_until_nul(&self.err).map_or_else(|_| "unknown".into(), |m| m.to_string_lossy().into_owned());
        SimError::Command { context: context.into(), message }
    }

    fn check(&self, rc: c_int, context: &str) -> Result<(), SimError> {
        if rc == 0 {
            Ok(())
        } else {
            Err(self.error(context))
        }
    }

    fn load(&mut self, args: &[String], context: &str) -> Result<(), SimError> {
        let mut args = args.to_vec();
        args.extend(QUIET.map(String::from));
        let owned: Vec<CString> = args.iter().map(|a| c(a)).collect();
        let ptrs: Vec<*const c_char> = owned.iter().map(|a| a.as_ptr()).collect();
        // SAFETY: `ptrs` points into `owned`, alive for the call; `err` is a buffer of its length.
        let rc = unsafe { (self.api.load)(ptrs.len() as c_int, ptrs.as_ptr(), self.err.as_mut_ptr().cast(), self.err.len()) };
        self.check(rc, &format!("load of {context}"))
    }

    /// A call that writes text into the buffer (grown until it fits).
    fn text_call(&mut self, context: &str, f: TextFn) -> Result<String, SimError> {
        loop {
            // SAFETY: both buffers are passed with their lengths.
            let rc = unsafe { f(self.text.as_mut_ptr().cast(), self.text.len(), self.err.as_mut_ptr().cast(), self.err.len()) };
            match rc {
                0 => {
                    let s = CStr::from_bytes_until_nul(&self.text).map_err(|_| self.error(context))?;
                    return Ok(s.to_string_lossy().into_owned());
                }
                -2 => self.text.resize(self.text.len() * 4, 0),
                _ => return Err(self.error(context)),
            }
        }
    }

    fn query_road(&mut self, ego_edge: Option<&str>) -> Result<Road, SimError> {
        let ctx = "road geometry query";
        let text = self.text_call(ctx, self.api.lanes)?;
        let bad = |m: String| SimError::Protocol { context: ctx.into(), message: m };
        let mut edges: Vec<String> = vec![];
        let mut lanes = vec![];
        for line in text.lines() {
            let f: Vec<&str> = line.split('\t').collect();
            let [edge, id, width, len, allowed, shape] = f[..] else { return Err(bad(format!("lane line `{line}`"))) };
            if !edges.iter().any(|e| e == edge) {
                edges.push(edge.to_string());
            }
            let index: i32 =
                id.strip_prefix(&format!("{edge}_")).and_then(|i| i.parse().ok()).ok_or_else(|| bad(format!("lane id {id}")))?;
            let num = |s: &str| s.parse::<f64>().map_err(|_| bad(format!("number `{s}` in `{line}`")));
            let points: Vec<(f64, f64)> = shape
                .split(';')
                .map(|p| p.split_once(',').ok_or_else(|| bad(format!("shape `{shape}`"))).and_then(|(x, y)| Ok((num(x)?, num(y)?))))
                .collect::<Result<_, _>>()?;
            let y = points.iter().map(|p| p.1).sum::<f64>() / points.len().max(1) as f64;
            let length = num(len)?;
            lanes.push((edge.to_string(), length, Lane { index, y_center: y, width: num(width)?, sidewalk: allowed == "pedestrian" }));
        }
        let (edge, onward) = crate::network::ego_route(&edges, ego_edge)?;
        let length = lanes.iter().find(|(e, _, _)| *e == edge).map_or(0.0, |l| l.1);
        let mut lanes: Vec<Lane> = lanes.into_iter().filter(|(e, _, _)| *e == edge).map(|(_, _, l)| l).collect();
        lanes.sort_by_key(|l| l.index);
        let edge = &edge;
        let road = Road { onward, ..Road::of_lanes(edge, length, lanes) };
        if road.road_lanes().count() == 0 {
            return Err(SimError::Command { context: ctx.into(), message: format!("edge {edge} has no road lanes") });
        }
        Ok(road)
    }
}

impl LibsumoSim {
    /// Move the ego and the pedestrians to their planned places, and step.
    fn move_actors(&mut self, ego: &Ego, pedestrians: &[Pedestrian]) -> Result<(), SimError> {
        let (front, heading) = crate::simulator::ego_front(self.road.path.as_ref(), ego);
        let lane = self.road.nearest_road_lane(ego.y).map_or(-1, |l| l.index);
        let (edge, ego_id) = (&self.edge_c, &self.ego_c);
        let (err, errlen) = (self.err.as_mut_ptr().cast::<c_char>(), self.err.len());
        // SAFETY: the C strings live for the calls; `err` is a buffer of `errlen`.
        let rc =
            unsafe { (self.api.move_vehicle)(ego_id.as_ptr(), edge.as_ptr(), lane, front.0, front.1, sumo_angle(heading), 2, err, errlen) };
        self.check(rc, "moveToXY of the ego")?;
        if let Some(t) = self.trace.as_mut() {
            let (edge, angle) = (&self.road.edge, sumo_angle(heading));
            t.line(format_args!("vehicle\t{EGO}\t{edge}\t{lane}\t{:?}\t{:?}\t{angle:?}\t2", front.0, front.1));
        }
        if self.ped_angles.len() < pedestrians.len() {
            self.ped_angles.resize(pedestrians.len(), 0.0);
        }
        for (i, p) in pedestrians.iter().enumerate() {
            let (x, y, walking) = crate::simulator::pedestrian_in_world(self.road.path.as_ref(), p);
            if let Some(a) = walking {
                self.ped_angles[i] = sumo_angle(a);
            }
            let id = c(&p.id);
            let (err, errlen) = (self.err.as_mut_ptr().cast::<c_char>(), self.err.len());
            // SAFETY: as above.
            let rc = unsafe { (self.api.move_person)(id.as_ptr(), edge.as_ptr(), x, y, self.ped_angles[i], 2, err, errlen) };
            self.check(rc, &format!("moveToXY of pedestrian {}", p.id))?;
            if let Some(t) = self.trace.as_mut() {
                let (edge, angle) = (&self.road.edge, self.ped_angles[i]);
                t.line(format_args!("person\t{}\t{edge}\t{x:?}\t{y:?}\t{angle:?}\t2", p.id));
            }
        }
        // SAFETY: as above.
        let rc = unsafe { (self.api.step)(self.err.as_mut_ptr().cast(), self.err.len()) };
        self.check(rc, "step")?;
        if let Some(t) = self.trace.as_mut() {
            t.line(format_args!("stepread"));
        }
        Ok(())
    }

    /// The step's results: the ego's rear-axle position and lane (SUMO reports the front),
    /// the colliding vehicles, and the other vehicles in range, sorted by id.
    fn read_step(&mut self, ego: &Ego) -> Result<StepReport, SimError> {
        let mut state = [0.0f64; 4];
        let mut n = 0usize;
        loop {
            let (err, errlen) = (self.err.as_mut_ptr().cast::<c_char>(), self.err.len());
            // SAFETY: every buffer is passed with its length (`rows` in rows of ROW).
            let rc = unsafe {
                (self.api.read)(
                    self.parked_c.as_ptr(),
                    state.as_mut_ptr(),
                    self.rows.as_mut_ptr(),
                    self.rows.len() / ROW,
                    &mut n,
                    self.ids.as_mut_ptr().cast(),
                    self.ids.len(),
                    self.crashed.as_mut_ptr().cast(),
                    self.crashed.len(),
                    err,
                    errlen,
                )
            };
            match rc {
                0 => break,
                1 => return Err(SimError::Command { context: "step".into(), message: "SUMO no longer reports the ego vehicle".into() }),
                -2 if n > self.rows.len() / ROW => self.rows.resize(n * ROW, 0.0),
                -2 => {
                    self.ids.resize(self.ids.len() * 4, 0);
                    self.crashed.resize(self.crashed.len() * 4, 0);
                }
                _ => return Err(self.error("the step's subscriptions")),
            }
        }
        let h = heading_from_sumo(state[2]);
        let mut report = StepReport {
            ego_lane: state[3] as i32,
            ego_xy: (state[0] - h.cos() * ego.length / 2.0, state[1] - h.sin() * ego.length / 2.0),
            ..StepReport::default()
        };
        let text = |b: &[u8]| CStr::from_bytes_until_nul(b).map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        report.colliding = text(&self.crashed).lines().map(String::from).collect();
        let ids = text(&self.ids);
        for (id, row) in ids.lines().zip(self.rows.chunks_exact(ROW)).take(n) {
            let (x, y, speed, angle, lane, length, width) = (row[0], row[1], row[2], row[3], row[4], row[5], row[6]);
            let heading = heading_from_sumo(angle);
            report.vehicles.push(Vehicle {
                id: id.to_string(),
                x: x - heading.cos() * length / 2.0,
                y: y - heading.sin() * length / 2.0,
                heading,
                speed,
                lane: lane as i32,
                length,
                width,
            });
        }
        report.vehicles.sort_by(|a, b| a.id.cmp(&b.id));
        Ok(report)
    }
}

impl Drop for LibsumoSim {
    fn drop(&mut self) {
        // SAFETY: `err` is a buffer of its length.
        unsafe { (self.api.close)(self.err.as_mut_ptr().cast(), self.err.len()) };
        IN_USE.store(false, Ordering::SeqCst);
    }
}

impl Simulator for LibsumoSim {
    fn road(&self) -> &Road {
        &self.road
    }

    fn describe(&self) -> String {
        match self.pinned_core {
            Some(core) => format!("{}, in process on core {core}", self.version),
            None => format!("{}, in process, unpinned", self.version),
        }
    }

    fn version(&self) -> String {
        self.version.clone()
    }

    fn start_episode(&mut self, start: &EpisodeStart) -> Result<(), SimError> {
        let routes = write_routes(self.dir.path(), &self.road, &self.ego_cfg, start)?;
        let args = base_args(&self.net, &routes, &self.route_files, start.seed, self.step_length, self.sublane);
        self.load(&args, "the episode")?;
        self.trace_load(&args, &routes)?;
        // The ego and the persons depart at time 0 and exist after the first step.
        // SAFETY: `err` is a buffer of its length.
        let rc = unsafe { (self.api.step)(self.err.as_mut_ptr().cast(), self.err.len()) };
        self.check(rc, "first step")?;
        // SAFETY: as above.
        let rc = unsafe { (self.api.setup_ego)(CONTEXT_RANGE, self.err.as_mut_ptr().cast(), self.err.len()) };
        self.check(rc, "ego subscription (did the ego depart?)")?;
        if let Some(t) = self.trace.as_mut() {
            t.line(format_args!("step"));
            t.line(format_args!("subscribe\t{CONTEXT_RANGE}"));
        }
        self.ped_angles = vec![0.0; start.pedestrians.len()];
        Ok(())
    }

    fn step(&mut self, ego: &Ego, pedestrians: &[Pedestrian]) -> Result<StepReport, SimError> {
        self.move_actors(ego, pedestrians)?;
        Ok(self.read_step(ego)?.in_frame(self.road.path.as_ref()))
    }
}
