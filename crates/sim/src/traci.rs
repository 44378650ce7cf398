//! TraCI wire layer over our own socket (with timeouts), using traci-rs's `Storage` for
//! the big-endian encoding. Commands are appended into one outgoing message so that a
//! simulation step — ego move, pedestrian moves, step — costs one round trip.

use std::io::{Read, Write};
use std::net::{Ipv4Addr, SocketAddr, TcpStream};
use std::time::{Duration, Instant};
use traci_rs::constants as c;
use traci_rs::storage::Storage;
pub use traci_rs::TraciError;

/// Simulation variable: ids of vehicles in a collision this step (missing from traci-rs).
pub const VAR_COLLIDING_VEHICLES_IDS: u8 = 0x81;
/// Context subscription response for vehicles.
pub const RESPONSE_SUBSCRIBE_VEHICLE_CONTEXT: u8 = c::RESPONSE_SUBSCRIBE_VEHICLE_CONTEXT;

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Pos(f64, f64),
    Double(f64),
    Int(i32),
    Byte(i32),
    String(String),
    StringList(Vec<String>),
    Polygon(Vec<(f64, f64)>),
    Other(u8),
}

impl Value {
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Double(v) => Some(v),
            Value::Int(v) => Some(v as f64),
            _ => None,
        }
    }
}

pub fn read_value(s: &mut Storage) -> Result<Value, TraciError> {
    let t = s.read_u8()?;
    Ok(match t {
        c::POSITION_2D => Value::Pos(s.read_f64()?, s.read_f64()?),
        0x03 => {
            let v = Value::Pos(s.read_f64()?, s.read_f64()?);
            s.read_f64()?;
            v
        }
        c::TYPE_DOUBLE => Value::Double(s.read_f64()?),
        c::TYPE_INTEGER => Value::Int(s.read_i32()?),
        c::TYPE_BYTE => Value::Byte(s.read_byte()?),
        c::TYPE_UBYTE => Value::Byte(s.read_u8()? as i32),
        c::TYPE_STRING => Value::String(s.read_string()?),
        c::TYPE_STRINGLIST => Value::StringList(s.read_string_list()?),
        c::TYPE_POLYGON => {
            let n = s.read_u8()?;
            let mut pts = Vec::with_capacity(n as usize);
            for _ in 0..n {
                pts.push((s.read_f64()?, s.read_f64()?));
            }
            Value::Polygon(pts)
        }
        c::TYPE_COLOR => {
            for _ in 0..4 {
                s.read_u8()?;
            }
            Value::Other(t)
        }
        other => return Err(TraciError::Protocol(format!("unsupported TraCI value type 0x{other:02x}"))),
    })
}

/// Append one command (length, id, content) to a message.
pub fn push_command(msg: &mut Storage, id: u8, content: &Storage) {
    let len = 2 + content.len();
    if len <= 255 {
        msg.write_u8(len as u8);
    } else {
        msg.write_u8(0);
        msg.write_i32((len + 4) as i32);
    }
    msg.write_u8(id);
    msg.write_packet(content.as_bytes());
}

/// Content of a moveToXY command for a vehicle (with lane) or a person (without).
pub fn move_to_xy(object: &str, edge: &str, lane: Option<i32>, x: f64, y: f64, sumo_angle: f64, keep_route: i32) -> Storage {
    let mut s = Storage::new();
    s.write_u8(c::MOVE_TO_XY);
    s.write_string(object);
    s.write_u8(c::TYPE_COMPOUND);
    s.write_i32(if lane.is_some() { 7 } else { 6 });
    s.write_u8(c::TYPE_STRING);
    s.write_string(edge);
    if let Some(l) = lane {
        s.write_u8(c::TYPE_INTEGER);
        s.write_i32(l);
    }
    for v in [x, y, sumo_angle] {
        s.write_u8(c::TYPE_DOUBLE);
        s.write_f64(v);
    }
    s.write_u8(c::TYPE_BYTE);
    s.write_u8(keep_route as u8);
    s.write_u8(c::TYPE_DOUBLE);
    s.write_f64(100.0);
    s
}

/// Content of a subscription over the whole simulation: variables of `object`, or with
/// `context` (domain, range) the variables of every object of that domain around it.
fn subscribe(object: &str, context: Option<(u8, f64)>, vars: &[u8]) -> Storage {
    let mut s = Storage::new();
    s.write_f64(0.0);
    s.write_f64(1e9);
    s.write_string(object);
    if let Some((domain, range)) = context {
        s.write_u8(domain);
        s.write_f64(range);
    }
    s.write_u8(vars.len() as u8);
    for v in vars {
        s.write_u8(*v);
    }
    s
}

pub fn subscribe_vars(object: &str, vars: &[u8]) -> Storage {
    subscribe(object, None, vars)
}

pub fn subscribe_context(object: &str, domain: u8, range: f64, vars: &[u8]) -> Storage {
    subscribe(object, Some((domain, range)), vars)
}

/// Content of a get command.
pub fn get_var(var: u8, object: &str) -> Storage {
    let mut s = Storage::new();
    s.write_u8(var);
    s.write_string(object);
    s
}

/// The head of a set command's content: the variable, the object and the value's type
/// (the value follows).
fn set_head(var: u8, object: &str, value_type: u8) -> Storage {
    let mut s = Storage::new();
    s.write_u8(var);
    s.write_string(object);
    s.write_u8(value_type);
    s
}

/// Content of a set command with an integer value.
pub fn set_int(var: u8, object: &str, value: i32) -> Storage {
    let mut s = set_head(var, object, c::TYPE_INTEGER);
    s.write_i32(value);
    s
}

/// Content of a set command with a string value.
pub fn set_string(var: u8, object: &str, value: &str) -> Storage {
    let mut s = set_head(var, object, c::TYPE_STRING);
    s.write_string(value);
    s
}

/// Content of a set command with a double value.
pub fn set_double(var: u8, object: &str, value: f64) -> Storage {
    let mut s = set_head(var, object, c::TYPE_DOUBLE);
    s.write_f64(value);
    s
}

/// Content of sumo-gui's screenshot command: the view `view` into `file` (PNG by its
/// extension), at the view's own size.
pub fn screenshot(view: &str, file: &str) -> Storage {
    let mut s = set_head(c::VAR_SCREENSHOT, view, c::TYPE_COMPOUND);
    s.write_i32(3);
    s.write_u8(c::TYPE_STRING);
    s.write_string(file);
    for size in [-1, -1] {
        s.write_u8(c::TYPE_INTEGER);
        s.write_i32(size);
    }
    s
}

pub fn sim_step() -> Storage {
    let mut s = Storage::new();
    s.write_f64(0.0);
    s
}

pub fn load_args(args: &[String]) -> Storage {
    let mut s = Storage::new();
    s.write_u8(c::TYPE_STRINGLIST);
    s.write_string_list(args);
    s
}

/// An error status SUMO answered a command with (its description).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct CommandFailed(pub String);

/// Read one command's status from a response: the outer error when the bytes are wrong,
/// the inner one when SUMO answered with an error status.
pub fn read_status(s: &mut Storage, expected: u8) -> Result<Result<(), CommandFailed>, TraciError> {
    let len = s.read_u8()?;
    if len == 0 {
        s.read_i32()?;
    }
    let id = s.read_u8()?;
    let result = s.read_u8()?;
    let description = s.read_string()?;
    if id != expected {
        return Err(TraciError::Protocol(format!("status for command 0x{id:02x} where 0x{expected:02x} was expected")));
    }
    Ok(match result {
        c::RTYPE_OK => Ok(()),
        c::RTYPE_NOTIMPLEMENTED => Err(CommandFailed(format!("not implemented: {description}"))),
        _ => Err(CommandFailed(description)),
    })
}

/// The header of a command's result block (after its status): length and response id.
pub fn read_result_header(s: &mut Storage) -> Result<u8, TraciError> {
    let len = s.read_u8()?;
    if len == 0 {
        s.read_i32()?;
    }
    s.read_u8()
}

/// One subscription result of a step.
#[derive(Debug, Clone, PartialEq)]
pub enum SubscriptionResult {
    Variables { response: u8, object: String, values: Vec<(u8, Value)> },
    Context { response: u8, object: String, objects: Vec<(String, Vec<(u8, Value)>)> },
}

pub fn read_subscriptions(s: &mut Storage) -> Result<Vec<SubscriptionResult>, TraciError> {
    let n = s.read_i32()?;
    let mut out = Vec::with_capacity(n.max(0) as usize);
    for _ in 0..n {
        let response = read_result_header(s)?;
        let object = s.read_string()?;
        let is_context = (0x90..=0x9f).contains(&response);
        if is_context {
            let _domain = s.read_u8()?;
            let nvars = s.read_u8()? as usize;
            let nobj = s.read_i32()?;
            let mut objects = Vec::with_capacity(nobj.max(0) as usize);
            for _ in 0..nobj {
                let id = s.read_string()?;
                let mut values = Vec::with_capacity(nvars);
                for _ in 0..nvars {
                    let var = s.read_u8()?;
                    let status = s.read_u8()?;
                    let v = read_value(s)?;
                    if status == c::RTYPE_OK {
                        values.push((var, v));
                    }
                }
                objects.push((id, values));
            }
            out.push(SubscriptionResult::Context { response, object, objects });
        } else {
            let nvars = s.read_u8()? as usize;
            let mut values = Vec::with_capacity(nvars);
            for _ in 0..nvars {
                let var = s.read_u8()?;
                let status = s.read_u8()?;
                let v = read_value(s)?;
                if status == c::RTYPE_OK {
                    values.push((var, v));
                }
            }
            out.push(SubscriptionResult::Variables { response, object, values });
        }
    }
    Ok(out)
}

/// A TraCI connection with read/write timeouts.
pub struct Connection {
    stream: TcpStream,
    header: [u8; 4],
    frame: Vec<u8>,
}

impl Connection {
    /// Connect to 127.0.0.1:port, retrying until `deadline`; `alive` is polled between
    /// attempts so a server that died is reported at once instead of at the deadline.
    pub fn connect(port: u16, deadline: Instant, io_timeout: Duration, mut alive: impl FnMut() -> bool) -> std::io::Result<Connection> {
        let addr = SocketAddr::from((Ipv4Addr::LOCALHOST, port));
        let mut wait = Duration::from_millis(5);
        loop {
            match TcpStream::connect_timeout(&addr, Duration::from_millis(500)) {
                Ok(stream) => {
                    stream.set_nodelay(true)?;
                    stream.set_read_timeout(Some(io_timeout))?;
                    stream.set_write_timeout(Some(io_timeout))?;
                    return Ok(Connection { stream, header: [0; 4], frame: Vec::with_capacity(4096) });
                }
                Err(e) => {
                    if !alive() {
                        return Err(std::io::Error::new(std::io::ErrorKind::ConnectionRefused, "server process exited"));
                    }
                    if Instant::now() + wait > deadline {
                        return Err(e);
                    }
                    std::thread::sleep(wait);
                    wait = (wait * 2).min(Duration::from_millis(100));
                }
            }
        }
    }

    /// Send one message and read its response.
    pub fn exchange(&mut self, msg: &Storage) -> std::io::Result<Storage> {
        let total = (msg.len() + 4) as u32;
        self.frame.clear();
        self.frame.extend_from_slice(&total.to_be_bytes());
        self.frame.extend_from_slice(msg.as_bytes());
        self.stream.write_all(&self.frame)?;
        self.stream.read_exact(&mut self.header)?;
        let len = u32::from_be_bytes(self.header) as usize;
        if !(4..=64 << 20).contains(&len) {
            return Err(std::io::Error::new(std::io::ErrorKind::InvalidData, format!("bad TraCI message length {len}")));
        }
        let mut payload = vec![0u8; len - 4];
        self.stream.read_exact(&mut payload)?;
        Ok(Storage::from_bytes(payload))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_commands_use_the_extended_length() {
        let mut content = Storage::new();
        content.write_packet(&[7u8; 300]);
        let mut msg = Storage::new();
        push_command(&mut msg, 0xc4, &content);
        let b = msg.as_bytes();
        assert_eq!(b[0], 0);
        assert_eq!(i32::from_be_bytes([b[1], b[2], b[3], b[4]]), 306);
        assert_eq!(b[5], 0xc4);
        let mut short = Storage::new();
        push_command(&mut short, 0x02, &sim_step());
        assert_eq!(short.as_bytes()[0], 10);
    }

    #[test]
    fn ego_move_command_size() {
        // Ego (67 bytes with id "ego" and edge "road"), one person (63 with id "ped0"),
        // the step (10) and the 4-byte length: one small message per step.
        let mut msg = Storage::new();
        push_command(&mut msg, c::CMD_SET_VEHICLE_VARIABLE, &move_to_xy("ego", "road", Some(2), 1.0, 2.0, 90.0, 2));
        push_command(&mut msg, c::CMD_SET_PERSON_VARIABLE, &move_to_xy("ped0", "road", None, 1.0, 2.0, 0.0, 2));
        push_command(&mut msg, c::CMD_SIMSTEP, &sim_step());
        assert_eq!(msg.len() + 4, 144);
    }

    #[test]
    fn status_and_values_parse() {
        let mut s = Storage::new();
        s.write_u8(1 + 1 + 1 + 4 + 3);
        s.write_u8(0x02);
        s.write_u8(0xff);
        s.write_string("bad");
        s.write_u8(c::TYPE_DOUBLE);
        s.write_f64(2.5);
        let mut r = Storage::from_bytes(s.as_bytes().to_vec());
        assert_eq!(read_status(&mut r, 0x02).unwrap(), Err(CommandFailed("bad".to_string())));
        assert_eq!(read_value(&mut r).unwrap(), Value::Double(2.5));
    }
}
