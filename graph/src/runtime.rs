//! The actor runtime: one thread per node, bounded crossbeam channels between them.
//!
//! - Backpressure: a full edge blocks its producer; nothing is dropped.
//! - Fan-out shares each message (`Arc` payloads) with every subscriber.
//! - Fan-in is deterministic: a node with several inputs waits until every open input has a
//!   message (or has ended), then takes the one with the smallest sensor-time key, ties going
//!   to the lower port. While waiting it keeps draining its other inputs into local queues,
//!   so an input that runs ahead cannot deadlock the graph (merge nodes trade memory for that).
//! - End of stream propagates as channel disconnection; every node's `finish` runs.
//! - An operator error or panic sets the run's abort flag: sources stop, the rest drain and
//!   finish, sinks flush what they have, and the failure is reported with the node's name.
//! - A stop request ([`stop_flag`], set by the CLI on SIGINT/SIGTERM) ends every source's
//!   stream where it is, as if the recording ended there: every node finishes, every sink
//!   writes what it has, and the outcome says the run was interrupted.

use std::collections::VecDeque;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Select, Sender, bounded};

use crate::message::Message;
use crate::registry::{BuildContext, FanIn, OpError, Operator, Outputs, Role};
use crate::spec::Pace;
use crate::validate::Plan;

static STOP: AtomicBool = AtomicBool::new(false);

/// The process-wide stop request: a signal handler may set it (it is a plain atomic).
pub fn stop_flag() -> &'static AtomicBool {
    &STOP
}

fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Counters the CLI polls for progress bars.
#[derive(Debug, Default)]
pub struct Progress {
    /// Items (events) emitted by sources so far.
    pub source_items: AtomicU64,
    /// Latest sensor time emitted by a source, in microseconds from its first message.
    pub sensor_elapsed_us: AtomicI64,
}

/// Per-node measurements of one run.
#[derive(Clone, Debug, Default)]
pub struct NodeMetrics {
    pub node: String,
    pub op: String,
    pub role: String,
    pub messages_in: u64,
    pub items_in: u64,
    pub messages_out: u64,
    pub items_out: u64,
    /// Wall time inside `process`/`produce` (includes waiting for a core).
    pub busy: Duration,
    /// CPU time of the node's thread over the run (`None` without a per-thread clock).
    pub cpu: Option<Duration>,
    /// Most messages seen waiting on one input edge (channel plus local merge queue).
    pub queue_high_water: u64,
    /// Durations of the `process`/`produce` calls, ns.
    pub latencies_ns: Histogram,
    /// CPU times of the calls, ns (empty without a per-thread clock): every call of the first
    /// [`CPU_SAMPLE_ALL`], then one in [`CPU_SAMPLE_EVERY`] at random ([`timed`]).
    pub cpu_ns: Histogram,
    /// Calls timed so far, and the state of the sampling of their CPU times.
    calls: u64,
    sampler: u64,
    /// What the operator warned about ([`crate::Outputs::warn`]).
    pub warnings: Vec<String>,
}

impl NodeMetrics {
    pub fn latency_quantile_us(&self, q: f64) -> Option<f64> {
        self.latencies_ns.quantile(q).map(|ns| ns as f64 / 1e3)
    }

    /// Quantile of the CPU time per call, µs.
    pub fn cpu_quantile_us(&self, q: f64) -> Option<f64> {
        self.cpu_ns.quantile(q).map(|ns| ns as f64 / 1e3)
    }
}

/// Per-call times in bounded memory (an HDR histogram, 2 significant digits: quantiles within
/// 1 %): a node called a billion times costs what one called a thousand times does. Three
/// digits made each of a node's two histograms about 170 KB of counts once values reach
/// seconds in ns, zeroed and grown as they came: a 2 ms recording's CPU 29 -> 26 ms
/// (farm-bench medians, 15 pairs: 0.90 of before; docs/decisions.md, session 30).
#[derive(Clone, Debug, Default)]
pub struct Histogram(Option<hdrhistogram::Histogram<u64>>);

impl Histogram {
    pub fn record(&mut self, value: u64) {
        if self.0.is_none() {
            self.0 = hdrhistogram::Histogram::new(2).ok();
        }
        if let Some(h) = &mut self.0 {
            // Auto-resizing: a value out of the tracked range widens it rather than failing.
            let _ = h.record(value.max(1));
        }
    }

    pub fn len(&self) -> u64 {
        self.0.as_ref().map_or(0, |h| h.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The value at quantile `q` (0 to 1); `None` when nothing was recorded.
    pub fn quantile(&self, q: f64) -> Option<u64> {
        self.0.as_ref().filter(|h| !h.is_empty()).map(|h| h.value_at_quantile(q))
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeFailure {
    pub node: String,
    pub op: String,
    pub message: String,
}

impl std::fmt::Display for NodeFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "node `{}` ({}) failed: {}", self.node, self.op, self.message)
    }
}

#[derive(Debug, Default)]
pub struct RunOutcome {
    pub metrics: Vec<NodeMetrics>,
    pub failures: Vec<NodeFailure>,
    pub wall: Duration,
    /// A stop was requested while the run went on: its sources ended early.
    pub interrupted: bool,
}

impl RunOutcome {
    pub fn complete(&self) -> bool {
        self.failures.is_empty() && !self.interrupted
    }
}

/// Identity of the run, for operator contexts.
#[derive(Clone, Debug)]
pub struct RunContext {
    pub graph_name: String,
    pub trial: String,
    pub run_dir: std::path::PathBuf,
}

/// FNV-1a over the node id, mixed with the run seed: stable across platforms and runs.
pub fn node_seed(seed: u64, node: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in node.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    let mut z = seed ^ h;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

struct NodeIo {
    inputs: Vec<Receiver<Message>>,
    /// The operator's port index of each connected input: optional ports left unconnected
    /// leave gaps, and an operator matches on its declared port numbers.
    input_ports: Vec<usize>,
    outputs: Vec<Vec<Sender<Message>>>,
}

/// Runs the plan to completion.
pub fn execute(plan: Plan, run: &RunContext, progress: &Progress) -> RunOutcome {
    let start = Instant::now();
    let settings = &plan.spec;
    let duration_limit_us = settings.duration_s.map(|s| (s * 1e6).round() as i64);
    let mut outcome = RunOutcome::default();

    // Build every operator first: a node that cannot start stops the run before anything flows.
    let mut ops: Vec<Box<dyn Operator>> = Vec::new();
    let mut metrics = Vec::new();
    let mut roles = Vec::new();
    let nodes: Vec<_> = plan.nodes.into_iter().map(|n| (n.id, n.op, n.prepared)).collect();
    for (id, op, prepared) in nodes {
        let ctx = BuildContext {
            node: id.clone(),
            graph_name: run.graph_name.clone(),
            trial: run.trial.clone(),
            seed: node_seed(settings.seed, &id),
            run_dir: run.run_dir.clone(),
            duration_limit_us,
        };
        roles.push(op.role);
        metrics.push(NodeMetrics {
            node: id.clone(),
            op: op.name.to_string(),
            role: format!("{:?}", op.role).to_lowercase(),
            sampler: 0x9E37_79B9_7F4A_7C15, // any state but 0, xorshift's fixed point
            ..Default::default()
        });
        match catch_unwind(AssertUnwindSafe(|| (prepared.build)(&ctx))) {
            Ok(Ok(o)) => ops.push(o),
            Ok(Err(e)) => outcome.failures.push(NodeFailure { node: id, op: op.name.into(), message: format!("cannot start: {e}") }),
            Err(p) => outcome.failures.push(NodeFailure {
                node: id,
                op: op.name.into(),
                message: format!("panicked while starting: {}", panic_text(&p)),
            }),
        }
    }
    if !outcome.failures.is_empty() {
        outcome.metrics = metrics;
        outcome.wall = start.elapsed();
        return outcome;
    }

    let n = ops.len();
    let mut io: Vec<NodeIo> = (0..n).map(|_| NodeIo { inputs: Vec::new(), input_ports: Vec::new(), outputs: Vec::new() }).collect();
    // Inputs ordered by port index (validation guarantees one edge per input port).
    let mut inputs: Vec<Vec<(usize, Receiver<Message>)>> = vec![Vec::new(); n];
    for (i, node_io) in io.iter_mut().enumerate() {
        let outs = plan.edges.iter().filter(|e| e.from == i).map(|e| e.from_port + 1).max().unwrap_or(0);
        node_io.outputs = vec![Vec::new(); outs];
    }
    for e in &plan.edges {
        let (tx, rx) = bounded(e.queue);
        io[e.from].outputs[e.from_port].push(tx);
        inputs[e.to].push((e.to_port, rx));
    }
    for (i, mut ins) in inputs.into_iter().enumerate() {
        ins.sort_by_key(|(p, _)| *p);
        io[i].input_ports = ins.iter().map(|(p, _)| *p).collect();
        io[i].inputs = ins.into_iter().map(|(_, rx)| rx).collect();
    }

    let aborted = Arc::new(AtomicBool::new(false));
    let failures = std::sync::Mutex::new(Vec::new());
    let pace = settings.pace;
    std::thread::scope(|scope| {
        let mut handles = Vec::new();
        // Not while another trial's operator counts the threads its build starts.
        let spawning = crate::cpu_time::Helpers::exclusive();
        for (((op, node_io), m), role) in ops.into_iter().zip(io).zip(metrics.iter_mut()).zip(roles) {
            let node_aborted = aborted.clone();
            let failures = &failures;
            let handle = std::thread::Builder::new().name(m.node.clone()).spawn_scoped(scope, move || {
                let mut helpers = None;
                let result = catch_unwind(AssertUnwindSafe(|| {
                    let mut op = op;
                    let r = match role {
                        Role::Source => run_source(op.as_mut(), node_io, m, &node_aborted, pace, duration_limit_us, progress),
                        _ => run_consumer(op.as_mut(), node_io, m, &node_aborted),
                    };
                    helpers = op.helper_cpu();
                    r
                }));
                m.cpu = crate::cpu_time::thread_cpu_time().map(|own| own + helpers.unwrap_or_default());
                let message = match result {
                    Ok(Ok(())) => return,
                    Ok(Err(e)) => e.to_string(),
                    Err(p) => format!("panicked: {}", panic_text(&p)),
                };
                node_aborted.store(true, Ordering::SeqCst);
                if let Ok(mut f) = failures.lock() {
                    f.push(NodeFailure { node: m.node.clone(), op: m.op.clone(), message });
                }
            });
            match handle {
                Ok(h) => handles.push(h),
                Err(e) => {
                    aborted.store(true, Ordering::SeqCst);
                    if let Ok(mut f) = failures.lock() {
                        f.push(NodeFailure { node: "runtime".into(), op: String::new(), message: format!("cannot spawn a thread: {e}") });
                    }
                }
            }
        }
        drop(spawning);
        for h in handles {
            let _ = h.join();
        }
    });
    outcome.failures = failures.into_inner().unwrap_or_default();
    outcome.metrics = metrics;
    outcome.wall = start.elapsed();
    outcome.interrupted = stop_requested();
    outcome
}

fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "(non-string panic payload)".into()
    }
}

fn send_all(outputs: &mut [Vec<Sender<Message>>], msgs: Vec<(usize, Message)>, m: &mut NodeMetrics) {
    for (port, msg) in msgs {
        m.messages_out += 1;
        m.items_out += msg.items();
        let Some(subscribers) = outputs.get_mut(port) else { continue };
        // A subscriber that hung up has failed; the abort flag already stops the run.
        subscribers.retain(|tx| tx.send(msg.clone()).is_ok());
    }
}

/// Calls whose CPU time is always measured, per node.
pub const CPU_SAMPLE_ALL: u64 = 256;
/// After those, one call in this many is measured.
pub const CPU_SAMPLE_EVERY: u64 = 8;

/// `f()`, its wall time recorded, and its CPU time for a sample of the calls. A thread's CPU
/// clock is a system call (1.5 µs here), twice per call: on a close-up's 6,800 event packets
/// per 0.2 s, through three nodes, that was 3 % of the run's CPU. The node's total CPU is
/// its thread's clock at its end, whatever the sample.
fn timed<T>(m: &mut NodeMetrics, f: impl FnOnce() -> T) -> T {
    m.calls += 1;
    // xorshift64: the sample is picked at random, so that no period in the messages (a
    // sink's ports taking turns) aligns with it.
    m.sampler ^= m.sampler << 13;
    m.sampler ^= m.sampler >> 7;
    m.sampler ^= m.sampler << 17;
    let measure_cpu = m.calls <= CPU_SAMPLE_ALL || m.sampler.is_multiple_of(CPU_SAMPLE_EVERY);
    let cpu0 = if measure_cpu { crate::cpu_time::thread_cpu_time() } else { None };
    let t = Instant::now();
    let r = f();
    let dt = t.elapsed();
    m.busy += dt;
    m.latencies_ns.record(dt.as_nanos() as u64);
    if let Some(a) = cpu0
        && let Some(b) = crate::cpu_time::thread_cpu_time()
    {
        m.cpu_ns.record(b.saturating_sub(a).as_nanos() as u64);
    }
    r
}

fn run_source(
    op: &mut dyn Operator,
    mut io: NodeIo,
    m: &mut NodeMetrics,
    aborted: &Arc<AtomicBool>,
    pace: Pace,
    limit_us: Option<i64>,
    progress: &Progress,
) -> Result<(), OpError> {
    let mut out = Outputs::new(aborted.clone());
    let wall0 = Instant::now();
    let mut t0: Option<i64> = None;
    loop {
        if aborted.load(Ordering::Relaxed) || stop_requested() {
            break;
        }
        let more = timed(m, || op.produce(&mut out))?;
        let mut msgs = out.take();
        let mut reached_limit = false;
        for (_, msg) in msgs.iter_mut() {
            let first = match &*msg {
                Message::Events(e) => e.events.first_t().unwrap_or(e.t_end_us),
                other => other.time_key(),
            };
            let start = *t0.get_or_insert(first);
            if let Some(limit) = limit_us {
                let end = start + limit;
                if let Message::Events(e) = msg {
                    if e.t_end_us > end {
                        let mut cut = (**e).clone();
                        cut.events.truncate_before(end);
                        cut.t_end_us = end;
                        *e = Arc::new(cut);
                        reached_limit = true;
                    }
                } else if msg.time_key() > end {
                    reached_limit = true;
                }
            }
            if let Message::Events(e) = msg {
                progress.source_items.fetch_add(e.events.len() as u64, Ordering::Relaxed);
                progress.sensor_elapsed_us.fetch_max(e.t_end_us - start, Ordering::Relaxed);
            }
        }
        if let Some(limit) = limit_us {
            let end = t0.unwrap_or(0) + limit;
            msgs.retain(|(_, msg)| matches!(msg, Message::Events(_)) || msg.time_key() <= end);
        }
        if pace == Pace::Realtime
            && let (Some(start), Some(key)) = (t0, msgs.iter().map(|(_, m)| m.time_key()).max())
        {
            let due = wall0 + Duration::from_micros((key - start).max(0) as u64);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        send_all(&mut io.outputs, msgs, m);
        if !more || reached_limit {
            break;
        }
    }
    let finished = timed(m, || op.finish(&mut out));
    m.warnings.append(&mut out.warnings);
    finished?;
    send_all(&mut io.outputs, out.take(), m);
    Ok(())
}

/// Messages a consumer takes from one input without blocking before it looks again.
const DRAIN_AT_ONCE: usize = 64;

/// Takes up to [`DRAIN_AT_ONCE`] messages that have arrived on `input` into `queue`, and
/// marks the input closed when it is, without blocking. Returns whether anything changed.
fn take_arrived(input: &Receiver<Message>, queue: &mut VecDeque<Message>, open: &mut bool) -> bool {
    for taken in 0..DRAIN_AT_ONCE {
        match input.try_recv() {
            Ok(msg) => queue.push_back(msg),
            Err(crossbeam_channel::TryRecvError::Disconnected) => {
                *open = false;
                return true;
            }
            Err(crossbeam_channel::TryRecvError::Empty) => return taken > 0,
        }
    }
    true
}

fn run_consumer(op: &mut dyn Operator, mut io: NodeIo, m: &mut NodeMetrics, aborted: &Arc<AtomicBool>) -> Result<(), OpError> {
    let mut out = Outputs::new(aborted.clone());
    let k = io.inputs.len();
    let mut queues: Vec<VecDeque<Message>> = (0..k).map(|_| VecDeque::new()).collect();
    let mut open = vec![true; k];
    let arrival = op.fan_in() == FanIn::Arrival;
    loop {
        // Wait until every open input has a head message (arrival order: any one), draining
        // all inputs meanwhile.
        while (0..k).any(|i| open[i] && queues[i].is_empty()) && !(arrival && queues.iter().any(|q| !q.is_empty())) {
            // What has already arrived is taken without a `Select` (its registration per
            // message cost a sink with five inputs a tenth of its CPU).
            let mut took = false;
            for i in 0..k {
                if !open[i] {
                    continue;
                }
                took |= take_arrived(&io.inputs[i], &mut queues[i], &mut open[i]);
                let waiting = (io.inputs[i].len() + queues[i].len()) as u64;
                m.queue_high_water = m.queue_high_water.max(waiting);
            }
            if !took {
                // Nothing had: wait until an open input has a message or closes; the next
                // pass takes it.
                let ready: Vec<usize> = (0..k).filter(|&i| open[i]).collect();
                let mut sel = Select::new();
                for &i in &ready {
                    sel.recv(&io.inputs[i]);
                }
                sel.ready();
            }
        }
        let next = (0..k).filter(|&i| !queues[i].is_empty()).min_by_key(|&i| (queues[i][0].time_key(), i));
        let Some(port) = next else { break };
        let Some(msg) = queues[port].pop_front() else { break };
        m.messages_in += 1;
        m.items_in += msg.items();
        let declared = io.input_ports[port];
        timed(m, || op.process(declared, &msg, &mut out))?;
        send_all(&mut io.outputs, out.take(), m);
    }
    let finished = timed(m, || op.finish(&mut out));
    m.warnings.append(&mut out.warnings);
    finished?;
    send_all(&mut io.outputs, out.take(), m);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::Histogram;

    #[test]
    fn histogram_quantiles_hold_two_digits_in_bounded_memory() {
        let mut h = Histogram::default();
        assert_eq!(h.quantile(0.5), None);
        // 1..=100_000 µs in ns, a million records: the quantiles of a uniform ramp.
        for i in 0..1_000_000u64 {
            h.record((i % 100_000 + 1) * 1000);
        }
        assert_eq!(h.len(), 1_000_000);
        for (q, expected) in [(0.5, 50_000_000.0), (0.99, 99_000_000.0), (0.01, 1_000_000.0)] {
            let v = h.quantile(q).expect("recorded") as f64;
            assert!((v - expected).abs() / expected < 1e-2, "q {q}: {v} against {expected}");
        }
        // A value far beyond the range seen so far widens it instead of being lost.
        h.record(3_600_000_000_000);
        assert!(h.quantile(1.0).expect("max") as f64 >= 3.59e12);
    }
}
