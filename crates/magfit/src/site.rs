//! The Earth's field where a sensor was calibrated, from the World Magnetic Model
//! (WMM2025 and its predecessor, NOAA/BGS, through the `world_magnetic_model` crate):
//! its strength F, inclination I (positive down) and declination D (positive east of
//! true north), each with the model's 1σ uncertainty
//! (<https://www.ncei.noaa.gov/products/world-magnetic-model/accuracy-limitations-error-model>).
//!
//! The model describes the core field: a site's crust, a building's steel and a
//! magnetic storm move the real field from it, so a fitted field is compared with F
//! within a wide margin ([`FIELD_TOLERANCE`]).

use crate::Error;
use world_magnetic_model::time::Date;
use world_magnetic_model::uom::si::angle::degree;
use world_magnetic_model::uom::si::f32::{Angle, Length};
use world_magnetic_model::uom::si::length::meter;
use world_magnetic_model::uom::si::magnetic_flux_density::nanotesla;
use world_magnetic_model::GeomagneticField;

/// A fitted field more than this share from the site's F is not the Earth's here: the
/// wrong units, or iron near the sensor. ArduPilot refuses a calibration whose field is
/// 30 % or more from its WMM table's.
pub const FIELD_TOLERANCE: f64 = 0.3;

/// Where and when: WGS 84 latitude and longitude (degrees, north and east positive),
/// height above the ellipsoid (metres), and the date.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Site {
    /// Latitude, degrees north.
    pub latitude_deg: f64,
    /// Longitude, degrees east.
    pub longitude_deg: f64,
    /// Height above the WGS 84 ellipsoid, metres.
    pub altitude_m: f64,
    /// The year.
    pub year: i32,
    /// The day of the year, 1–366.
    pub day: u16,
}

/// The model's field at a [`Site`].
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SiteField {
    /// Total intensity F, nanotesla.
    pub field_nt: f64,
    /// F's 1σ uncertainty, nanotesla.
    pub field_uncertainty_nt: f64,
    /// Inclination I, degrees (positive: the field points down).
    pub inclination_deg: f64,
    /// I's 1σ uncertainty, degrees.
    pub inclination_uncertainty_deg: f64,
    /// Declination D, degrees (positive: magnetic north east of true north).
    pub declination_deg: f64,
    /// D's 1σ uncertainty, degrees (larger near the magnetic poles).
    pub declination_uncertainty_deg: f64,
    /// For a date outside the bundled models: the date the field is the model's at (the
    /// nearest it covers, `YYYY-MM-DD`) and the years between. Each uncertainty above then
    /// includes the field's secular change over those years, at the model's own rate there
    /// ([`Site::field`]).
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub model_date: Option<alloc::string::String>,
    /// The years between the date asked and [`SiteField::model_date`].
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub years_from_model: Option<f64>,
    /// D's change over those years at the model's rate, degrees: the part of D's
    /// uncertainty the years add, which a heading predicted against true north adds too.
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub declination_drift_deg: Option<f64>,
}

/// The first and the last day the bundled models (WMM2020, WMM2025) cover, as year and day
/// of the year.
pub const MODEL_SPAN: [(i32, u16); 2] = [(2020, 1), (2029, 365)];

impl Site {
    /// The model's field here; an error naming what is outside the model (a latitude
    /// past ±90°, a height outside −1…850 km).
    ///
    /// A date outside [`MODEL_SPAN`] takes the field of its nearest day, and each
    /// uncertainty grows by the secular change of the years between: the change the model
    /// itself gives over the year next to that day, times the years, added in quadrature
    /// (the core field drifts by up to about 0.2°/year in D and I and 100 nT/year in F).
    pub fn field(&self) -> Result<SiteField, Error> {
        let date = Date::from_ordinal_date(self.year, self.day)
            .map_err(|e| Error::Site(alloc::format!("no such date: {e}")))?;
        let [first, last] = MODEL_SPAN.map(|(y, d)| Date::from_ordinal_date(y, d).expect("a date"));
        if (first..=last).contains(&date) {
            return self.model_field(date);
        }
        let (near, inside) = match date < first {
            true => (first, first.replace_year(first.year() + 1)),
            false => (last, last.replace_year(last.year() - 1)),
        };
        let inside = inside.map_err(|e| Error::Site(alloc::format!("{e}")))?;
        let (f, g) = (self.model_field(near)?, self.model_field(inside)?);
        let years = (date.to_julian_day() - near.to_julian_day()).abs() as f64 / 365.25;
        let grow = |sigma: f64, per_year: f64| crate::math::sqrt(sigma * sigma + (per_year * years).powi(2));
        let (y, m, d) = (near.year(), near.month() as u8, near.day());
        Ok(SiteField {
            field_uncertainty_nt: grow(f.field_uncertainty_nt, f.field_nt - g.field_nt),
            inclination_uncertainty_deg: grow(
                f.inclination_uncertainty_deg,
                f.inclination_deg - g.inclination_deg,
            ),
            declination_uncertainty_deg: grow(
                f.declination_uncertainty_deg,
                f.declination_deg - g.declination_deg,
            ),
            model_date: Some(alloc::format!("{y:04}-{m:02}-{d:02}")),
            years_from_model: Some(years),
            declination_drift_deg: Some((f.declination_deg - g.declination_deg).abs() * years),
            ..f
        })
    }

    /// The bundled model's field here on `date`.
    fn model_field(&self, date: Date) -> Result<SiteField, Error> {
        let bad = |what: alloc::string::String| Error::Site(what);
        if !(self.latitude_deg.is_finite() && (-90.0..=90.0).contains(&self.latitude_deg)) {
            return Err(bad(alloc::format!(
                "latitude {} is not between -90 and 90 degrees",
                self.latitude_deg
            )));
        }
        if !(self.longitude_deg.is_finite() && (-180.0..=360.0).contains(&self.longitude_deg)) {
            return Err(bad(alloc::format!(
                "longitude {} is not between -180 and 180 degrees",
                self.longitude_deg
            )));
        }
        let f = GeomagneticField::new(
            Length::new::<meter>(self.altitude_m as f32),
            Angle::new::<degree>(self.latitude_deg as f32),
            Angle::new::<degree>(self.longitude_deg as f32),
            date,
        )
        .map_err(|e| bad(alloc::format!("{e}")))?;
        // The model is single precision: its numbers as the shortest decimals that are them.
        let wide = |v: f32| alloc::string::ToString::to_string(&v).parse::<f64>().unwrap_or(v as f64);
        let deg = |a: Angle| wide(a.get::<degree>());
        Ok(SiteField {
            field_nt: wide(f.f().get::<nanotesla>()),
            field_uncertainty_nt: wide(f.f_uncertainty().get::<nanotesla>()),
            inclination_deg: deg(f.inclination()),
            inclination_uncertainty_deg: deg(f.inclination_uncertainty()),
            declination_deg: deg(f.declination()),
            declination_uncertainty_deg: deg(f.declination_uncertainty()),
            model_date: None,
            years_from_model: None,
            declination_drift_deg: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against pygeomag 1.1.0 (PyPI), an independent implementation of WMM2025: the
    /// model's field at three sites, to 1 nT and 0.01° (both round the same f32 model).
    #[test]
    fn the_model_gives_what_an_independent_implementation_gives() {
        let sites = [
            // latitude, longitude, height (m), year, day; F (nT), I, D (degrees).
            (52.0, 4.4, 0.0, 2026, 351, 49_468.3, 67.191, 2.637),
            (89.0, -121.0, 28_000.0, 2025, 1, 56_214.4, 88.467, -99.775),
            (-45.0, 170.0, 0.0, 2027, 183, 58_414.5, -70.160, 25.570),
        ];
        for (lat, lon, alt, year, day, f, i, d) in sites {
            let site = Site { latitude_deg: lat, longitude_deg: lon, altitude_m: alt, year, day };
            let got = site.field().unwrap();
            assert!((got.field_nt - f).abs() < 1.0, "{site:?}: {got:?}");
            assert!((got.inclination_deg - i).abs() < 0.01, "{site:?}: {got:?}");
            assert!((got.declination_deg - d).abs() < 0.01, "{site:?}: {got:?}");
            assert!(got.field_uncertainty_nt > 50.0 && got.field_uncertainty_nt < 500.0);
        }
    }

    /// Rows of NOAA/BGS's published WMM2025 test values (WMM2025_TestValues.txt, as
    /// boxpet/pygeomag keeps it at test/test_values/WMM2025_TEST_VALUES.txt): decimal year,
    /// height (km), latitude, longitude; D, I (degrees, 2 decimals), F (nT). A half year
    /// is day 183 (0.0014 year early: under 0.2 nT of secular change).
    #[test]
    fn the_model_gives_the_published_wmm2025_test_values() {
        let rows = [
            (2025, 1, 28.0, 89.0, -121.0, -99.77, 88.47, 56_214.419_888),
            (2025, 1, 48.0, 80.0, -96.0, -29.91, 87.77, 55_665.134_163),
            (2025, 1, 65.0, 43.0, 93.0, 0.50, 64.10, 55_626.621_348),
            (2025, 1, 51.0, -33.0, 109.0, -5.49, -67.50, 57_054.752_538),
            (2025, 1, 18.0, 0.0, 21.0, 1.29, -26.06, 32_594.761_714),
            (2025, 183, 6.0, -36.0, -137.0, 20.28, -52.11, 41_280.516_301),
            (2026, 183, 14.0, 0.0, 80.0, -3.10, -17.15, 41_327.424_134),
            (2029, 183, 77.0, -18.0, 138.0, 4.45, -47.55, 47_186.021_876),
        ];
        for (year, day, km, lat, lon, d, i, f) in rows {
            let site = Site { latitude_deg: lat, longitude_deg: lon, altitude_m: km * 1000.0, year, day };
            let got = site.field().unwrap();
            // The crate computes in f32: 1 nT, and the table's own rounding of D and I.
            assert!((got.field_nt - f).abs() < 1.0, "{site:?}: {got:?}");
            assert!((got.inclination_deg - i).abs() <= 0.0051, "{site:?}: {got:?}");
            assert!((got.declination_deg - d).abs() <= 0.0051, "{site:?}: {got:?}");
        }
    }

    #[test]
    fn a_site_outside_the_model_is_named() {
        let site = Site { latitude_deg: 91.0, longitude_deg: 0.0, altitude_m: 0.0, year: 2026, day: 1 };
        assert!(alloc::format!("{}", site.field().unwrap_err()).contains("latitude 91"));
        let site = Site { latitude_deg: 50.0, longitude_deg: 0.0, altitude_m: 0.0, year: 2026, day: 400 };
        assert!(alloc::format!("{}", site.field().unwrap_err()).contains("no such date"));
    }

    /// A date before the models: the field of their first day, its uncertainty grown by
    /// the years between at the model's rate (in Zurich D moves about 0.2°/year, F about
    /// 30 nT/year); after them, the last day's.
    #[test]
    fn a_date_outside_the_models_takes_the_nearest_with_the_drift_of_the_years_between() {
        let at = |year, day| {
            Site { latitude_deg: 47.37, longitude_deg: 8.54, altitude_m: 400.0, year, day }.field()
        };
        let first = at(2020, 1).unwrap();
        let old = at(2016, 1).unwrap();
        assert_eq!(old.model_date.as_deref(), Some("2020-01-01"));
        assert!((old.years_from_model.unwrap() - 4.0).abs() < 0.01, "{old:?}");
        assert_eq!((old.field_nt, old.declination_deg), (first.field_nt, first.declination_deg));
        let grown = old.declination_uncertainty_deg - first.declination_uncertainty_deg;
        let rate = (at(2021, 1).unwrap().declination_deg - first.declination_deg).abs();
        assert!(rate > 0.05 && rate < 0.4, "{rate}");
        let expected = (first.declination_uncertainty_deg.powi(2) + (4.0 * rate).powi(2)).sqrt();
        assert!((old.declination_uncertainty_deg - expected).abs() < 0.01 * rate, "{old:?}");
        assert!(grown > 0.0);
        let late = at(2035, 1).unwrap();
        assert_eq!(late.model_date.as_deref(), Some("2029-12-31"));
        assert!((late.years_from_model.unwrap() - 5.0).abs() < 0.01);
        assert_eq!(first.model_date, None);
    }
}
