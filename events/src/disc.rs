//! A rotor disc as the camera sees it: a circle in the rotor plane, an ellipse on the image
//! when the view is oblique (weak perspective).

/// The image of a rotor disc: centre (px), semi-major axis `radius` (px), the ratio of the
/// minor to the major axis (1: a circle, the fronto-parallel view; cos of the view angle
/// otherwise) and the direction of the major axis (rad, from +x towards +y, rows down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disc {
    pub cx: f64,
    pub cy: f64,
    pub radius: f64,
    pub axis_ratio: f64,
    pub major_angle_rad: f64,
}

impl Default for Disc {
    fn default() -> Disc {
        Disc::circle(0.0, 0.0, 0.0)
    }
}

/// A stretch by `k` along a disc's minor axis about its centre (see [`Disc::rectify`]).
#[derive(Clone, Copy, Debug)]
pub struct MinorScale {
    cx: f64,
    cy: f64,
    s: f64,
    c: f64,
    k: f64,
    identity: bool,
}

impl MinorScale {
    /// Whether [`MinorScale::apply`] returns its point unchanged (a circle's rectifier).
    pub fn is_identity(&self) -> bool {
        self.identity
    }

    #[inline]
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        if self.identity {
            return (x, y);
        }
        let (s, c) = (self.s, self.c);
        let (dx, dy) = (x - self.cx, y - self.cy);
        let (u, v) = (dx * c + dy * s, (-dx * s + dy * c) * self.k);
        (self.cx + u * c - v * s, self.cy + u * s + v * c)
    }
}

impl Disc {
    pub fn circle(cx: f64, cy: f64, radius: f64) -> Disc {
        Disc { cx, cy, radius, axis_ratio: 1.0, major_angle_rad: 0.0 }
    }

    /// Maps an image point to the rectified frame, where the disc is the circle of `radius`
    /// about the same centre: the minor-axis component is stretched by `1 / axis_ratio`.
    /// A stretch keeps the sense of rotation, so spin directions carry over unchanged.
    pub fn rectify(&self, x: f64, y: f64) -> (f64, f64) {
        self.scale_minor(x, y, 1.0 / self.axis_ratio)
    }

    /// The inverse of [`Disc::rectify`].
    pub fn unrectify(&self, x: f64, y: f64) -> (f64, f64) {
        self.scale_minor(x, y, self.axis_ratio)
    }

    /// [`Disc::rectify`] with its sine and cosine computed once, for mapping many points.
    pub fn rectifier(&self) -> MinorScale {
        self.minor_scale(1.0 / self.axis_ratio)
    }

    fn minor_scale(&self, k: f64) -> MinorScale {
        let (s, c) = self.major_angle_rad.sin_cos();
        MinorScale { cx: self.cx, cy: self.cy, s, c, k, identity: self.axis_ratio == 1.0 }
    }

    fn scale_minor(&self, x: f64, y: f64, k: f64) -> (f64, f64) {
        self.minor_scale(k).apply(x, y)
    }

    /// `n + 1` points around the outline on the image (closed).
    pub fn outline(&self, n: usize) -> Vec<[f64; 2]> {
        (0..=n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n.max(1) as f64;
                let (x, y) = self.unrectify(self.cx + self.radius * a.cos(), self.cy + self.radius * a.sin());
                [x, y]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectify_maps_the_ellipse_onto_the_circle_and_back() {
        let d = Disc { cx: 10.0, cy: 20.0, radius: 8.0, axis_ratio: 0.5, major_angle_rad: 0.3 };
        for p in d.outline(16) {
            let (x, y) = d.rectify(p[0], p[1]);
            assert!(((x - 10.0).hypot(y - 20.0) - 8.0).abs() < 1e-9, "{p:?} -> {x} {y}");
            let (bx, by) = d.unrectify(x, y);
            assert!((bx - p[0]).abs() < 1e-9 && (by - p[1]).abs() < 1e-9);
        }
        // The major-axis end is fixed; the minor-axis end (4 px away) moves out to 8 px.
        let (s, c) = 0.3f64.sin_cos();
        let (x, y) = d.rectify(10.0 + 8.0 * c, 20.0 + 8.0 * s);
        assert!((x - 10.0 - 8.0 * c).abs() < 1e-9 && (y - 20.0 - 8.0 * s).abs() < 1e-9);
        let (x, y) = d.rectify(10.0 - 4.0 * s, 20.0 + 4.0 * c);
        assert!((x - 10.0 + 8.0 * s).abs() < 1e-9 && (y - 20.0 - 8.0 * c).abs() < 1e-9);
    }
}
