//! MotionCal, the calibration tool of PJRC's and Adafruit's boards: its calibration
//! packet, which the boards' sketches read from the serial port and store (`magfit live
//! --send motioncal`). MotionCal's rule for "good enough", which magfit's stopping is
//! measured against, is the lab's (`magfit_lab::motioncal`).

use magfit::Calibration;

/// The length of MotionCal's calibration packet.
pub const PACKET: usize = 68;

/// The CRC-16 the sketches check: reflected 0xA001, initial 0xFFFF.
pub fn crc16(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0xFFFF_u16, |mut crc, &b| {
        crc ^= u16::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xA001 } else { crc >> 1 };
        }
        crc
    })
}

/// MotionCal's calibration packet: 68 bytes, all little-endian.
///
/// | bytes | what |
/// |---|---|
/// | 0–1 | the signature 117, 84 |
/// | 2–13, 14–25 | accelerometer and gyroscope offsets, three `f32` each (sent as zero) |
/// | 26–37 | the hard-iron offset, three `f32`, µT |
/// | 38–41 | the field strength, `f32`, µT |
/// | 42–65 | the soft-iron matrix: `m00, m11, m22, m01, m02, m12` as `f32` |
/// | 66–67 | CRC-16 (reflected polynomial 0xA001, initial 0xFFFF) of bytes 0–65 |
///
/// The board applies it as magfit does: `calibrated = M · (raw − offset)`, `|calibrated|`
/// about the field. Layout as MotionCal's `send_calibration` writes it (rawdata.c).
/// `cal` must be in µT.
pub fn packet(cal: &Calibration) -> [u8; PACKET] {
    let m = &cal.matrix;
    let values: [f64; 16] = [
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        cal.offset.x,
        cal.offset.y,
        cal.offset.z,
        cal.field,
        m[(0, 0)],
        m[(1, 1)],
        m[(2, 2)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 2)],
    ];
    let mut out = [0u8; PACKET];
    out[0] = 117;
    out[1] = 84;
    for (k, v) in values.iter().enumerate() {
        out[2 + 4 * k..6 + 4 * k].copy_from_slice(&(*v as f32).to_le_bytes());
    }
    let crc = crc16(&out[..66]);
    out[66..].copy_from_slice(&crc.to_le_bytes());
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use magfit::nalgebra::{Matrix3, Vector3};

    #[test]
    fn the_packet_carries_the_calibration_and_its_crc() {
        let cal = Calibration {
            offset: Vector3::new(12.5, -3.25, 40.0),
            matrix: Matrix3::new(1.01, 0.02, -0.01, 0.02, 0.98, 0.03, -0.01, 0.03, 1.0),
            field: 48.5,
        };
        let p = packet(&cal);
        assert_eq!(&p[..2], &[117, 84]);
        let f = |k: usize| f32::from_le_bytes(p[2 + 4 * k..6 + 4 * k].try_into().unwrap());
        assert_eq!([f(6), f(7), f(8), f(9)], [12.5, -3.25, 40.0, 48.5]);
        assert_eq!([f(10), f(13), f(15)], [1.01, 0.02, 0.03]);
        assert_eq!(u16::from_le_bytes([p[66], p[67]]), crc16(&p[..66]));
        // The CRC-16/MODBUS check value.
        assert_eq!(crc16(b"123456789"), 0x4B37);
    }
}
