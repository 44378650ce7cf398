//! `bank check` and `bank condense`: what a bank's entries say against each other and
//! against the expert, and the entries that still decide the whole bank's labels.

use super::*;
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_batch::review::{self};
use crosswalk_memory::jsonl::{self, Provenance};
use crosswalk_memory::MemoryConfig;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// What `bank check` weighs entries with.
pub struct CheckOptions<'a> {
    /// A batch's results folder: entries its episodes never retrieved are listed.
    pub results: Option<&'a Path>,
    pub json: bool,
    /// An entry is contradicted when its neighbours want a speed this far off its label, m/s.
    pub threshold: f64,
    /// What one action changes the target speed by, m/s.
    pub step: f64,
}

/// The suspect entries of a bank, with their reasons; a summary line on stderr's behalf
/// goes to `out` after them (not with --json).
pub fn check(bank: &Path, o: &CheckOptions, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<usize> {
    use crosswalk_memory::audit::{leave_one_out, near_duplicates, Reason};
    let (_, entries) = load_entries(bank, cfg)?;
    let loo = leave_one_out(&entries, cfg, o.step, o.threshold);
    let mut reasons: BTreeMap<String, Vec<Reason>> = BTreeMap::new();
    let (contradicted, duplicates) = (loo.contradicted.len(), near_duplicates(&entries, cfg, o.step));
    for (id, r) in loo.contradicted.iter().cloned().chain(duplicates.iter().cloned()) {
        reasons.entry(id).or_default().push(r);
    }
    let mut against_expert = 0;
    for e in &entries {
        let expert = crosswalk_decision::keyed_scene::expert_on(&e.features);
        // Past a lead, the room the key holds is gaps without the speeds of the vehicles
        // that bound them, and those speeds decide whether a gap holds while a change takes.
        // So where the expert would change lanes but the entry keeps its lane or changes to
        // the other side (the expert takes the left lane when both hold as far as the key
        // says), or where the entry changes into a lane with a vehicle in it and the expert
        // would not, the key cannot tell them apart. Whether the lane exists, and whether a
        // change is under way (the heading), it holds.
        use crosswalk_base::observe::key::LANE_GAP_CAP;
        use crosswalk_memory::vote::{lane_gaps, side};
        let bounded = |a| {
            side(a).is_some_and(|s| {
                let r = lane_gaps(&e.features)[s];
                r.ahead > 0.0 && (r.ahead < LANE_GAP_CAP || r.behind < LANE_GAP_CAP)
            })
        };
        let undecidable = e.features.lead.is_some() && (expert.is_turn() || bounded(e.current().action));
        if expert != e.current().action && !undecidable {
            reasons.entry(e.id.clone()).or_default().push(Reason::ExpertDisagrees { expert });
            against_expert += 1;
        }
    }
    let mut unused = 0;
    if let Some(dir) = o.results {
        let uses = review::retrieval(dir)?;
        let seen: std::collections::HashSet<&str> = uses.iter().filter(|u| u.retrieved > 0).map(|u| u.id.as_str()).collect();
        for e in entries.iter().filter(|e| !seen.contains(e.id.as_str())) {
            reasons.entry(e.id.clone()).or_default().push(Reason::NeverRetrieved);
            unused += 1;
        }
    }
    // In the bank's order.
    for e in entries.iter().filter(|e| reasons.contains_key(&e.id)) {
        let rs = &reasons[&e.id];
        if o.json {
            writeln!(out, "{}", serde_json::json!({ "id": e.id, "action": e.current().action.name(), "reasons": rs }))?;
        } else {
            let said: Vec<String> = rs.iter().map(Reason::describe).collect();
            writeln!(out, "{}  {} at {:.1} m/s: {}", e.id, e.current().action.name(), e.features.v_ego, said.join("; "))?;
        }
    }
    if !o.json {
        writeln!(
            out,
            "{} of {} entries suspect: {contradicted} contradicted by their neighbours, {against_expert} by the expert, {} near-duplicates{}; leave-one-out agreement {:.1} % ({} key, k = {})",
            reasons.len(),
            entries.len(),
            duplicates.len(),
            if o.results.is_some() { format!(", {unused} never retrieved") } else { String::new() },
            100.0 * loo.agreement(),
            cfg.key.name(),
            cfg.k
        )?;
    }
    Ok(reasons.len())
}

/// Hart's condensation of a bank into `output`: the entries that still decide the whole
/// bank's as labelled, with provenance; prints the sizes and the agreements.
pub fn condense(bank: &Path, output: &Path, step: f64, command: &str, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    use crosswalk_memory::audit;
    let (mut header, entries) = load_entries(bank, cfg)?;
    if entries.is_empty() {
        return Err(Error::bad_input(format!("--bank {}: holds no entry to condense", bank.display())));
    }
    let kept: Vec<crosswalk_memory::Entry> = audit::condense(&entries, cfg, step).into_iter().map(|i| entries[i].clone()).collect();
    let whole = audit::leave_one_out(&entries, cfg, step, f64::INFINITY);
    let by_kept = audit::agreement_with(&kept, &entries, cfg, step);
    header.bank_id = format!("{}-condensed", header.bank_id);
    header.entries = Some(kept.len());
    header.provenance = Provenance {
        how: format!("condense (Hart, {} key, k = {}) of {} ({})", cfg.key.name(), cfg.k, bank.display(), header.provenance.how),
        command: command.to_string(),
        crosswalk_version: env!("CARGO_PKG_VERSION").into(),
        created_unix_ms: crosswalk_base::record::unix_ms(),
        ..header.provenance
    };
    jsonl::write(output, &header, &kept).with_context(|| format!("cannot write {}", output.display()))?;
    let pct = |k: usize| 100.0 * k as f64 / entries.len() as f64;
    writeln!(out, "kept {} of {} entries into {}", kept.len(), entries.len(), output.display())?;
    writeln!(
        out,
        "decided as labelled: by the whole bank without each entry (leave-one-out) {:.1} %; by the kept entries, all {} {:.1} %",
        pct(whole.agree),
        entries.len(),
        pct(by_kept)
    )?;
    Ok(())
}
