//! Catalogs: the folders a scenario's `CatalogLocations` name, every `.xosc` in them read,
//! and an entry found by its catalog's name and its own, with the parameters its reference
//! assigns.

use crate::expr::Value;
use crate::params::{self, Params};
use crate::xml::{child, elements, Source, XoscError};
use std::collections::BTreeMap;

/// The catalog files a scenario can reach.
#[derive(Debug, Clone, Default)]
pub struct Catalogs {
    files: Vec<Source>,
}

impl Catalogs {
    /// Every catalog file in the folders `locations` (a scenario's `CatalogLocations`,
    /// absent: none) names; a folder that is not there is an error at its line.
    pub fn locate(src: &Source, locations: Option<roxmltree::Node>, scope: &Params) -> Result<Catalogs, XoscError> {
        let mut files = Vec::new();
        for kind in locations.into_iter().flat_map(elements) {
            let dir = child(kind, "Directory").ok_or_else(|| src.error(kind, "no Directory"))?;
            let path = src.beside(&scope.text(src, dir, "path")?);
            let listing = std::fs::read_dir(&path).map_err(|e| src.error(dir, format!("catalog folder {}: {e}", path.display())))?;
            let mut paths: Vec<_> =
                listing.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "xosc")).collect();
            paths.sort();
            for p in paths {
                files.push(Source::read(&p, Some((src, dir)))?);
            }
        }
        Ok(Catalogs { files })
    }

    /// Run `f` on the entry a `CatalogReference` names, with the entry's own parameters
    /// (its declarations, overridden by the reference's assignments evaluated in `scope`).
    pub fn with_entry<T>(
        &self,
        src: &Source,
        reference: roxmltree::Node,
        scope: &Params,
        f: impl FnOnce(&Source, roxmltree::Node, &Params) -> Result<T, XoscError>,
    ) -> Result<T, XoscError> {
        let catalog = scope.text(src, reference, "catalogName")?;
        let entry = scope.text(src, reference, "entryName")?;
        let assigned: BTreeMap<String, Value> = params::assignments(src, reference, scope)?;
        for file in &self.files {
            let doc = file.parse()?;
            let Some(cat) = child(doc.root_element(), "Catalog") else { continue };
            if cat.attribute("name") != Some(catalog.as_str()) {
                continue;
            }
            let found = elements(cat).find(|e| e.attribute("name") == Some(entry.as_str()));
            if let Some(node) = found {
                let own = params::declare(file, child(node, "ParameterDeclarations"), &assigned)?;
                return f(file, node, &own);
            }
        }
        let known: Vec<String> = self
            .files
            .iter()
            .filter_map(|f| {
                let doc = f.parse().ok()?;
                child(doc.root_element(), "Catalog").and_then(|c| c.attribute("name")).map(|n| format!("{n} ({})", f.path.display()))
            })
            .collect();
        Err(src.error(
            reference,
            format!(
                "no entry `{entry}` in a catalog `{catalog}`; the scenario's catalogs are {}",
                if known.is_empty() { "none".to_string() } else { known.join(", ") }
            ),
        ))
    }
}
