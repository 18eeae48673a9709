//! Branch-free compaction: every item is written at the output's end and only a kept one
//! advances it, so no branch depends on which items stay. Where that is a coin toss (a
//! thinned window's events) or a rotor's edge against the noise, a branch per item
//! mispredicted often enough to cost more than the writes (perf: the heatmap filter's largest
//! cost on the indoor rotor; the segmentation's member lists).

/// `out` (emptied first) takes `item(i).1` for each `i < n` whose `item(i).0` holds, in order.
pub fn compact<T: Copy + Default>(out: &mut Vec<T>, n: usize, item: impl FnMut(usize) -> (bool, T)) {
    out.clear();
    compact_onto(out, n, item);
}

/// [`compact`] after what `out` holds.
pub fn compact_onto<T: Copy + Default>(out: &mut Vec<T>, n: usize, mut item: impl FnMut(usize) -> (bool, T)) {
    let from = out.len();
    out.resize(from + n, T::default());
    // A slice, not the vector: through the vector its pointer and length were loaded again
    // for every item (perf annotate), a store into it possibly having changed them.
    let buf = &mut out[from..];
    let mut len = 0;
    for i in 0..n {
        let (keep, v) = item(i);
        buf[len] = v;
        len += keep as usize;
    }
    out.truncate(from + len);
}

/// Keeps the items of `v` for which `keep` holds, in order: [`Vec::retain`] without a branch
/// per item.
pub fn retain<T: Copy>(v: &mut Vec<T>, keep: impl FnMut(T) -> bool) {
    retain_from(v, 0, keep);
}

/// [`retain`] on the items from index `from` on (those before stay).
pub fn retain_from<T: Copy>(v: &mut Vec<T>, from: usize, mut keep: impl FnMut(T) -> bool) {
    let buf = &mut v[from..];
    let mut len = 0;
    for j in 0..buf.len() {
        let item = buf[j];
        buf[len] = item;
        len += keep(item) as usize;
    }
    v.truncate(from + len);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compact_keeps_the_kept_items_in_order() {
        let mut out = vec![7u32; 3];
        compact(&mut out, 6, |i| (i % 3 != 1, 10 * i as u32));
        assert_eq!(out, [0, 20, 30, 50]);
        compact(&mut out, 4, |_| (false, 1));
        assert!(out.is_empty());
    }

    #[test]
    fn retain_keeps_the_kept_items_in_order() {
        let mut v = vec![1u32, 2, 3, 4, 5, 6];
        retain(&mut v, |x| x % 2 == 0);
        assert_eq!(v, [2, 4, 6]);
        retain(&mut v, |_| false);
        assert!(v.is_empty());
    }
}
