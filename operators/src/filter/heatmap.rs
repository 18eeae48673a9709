//! `filter.heatmap`: temporal distribution-informed event filtering (paper section 3.1.1).
//!
//! Events of each window of `window_us` (aligned to multiples of it in sensor time) are
//! binned into `bin_px x bin_px` cells. A cell is dropped when its count is below
//! `count_ratio` times a reference count (the paper: "three times lower" than the mean), or when its ON share is further than `polarity_balance` from one half
//! (rotation is bipolar, noise tends to be unipolar; the paper gives no threshold — ours
//! keeps shares in [0.1, 0.9] by default). The window must outlast a blade's passage over a
//! cell — both of its edges must fall in it for the cell to look bipolar — so the default is
//! 5 ms (shorter windows drop most events and bias the centre: docs/decisions.md).
//! Kept events leave in time order, one window late.
//!
//! Which mean the paper means is not said; `count_reference` chooses:
//! - `cells`: the mean count of the window's non-empty cells (empty ones hold nothing to
//!   drop). Under dense background activity most non-empty cells hold one noise event, the
//!   mean falls to about one and nothing is dropped (docs/decisions.md).
//! - `events` (default): the event-weighted mean, sum(c^2) / sum(c) — the count of the cell
//!   an average event lies in. Rotor cells hold most events, so the reference stays at a
//!   rotor cell's count however many cells the noise touches; partial rim cells below a
//!   third of it go with the noise.

use std::sync::Arc;

use eventpro_cer::compact::{compact_onto, retain_from};
use eventpro_graph::events::{EventPacket, SensorSize};
use eventpro_graph::{
    BuildContext, ColumnData, EventMsg, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec,
    PortType, PrepareContext, Role, RowsMsg, Table, Windows, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_EVENTS: usize = 0;
const OUT_STATS: usize = 1;

pub const SPEC: OpSpec = OpSpec {
    name: "filter.heatmap",
    role: Role::Transform,
    doc: "Paper section 3.1.1: drops events of heatmap cells (bin_px x bin_px, per window_us) whose count is far below the \
          window's mean or whose ON/OFF balance is off; optionally thins what it keeps to `max_rate_mev_s`. Rows on `stats`: \
          t_start_us, events_in, kept, dropped_count, dropped_polarity, dropped_rate (counts per window).",
    inputs: &[PortSpec::new("events", PortType::EventPacket, "events to filter")],
    outputs: &[
        PortSpec::new("events", PortType::EventPacket, "kept events"),
        PortSpec::new("stats", PortType::Rows, "kept/dropped counts per window"),
    ],
    params_schema: params_schema::<HeatmapParams>,
    prepare: prepare::<Heatmap>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HeatmapParams {
    /// Window length, µs.
    #[param(default = 5000, range = 10..=1_000_000)]
    pub window_us: i64,
    /// Cell side, px.
    #[param(default = 5, range = 1..=256)]
    pub bin_px: u32,
    /// Drop cells with fewer events than this times the mean of non-empty cells.
    #[param(default = 1.0 / 3.0, range = 0.0..=1.0)]
    pub count_ratio: f64,
    /// Drop cells whose ON share differs from 0.5 by more than this (0.5 keeps all).
    #[param(default = 0.4, range = 0.0..=0.5)]
    pub polarity_balance: f64,
    /// The mean `count_ratio` applies to: `events` (event-weighted) or `cells` (non-empty cells).
    #[serde(default)]
    pub count_reference: CountReference,
    /// Our addition against dense uniform noise (0: off): also drop cells whose count is
    /// within this many standard deviations of a uniform background's, m + k √m with m the
    /// window's events over all the sensor's cells (Poisson). Where noise fills every cell
    /// the count test's reference is the noise itself and keeps it; a sparse background
    /// makes m tiny and the test a no-op (docs/decisions.md).
    #[serde(default)]
    #[param(range = 0.0..=10.0)]
    pub background_sigmas: f64,
    /// Event rate controller on what the filter keeps, M events/s (0: off; ours, not the
    /// paper's): a window keeping more than this rate passes on about that many of its kept
    /// events, each with the share's probability by a hash of its index in the stream (the
    /// same events on every run, no pattern in space), as a Prophesee sensor's ERC drops
    /// events above its threshold. A partial window (the stream's first or last) gets a whole
    /// window's allowance. CMax samples a
    /// few thousand events per batch however dense the stream, so a dense stream's excess
    /// costs the segmentation and the batcher without informing the estimate. After the cell
    /// tests, which thinning would change: the background test's `m + k√m` does not scale
    /// with the events. Counted in `stats` as `dropped_rate`.
    #[serde(default)]
    #[param(range = 0.0..=100_000.0)]
    pub max_rate_mev_s: f64,
}

/// The reference count of the count test (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CountReference {
    /// sum(c^2) / sum(c) over the window's cells.
    #[default]
    Events,
    /// Events over non-empty cells.
    Cells,
}

impl Params for HeatmapParams {
    type Checked = HeatmapParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        Ok(self)
    }
}

pub struct Heatmap {
    p: HeatmapParams,
    window: Windows,
    /// The open window's events: the runs of the packets they came in (held, not copied).
    held: Vec<(Arc<EventMsg>, std::ops::Range<usize>)>,
    sensor: Option<SensorSize>,
    /// The open window's tally per cell, counted as its events arrive: its events in the
    /// low 32 bits, its ON events in the high 32 (one update an event, not two). Events go
    /// to `tally` and `tally_odd` in turn, added together at the window's close: in a dense
    /// stream consecutive events often share a cell, and one tally made each update wait for
    /// the one before it (its load waits on the store: `perf annotate` put a quarter of the
    /// count there).
    tally: Vec<u64>,
    tally_odd: Vec<u64>,
    /// The cells holding events, listed at the window's close (the first `touched_len`; a
    /// slot per cell and one spare, as the listing writes before it counts).
    touched: Vec<u32>,
    touched_len: usize,
    /// The open window's cell of each event (in arrival order), each cell's verdict, and the
    /// kept events' indices into their held runs, run after run (each ending at its
    /// `kept_ends`). Kept between windows: no allocation.
    cell_of_event: Vec<u32>,
    keep_cell: Vec<bool>,
    kept_idx: Vec<u32>,
    kept_ends: Vec<usize>,
    /// The thinning's verdict on each of a run's kept cells' events.
    thinning_keeps: Vec<bool>,
    /// How an event's cell is found, for the sensor it was built for.
    grid: Option<(SensorSize, CellGrid)>,
    stats: [Vec<u64>; 5],
    starts: Vec<i64>,
    /// Events of the windows closed so far (the stream index of the next window's first),
    /// and those the rate controller dropped.
    closed_events: u64,
    dropped_by_rate: u64,
}

impl OperatorFactory for Heatmap {
    type Params = HeatmapParams;

    fn build(p: HeatmapParams, _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(Heatmap {
            window: Windows::new(p.window_us),
            p,
            held: Vec::new(),
            sensor: None,
            tally: Vec::new(),
            tally_odd: Vec::new(),
            touched: Vec::new(),
            touched_len: 0,
            cell_of_event: Vec::new(),
            keep_cell: Vec::new(),
            kept_idx: Vec::new(),
            kept_ends: Vec::new(),
            thinning_keeps: Vec::new(),
            grid: None,
            stats: Default::default(),
            starts: Vec::new(),
            closed_events: 0,
            dropped_by_rate: 0,
        }))
    }
}

impl Heatmap {
    fn cols(&self, s: SensorSize) -> usize {
        s.width.div_ceil(self.p.bin_px) as usize
    }

    /// Counts events `run` of a packet into the open window's cells.
    fn count(&mut self, e: &EventPacket, run: std::ops::Range<usize>, sensor: SensorSize) {
        if self.grid.as_ref().is_none_or(|(built_for, _)| *built_for != sensor) {
            self.grid = Some((sensor, CellGrid::new(sensor, self.p.bin_px)));
        }
        let first = self.cell_of_event.len();
        if let Some((_, grid)) = &self.grid {
            grid.cells_of(&e.x[run.clone()], &e.y[run.clone()], &mut self.cell_of_event);
        }
        let (even, odd) = (&mut self.tally[..], &mut self.tally_odd[..]);
        let (cells, polarities) = (&self.cell_of_event[first..], &e.p[run]);
        let (cell_pairs, last_cell) = cells.as_chunks::<2>();
        let (polarity_pairs, last_polarity) = polarities.as_chunks::<2>();
        for (&[c0, c1], &[p0, p1]) in cell_pairs.iter().zip(polarity_pairs) {
            even[c0 as usize] += vote(p0 != 0);
            odd[c1 as usize] += vote(p1 != 0);
        }
        if let (Some(&c), Some(&p)) = (last_cell.first(), last_polarity.first()) {
            even[c as usize] += vote(p != 0);
        }
    }

    /// Lists the open window's cells that hold events in `touched` and adds `tally_odd` into
    /// `tally` there (zeroing it). A window with events for a good share of the cells scans
    /// every cell (branch-free); a sparser one lists its events' cells, a cell at its first
    /// event (`keep_cell` marks the listed ones until the verdicts overwrite it).
    fn list_touched(&mut self) {
        let (tally, odd, touched) = (&mut self.tally[..], &mut self.tally_odd[..], &mut self.touched[..]);
        let mut len = 0;
        if 2 * self.cell_of_event.len() >= tally.len() {
            for (c, (v, w)) in tally.iter_mut().zip(odd.iter_mut()).enumerate() {
                *v += std::mem::take(w);
                touched[len] = c as u32;
                len += usize::from(*v != 0);
            }
        } else {
            for &c in &self.cell_of_event {
                let listed = &mut self.keep_cell[c as usize];
                if !*listed {
                    *listed = true;
                    touched[len] = c;
                    len += 1;
                    tally[c as usize] += std::mem::take(&mut odd[c as usize]);
                }
            }
        }
        self.touched_len = len;
    }

    /// Filters the open window (its events counted as they came) and emits what it keeps.
    fn close(&mut self, start: i64, out: &mut Outputs) {
        let Some(sensor) = self.sensor else { return };
        self.list_touched();
        let events = self.cell_of_event.len();
        let touched = &self.touched[..self.touched_len];
        let tally = |c: u32| split_tally(self.tally[c as usize]);
        let reference = match self.p.count_reference {
            _ if touched.is_empty() => 0.0,
            CountReference::Cells => events as f64 / touched.len() as f64,
            CountReference::Events => {
                // In integers: the same sum in any order of the cells.
                let squares: u128 = touched.iter().map(|&c| u128::from(tally(c).0).pow(2)).sum();
                squares as f64 / events as f64
            }
        };
        let background = events as f64 / self.tally.len().max(1) as f64;
        // A uniform background's count plus k standard deviations (-1 when off: drops nothing).
        let background_max = if self.p.background_sigmas > 0.0 { background + self.p.background_sigmas * background.sqrt() } else { -1.0 };
        let min_count = reference * self.p.count_ratio;
        // The verdict is the cell's: taken once per touched cell, then each event looks it up.
        let (mut by_count, mut by_polarity, mut kept_total) = (0u64, 0u64, 0usize);
        for &c in touched {
            let (in_cell, on) = tally(c);
            let n = in_cell as f64;
            self.keep_cell[c as usize] = if n < min_count || n <= background_max {
                by_count += in_cell as u64;
                false
            } else if (on as f64 / n - 0.5).abs() > self.p.polarity_balance {
                by_polarity += in_cell as u64;
                false
            } else {
                kept_total += in_cell as usize;
                true
            };
        }
        let thinning = Thinning::for_window(self.p.max_rate_mev_s, self.p.window_us, kept_total);
        // Every held run's kept indices first, so that the packet is allocated at its size:
        // sized for the kept cells' events before the thinning, a quadrotor's windows had
        // 3.6 times the room they filled, and a packet's room is memory a queue holds.
        let mut cells = &self.cell_of_event[..];
        let mut index = self.closed_events;
        self.kept_idx.clear();
        self.kept_ends.clear();
        for (_, run) in &self.held {
            let (of_run, rest) = cells.split_at(run.len());
            cells = rest;
            kept_indices(of_run, run.start, index, &self.keep_cell, thinning.as_ref(), &mut self.kept_idx, &mut self.thinning_keeps);
            self.kept_ends.push(self.kept_idx.len());
            index += run.len() as u64;
        }
        self.closed_events = index;
        // The kept events gathered from each held run, in arrival (time) order.
        let mut kept = EventPacket::with_capacity(self.kept_idx.len());
        let mut from = 0;
        for ((m, _), &to) in self.held.drain(..).zip(&self.kept_ends) {
            kept.extend_gathered(&m.events, &self.kept_idx[from..to]);
            from = to;
        }
        self.cell_of_event.clear();
        for &c in &self.touched[..self.touched_len] {
            self.tally[c as usize] = 0;
            self.keep_cell[c as usize] = false;
        }
        self.touched_len = 0;
        self.starts.push(start);
        let by_rate = (kept_total - kept.len()) as u64;
        self.dropped_by_rate += by_rate;
        for (col, v) in self.stats.iter_mut().zip([events as u64, kept.len() as u64, by_count, by_polarity, by_rate]) {
            col.push(v);
        }
        let t_end_us = start + self.p.window_us - 1;
        out.emit(OUT_EVENTS, Message::Events(Arc::new(EventMsg { sensor, events: kept, t_end_us })));
    }

    fn flush_stats(&mut self, out: &mut Outputs) {
        if self.starts.is_empty() {
            return;
        }
        let [a, b, c, d, r] = std::mem::take(&mut self.stats);
        let starts = std::mem::take(&mut self.starts);
        let t_us = starts.last().copied().unwrap_or(0) + self.p.window_us;
        let table = Table::new()
            .with("t_start_us", "us", ColumnData::I64(starts))
            .with("events_in", "events", ColumnData::U64(a))
            .with("kept", "events", ColumnData::U64(b))
            .with("dropped_count", "events", ColumnData::U64(c))
            .with("dropped_polarity", "events", ColumnData::U64(d))
            .with("dropped_rate", "events", ColumnData::U64(r));
        out.emit(OUT_STATS, Message::Rows(Arc::new(RowsMsg { table, t_us })));
    }
}

/// How an event's cell (row-major, `bin x bin` pixels) is found. Coordinates beyond the
/// sensor (a reader's business to reject) count in the edge cell.
#[derive(Clone, Debug)]
enum CellGrid {
    /// `x / bin` and `y / bin` as a multiply and a shift each, exact for every coordinate of
    /// the sensor (checked when built): a loop the compiler vectorises, where table lookups
    /// were two loads an event (a third of the filter's counting on the close-up).
    Arithmetic(Divisions),
    /// Cell column of each pixel column and first cell of each pixel row, for a sensor whose
    /// coordinates the arithmetic cannot divide in 32 bits.
    Tables { col_of: Vec<u32>, row_of: Vec<u32> },
}

impl CellGrid {
    fn new(sensor: SensorSize, bin: u32) -> CellGrid {
        let cols = sensor.width.div_ceil(bin);
        let (max_x, max_y) = (sensor.width.saturating_sub(1), sensor.height.saturating_sub(1));
        let arithmetic = (|| {
            let (max_x, max_y) = (u16::try_from(max_x).ok()?, u16::try_from(max_y).ok()?);
            let (col, row) = (Divide::exact_up_to(bin, max_x)?, Divide::exact_up_to(bin, max_y)?);
            // The first cell of the last row, plus the last column, fits in 32 bits.
            (u32::from(max_y) / bin).checked_mul(cols)?.checked_add(cols)?;
            Some(CellGrid::Arithmetic(Divisions { col, row, cols, max_x, max_y }))
        })();
        arithmetic.unwrap_or_else(|| CellGrid::tables(sensor, bin))
    }

    /// [`CellGrid::Tables`] for `sensor` and `bin`.
    fn tables(sensor: SensorSize, bin: u32) -> CellGrid {
        let cols = sensor.width.div_ceil(bin);
        CellGrid::Tables {
            col_of: (0..sensor.width).map(|x| x / bin).collect(),
            row_of: (0..sensor.height).map(|y| y / bin * cols).collect(),
        }
    }

    /// Appends the cell of each event (`x`, `y`) to `out`.
    fn cells_of(&self, x: &[u16], y: &[u16], out: &mut Vec<u32>) {
        match self {
            &CellGrid::Arithmetic(divisions) => arithmetic_cells(x, y, divisions, out),
            CellGrid::Tables { col_of, row_of } => {
                let (last_col, last_row) = (col_of.last().copied().unwrap_or(0), row_of.last().copied().unwrap_or(0));
                out.extend(x.iter().zip(y).map(|(&x, &y)| {
                    row_of.get(y as usize).copied().unwrap_or(last_row) + col_of.get(x as usize).copied().unwrap_or(last_col)
                }));
            }
        }
    }
}

/// [`CellGrid::Arithmetic`]'s divisions: column and row of a pixel, cells a row, and the
/// sensor's last coordinates (beyond them, the edge cell).
#[derive(Clone, Copy, Debug)]
struct Divisions {
    col: Divide,
    row: Divide,
    cols: u32,
    max_x: u16,
    max_y: u16,
}

impl Divisions {
    #[inline(always)]
    fn cell(self, x: u16, y: u16) -> u32 {
        self.row.of(u32::from(y.min(self.max_y))) * self.cols + self.col.of(u32::from(x.min(self.max_x)))
    }
}

/// `v / d` as `(v * by) >> shift` in 32 bits.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Divide {
    by: u32,
    shift: u32,
}

impl Divide {
    /// The division by `d` exact for every `v <= max` (each tried), if one is.
    fn exact_up_to(d: u32, max: u16) -> Option<Divide> {
        (0..32).find_map(|shift| {
            let by = (1u64 << shift).div_ceil(u64::from(d));
            let fits = u64::from(max) * by < 1 << 32;
            let exact = fits && (0..=u32::from(max)).all(|v| ((u64::from(v) * by) >> shift) as u32 == v / d);
            exact.then_some(Divide { by: by as u32, shift })
        })
    }

    #[inline(always)]
    fn of(self, v: u32) -> u32 {
        (v * self.by) >> self.shift
    }
}

eventpro_events::with_avx2! {
    fn arithmetic_cells(x: &[u16], y: &[u16], divisions: Divisions, out: &mut Vec<u32>) = arithmetic_cells_portable;
}

#[inline(always)]
fn arithmetic_cells_portable(x: &[u16], y: &[u16], divisions: Divisions, out: &mut Vec<u32>) {
    // A loop over slices, not `extend`: its `fold` was not inlined into the AVX2 copy. Into
    // the spare capacity: zeroing it first cost as much as the loop.
    let n = x.len().min(y.len());
    out.reserve(n);
    for (cell, (&x, &y)) in out.spare_capacity_mut()[..n].iter_mut().zip(x.iter().zip(y)) {
        cell.write(divisions.cell(x, y));
    }
    // SAFETY: the `n` slots past the length were just written (and `reserve` made them).
    unsafe { out.set_len(out.len() + n) };
}

/// One event's addition to its cell's tally (events in the low 32 bits, ON events in the high).
fn vote(on: bool) -> u64 {
    1 | u64::from(on) << 32
}

/// A cell's tally as (events, ON events).
fn split_tally(v: u64) -> (u32, u32) {
    (v as u32, (v >> 32) as u32)
}

/// The indices (from `start`) of the events of a run, of cells `of_run`, that `keep_cell` and
/// `thinning` keep, appended to `out` (a window's runs in turn); `first` is the run's first
/// stream index. Branch-free
/// ([`eventpro_cer::compact`]): whether an event stays is a coin toss when a window is
/// thinned. The hash is taken only for the kept cells' events, in a pass of its own (which
/// vectorises, AVX2) before the second compaction: in a dense scene the cell tests drop most
/// events (the 0.2 m close-up: 96 %), and hashing every event was most of the filter's
/// closing of a window.
fn kept_indices(
    of_run: &[u32],
    start: usize,
    first: u64,
    keep_cell: &[bool],
    thinning: Option<&Thinning>,
    out: &mut Vec<u32>,
    keeps: &mut Vec<bool>,
) {
    let from = out.len();
    compact_onto(out, of_run.len(), |i| (keep_cell[of_run[i] as usize], (start + i) as u32));
    if let Some(t) = thinning {
        thinning_keeps(&out[from..], first.wrapping_sub(start as u64), t, keeps);
        let mut next = keeps.iter();
        retain_from(out, from, |_| next.next().copied().unwrap_or(false));
    }
}

eventpro_events::with_avx2! {
    /// Whether `thinning` keeps each of `indices`, at stream index `offset + index`.
    fn thinning_keeps(indices: &[u32], offset: u64, thinning: &Thinning, keeps: &mut Vec<bool>) = thinning_keeps_portable;
}

#[inline(always)]
fn thinning_keeps_portable(indices: &[u32], offset: u64, thinning: &Thinning, keeps: &mut Vec<bool>) {
    keeps.clear();
    keeps.reserve(indices.len());
    // A loop over slices into the spare capacity (as `arithmetic_cells`).
    for (keep, &index) in keeps.spare_capacity_mut()[..indices.len()].iter_mut().zip(indices) {
        keep.write(thinning.keeps(offset.wrapping_add(u64::from(index))));
    }
    // SAFETY: the first `indices.len()` slots past the (zero) length were just written.
    unsafe { keeps.set_len(indices.len()) };
}

/// Keeps a share of events by a hash of their stream index: below `share · 2^64` keeps.
struct Thinning {
    below: u64,
}

impl Thinning {
    /// The thinning of a window of `window_us` that kept `kept` events, under a cap of
    /// `max_rate` events per µs (M events/s); `None` when off or under the cap.
    fn for_window(max_rate: f64, window_us: i64, kept: usize) -> Option<Thinning> {
        let share = max_rate * window_us as f64 / kept.max(1) as f64;
        (max_rate > 0.0 && share < 1.0).then_some(Thinning { below: (share * 18_446_744_073_709_551_616.0) as u64 })
    }

    #[inline(always)]
    fn keeps(&self, index: u64) -> bool {
        // SplitMix64 (the simulator's seed mixer): consecutive indices, unrelated hashes.
        eventpro_sim::simulator::mix(index, 1) < self.below
    }
}

impl Operator for Heatmap {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        let Some(m) = msg.events() else { return Ok(()) };
        if self.sensor != Some(m.sensor) {
            self.sensor = Some(m.sensor);
            let cells = self.cols(m.sensor) * m.sensor.height.div_ceil(self.p.bin_px) as usize;
            self.tally = vec![0; cells];
            self.tally_odd = vec![0; cells];
            self.touched = vec![0; cells + 1];
            self.keep_cell = vec![false; cells];
            // The open window's events so far are counted again, in the new sensor's cells.
            self.touched_len = 0;
            self.cell_of_event.clear();
            let held = std::mem::take(&mut self.held);
            for (msg, run) in &held {
                self.count(&msg.events, run.clone(), m.sensor);
            }
            self.held = held;
        }
        for (closed, run) in self.window.segments(&m.events.t) {
            if let Some(closed) = closed {
                self.close(closed, out);
            }
            self.count(&m.events, run.clone(), m.sensor);
            self.held.push((Arc::clone(m), run));
        }
        self.flush_stats(out);
        Ok(())
    }

    fn finish(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        if let Some(s) = self.window.finish() {
            self.close(s, out);
        }
        self.flush_stats(out);
        if self.dropped_by_rate > 0 {
            out.warn(format!(
                "the rate controller (max_rate_mev_s {}) dropped {} of {} events ({:.1} %)",
                self.p.max_rate_mev_s,
                self.dropped_by_rate,
                self.closed_events,
                100.0 * self.dropped_by_rate as f64 / self.closed_events.max(1) as f64
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kept_indices_are_the_kept_cells_events_thinned_by_their_stream_index() {
        let keep_cell = [true, false, true];
        let of_run: Vec<u32> = (0..1000).map(|i| (i * 7 % 3) as u32).collect();
        let mut out = Vec::new();
        kept_indices(&of_run[..6], 10, 0, &keep_cell, None, &mut out, &mut Vec::new());
        // Cells 0, 1, 2, 0, 1, 2: the cells 0 and 2 keep theirs.
        assert_eq!(out, [10, 12, 13, 15]);
        let thinning = Thinning::for_window(0.1, 5000, 1000).expect("thinned");
        out.clear();
        kept_indices(&of_run, 0, 12_345, &keep_cell, Some(&thinning), &mut out, &mut Vec::new());
        let expected: Vec<u32> =
            (0..of_run.len()).filter(|&i| keep_cell[of_run[i] as usize] && thinning.keeps(12_345 + i as u64)).map(|i| i as u32).collect();
        assert_eq!(out, expected);
        assert!(!out.is_empty() && out.len() < 600, "{} kept", out.len());
    }
    #[test]
    fn arithmetic_cells_are_the_tables_cells_on_and_beyond_the_sensor() {
        for (width, height, bin) in [(1280, 720, 5), (640, 480, 1), (346, 260, 7), (1280, 720, 256), (3, 2, 4), (65535, 3, 3)] {
            let sensor = SensorSize { width, height };
            let grid = CellGrid::new(sensor, bin);
            assert!(matches!(grid, CellGrid::Arithmetic(_)), "{width}x{height} by {bin}");
            let tables = CellGrid::tables(sensor, bin);
            // Every pixel of a row and a column, the corners, and coordinates off the sensor.
            let mut xs: Vec<u16> = (0..width.min(5000) as u16).chain([u16::MAX, width.min(65535) as u16]).collect();
            let mut ys: Vec<u16> = (0..xs.len()).map(|i| (i as u32 * 7 % (height + 3)) as u16).collect();
            xs.extend((0..height as u16).map(|_| (width - 1) as u16));
            ys.extend(0..height as u16);
            let (mut got, mut want) = (Vec::new(), Vec::new());
            grid.cells_of(&xs, &ys, &mut got);
            tables.cells_of(&xs, &ys, &mut want);
            assert_eq!(got, want, "{width}x{height} by {bin}");
        }
        // Coordinates past 16 bits: the tables.
        assert!(matches!(CellGrid::new(SensorSize { width: 70_000, height: 4 }, 5), CellGrid::Tables { .. }));
    }
}
