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

/// Room in a packet's columns for events appended one bounds check each
/// ([`EventPacket::columns_with_room`]); the packet takes them in when this is dropped.
pub(crate) struct Columns<'a> {
    packet: &'a mut EventPacket,
    t: *mut i64,
    x: *mut u16,
    y: *mut u16,
    p: *mut u8,
    start: usize,
    written: usize,
    room: usize,
}

impl Columns<'_> {
    /// Appends an event; panics past the room asked for.
    #[inline(always)]
    pub(crate) fn push(&mut self, t: i64, x: u16, y: u16, p: u8) {
        assert!(self.written < self.room, "Columns::push past the room asked for");
        // SAFETY: `written < room`, and each column has capacity for `start + room`
        // elements (reserved in `columns_with_room`), so the slots are inside the buffers;
        // no other reference to the buffers exists while `self` lives.
        unsafe {
            self.t.add(self.written).write(t);
            self.x.add(self.written).write(x);
            self.y.add(self.written).write(y);
            self.p.add(self.written).write(p);
        }
        self.written += 1;
    }

    /// Appends events of time `t` from `next` until it returns `None` or `most` were
    /// appended (within the room); returns how many. The columns' pointers live in locals
    /// here: through `push` the compiler reloads them for every event, as its writes might
    /// alias `self`.
    #[inline(always)]
    pub(crate) fn push_run(&mut self, t: i64, most: usize, mut next: impl FnMut() -> Option<(u16, u16, u8)>) -> usize {
        let end = self.written + most.min(self.room - self.written);
        let (pt, px, py, pp) = (self.t, self.x, self.y, self.p);
        let start = self.written;
        let mut k = start;
        while k < end {
            let Some((x, y, p)) = next() else { break };
            // SAFETY: `k < end <= room`, inside the capacity reserved for `start + room`
            // elements, as in `push`.
            unsafe {
                pt.add(k).write(t);
                px.add(k).write(x);
                py.add(k).write(y);
                pp.add(k).write(p);
            }
            k += 1;
        }
        self.written = k;
        k - start
    }

    /// Appends the event `event(item)` of each of `items`, within the room (panics past it).
    /// As [`Columns::push_run`], the columns' pointers in locals.
    #[inline(always)]
    pub(crate) fn push_each<I: Copy>(&mut self, items: &[I], mut event: impl FnMut(I) -> (i64, u16, u16, u8)) {
        assert!(items.len() <= self.room - self.written, "Columns::push_each past the room asked for");
        let (pt, px, py, pp) = (self.t, self.x, self.y, self.p);
        let from = self.written;
        for (k, &item) in items.iter().enumerate() {
            let (t, x, y, p) = event(item);
            // SAFETY: `from + k < from + items.len() <= room`: inside the room reserved past
            // the packet's events (`columns_with_room`), as in `push`.
            unsafe {
                pt.add(from + k).write(t);
                px.add(from + k).write(x);
                py.add(from + k).write(y);
                pp.add(from + k).write(p);
            }
        }
        self.written = from + items.len();
    }

    /// Appends events decoded from consecutive 4-byte little-endian `records` by `decode`,
    /// until it returns `None`, the records end or `most` were appended (within the room);
    /// returns how many. As [`Columns::push_run`], with the record's position the one
    /// counter the loop keeps: a closure that advanced its own index, kept the decoder's state
    /// and noted why it stopped left too few registers for the columns' pointers, which were
    /// loaded again for every event (perf annotate).
    #[inline(always)]
    pub(crate) fn push_records(&mut self, records: &[u8], most: usize, decode: impl Fn(u32) -> Option<(i64, u16, u16, u8)>) -> usize {
        let n = (records.len() / 4).min(most).min(self.room - self.written);
        let (pt, px, py, pp) = (self.t, self.x, self.y, self.p);
        let from = self.written;
        let mut k = 0;
        let (records, _) = records.as_chunks::<4>();
        for r in &records[..n] {
            let Some((t, x, y, p)) = decode(u32::from_le_bytes(*r)) else { break };
            // SAFETY: `from + k < from + n <= room`: inside the room reserved past the
            // packet's events (`columns_with_room`), as in `push`.
            unsafe {
                pt.add(from + k).write(t);
                px.add(from + k).write(x);
                py.add(from + k).write(y);
                pp.add(from + k).write(p);
            }
            k += 1;
        }
        self.written = from + k;
        k
    }

    /// Appends events of time `t` eight at a time, each eight decoded from a chunk of
    /// `chunks` by `decode` (their x, y and polarity), until it refuses one (`None`), the
    /// chunks end or fewer than eight of `most` (and of the room) are left; returns how many
    /// (a multiple of eight). For a vectorised decoder: as [`Columns::push_records`], eight
    /// records a step.
    #[inline(always)]
    pub(crate) fn push_eights(
        &mut self,
        t: i64,
        chunks: &[[u8; 32]],
        most: usize,
        mut decode: impl FnMut(&[u8; 32]) -> Option<([u16; 8], [u16; 8], [u8; 8])>,
    ) -> usize {
        let n = chunks.len().min(most.min(self.room - self.written) / 8);
        let (pt, px, py, pp) = (self.t, self.x, self.y, self.p);
        let start = self.written;
        let mut k = start;
        for chunk in &chunks[..n] {
            let Some((x, y, p)) = decode(chunk) else { break };
            // SAFETY: at most `n` chunks of eight, `8 n <= room - written`: inside the room
            // reserved past the packet's events (`columns_with_room`), as in `push`.
            unsafe {
                for j in 0..8 {
                    pt.add(k + j).write(t);
                }
                std::ptr::copy_nonoverlapping(x.as_ptr(), px.add(k), 8);
                std::ptr::copy_nonoverlapping(y.as_ptr(), py.add(k), 8);
                std::ptr::copy_nonoverlapping(p.as_ptr(), pp.add(k), 8);
            }
            k += 8;
        }
        self.written = k;
        k - start
    }

    /// Events in the packet, those written included.
    #[inline(always)]
    pub(crate) fn len(&self) -> usize {
        self.start + self.written
    }
}

impl Drop for Columns<'_> {
    fn drop(&mut self) {
        let len = self.start + self.written;
        // SAFETY: the first `start` elements were there, and `push` initialised the next
        // `written` ones, in order, within the reserved capacity.
        unsafe {
            self.packet.t.set_len(len);
            self.packet.x.set_len(len);
            self.packet.y.set_len(len);
            self.packet.p.set_len(len);
        }
    }
}

impl EventPacket {
    /// Room for `room` more events, appended through the columns returned (one bounds check
    /// an event, where [`EventPacket::push`] checks four capacities, and no zeroing: a
    /// decoder's inner loop); the packet holds them once the columns are dropped.
    pub(crate) fn columns_with_room(&mut self, room: usize) -> Columns<'_> {
        let start = self.len();
        // The lengths `Drop` sets assume columns of one length (they are public fields).
        assert!(
            self.x.len() == start && self.y.len() == start && self.p.len() == start,
            "EventPacket columns of different lengths: t {}, x {}, y {}, p {}",
            start,
            self.x.len(),
            self.y.len(),
            self.p.len()
        );
        self.t.reserve(room);
        self.x.reserve(room);
        self.y.reserve(room);
        self.p.reserve(room);
        // Raw pointers into the spare capacity: the buffers are not touched through `self`
        // until the columns are dropped, which only sets the lengths.
        let (t, x, y, p) = (
            self.t.spare_capacity_mut().as_mut_ptr().cast::<i64>(),
            self.x.spare_capacity_mut().as_mut_ptr().cast::<u16>(),
            self.y.spare_capacity_mut().as_mut_ptr().cast::<u16>(),
            self.p.spare_capacity_mut().as_mut_ptr().cast::<u8>(),
        );
        Columns { packet: self, t, x, y, p, start, written: 0, room }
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

    /// Whether every event from `from` on lies on `sensor` and none is earlier than the one
    /// before it (the first no earlier than `previous`, the time before it): a reader's output
    /// checked in one pass. Column by column, each a reduction without a carried value, so
    /// that it vectorises (a loop carrying the previous time did not; with AVX2, whose 64-bit
    /// compare SSE2 lacks, when the CPU has it).
    pub fn in_order_on(&self, from: usize, sensor: SensorSize, previous: i64) -> bool {
        let from = from.min(self.len());
        in_order_on_sensor(&self.t[from..], &self.x[from..], &self.y[from..], previous, sensor.width, sensor.height)
    }

    /// The events at `indices`, in that order.
    pub fn gather(&self, indices: &[u32]) -> EventPacket {
        let mut e = EventPacket::with_capacity(indices.len());
        e.extend_gathered(self, indices);
        e
    }

    /// Appends the events of `src` at `indices`, in their order. One pass for the four
    /// columns, an index checked once (a pass per column, each through `extend`, loaded and
    /// checked every index four times: the heatmap filter's and the segmentation's gathers).
    pub fn extend_gathered(&mut self, src: &EventPacket, indices: &[u32]) {
        let n = src.len();
        assert!(
            src.x.len() == n && src.y.len() == n && src.p.len() == n,
            "EventPacket columns of different lengths: t {n}, x {}, y {}, p {}",
            src.x.len(),
            src.y.len(),
            src.p.len()
        );
        let mut out = self.columns_with_room(indices.len());
        let (t, x, y, p) = (&src.t[..n], &src.x[..n], &src.y[..n], &src.p[..n]);
        // The slices' one length: `t[i]`'s check covers the other three.
        out.push_each(indices, |i| {
            let i = i as usize;
            (t[i], x[i], y[i], p[i])
        });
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

crate::with_avx2! {
    fn in_order_on_sensor(t: &[i64], x: &[u16], y: &[u16], previous: i64, width: u32, height: u32) -> bool = in_order_on_sensor_portable;
}

#[inline(always)]
fn in_order_on_sensor_portable(t: &[i64], x: &[u16], y: &[u16], previous: i64, width: u32, height: u32) -> bool {
    let Some(&first) = t.first() else { return true };
    // Coordinates are below 2^16: a bound beyond it holds every one.
    // Each reduction in its column's lane width (a byte-wide one packed every compare down).
    let below = |bound: u32, c: &[u16]| match u16::try_from(bound) {
        Ok(bound) => c.iter().fold(0u16, |bad, &v| bad | u16::from(v >= bound)) == 0,
        Err(_) => true,
    };
    let ordered = t[1..].iter().zip(t).fold(0u64, |bad, (&next, &before)| bad | u64::from(next < before)) == 0;
    first >= previous && ordered && below(width, x) && below(height, y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_append_after_the_packets_events_and_keep_only_what_was_written() {
        let mut e = EventPacket::default();
        e.push(1, 2, 3, 1);
        {
            let mut c = e.columns_with_room(3);
            c.push(4, 5, 6, 0);
            c.push(7, 8, 9, 1);
            assert_eq!(c.len(), 3);
        }
        assert_eq!(e, EventPacket { t: vec![1, 4, 7], x: vec![2, 5, 8], y: vec![3, 6, 9], p: vec![1, 0, 1] });
    }

    #[test]
    fn a_run_stops_at_its_end_its_limit_or_the_room() {
        let mut e = EventPacket::default();
        e.push(1, 2, 3, 1);
        {
            let mut c = e.columns_with_room(4);
            let mut xs = [10u16, 11, 12].into_iter();
            assert_eq!(c.push_run(5, 9, || xs.next().map(|x| (x, x + 1, 1))), 3, "the run's end");
            let mut xs = [20u16, 21].into_iter();
            assert_eq!(c.push_run(6, 1, || xs.next().map(|x| (x, 0, 0))), 1, "the limit");
            assert_eq!(xs.next(), Some(21), "nothing asked beyond the limit");
            assert_eq!(c.push_run(7, 9, || Some((30, 0, 0))), 0, "no room left");
            assert_eq!(c.len(), 5);
        }
        assert_eq!(
            e,
            EventPacket { t: vec![1, 5, 5, 5, 6], x: vec![2, 10, 11, 12, 20], y: vec![3, 11, 12, 13, 0], p: vec![1, 1, 1, 1, 0] }
        );
    }

    #[test]
    #[should_panic(expected = "different lengths")]
    fn columns_refuse_a_packet_whose_columns_differ_in_length() {
        let mut e = EventPacket { t: vec![0; 3], ..EventPacket::default() };
        let _ = e.columns_with_room(1);
    }

    #[test]
    #[should_panic(expected = "past the room")]
    fn columns_refuse_an_event_past_their_room() {
        let mut e = EventPacket::default();
        let mut c = e.columns_with_room(1);
        c.push(0, 0, 0, 0);
        c.push(1, 1, 1, 1);
    }
    #[test]
    fn the_check_refuses_an_event_back_in_time_or_off_the_sensor_wherever_it_is() {
        let sensor = SensorSize { width: 20, height: 10 };
        // Longer than a vector, so that each fault lands in the vectorised body and its tail.
        let n = 70;
        let good = EventPacket {
            t: (0..n).map(|i| 100 + i / 3).collect(),
            x: vec![19; n as usize],
            y: vec![9; n as usize],
            p: vec![0; n as usize],
        };
        assert!(good.in_order_on(0, sensor, 100));
        assert!(good.in_order_on(40, sensor, good.t[39]) && !good.in_order_on(40, sensor, good.t[40] + 1));
        assert!(!good.in_order_on(0, sensor, 101), "the first event before the previous packet's last");
        assert!(EventPacket::default().in_order_on(0, sensor, i64::MAX));
        assert!(good.in_order_on(0, SensorSize { width: 1 << 20, height: 1 << 20 }, 0));
        for at in [1, 33, 69] {
            let mut back = good.clone();
            back.t[at] = back.t[at - 1] - 1;
            assert!(!back.in_order_on(0, sensor, 0), "back in time at {at}");
            let mut wide = good.clone();
            wide.x[at] = 20;
            assert!(!wide.in_order_on(0, sensor, 0), "x off the sensor at {at}");
            let mut tall = good.clone();
            tall.y[at] = 10;
            assert!(!tall.in_order_on(0, sensor, 0), "y off the sensor at {at}");
        }
    }
}
