/// Ground truth of one propeller at one time (from a simulator, or a tachometer log).
#[derive(Clone, Debug, PartialEq)]
pub struct PropellerTruth {
    pub propeller: u32,
    pub t_us: i64,
    pub rpm: f64,
    /// Image angle of blade 0 (atan2 sense, rows down) in [0, 2 pi).
    pub phase_rad: f64,
    /// Rotation centre on the image, px.
    pub cx: f64,
    pub cy: f64,
    /// Semi-major and semi-minor axes of the rotor disc on the image, px (the view angle
    /// foreshortens y).
    pub radius_px: f64,
    pub radius_minor_px: f64,
    pub blades: u32,
    /// +1 when the image angle grows with time.
    pub direction: i8,
}
