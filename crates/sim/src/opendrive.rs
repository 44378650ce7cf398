//! An OpenDRIVE road, or an OpenStreetMap map, as a SUMO network: converted by netconvert
//! once, with its sidewalks and crossings guessed, and kept under a cache folder by the
//! content hash of the file (and of the options), so the next run of any scenario on the
//! same road reads it at once.

use crate::network::sumo_home;
use crate::simulator::SimError;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::Command;

/// netconvert's options for an OpenDRIVE import; part of the cache key. OpenDRIVE's
/// coordinates are kept (no offset), and each lane keeps its road and lane id as its
/// `origId` parameter (`0_-1`: road 0, lane -1; a guessed sidewalk carries the id of the
/// lane it was added beside, and allows only pedestrians).
const OPTIONS: [&str; 5] =
    ["--sidewalks.guess", "--crossings.guess", "--no-turnarounds", "--offset.disable-normalization", "--output.original-names"];

/// netconvert's options for an OpenStreetMap import: the sidewalks the map tags, and guessed
/// where it tags none, with crossings at the junctions (Debian's SUMO 1.15 has no
/// `--osm.crossings`); part of the cache key.
const OSM_OPTIONS: [&str; 6] =
    ["--osm.sidewalks", "--sidewalks.guess", "--crossings.guess", "--no-turnarounds", "--geometry.remove", "--output.original-names"];

/// A converted network, and whether this call ran netconvert (false: from the cache).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Converted {
    pub net: PathBuf,
    pub converted: bool,
}

/// The SUMO network of the OpenDRIVE file `xodr`, from `cache` (made if missing) or
/// converted with `netconvert` into it.
pub fn network(xodr: &Path, cache: &Path, netconvert: &str) -> Result<Converted, SimError> {
    convert(xodr, "--opendrive-files", &OPTIONS, cache, netconvert)
}

/// The SUMO network of the OpenStreetMap file `osm`, as [`network`] does it.
pub fn osm_network(osm: &Path, cache: &Path, netconvert: &str) -> Result<Converted, SimError> {
    convert(osm, "--osm-files", &OSM_OPTIONS, cache, netconvert)
}

fn convert(xodr: &Path, input: &str, options: &[&str], cache: &Path, netconvert: &str) -> Result<Converted, SimError> {
    let io = |what: String| move |e: std::io::Error| SimError::Io(format!("{what}: {e}"));
    let text = std::fs::read(xodr).map_err(io(format!("cannot read the road {}", xodr.display())))?;
    let mut hash = Sha256::new();
    hash.update(&text);
    for o in options {
        hash.update(o.as_bytes());
    }
    let key: String = hash.finalize().iter().take(8).map(|b| format!("{b:02x}")).collect();
    let stem = xodr.file_stem().map_or("road".into(), |s| s.to_string_lossy().to_string());
    let net = cache.join(format!("{stem}-{key}.net.xml"));
    if net.is_file() {
        return Ok(Converted { net, converted: false });
    }
    std::fs::create_dir_all(cache).map_err(io(format!("cannot create the network cache {}", cache.display())))?;
    // Written beside, then renamed: a run stopped mid-way leaves no half network behind.
    let partial = cache.join(format!("{stem}-{key}.{}.partial.net.xml", std::process::id()));
    let output = Command::new(netconvert)
        .env("SUMO_HOME", sumo_home())
        .arg(input)
        .arg(xodr)
        .args(options)
        .arg("--output-file")
        .arg(&partial)
        .output()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => SimError::NotFound { binary: netconvert.into() },
            _ => SimError::Netconvert { context: netconvert.into(), message: e.to_string() },
        })?;
    let said = String::from_utf8_lossy(&output.stderr).trim().to_string();
    if !output.status.success() || !partial.is_file() {
        let _ = std::fs::remove_file(&partial);
        let hint = if said.contains("Edge has no lanes") || said.contains("type map") || said.contains("types could not be loaded") {
            format!(" (netconvert's OpenDRIVE type maps are missing under {}/data/typemap: install the Debian package sumo-tools, or run scripts/setup)", sumo_home())
        } else {
            String::new()
        };
        let said = if said.is_empty() { "it wrote no network".to_string() } else { said };
        return Err(SimError::Netconvert { context: xodr.display().to_string(), message: format!("{said}{hint}") });
    }
    std::fs::rename(&partial, &net).map_err(io(format!("cannot move {} into place", partial.display())))?;
    Ok(Converted { net, converted: true })
}

/// The SUMO edge that holds lane `lane` of OpenDRIVE road `road` in the converted network
/// `net` (the edge of the lane whose `origId` is `road_lane`, not the sidewalk netconvert
/// guessed beside it, which carries the same id).
pub fn edge_of(net: &Path, road: &str, lane: i32) -> Result<String, SimError> {
    let bad = |message: String| SimError::Netconvert { context: net.display().to_string(), message };
    let text = std::fs::read_to_string(net).map_err(|e| SimError::Io(format!("cannot read the network {}: {e}", net.display())))?;
    let doc = roxmltree::Document::parse(&text).map_err(|e| bad(format!("not a SUMO network: {e}")))?;
    let orig = format!("{road}_{lane}");
    doc.descendants()
        .filter(|n| n.has_tag_name("lane") && n.attribute("allow") != Some("pedestrian"))
        .find(|n| {
            n.children().any(|p| p.has_tag_name("param") && p.attribute("key") == Some("origId") && p.attribute("value") == Some(&orig))
        })
        .and_then(|n| n.parent())
        .and_then(|e| e.attribute("id"))
        .map(String::from)
        .ok_or_else(|| bad(format!("no SUMO lane holds lane {lane} of road {road} (origId {orig})")))
}
