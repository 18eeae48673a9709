/// Sensor geometry in pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SensorSize {
    pub width: u32,
    pub height: u32,
}

impl std::fmt::Display for SensorSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.width, self.height)
    }
}

/// A packet of events as struct of arrays: `t` in integer microseconds, `x`/`y` pixel
/// coordinates, `p` polarity (1 = ON, 0 = OFF). All columns have the same length.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EventPacket {
    pub t: Vec<i64>,
    pub x: Vec<u16>,
    pub y: Vec<u16>,
    pub p: Vec<u8>,
}

/// A packet's columns opened for writing by index ([`EventPacket::columns_with_room`]).
pub struct Columns<'a> {
    t: &'a mut [i64],
    x: &'a mut [u16],
    y: &'a mut [u16],
    p: &'a mut [u8],
    len: usize,
}

impl Columns<'_> {
    /// Writes an event after the last one; panics past the room asked for.
    #[inline(always)]
    pub fn push(&mut self, t: i64, x: u16, y: u16, p: u8) {
        let i = self.len;
        (self.t[i], self.x[i], self.y[i], self.p[i]) = (t, x, y, p);
        self.len += 1;
    }

    /// Events in the packet, those written included.
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.len
    }

    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl EventPacket {
    /// Room for `room` more events, written by index through the columns returned (one
    /// bounds check an event, where [`EventPacket::push`] checks four capacities: a decoder's
    /// inner loop); then [`EventPacket::truncate`] to their `len()` drops the room not used.
    pub fn columns_with_room(&mut self, room: usize) -> Columns<'_> {
        let (start, end) = (self.len(), self.len() + room);
        self.t.resize(end, 0);
        self.x.resize(end, 0);
        self.y.resize(end, 0);
        self.p.resize(end, 0);
        Columns { t: &mut self.t, x: &mut self.x, y: &mut self.y, p: &mut self.p, len: start }
    }

    /// Keeps the first `n` events.
    pub fn truncate(&mut self, n: usize) {
        self.t.truncate(n);
        self.x.truncate(n);
        self.y.truncate(n);
        self.p.truncate(n);
    }

    pub fn with_capacity(n: usize) -> Self {
        Self { t: Vec::with_capacity(n), x: Vec::with_capacity(n), y: Vec::with_capacity(n), p: Vec::with_capacity(n) }
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.t.len()
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    #[inline]
    pub fn push(&mut self, t: i64, x: u16, y: u16, p: u8) {
        self.t.push(t);
        self.x.push(x);
        self.y.push(y);
        self.p.push(p);
    }

    pub fn clear(&mut self) {
        self.t.clear();
        self.x.clear();
        self.y.clear();
        self.p.clear();
    }

    /// Appends all events of `other`.
    pub fn extend_from(&mut self, other: &EventPacket) {
        self.extend_from_range(other, 0..other.len());
    }

    /// Appends events `range` of `other`.
    pub fn extend_from_range(&mut self, other: &EventPacket, range: std::ops::Range<usize>) {
        self.t.extend_from_slice(&other.t[range.clone()]);
        self.x.extend_from_slice(&other.x[range.clone()]);
        self.y.extend_from_slice(&other.y[range.clone()]);
        self.p.extend_from_slice(&other.p[range]);
    }

    /// Keeps only events with `t < t_end`; returns how many were dropped.
    pub fn truncate_before(&mut self, t_end: i64) -> usize {
        let keep = self.t.partition_point(|&t| t < t_end);
        let dropped = self.len() - keep;
        self.t.truncate(keep);
        self.x.truncate(keep);
        self.y.truncate(keep);
        self.p.truncate(keep);
        dropped
    }

    /// The events at `indices`, in that order.
    pub fn gather(&self, indices: &[u32]) -> EventPacket {
        let mut e = EventPacket::with_capacity(indices.len());
        e.extend_gathered(self, indices);
        e
    }

    /// Appends the events of `src` at `indices`, in their order.
    pub fn extend_gathered(&mut self, src: &EventPacket, indices: &[u32]) {
        fn column<T: Copy>(to: &mut Vec<T>, c: &[T], indices: &[u32]) {
            to.extend(indices.iter().map(|&i| c[i as usize]));
        }
        column(&mut self.t, &src.t, indices);
        column(&mut self.x, &src.x, indices);
        column(&mut self.y, &src.y, indices);
        column(&mut self.p, &src.p, indices);
    }

    /// Drops the first `n` events, keeping the columns' capacity.
    pub fn remove_front(&mut self, n: usize) {
        let n = n.min(self.len());
        self.t.drain(..n);
        self.x.drain(..n);
        self.y.drain(..n);
        self.p.drain(..n);
    }

    /// Splits off the events from index `at` on into a new packet.
    pub fn split_off(&mut self, at: usize) -> EventPacket {
        EventPacket { t: self.t.split_off(at), x: self.x.split_off(at), y: self.y.split_off(at), p: self.p.split_off(at) }
    }

    pub fn first_t(&self) -> Option<i64> {
        self.t.first().copied()
    }

    pub fn last_t(&self) -> Option<i64> {
        self.t.last().copied()
    }

    /// Number of ON events.
    pub fn on_count(&self) -> usize {
        self.p.iter().filter(|&&p| p != 0).count()
    }
}
