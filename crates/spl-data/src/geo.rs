//! Latitude/longitude to local metres, and great-circle distances.
//!
//! The evaluator needs metre tolerances (St Lucia: 20 m). Two tools:
//!
//! - [`haversine_m`]: great-circle distance on a sphere of radius
//!   6,371,008.8 m (the WGS84 mean radius). Against the ellipsoid it is off by
//!   at most ~0.5 % (the sphere-vs-ellipsoid flattening), i.e. ≤ 0.1 m on 20 m.
//! - [`TransverseMercator`] on the WGS84 ellipsoid with Krüger's series to
//!   order n⁶ (Karney 2011, "Transverse Mercator with an accuracy of a few
//!   nanometers"): the projection itself is exact to well under 1 mm within
//!   ~4,000 km of the central meridian. Distances measured in the projected
//!   plane carry the projection's scale error, `k − 1 ≈ x² / (2R²)` at
//!   distance `x` from the central meridian (with `k0 = 1`): 0.012 % at 100 km,
//!   0.11 % at 300 km. [`LocalProjection`] puts the central meridian through the
//!   middle of the data, so for every route of the paper (Oxford and St Lucia
//!   ≤ 10 km across; Nordland ≈ 210 km east–west, so ≤ 105 km from the
//!   meridian) a metre tolerance is exact to better than 0.02 %.
//!   [`Utm`] is the same projection with the UTM zone conventions (`k0 =
//!   0.9996`, false easting 500 km), checked against PROJ in the tests.
//!
//! An equirectangular approximation (x = R·cos φ0·Δλ) is *not* used: across
//! Nordland's 4° of latitude its east–west scale is wrong by up to 15 %.

const WGS84_A: f64 = 6_378_137.0;
const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// Mean Earth radius `(2a + b) / 3` of WGS84, metres.
pub const MEAN_EARTH_RADIUS_M: f64 = 6_371_008.8;

/// Great-circle distance in metres between two (lat, lon) points in degrees.
pub fn haversine_m(lat1: f64, lon1: f64, lat2: f64, lon2: f64) -> f64 {
    let (p1, p2) = (lat1.to_radians(), lat2.to_radians());
    let dp = p2 - p1;
    let dl = (lon2 - lon1).to_radians();
    let h = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
    2.0 * MEAN_EARTH_RADIUS_M * h.sqrt().min(1.0).asin()
}

/// Transverse Mercator on WGS84 (Krüger series to n⁶).
#[derive(Clone, Debug, PartialEq)]
pub struct TransverseMercator {
    /// Central meridian, degrees.
    pub lon0: f64,
    /// Scale on the central meridian.
    pub k0: f64,
    /// Added to eastings, metres.
    pub false_easting: f64,
    /// Added to northings, metres.
    pub false_northing: f64,
    big_a: f64,
    alpha: [f64; 6],
    e: f64,
}

impl TransverseMercator {
    /// A projection with the given central meridian, scale and false origin.
    pub fn new(lon0: f64, k0: f64, false_easting: f64, false_northing: f64) -> Self {
        let f = WGS84_F;
        let n = f / (2.0 - f);
        let (n2, n3) = (n * n, n * n * n);
        let (n4, n5, n6) = (n2 * n2, n2 * n3, n3 * n3);
        let big_a = WGS84_A / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0 + n6 / 256.0);
        let alpha = [
            n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0 - 127.0 * n5 / 288.0
                + 7891.0 * n6 / 37800.0,
            13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0 + 281.0 * n5 / 630.0
                - 1_983_433.0 * n6 / 1_935_360.0,
            61.0 * n3 / 240.0 - 103.0 * n4 / 140.0
                + 15061.0 * n5 / 26880.0
                + 167_603.0 * n6 / 181_440.0,
            49561.0 * n4 / 161_280.0 - 179.0 * n5 / 168.0 + 6_601_661.0 * n6 / 7_257_600.0,
            34729.0 * n5 / 80640.0 - 3_418_889.0 * n6 / 1_995_840.0,
            212_378_941.0 * n6 / 319_334_400.0,
        ];
        let e = 2.0 * n.sqrt() / (1.0 + n);
        TransverseMercator {
            lon0,
            k0,
            false_easting,
            false_northing,
            big_a,
            alpha,
            e,
        }
    }

    /// (easting, northing) in metres of (lat, lon) in degrees.
    pub fn forward(&self, lat: f64, lon: f64) -> (f64, f64) {
        let phi = lat.to_radians();
        let dl = (lon - self.lon0).to_radians();
        let s = phi.sin();
        let t = (s.atanh() - self.e * (self.e * s).atanh()).sinh();
        let xi = t.atan2(dl.cos());
        let eta = (dl.sin() / (1.0 + t * t).sqrt()).atanh();
        let (mut x, mut y) = (eta, xi);
        for (j, a) in self.alpha.iter().enumerate() {
            let k = 2.0 * (j as f64 + 1.0);
            x += a * (k * xi).cos() * (k * eta).sinh();
            y += a * (k * xi).sin() * (k * eta).cosh();
        }
        (
            self.false_easting + self.k0 * self.big_a * x,
            self.false_northing + self.k0 * self.big_a * y,
        )
    }
}

/// UTM: transverse Mercator with `k0 = 0.9996`, false easting 500 km and,
/// south of the equator, false northing 10,000 km.
#[derive(Clone, Debug, PartialEq)]
pub struct Utm {
    /// Zone 1–60.
    pub zone: u8,
    /// Southern hemisphere (false northing 10,000 km).
    pub south: bool,
    tm: TransverseMercator,
}

impl Utm {
    /// The projection of one UTM zone.
    pub fn new(zone: u8, south: bool) -> crate::Result<Self> {
        if !(1..=60).contains(&zone) {
            return Err(crate::Error::param("utm zone", zone, "must be 1..=60"));
        }
        let lon0 = -183.0 + 6.0 * zone as f64;
        let fn_ = if south { 10_000_000.0 } else { 0.0 };
        Ok(Utm {
            zone,
            south,
            tm: TransverseMercator::new(lon0, 0.9996, 500_000.0, fn_),
        })
    }

    /// The standard zone of a point (ignoring the Norway/Svalbard exceptions).
    pub fn zone_of(lat: f64, lon: f64) -> crate::Result<Self> {
        let z = (((lon + 180.0) / 6.0).floor() as i64).rem_euclid(60) + 1;
        Utm::new(z as u8, lat < 0.0)
    }

    /// (easting, northing) in metres.
    pub fn forward(&self, lat: f64, lon: f64) -> (f64, f64) {
        self.tm.forward(lat, lon)
    }
}

/// A local metric frame: transverse Mercator with `k0 = 1`, central meridian
/// through `lon0`, and (0, 0) at (`lat0`, `lon0`). x grows east, y north.
///
/// Use one projection for every traversal that will be compared (build it with
/// [`LocalProjection::fit`] over all of them), so that their metres agree.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalProjection {
    /// Origin latitude, degrees.
    pub lat0: f64,
    /// Origin longitude and central meridian, degrees.
    pub lon0: f64,
    tm: TransverseMercator,
    y0: f64,
}

impl LocalProjection {
    /// A projection with its origin at (`lat0`, `lon0`).
    pub fn new(lat0: f64, lon0: f64) -> Self {
        let tm = TransverseMercator::new(lon0, 1.0, 0.0, 0.0);
        let (_, y0) = tm.forward(lat0, lon0);
        LocalProjection { lat0, lon0, tm, y0 }
    }

    /// (x, y) in metres of (lat, lon) in degrees.
    pub fn forward(&self, lat: f64, lon: f64) -> (f64, f64) {
        let (x, y) = self.tm.forward(lat, lon);
        (x, y - self.y0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Reference values from PROJ 9 (pyproj 3.7.2, EPSG:326xx / 327xx).
    #[test]
    fn utm_matches_proj_on_reference_points() {
        let cases = [
            // (lat, lon, zone, south, easting, northing)
            (45.0, 3.0, 31, false, 500_000.0, 4_982_950.400_226_552),
            (
                48.8583,
                2.2945,
                31,
                false,
                448_251.898_290_580,
                5_411_943.793_808_408,
            ),
            (
                66.4973,
                14.9341,
                33,
                false,
                497_067.382_035_669,
                7_375_343.855_865_493,
            ),
            (
                51.7520,
                -1.2577,
                30,
                false,
                620_265.362_528_502,
                5_734_891.771_555_521,
            ),
            (
                -27.4975,
                153.0137,
                56,
                true,
                501_353.215_377_146,
                6_958_460.026_962_671,
            ),
        ];
        for (lat, lon, zone, south, e, n) in cases {
            let utm = Utm::zone_of(lat, lon).unwrap();
            assert_eq!((utm.zone, utm.south), (zone, south));
            let (x, y) = utm.forward(lat, lon);
            assert!((x - e).abs() < 1e-3, "easting {x} vs {e}");
            assert!((y - n).abs() < 1e-3, "northing {y} vs {n}");
        }
    }

    #[test]
    fn haversine_matches_ellipsoidal_distance_to_half_a_percent() {
        // Nordland end to end: PROJ's geodesic (WGS84) gives 402,477.79 m.
        let d = haversine_m(63.43698, 10.40567, 66.4973, 14.9341);
        assert!((d - 402_477.79).abs() / 402_477.79 < 5e-3, "{d}");
    }

    #[test]
    fn local_projection_agrees_with_haversine_on_short_distances() {
        let p = LocalProjection::new(-27.5, 153.0);
        let (lat1, lon1, lat2, lon2) = (-27.4975, 153.0137, -27.4985, 153.0140);
        let (x1, y1) = p.forward(lat1, lon1);
        let (x2, y2) = p.forward(lat2, lon2);
        let plane = ((x1 - x2).powi(2) + (y1 - y2).powi(2)).sqrt();
        let sphere = haversine_m(lat1, lon1, lat2, lon2);
        assert!(
            (plane - sphere).abs() / sphere < 5e-3,
            "{plane} vs {sphere}"
        );
        let (x0, y0) = p.forward(-27.5, 153.0);
        assert!(x0.abs() < 1e-9 && y0.abs() < 1e-9);
        // North is +y, east is +x.
        assert!(p.forward(-27.4, 153.0).1 > 0.0 && p.forward(-27.5, 153.1).0 > 0.0);
    }

    #[test]
    fn rejects_invalid_utm_zone() {
        assert!(Utm::new(0, false).is_err());
        assert!(Utm::new(61, false).is_err());
    }
}
