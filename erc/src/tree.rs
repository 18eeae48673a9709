//! A CART classification tree with Gini impurity (Breiman et al. 1984), the decision tree of
//! paper Fig. 16d.
//!
//! Ours rather than linfa-trees 0.8.1: that crate keeps class frequencies in a `HashMap` with
//! the standard random hasher, so the order in which it sums Gini terms (in `f32`) and breaks
//! ties between classes changes from one process to the next, and the same seed gave a
//! different tree, hence a different Fig. 16 accuracy, in different runs
//! (docs/decisions.md). Here class counts are integers in a vector, impurity is
//! computed in `f64` in class order, and every tie has a stated winner: the lower feature,
//! then the lower threshold; in a leaf, the lower class.

use ndarray::Array2;

/// The smallest impurity decrease worth a split (a split that does not separate anything
/// only deepens the tree).
const MIN_DECREASE: f64 = 1e-12;

#[derive(Clone, Debug, PartialEq)]
enum Node {
    Leaf(usize),
    Split { feature: usize, threshold: f64, below: Box<Node>, above: Box<Node> },
}

/// A fitted tree: records with `x[feature] <= threshold` go to `below`.
#[derive(Clone, Debug, PartialEq)]
pub struct DecisionTree {
    root: Node,
}

impl DecisionTree {
    /// Grows a tree on records `x` (rows) with classes `y`, at most `max_depth` splits deep.
    /// `x` and `y` are not empty and have as many rows as labels (the caller checks).
    pub fn fit(x: &Array2<f64>, y: &[usize], max_depth: usize) -> DecisionTree {
        let classes = y.iter().max().map_or(1, |m| m + 1);
        let rows: Vec<usize> = (0..y.len()).collect();
        DecisionTree { root: grow(x, y, classes, rows, max_depth) }
    }

    pub fn predict(&self, x: &Array2<f64>) -> Vec<usize> {
        x.rows()
            .into_iter()
            .map(|r| {
                let mut node = &self.root;
                loop {
                    match node {
                        Node::Leaf(c) => break *c,
                        Node::Split { feature, threshold, below, above } => node = if r[*feature] <= *threshold { below } else { above },
                    }
                }
            })
            .collect()
    }

    /// Splits from the root to the deepest leaf.
    pub fn depth(&self) -> usize {
        fn depth(n: &Node) -> usize {
            match n {
                Node::Leaf(_) => 0,
                Node::Split { below, above, .. } => 1 + depth(below).max(depth(above)),
            }
        }
        depth(&self.root)
    }
}

fn counts(y: &[usize], rows: &[usize], classes: usize) -> Vec<usize> {
    let mut c = vec![0; classes];
    for &r in rows {
        c[y[r]] += 1;
    }
    c
}

/// Gini impurity of a class count vector, times its total (so that child impurities add).
fn weighted_gini(counts: &[usize], total: usize) -> f64 {
    if total == 0 {
        return 0.0;
    }
    let n = total as f64;
    n - counts.iter().map(|&c| (c as f64) * (c as f64)).sum::<f64>() / n
}

/// The most frequent class; the lower class on ties.
fn majority(counts: &[usize]) -> usize {
    let mut best = 0;
    for (c, &n) in counts.iter().enumerate() {
        if n > counts[best] {
            best = c;
        }
    }
    best
}

fn grow(x: &Array2<f64>, y: &[usize], classes: usize, rows: Vec<usize>, depth_left: usize) -> Node {
    let here = counts(y, &rows, classes);
    let impurity = weighted_gini(&here, rows.len());
    if depth_left == 0 || impurity <= MIN_DECREASE {
        return Node::Leaf(majority(&here));
    }
    // (score, feature, threshold): the lowest weighted child impurity wins.
    let mut best: Option<(f64, usize, f64)> = None;
    let mut order = rows.clone();
    for feature in 0..x.ncols() {
        order.sort_by(|&a, &b| x[[a, feature]].total_cmp(&x[[b, feature]]).then(a.cmp(&b)));
        let mut below = vec![0; classes];
        let mut above = here.clone();
        for i in 0..order.len() - 1 {
            let r = order[i];
            below[y[r]] += 1;
            above[y[r]] -= 1;
            let (v, next) = (x[[r, feature]], x[[order[i + 1], feature]]);
            if v == next {
                continue;
            }
            let score = weighted_gini(&below, i + 1) + weighted_gini(&above, order.len() - i - 1);
            if best.is_none_or(|(s, _, _)| score < s) {
                best = Some((score, feature, v + (next - v) / 2.0));
            }
        }
    }
    match best {
        Some((score, feature, threshold)) if impurity - score > MIN_DECREASE => {
            let (below, above): (Vec<usize>, Vec<usize>) = rows.into_iter().partition(|&r| x[[r, feature]] <= threshold);
            Node::Split {
                feature,
                threshold,
                below: Box::new(grow(x, y, classes, below, depth_left - 1)),
                above: Box::new(grow(x, y, classes, above, depth_left - 1)),
            }
        }
        _ => Node::Leaf(majority(&here)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn one_split_separates_two_classes_at_the_midpoint() {
        let x = array![[0.0, 5.0], [1.0, 5.0], [3.0, 5.0], [4.0, 5.0]];
        let tree = DecisionTree::fit(&x, &[0, 0, 1, 1], 5);
        assert_eq!(tree.root, Node::Split { feature: 0, threshold: 2.0, below: Box::new(Node::Leaf(0)), above: Box::new(Node::Leaf(1)) });
        assert_eq!(tree.predict(&array![[1.99, 0.0], [2.0, 0.0], [2.01, 0.0]]), [0, 0, 1]);
    }

    #[test]
    fn xor_needs_two_levels_and_a_depth_limit_stops_at_one() {
        // Corners of a square, class = x0 xor x1, and one more record of class 1 (balanced
        // xor offers a greedy split no gain at all).
        let x = array![[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.9]];
        let y = [0, 1, 1, 0, 1];
        let deep = DecisionTree::fit(&x, &y, 4);
        assert_eq!(deep.predict(&x), y);
        assert_eq!(deep.depth(), 2);
        let shallow = DecisionTree::fit(&x, &y, 1);
        assert!(shallow.depth() <= 1);
        assert_ne!(shallow.predict(&x), y);
    }

    #[test]
    fn a_pure_or_inseparable_node_is_a_leaf_and_ties_go_to_the_lower_class() {
        let x = array![[1.0], [1.0], [1.0], [1.0]];
        assert_eq!(DecisionTree::fit(&x, &[3, 2, 3, 2], 8).root, Node::Leaf(2));
        assert_eq!(DecisionTree::fit(&x, &[1, 1, 1, 1], 8).root, Node::Leaf(1));
    }

    #[test]
    fn the_same_records_give_the_same_tree_whatever_their_order() {
        // Ties everywhere: the tree must not depend on the order of the rows.
        let x = array![[0.0, 1.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0], [2.0, 2.0], [2.0, 0.0]];
        let y = [0, 1, 2, 0, 2, 1];
        let a = DecisionTree::fit(&x, &y, 6);
        let order = [5, 3, 1, 4, 0, 2];
        let xp = Array2::from_shape_fn((6, 2), |(i, j)| x[[order[i], j]]);
        let yp: Vec<usize> = order.iter().map(|&i| y[i]).collect();
        assert_eq!(DecisionTree::fit(&xp, &yp, 6), a);
        assert_eq!(a.predict(&x), y);
    }
}
