//! The memory bank: kNN queries, durable inserts, a large bank's write and size.

use std::path::Path;
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct MemoryFigures {
    pub small_entries: usize,
    pub small_query_us: f64,
    pub large_entries: usize,
    pub large_index_build_s: f64,
    pub large_query_us: f64,
    pub insert_p50_us: f64,
    pub insert_p95_us: f64,
    pub large_bank_write_s: f64,
    pub large_bank_open_s: f64,
    pub large_bank_bytes: u64,
    /// The first live count of the large bank (a scan), seconds.
    pub large_live_first_s: f64,
    /// One durable store and the live count after it, µs.
    pub large_store_and_count_us: f64,
    /// The live count after reopening (read back, no scan), µs.
    pub large_live_reopened_us: f64,
}

fn query_us(index: &crosswalk_memory::Index, k: usize, queries: &[crosswalk_base::observe::Features]) -> f64 {
    let t = Instant::now();
    let mut sink = 0usize;
    for q in queries {
        sink += index.query(q, k).len();
    }
    std::hint::black_box(sink);
    t.elapsed().as_secs_f64() * 1e6 / queries.len() as f64
}

fn dir_bytes(p: &Path) -> u64 {
    std::fs::read_dir(p)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| match e.metadata() {
            Ok(m) if m.is_dir() => dir_bytes(&e.path()),
            Ok(m) => m.len(),
            Err(_) => 0,
        })
        .sum()
}

/// 300 durable inserts into a new bank in `dir`: each one's time, µs, sorted.
fn insert_latencies_us(cfg: &crosswalk_memory::MemoryConfig, dir: &Path) -> crosswalk_base::error::Result<Vec<f64>> {
    use crosswalk_memory::{synthetic, Bank};
    let _ = std::fs::remove_dir_all(dir);
    let mut bank = Bank::create(dir, "bench", &Default::default(), cfg)?;
    let mut lat = Vec::new();
    for i in 0..300 {
        let e = synthetic(i, 7, cfg);
        let t = Instant::now();
        bank.insert(&e)?;
        lat.push(t.elapsed().as_secs_f64() * 1e6);
    }
    lat.sort_by(f64::total_cmp);
    Ok(lat)
}

/// Write `large` synthetic entries into a new bank in `dir` (batches of 10,000, one flush
/// at the end) and close it: seconds.
fn write_large_bank(cfg: &crosswalk_memory::MemoryConfig, dir: &Path, large: usize) -> crosswalk_base::error::Result<f64> {
    use crosswalk_memory::{synthetic, Bank};
    let _ = std::fs::remove_dir_all(dir);
    let t = Instant::now();
    let mut bank = Bank::create(dir, "bench-large", &Default::default(), cfg)?;
    let mut chunk = Vec::with_capacity(10_000);
    for i in 0..large as u64 {
        chunk.push(synthetic(i, 1, cfg));
        if chunk.len() == 10_000 {
            bank.insert_unsynced_batch(&chunk)?;
            chunk.clear();
        }
    }
    bank.insert_unsynced_batch(&chunk)?;
    bank.flush()?;
    drop(bank);
    Ok(t.elapsed().as_secs_f64())
}

/// kNN query time (k from the config) on a real bank and on `large` synthetic entries,
/// durable insert latency, and write and open time of a `large`-entry sled bank.
pub fn memory_figures(
    cfg: &crosswalk_memory::MemoryConfig,
    small: &Path,
    large: usize,
    work: &Path,
    progress: &mut dyn FnMut(&str),
) -> crosswalk_base::error::Result<MemoryFigures> {
    use crosswalk_memory::{jsonl, synthetic, Bank, Index};
    let queries: Vec<crosswalk_base::observe::Features> = (0..20_000).map(|i| synthetic(i, 99, cfg).features).collect();
    let (_, entries) = jsonl::read(small)?;
    let mut index = Index::new(cfg);
    for e in &entries {
        index.insert(&e.id, &e.features);
    }
    let small_query_us = query_us(&index, cfg.k, &queries);
    progress("building the large index");
    let t = Instant::now();
    let mut big = Index::new(cfg);
    for i in 0..large as u64 {
        big.insert(&format!("s{i}"), &synthetic(i, 1, cfg).features);
    }
    let large_index_build_s = t.elapsed().as_secs_f64();
    let large_query_us = query_us(&big, cfg.k, &queries[..5000]);
    drop(big);
    progress("timing durable inserts");
    let small_dir = work.join("insert-bank");
    let lat = insert_latencies_us(cfg, &small_dir)?;
    progress(&format!("writing a {large}-entry bank"));
    let big_dir = work.join("large-bank");
    let large_bank_write_s = write_large_bank(cfg, &big_dir, large)?;
    progress("opening it");
    let t = Instant::now();
    let mut bank = Bank::open(&big_dir, cfg)?;
    let large_bank_open_s = t.elapsed().as_secs_f64();
    let n = bank.len();
    // The curation screen's status count: one scan on first use, then kept by the writes.
    let t = Instant::now();
    let live = bank.live_len();
    let large_live_first_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    bank.insert(&synthetic(large as u64 + 1, 1, cfg))?;
    if bank.live_len() != live + 1 {
        return Err(crosswalk_base::error::Error::failure(format!(
            "the live count went from {live} to {} after one store",
            bank.live_len()
        )));
    }
    let large_store_and_count_us = t.elapsed().as_secs_f64() * 1e6;
    drop(bank);
    let bank = Bank::open(&big_dir, cfg)?;
    let t = Instant::now();
    if bank.live_len() != live + 1 {
        return Err(crosswalk_base::error::Error::failure(format!("the live count read back as {}, not {}", bank.live_len(), live + 1)));
    }
    let large_live_reopened_us = t.elapsed().as_secs_f64() * 1e6;
    drop(bank);
    let large_bank_bytes = dir_bytes(&big_dir);
    let _ = std::fs::remove_dir_all(&big_dir);
    let _ = std::fs::remove_dir_all(&small_dir);
    if n != large {
        return Err(crosswalk_base::error::Error::failure(format!("the large bank reopened with {n} entries, not {large}")));
    }
    Ok(MemoryFigures {
        small_entries: entries.len(),
        small_query_us,
        large_entries: large,
        large_index_build_s,
        large_query_us,
        insert_p50_us: crosswalk_base::stats::percentile(&lat, 50.0).unwrap_or(f64::NAN),
        insert_p95_us: crosswalk_base::stats::percentile(&lat, 95.0).unwrap_or(f64::NAN),
        large_bank_write_s,
        large_bank_open_s,
        large_bank_bytes,
        large_live_first_s,
        large_store_and_count_us,
        large_live_reopened_us,
    })
}
