//! # magfit — three-axis magnetometer calibration that knows when its data is not good enough
//!
//! The error model (Gao et al. 2015, eq. 1): a raw reading is
//! `h = K·T·C·H + b + noise`, so the readings of a rotating sensor lie on an ellipsoid.
//! Calibration fits that ellipsoid and inverts it.
//!
//! ## Conventions (stated once, used everywhere)
//!
//! * `calibrated = matrix · (raw − offset)` ([`Calibration`]).
//! * `matrix` is symmetric positive definite with determinant 1, unless the caller gives
//!   a field strength, in which case it is scaled so that `|calibrated| ≈ field`.
//! * `field` is the calibrated magnitude, in the input's units.
//! * Angles are in degrees at the API surface, radians inside.
//!
//! ## Example
//!
//! ```
//! use magfit::{fit, FitOptions, Model};
//! use nalgebra::Vector3;
//!
//! // Readings of a sensor turned through every direction, with a hard-iron offset.
//! let offset = Vector3::new(10.0, -4.0, 2.5);
//! let samples: Vec<Vector3<f64>> = magfit::sphere_grid(400)
//!     .into_iter()
//!     .map(|u| u * 48.0 + offset)
//!     .collect();
//! let result = fit(&samples, &FitOptions { model: Model::Ellipsoid, ..FitOptions::default() })?;
//! assert!((result.calibration.offset - offset).norm() < 1e-6);
//! assert!((result.calibration.field - 48.0).abs() < 1e-6);
//! # Ok::<(), magfit::Error>(())
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate throughout: it is true for NaN, which must fail every check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

mod error;
pub mod faults;
pub mod fit;
pub mod grid;
pub mod heading;
pub mod judge;
mod math;
mod metric;
mod model;
mod par;
pub mod pipeline;
pub mod rests;
#[cfg(feature = "wmm")]
pub mod site;
pub mod stream;

pub use error::Error;
pub use fit::{fit, FitOptions, FitResult, Model, Warning};
pub use math::{sphere_grid, sphere_rule};
pub use metric::{vector_error, Distortion};
pub use model::Calibration;
pub use nalgebra;
pub use pipeline::{calibrate, Calibrated, Options};
