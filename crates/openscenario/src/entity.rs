//! The scenario's entities as a simulator places them: what each is (a car, a cyclist, an
//! adult or a child on foot), its bounding box, and a vehicle's performance (the ego's
//! `maxDeceleration` bounds the planner's braking).

use crate::catalog::Catalogs;
use crate::params::Params;
use crate::xml::{child, Source, XoscError};

/// What an entity is, as the driver sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Car,
    Bicycle,
    Motorbike,
    /// On foot; `child` when its box is a child's (the suite's NCAP_Child, 1.154 m tall).
    Pedestrian {
        child: bool,
    },
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Car => "car",
            Kind::Bicycle => "cyclist",
            Kind::Motorbike => "motorcyclist",
            Kind::Pedestrian { child: true } => "child",
            Kind::Pedestrian { child: false } => "adult",
        }
    }

    /// A vulnerable road user: on foot or on two wheels.
    pub fn vulnerable(self) -> bool {
        !matches!(self, Kind::Car)
    }
}

/// A pedestrian this tall or shorter is a child, m (the EPTc is 1.154 m; the EPTa 1.8 m).
const CHILD_HEIGHT: f64 = 1.4;

/// One entity.
#[derive(Debug, Clone, PartialEq)]
pub struct Entity {
    pub name: String,
    pub kind: Kind,
    /// The catalog entry (or inline element) it was made from.
    pub model: String,
    pub length: f64,
    pub width: f64,
    pub height: f64,
    /// The box's centre ahead of the entity's reference point (a vehicle's rear axle), m.
    pub center_x: f64,
    /// A vehicle's performance: m/s, m/s², m/s² (None for a pedestrian).
    pub max_speed: Option<f64>,
    pub max_acceleration: Option<f64>,
    pub max_deceleration: Option<f64>,
}

/// The entities of a scenario's `Entities` element, in order.
pub fn read(src: &Source, entities: roxmltree::Node, scope: &Params, catalogs: &Catalogs) -> Result<Vec<Entity>, XoscError> {
    let mut out = Vec::new();
    for obj in crate::xml::children(entities, "ScenarioObject") {
        let name = scope.text(src, obj, "name")?;
        let e = if let Some(r) = child(obj, "CatalogReference") {
            catalogs.with_entry(src, r, scope, |file, node, own| entity(file, node, own, &name))?
        } else if let Some(node) = child(obj, "Vehicle").or_else(|| child(obj, "Pedestrian")) {
            entity(src, node, scope, &name)?
        } else {
            let what = crate::xml::elements(obj).next().map_or("nothing".to_string(), |e| format!("<{}>", e.tag_name().name()));
            return Err(
                src.unsupported(obj, format!("an entity made of {what} (a Vehicle, a Pedestrian or a CatalogReference to one is read)"))
            );
        };
        out.push(e);
    }
    Ok(out)
}

fn entity(src: &Source, node: roxmltree::Node, p: &Params, name: &str) -> Result<Entity, XoscError> {
    if !matches!(node.tag_name().name(), "Vehicle" | "Pedestrian") {
        return Err(src.unsupported(node, format!("an entity that is a {} (vehicles and pedestrians are read)", node.tag_name().name())));
    }
    let model = p.text(src, node, "name")?;
    let bbox = child(node, "BoundingBox").ok_or_else(|| src.error(node, format!("`{model}` has no BoundingBox")))?;
    let dims = child(bbox, "Dimensions").ok_or_else(|| src.error(bbox, "no Dimensions"))?;
    let center = child(bbox, "Center").ok_or_else(|| src.error(bbox, "no Center"))?;
    let (length, width, height) = (p.number(src, dims, "length")?, p.number(src, dims, "width")?, p.number(src, dims, "height")?);
    if !(length > 0.0 && width > 0.0) {
        return Err(src.error(dims, format!("`{model}`: a box {length} × {width} m")));
    }
    let center_x = p.number(src, center, "x")?;
    let (kind, perf) = match node.tag_name().name() {
        "Pedestrian" => match p.text(src, node, "pedestrianCategory")?.as_str() {
            "pedestrian" => (Kind::Pedestrian { child: height <= CHILD_HEIGHT }, None),
            other => return Err(src.unsupported(node, format!("a pedestrian of category `{other}`"))),
        },
        _ => {
            let kind = match p.text(src, node, "vehicleCategory")?.as_str() {
                "car" | "van" => Kind::Car,
                "bicycle" => Kind::Bicycle,
                "motorbike" => Kind::Motorbike,
                other => return Err(src.unsupported(node, format!("a vehicle of category `{other}`"))),
            };
            let perf = child(node, "Performance").ok_or_else(|| src.error(node, format!("`{model}` has no Performance")))?;
            (kind, Some(perf))
        }
    };
    let perf_of = |a: &str| perf.map(|n| p.number(src, n, a)).transpose();
    Ok(Entity {
        name: name.to_string(),
        kind,
        model,
        length,
        width,
        height,
        center_x,
        max_speed: perf_of("maxSpeed")?,
        max_acceleration: perf_of("maxAcceleration")?,
        max_deceleration: perf_of("maxDeceleration")?,
    })
}
