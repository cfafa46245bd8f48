//! The standard sensor rotations of ArduPilot and PX4 (`enum Rotation`; `COMPASS_ORIENT`,
//! `CAL_MAGn_ROT`): a sensor mounted by one of them reads `v_sensor = Qᵀ · v_body`, and the
//! firmware turns it back with `v_body = Q · v_sensor`, `Q = R_z(yaw)·R_y(pitch)·R_x(roll)`
//! (AP_Math `rotations.h`, `Vector3::rotate`; PX4 `conversion/rotation.h`).

use nalgebra::Matrix3;

/// One standard rotation: its number in both firmwares, its name without `ROTATION_`, and
/// its roll, pitch and yaw in degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandardRotation {
    /// The enum's number (`COMPASS_ORIENT`, `CAL_MAGn_ROT`).
    pub number: u8,
    /// The enum's name, without `ROTATION_`.
    pub name: &'static str,
    /// Roll, pitch, yaw, degrees.
    pub euler_deg: [f64; 3],
}

impl StandardRotation {
    /// `Q`: sensor axes to body axes.
    pub fn matrix(&self) -> Matrix3<f64> {
        let [r, p, y] = self.euler_deg.map(f64::to_radians);
        crate::math::euler_rotation(r, p, y).into_inner()
    }
}

const fn rot(number: u8, name: &'static str, roll: f64, pitch: f64, yaw: f64) -> StandardRotation {
    StandardRotation { number, name, euler_deg: [roll, pitch, yaw] }
}

/// The rotations 0–40 that ArduPilot and PX4 share, by number (38 is the odd mounting of
/// one board, at 68° pitch and 293° yaw).
pub const STANDARD: [StandardRotation; 41] = [
    rot(0, "NONE", 0.0, 0.0, 0.0),
    rot(1, "YAW_45", 0.0, 0.0, 45.0),
    rot(2, "YAW_90", 0.0, 0.0, 90.0),
    rot(3, "YAW_135", 0.0, 0.0, 135.0),
    rot(4, "YAW_180", 0.0, 0.0, 180.0),
    rot(5, "YAW_225", 0.0, 0.0, 225.0),
    rot(6, "YAW_270", 0.0, 0.0, 270.0),
    rot(7, "YAW_315", 0.0, 0.0, 315.0),
    rot(8, "ROLL_180", 180.0, 0.0, 0.0),
    rot(9, "ROLL_180_YAW_45", 180.0, 0.0, 45.0),
    rot(10, "ROLL_180_YAW_90", 180.0, 0.0, 90.0),
    rot(11, "ROLL_180_YAW_135", 180.0, 0.0, 135.0),
    rot(12, "PITCH_180", 0.0, 180.0, 0.0),
    rot(13, "ROLL_180_YAW_225", 180.0, 0.0, 225.0),
    rot(14, "ROLL_180_YAW_270", 180.0, 0.0, 270.0),
    rot(15, "ROLL_180_YAW_315", 180.0, 0.0, 315.0),
    rot(16, "ROLL_90", 90.0, 0.0, 0.0),
    rot(17, "ROLL_90_YAW_45", 90.0, 0.0, 45.0),
    rot(18, "ROLL_90_YAW_90", 90.0, 0.0, 90.0),
    rot(19, "ROLL_90_YAW_135", 90.0, 0.0, 135.0),
    rot(20, "ROLL_270", 270.0, 0.0, 0.0),
    rot(21, "ROLL_270_YAW_45", 270.0, 0.0, 45.0),
    rot(22, "ROLL_270_YAW_90", 270.0, 0.0, 90.0),
    rot(23, "ROLL_270_YAW_135", 270.0, 0.0, 135.0),
    rot(24, "PITCH_90", 0.0, 90.0, 0.0),
    rot(25, "PITCH_270", 0.0, 270.0, 0.0),
    rot(26, "PITCH_180_YAW_90", 0.0, 180.0, 90.0),
    rot(27, "PITCH_180_YAW_270", 0.0, 180.0, 270.0),
    rot(28, "ROLL_90_PITCH_90", 90.0, 90.0, 0.0),
    rot(29, "ROLL_180_PITCH_90", 180.0, 90.0, 0.0),
    rot(30, "ROLL_270_PITCH_90", 270.0, 90.0, 0.0),
    rot(31, "ROLL_90_PITCH_180", 90.0, 180.0, 0.0),
    rot(32, "ROLL_270_PITCH_180", 270.0, 180.0, 0.0),
    rot(33, "ROLL_90_PITCH_270", 90.0, 270.0, 0.0),
    rot(34, "ROLL_180_PITCH_270", 180.0, 270.0, 0.0),
    rot(35, "ROLL_270_PITCH_270", 270.0, 270.0, 0.0),
    rot(36, "ROLL_90_PITCH_180_YAW_90", 90.0, 180.0, 90.0),
    rot(37, "ROLL_90_YAW_270", 90.0, 0.0, 270.0),
    rot(38, "ROLL_90_PITCH_68_YAW_293", 90.0, 68.8, 293.3),
    rot(39, "PITCH_315", 0.0, 315.0, 0.0),
    rot(40, "ROLL_90_PITCH_315", 90.0, 315.0, 0.0),
];

/// The standard rotation nearest `q` (sensor axes to body axes) and the angle between
/// them, degrees.
pub fn nearest(q: &Matrix3<f64>) -> (&'static StandardRotation, f64) {
    let angle = |s: &StandardRotation| {
        let d = s.matrix().transpose() * q;
        libm::acos(((d.trace() - 1.0) / 2.0).clamp(-1.0, 1.0)).to_degrees()
    };
    // Of two names for one rotation, the first (the lower number).
    let mut best = (&STANDARD[0], angle(&STANDARD[0]));
    for s in &STANDARD[1..] {
        let a = angle(s);
        if a < best.1 - 1e-6 {
            best = (s, a);
        }
    }
    best
}

/// The standard rotation of a name (`ROLL_180`, `rotation_roll_180`, any case) or number
/// (`8`), as `COMPASS_ORIENT` takes them.
pub fn named(name: &str) -> Option<&'static StandardRotation> {
    let name = name.trim();
    if let Ok(n) = name.parse::<u8>() {
        return STANDARD.iter().find(|s| s.number == n);
    }
    let upper = name.to_ascii_uppercase();
    let bare = upper.strip_prefix("ROTATION_").unwrap_or(&upper);
    STANDARD.iter().find(|s| s.name == bare)
}

/// The mounting that turns the sensor's z the other way from `s` (`s` then a roll of
/// 180° about the sensor's x): what a compass mounted upside down needs.
pub fn flipped(s: &StandardRotation) -> &'static StandardRotation {
    nearest(&(s.matrix() * Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, -1.0)))).0
}

/// The standard rotations less the second names of one rotation (26 and 27 are 14 and 10):
/// what a search tries.
pub fn distinct() -> impl Iterator<Item = &'static StandardRotation> {
    STANDARD.iter().filter(|s| !matches!(s.number, 26 | 27))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_is_a_rotation_and_distinct_where_the_firmware_says_so() {
        for s in &STANDARD {
            let q = s.matrix();
            assert!((q * q.transpose() - Matrix3::identity()).norm() < 1e-12, "{}", s.name);
            assert!((q.determinant() - 1.0).abs() < 1e-12, "{}", s.name);
            let (found, angle) = nearest(&q);
            assert!(angle < 1e-6 && (found.matrix() - q).norm() < 1e-9, "{}", s.name);
        }
        // Two pairs of names are one rotation (PITCH_180_YAW_90 = ROLL_180_YAW_270, and
        // PITCH_180_YAW_270 = ROLL_180_YAW_90): the others all differ.
        let same = |a: usize, b: usize| (STANDARD[a].matrix() - STANDARD[b].matrix()).norm() < 1e-9;
        assert!(same(26, 14) && same(27, 10));
        assert_eq!(distinct().count(), 39);
        let pairs =
            (0..41).flat_map(|a| (a + 1..41).map(move |b| (a, b))).filter(|&(a, b)| same(a, b)).count();
        assert_eq!(pairs, 2);
    }

    #[test]
    fn names_and_numbers_find_their_rotation_and_the_flip_is_a_roll_of_180() {
        assert_eq!(named("ROLL_180").unwrap().number, 8);
        assert_eq!(named("rotation_yaw_90").unwrap().number, 2);
        assert_eq!(named("10").unwrap().name, "ROLL_180_YAW_90");
        assert!(named("ROLL_181").is_none() && named("41").is_none());
        assert_eq!(flipped(&STANDARD[0]).name, "ROLL_180");
        assert_eq!(flipped(&STANDARD[8]).name, "NONE");
        assert_eq!(flipped(&STANDARD[2]).name, "ROLL_180_YAW_90");
    }

    #[test]
    fn roll_180_yaw_90_swaps_x_and_y_and_flips_z() {
        // body x = sensor y, body y = sensor x, body z = −sensor z (the MPU-9250's
        // magnetometer on its accelerometer's axes).
        let q = STANDARD[10].matrix();
        let v = nalgebra::Vector3::new(1.0, 2.0, 3.0);
        assert!((q * v - nalgebra::Vector3::new(2.0, 1.0, -3.0)).norm() < 1e-12);
    }
}
