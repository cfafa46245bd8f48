use core::fmt;

/// Why a calibration could not be computed. Every variant says what to do about it.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// The model needs at least `needed` samples.
    TooFewSamples {
        /// Samples the model needs.
        needed: usize,
        /// Samples given.
        got: usize,
    },
    /// A sample component is NaN or infinite (`index` is 0-based).
    NonFinite {
        /// Index of the offending sample.
        index: usize,
    },
    /// All samples are (nearly) the same point: the sensor was not rotated.
    Identical,
    /// The samples lie on one plane: the sensor was turned about one axis only.
    Planar {
        /// Thickness of the data normal to its best plane, as a fraction of its radius.
        thickness: f64,
    },
    /// The data do not describe an ellipsoid (for example a cap too small or too noisy).
    NotEllipsoid,
    /// Too few pairs of compass and reference headings, or not in every 45°, for a
    /// deviation curve (`heading::deviation`).
    TooFewHeadings {
        /// Pairs with both headings.
        pairs: usize,
    },
    /// The readings of a quick calibration spread more than a still sensor's (`fit::quick`).
    NotStill {
        /// RMS about their mean, a share of the field.
        spread: f64,
    },
    /// Level turns whose readings do not describe an ellipse in the plane of turning
    /// (`fit::planar`): too little of a circle, or too noisy.
    NotEllipse,
    /// The data describe an ellipsoid more elongated than any soft iron produces.
    TooElongated {
        /// Ratio of the longest to the shortest semi-axis found.
        axis_ratio: f64,
    },
    /// Too few readings could be paired with a reference orientation (an orientation-aided
    /// calibration).
    Unreferenced {
        /// Readings that had a reference at their time.
        paired: usize,
    },
    /// The reference orientations do not determine an orientation-aided calibration: the
    /// sensor was hardly turned while the reference watched, or the lag is far off.
    ReferenceUndetermined,
    /// A calibration read back is not usable (matrix not symmetric positive definite, …).
    InvalidCalibration(&'static str),
    /// A site the World Magnetic Model does not cover (`site`): what is outside it.
    Site(alloc::string::String),
    /// Too few still samples with an accelerometer reading, or too few attitudes among
    /// them, to find the magnetometer's rotation against the accelerometer (`heading`).
    Unaligned {
        /// Still samples paired with a magnetometer reading.
        pairs: usize,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::TooFewSamples { needed, got } => {
                write!(f, "too few samples: the model needs at least {needed}, got {got}")
            }
            Error::NonFinite { index } => {
                write!(f, "sample {} is NaN or infinite", index + 1)
            }
            Error::Identical => {
                write!(f, "all samples are the same point: rotate the sensor through many orientations")
            }
            Error::Planar { thickness } => write!(
                f,
                "samples lie on a single plane (thickness {:.2} % of the radius): the sensor \
                 was turned about one axis only; rotate about another axis",
                thickness * 100.0
            ),
            Error::TooFewHeadings { pairs } => write!(
                f,
                "{pairs} pairs of compass and reference heading do not reach every 45° of heading: a deviation \
                 curve needs the vehicle pointed through a full circle while the reference is known"
            ),
            Error::NotStill { spread } => write!(
                f,
                "the readings spread by {:.1} % of the field: a quick calibration needs the vehicle still at its \
                 known yaw for a few seconds",
                spread * 100.0
            ),
            Error::NotEllipse => write!(
                f,
                "the readings do not describe an ellipse in the plane of turning: drive at least one full circle, \
                 slowly and level"
            ),
            Error::NotEllipsoid => {
                write!(f, "the samples do not describe an ellipsoid: cover more orientations")
            }
            Error::TooElongated { axis_ratio } => write!(
                f,
                "the fitted ellipsoid has axis ratio {axis_ratio:.2}, more than soft iron \
                 produces: check the sensor and its surroundings"
            ),
            Error::Unreferenced { paired } => write!(
                f,
                "only {paired} readings have a reference orientation at their time: check the reference's \
                 columns, the rows chosen and the time column"
            ),
            Error::ReferenceUndetermined => write!(
                f,
                "the reference orientations do not determine the calibration: turn the sensor through more \
                 orientations while the reference watches, or check the lag"
            ),
            Error::InvalidCalibration(why) => write!(f, "invalid calibration: {why}"),
            Error::Site(why) => write!(f, "{why}"),
            Error::Unaligned { pairs } => write!(
                f,
                "{pairs} still samples with an accelerometer reading do not determine the magnetometer's \
                 rotation against the accelerometer: hold the sensor still in several orientations, tilted \
                 as well as turned"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for Error {}
