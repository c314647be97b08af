//! Interpolation on breakpoint tables: 1-D curves and 2-D maps.
//!
//! Both clamp at the table's edges (no extrapolation) and report when they did,
//! so that a simulation can count the steps that left a map. Axes that are
//! (nearly) uniformly spaced — most engine and machine maps — are located in
//! O(1): the index is guessed from the mean spacing and corrected by one
//! step, with a binary search as the fallback, so the result is exact for any
//! axis.

use std::path::Path;

use crate::error::{Error, Result};
use crate::io::csv_table::NumericTable;

/// A strictly increasing list of breakpoints.
#[derive(Debug, Clone)]
pub struct Axis {
    values: Vec<f64>,
    /// The first and last breakpoints, the inverse of the mean step (the
    /// starting guess of [`Axis::locate`]) and the last interval's index:
    /// kept beside the values so that a lookup reads them without a bounds
    /// check.
    first: f64,
    last: f64,
    inv_step: f64,
    last_index: usize,
}

/// Where a value falls on an axis: between breakpoints `index` and `index + 1`
/// at fraction `weight` in [0, 1]; `clamped` when it was outside the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Location {
    pub index: usize,
    pub weight: f64,
    pub clamped: bool,
}

impl Axis {
    /// `what` names the axis in error messages (e.g. "data/x.csv: column `speed_rpm`").
    pub fn new(values: Vec<f64>, what: &str) -> Result<Self> {
        if values.len() < 2 {
            return Err(Error::invalid(
                what,
                format!(
                    "an axis needs at least 2 breakpoints, found {}",
                    values.len()
                ),
            ));
        }
        for (i, w) in values.windows(2).enumerate() {
            if !(w[1] > w[0]) {
                return Err(Error::invalid(
                    what,
                    format!(
                        "breakpoints must be strictly increasing, but breakpoint {} ({}) is not greater than breakpoint {} ({})",
                        i + 2,
                        w[1],
                        i + 1,
                        w[0]
                    ),
                ));
            }
        }
        let n = values.len();
        Ok(Axis {
            first: values[0],
            last: values[n - 1],
            inv_step: (n - 1) as f64 / (values[n - 1] - values[0]),
            last_index: n - 2,
            values,
        })
    }

    pub fn values(&self) -> &[f64] {
        &self.values
    }

    pub fn first(&self) -> f64 {
        self.first
    }

    pub fn last(&self) -> f64 {
        self.last
    }

    /// Multiplies every breakpoint by `k` (> 0), keeping the order.
    pub fn scale(&mut self, k: f64) {
        assert!(k > 0.0, "axis scale factor must be positive");
        for v in &mut self.values {
            *v *= k;
        }
        self.first *= k;
        self.last *= k;
        self.inv_step /= k;
    }

    // Always inlined: it is called from every map lookup of every step, and
    // the call and the returned struct cost as much as the search.
    #[inline(always)]
    pub fn locate(&self, x: f64) -> Location {
        let (first, last) = (self.first, self.last);
        if x <= first {
            return Location {
                index: 0,
                weight: 0.0,
                clamped: x < first,
            };
        }
        if x >= last {
            return Location {
                index: self.last_index,
                weight: 1.0,
                clamped: x > last,
            };
        }
        // Here first < x < last: guess from the mean spacing, then one step
        // either way (enough on a nearly uniform axis), else a binary search.
        // The guess goes through i64: on x86-64 a float-to-unsigned cast costs
        // a dozen more instructions than a signed one, in the hottest line of
        // a simulation. It is >= 0 here (x > first; NaN casts to 0), so only
        // its upper end needs a bound. The guess's breakpoints are the
        // interval's unless it was off.
        let v = &self.values[..];
        let mut index = (((x - first) * self.inv_step) as i64 as usize).min(self.last_index);
        let (mut a, mut b) = (v[index], v[index + 1]);
        if a > x {
            index -= 1; // >= 0: v[0] < x
            if v[index] > x {
                index = v.partition_point(|&b| b <= x) - 1;
            }
            (a, b) = (v[index], v[index + 1]);
        } else if b <= x {
            index += 1; // <= n - 2: x < v[n - 1]
            if v[index + 1] <= x {
                index = v.partition_point(|&b| b <= x) - 1;
            }
            (a, b) = (v[index], v[index + 1]);
        }
        Location {
            index,
            weight: (x - a) / (b - a),
            clamped: false,
        }
    }
}

/// y(x) by linear interpolation, clamped at the ends.
#[derive(Debug, Clone)]
pub struct Curve {
    axis: Axis,
    y: Vec<f64>,
}

impl Curve {
    pub fn new(x: Vec<f64>, y: Vec<f64>, what: &str) -> Result<Self> {
        if x.len() != y.len() {
            return Err(Error::invalid(
                what,
                format!("{} breakpoints but {} values", x.len(), y.len()),
            ));
        }
        Ok(Curve {
            axis: Axis::new(x, what)?,
            y,
        })
    }

    /// Reads columns `x_col` and `y_col` of a CSV file.
    pub fn from_csv(table: &NumericTable, x_col: &str, y_col: &str) -> Result<Self> {
        let what = format!("{}: column `{x_col}`", table.path.display());
        Curve::new(
            table.column(x_col).to_vec(),
            table.column(y_col).to_vec(),
            &what,
        )
    }

    #[inline(always)]
    pub fn eval(&self, x: f64) -> f64 {
        self.eval_at(self.axis.locate(x))
    }

    /// Where `x` falls on this curve's axis (to evaluate several curves that
    /// share the axis with one search).
    #[inline]
    pub fn locate(&self, x: f64) -> Location {
        self.axis.locate(x)
    }

    /// The value at a location found on this curve's axis (or an identical one).
    #[inline]
    pub fn eval_at(&self, l: Location) -> f64 {
        self.y[l.index] + l.weight * (self.y[l.index + 1] - self.y[l.index])
    }

    pub fn x(&self) -> &[f64] {
        self.axis.values()
    }

    pub fn y(&self) -> &[f64] {
        &self.y
    }

    pub fn x_max(&self) -> f64 {
        self.axis.last()
    }

    pub fn scale_x(&mut self, k: f64) {
        self.axis.scale(k);
    }

    pub fn scale_y(&mut self, k: f64) {
        for v in &mut self.y {
            *v *= k;
        }
    }

    pub fn max_y(&self) -> f64 {
        self.y.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
    }
}

/// z(x, y) by bilinear interpolation on a full grid, clamped at the edges.
#[derive(Debug, Clone)]
pub struct Map2 {
    x: Axis,
    y: Axis,
    /// Row-major by x: `z[i * ny + j]` is the value at `(x_i, y_j)`.
    z: Vec<f64>,
}

impl Map2 {
    pub fn new(x: Vec<f64>, y: Vec<f64>, z: Vec<f64>, what: &str) -> Result<Self> {
        if z.len() != x.len() * y.len() {
            return Err(Error::invalid(
                what,
                format!(
                    "grid of {}x{} needs {} values, found {}",
                    x.len(),
                    y.len(),
                    x.len() * y.len(),
                    z.len()
                ),
            ));
        }
        Ok(Map2 {
            x: Axis::new(x, &format!("{what} (first axis)"))?,
            y: Axis::new(y, &format!("{what} (second axis)"))?,
            z,
        })
    }

    /// Builds a map from a long-format table (one row per grid point, in any
    /// order). Every (x, y) combination of the distinct breakpoints must be
    /// present exactly once.
    pub fn from_long_csv(
        table: &NumericTable,
        x_col: &str,
        y_col: &str,
        z_col: &str,
    ) -> Result<Self> {
        let path: &Path = &table.path;
        let (xs, ys, zs) = (
            table.column(x_col),
            table.column(y_col),
            table.column(z_col),
        );
        let distinct = |v: &[f64]| {
            let mut d = v.to_vec();
            d.sort_by(|a, b| a.partial_cmp(b).unwrap());
            d.dedup();
            d
        };
        let (xa, ya) = (distinct(xs), distinct(ys));
        let mut z = vec![f64::NAN; xa.len() * ya.len()];
        for r in 0..table.len() {
            let i = xa.partition_point(|&v| v < xs[r]);
            let j = ya.partition_point(|&v| v < ys[r]);
            let slot = &mut z[i * ya.len() + j];
            if !slot.is_nan() {
                return Err(Error::line(
                    path,
                    NumericTable::line_of(r),
                    format!(
                        "duplicate grid point {x_col} = {}, {y_col} = {}",
                        xs[r], ys[r]
                    ),
                ));
            }
            *slot = zs[r];
        }
        if let Some(k) = z.iter().position(|v| v.is_nan()) {
            return Err(Error::file(
                path,
                format!(
                    "the map is not a full grid: no row for {x_col} = {}, {y_col} = {} ({} {x_col} x {} {y_col} breakpoints need {} rows, found {})",
                    xa[k / ya.len()],
                    ya[k % ya.len()],
                    xa.len(),
                    ya.len(),
                    xa.len() * ya.len(),
                    table.len()
                ),
            ));
        }
        Map2::new(xa, ya, z, &format!("{}", path.display()))
    }

    /// Value and whether (x, y) was outside the grid (clamped).
    #[inline(always)]
    pub fn eval(&self, x: f64, y: f64) -> (f64, bool) {
        let lx = self.x.locate(x);
        let ly = self.y.locate(y);
        let ny = self.y.values().len();
        let (i, j) = (lx.index, ly.index);
        let z00 = self.z[i * ny + j];
        let z01 = self.z[i * ny + j + 1];
        let z10 = self.z[(i + 1) * ny + j];
        let z11 = self.z[(i + 1) * ny + j + 1];
        let a = z00 + ly.weight * (z01 - z00);
        let b = z10 + ly.weight * (z11 - z10);
        (a + lx.weight * (b - a), lx.clamped || ly.clamped)
    }

    pub fn x_axis(&self) -> &Axis {
        &self.x
    }

    pub fn y_axis(&self) -> &Axis {
        &self.y
    }

    /// Grid value at breakpoints `(i, j)`.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.z[i * self.y.values().len() + j]
    }

    pub fn scale_x(&mut self, k: f64) {
        self.x.scale(k);
    }

    pub fn scale_y(&mut self, k: f64) {
        self.y.scale(k);
    }

    pub fn scale_z(&mut self, k: f64) {
        for v in &mut self.z {
            *v *= k;
        }
    }
}

/// A 2-D map cut at a fixed first-axis value into a 1-D slice along its
/// second axis (the same bilinear interpolation), over a range of the
/// second axis's intervals: the slice's value at each breakpoint and each
/// interval's slope, each computed once. It is how a map is read many times
/// at one speed (the optimising strategies' candidates of a gear:
/// [`crate::powertrain::Engine::fuel_curve_at`],
/// [`crate::powertrain::Machine::efficiency_curve_at`]); its values equal
/// [`Map2::eval`]'s at the same point to rounding (the same interpolation,
/// summed in another order).
#[derive(Default)]
pub struct MapSlice {
    /// Row of the first axis and weight of the next row.
    row: usize,
    weight: f64,
    /// The values at breakpoints `first..`, and of intervals
    /// `first..first + intervals.len()` the value at the lower breakpoint
    /// and the slope.
    first: usize,
    z: Vec<f64>,
    intervals: Vec<(f64, f64)>,
}

impl MapSlice {
    /// The slice of `map` at `x` over intervals `first..=last`.
    pub fn cut(&mut self, map: &Map2, x: f64, first: usize, last: usize) {
        let at = map.x_axis().locate(x);
        let (row, w) = (at.index, at.weight);
        self.row = row;
        self.weight = w;
        self.first = first;
        // Plain loops over pre-sized buffers (the map's fields stay in
        // registers; an `extend` through a closure reloads them per value).
        let y = &map.y_axis().values()[first..last + 2];
        self.z.clear();
        self.z.resize(y.len(), 0.0);
        for (j, z) in (first..).zip(self.z.iter_mut()) {
            let (a, b) = (map.at(row, j), map.at(row + 1, j));
            *z = a + w * (b - a);
        }
        self.intervals.clear();
        self.intervals.resize(y.len() - 1, (0.0, 0.0));
        for ((iv, z), y) in self
            .intervals
            .iter_mut()
            .zip(self.z.windows(2))
            .zip(y.windows(2))
        {
            *iv = (z[0], (z[1] - z[0]) / (y[1] - y[0]));
        }
    }

    #[inline]
    fn value(&self, map: &Map2, j: usize) -> f64 {
        let (a, b) = (map.at(self.row, j), map.at(self.row + 1, j));
        a + self.weight * (b - a)
    }

    /// Interval `k` of the slice: its value at breakpoint `k` and its slope.
    #[inline(always)]
    pub fn interval(&self, map: &Map2, k: usize) -> (f64, f64) {
        // Below `first` the index wraps round to far beyond the end.
        match self.intervals.get(k.wrapping_sub(self.first)) {
            Some(&iv) => iv,
            None => self.outside(map, k),
        }
    }

    /// The slice's value at `y` (already clamped to the axis) in interval `k`
    /// (the one `y` falls in, or the last one at the axis's end).
    #[inline(always)]
    pub fn value_in(&self, map: &Map2, k: usize, y: f64) -> f64 {
        let (z, slope) = self.interval(map, k);
        z + (y - map.y_axis().values()[k]) * slope
    }

    /// An interval outside the range cut (not reached on the shipped maps).
    #[cold]
    #[inline(never)]
    fn outside(&self, map: &Map2, k: usize) -> (f64, f64) {
        let y = map.y_axis().values();
        let z = self.value(map, k);
        (z, (self.value(map, k + 1) - z) / (y[k + 1] - y[k]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_interpolates_and_clamps() {
        let c = Curve::new(vec![0.0, 1.0, 3.0], vec![0.0, 10.0, 30.0], "c").unwrap();
        assert_eq!(c.eval(0.5), 5.0);
        assert_eq!(c.eval(2.0), 20.0);
        assert_eq!(c.eval(-1.0), 0.0);
        assert_eq!(c.eval(9.0), 30.0);
    }

    #[test]
    fn locate_agrees_with_a_binary_search_on_any_axis() {
        let mut rng = crate::rng::Rng::new(3);
        let uniform: Vec<f64> = (0..11).map(|i| i as f64 * 0.5).collect();
        let near_uniform = vec![0.0, 650.1, 1300.1, 1950.2, 2600.2, 3250.3, 3900.4];
        let irregular = vec![0.0, 387.1, 774.3, 1040.0, 1326.0, 4954.3, 7260.0];
        for values in [uniform, near_uniform, irregular] {
            let axis = Axis::new(values.clone(), "a").unwrap();
            let (lo, hi) = (values[0], values[values.len() - 1]);
            let probes = (0..2000)
                .map(|_| lo - 1.0 + (hi - lo + 2.0) * rng.next_f64())
                .chain(values.iter().copied());
            for x in probes {
                let l = axis.locate(x);
                let expected = values
                    .partition_point(|&b| b <= x)
                    .clamp(1, values.len() - 1)
                    - 1;
                assert_eq!(l.index, expected, "x = {x} on {values:?}");
                assert!((0.0..=1.0).contains(&l.weight));
                assert_eq!(l.clamped, x < lo || x > hi);
            }
        }
    }

    #[test]
    fn bilinear_reproduces_a_bilinear_function_exactly() {
        // z = 2 + 3x + 5y + 7xy is reproduced exactly by bilinear interpolation.
        let xs = vec![0.0, 1.0, 2.5, 4.0];
        let ys = vec![-1.0, 0.0, 2.0];
        let f = |x: f64, y: f64| 2.0 + 3.0 * x + 5.0 * y + 7.0 * x * y;
        let z: Vec<f64> = xs
            .iter()
            .flat_map(|&x| ys.iter().map(move |&y| f(x, y)))
            .collect();
        let m = Map2::new(xs, ys, z, "m").unwrap();
        for &(x, y) in &[(0.3, -0.2), (2.0, 1.5), (3.9, 0.01), (1.0, 0.0)] {
            let (v, clamped) = m.eval(x, y);
            assert!((v - f(x, y)).abs() < 1e-12);
            assert!(!clamped);
        }
        let (v, clamped) = m.eval(10.0, 0.0);
        assert!(clamped);
        assert!((v - f(4.0, 0.0)).abs() < 1e-12);
    }

    #[test]
    fn axis_rejects_non_increasing_breakpoints() {
        let e = Axis::new(vec![0.0, 2.0, 2.0], "file.csv: column `speed_rpm`").unwrap_err();
        assert!(e.to_string().contains("strictly increasing"), "{e}");
        assert!(e.to_string().contains("speed_rpm"), "{e}");
    }

    #[test]
    fn long_csv_must_be_a_full_grid() {
        let p = Path::new("m.csv");
        let t =
            NumericTable::parse("x,y,z\n0,0,1\n0,1,2\n1,0,3\n", p, &["x", "y", "z"], &[]).unwrap();
        let e = Map2::from_long_csv(&t, "x", "y", "z").unwrap_err();
        assert!(e.to_string().contains("not a full grid"), "{e}");
        let t = NumericTable::parse(
            "x,y,z\n1,1,4\n0,0,1\n0,1,2\n1,0,3\n",
            p,
            &["x", "y", "z"],
            &[],
        )
        .unwrap();
        let m = Map2::from_long_csv(&t, "x", "y", "z").unwrap();
        assert_eq!(m.eval(0.5, 0.5).0, 2.5);
    }
}
