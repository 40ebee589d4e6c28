//! Task-performance metrics of the thesis (§II-C-4, appendix A) computed from a flange path.

use nalgebra::Vector3;
use thiserror::Error;

/// Why a metric could not be computed.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum MetricsError {
    /// The predefined trajectory has zero length.
    #[error("the trajectory start and end coincide")]
    DegenerateTrajectory,
    /// A parameter is out of range (planes = 0, tolerance ≤ 0, …).
    #[error("invalid parameter `{0}`")]
    InvalidParameter(&'static str),
    /// The path contains a non-finite point, or times and points differ in number.
    #[error("invalid path: {0}")]
    InvalidPath(&'static str),
}

/// Trajectory accuracy (thesis eq. A.1) and its intermediate results.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryAccuracy {
    /// TA: the largest distance of a plane's barycentre from the trajectory, metres (over the
    /// planes that have points; 0 when none has).
    pub value: f64,
    /// Per plane, the barycentre of the path points within ±tolerance of it.
    pub barycentres: Vec<Option<Vector3<f64>>>,
    /// Per plane, the barycentre's distance from the trajectory.
    pub errors: Vec<Option<f64>>,
    /// Indices of planes no path point came near (reported, not silently dropped).
    pub empty_planes: Vec<usize>,
}

/// Trajectory accuracy of `path` against the straight trajectory `start → end`: `planes` normal
/// planes at `s_i = i·L/(planes + 1)`, i = 1..planes (the interior of the trajectory, so the start
/// and finish spheres do not bias it); each plane collects the path points within ±`tolerance`
/// of it, their mean is the barycentre, and TA is the largest distance of a barycentre from the
/// trajectory (eq. A.1, measured perpendicular to the line, so a straight path scores exactly 0).
///
/// ```
/// use nalgebra::Vector3;
/// use selfmotion_server::metrics::trajectory_accuracy;
/// let path: Vec<_> = (0..=100).map(|i| Vector3::new(i as f64 * 0.01, 0.0, 0.0)).collect();
/// let ta = trajectory_accuracy(&path, &Vector3::zeros(), &Vector3::x(), 30, 0.005).unwrap();
/// assert!(ta.value < 1e-12 && ta.empty_planes.is_empty());
/// ```
pub fn trajectory_accuracy(
    path: &[Vector3<f64>],
    start: &Vector3<f64>,
    end: &Vector3<f64>,
    planes: usize,
    tolerance: f64,
) -> Result<TrajectoryAccuracy, MetricsError> {
    if planes == 0 {
        return Err(MetricsError::InvalidParameter("planes"));
    }
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(MetricsError::InvalidParameter("tolerance"));
    }
    if path.iter().any(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(MetricsError::InvalidPath("non-finite point"));
    }
    let axis = end - start;
    let length = axis.norm();
    if !(length.is_finite() && length > 0.0) {
        return Err(MetricsError::DegenerateTrajectory);
    }
    let direction = axis / length;
    let mut sums = vec![(Vector3::zeros(), 0usize); planes];
    for p in path {
        let s = (p - start).dot(&direction);
        for (i, sum) in sums.iter_mut().enumerate() {
            let si = (i + 1) as f64 * length / (planes + 1) as f64;
            if (s - si).abs() <= tolerance {
                sum.0 += p;
                sum.1 += 1;
            }
        }
    }
    let mut out = TrajectoryAccuracy {
        value: 0.0,
        barycentres: Vec::with_capacity(planes),
        errors: Vec::with_capacity(planes),
        empty_planes: Vec::new(),
    };
    for (i, (sum, count)) in sums.into_iter().enumerate() {
        if count == 0 {
            out.barycentres.push(None);
            out.errors.push(None);
            out.empty_planes.push(i);
            continue;
        }
        let barycentre = sum / count as f64;
        // Distance from the trajectory (perpendicular): the barycentre's small offset along the
        // line, inside the plane's ±tolerance window, is not a trajectory error.
        let r = barycentre - start;
        let error = (r - direction * r.dot(&direction)).norm();
        out.value = out.value.max(error);
        out.barycentres.push(Some(barycentre));
        out.errors.push(Some(error));
    }
    Ok(out)
}

/// Trajectory completion time: from the last moment the path leaves the start sphere (before
/// first reaching the finish) to the first moment it is inside the finish sphere; `None` if it
/// never reaches the finish.
pub fn completion_time(
    path: &[Vector3<f64>],
    times: &[f64],
    start: &Vector3<f64>,
    end: &Vector3<f64>,
    radius: f64,
) -> Result<Option<f64>, MetricsError> {
    if path.len() != times.len() {
        return Err(MetricsError::InvalidPath("path and times differ in length"));
    }
    if !(radius.is_finite() && radius > 0.0) {
        return Err(MetricsError::InvalidParameter("radius"));
    }
    let mut left = None;
    for (p, &t) in path.iter().zip(times) {
        if !t.is_finite() || !p.iter().all(|v| v.is_finite()) {
            return Err(MetricsError::InvalidPath("non-finite sample"));
        }
        if (p - start).norm() <= radius {
            left = None;
        } else if left.is_none() {
            left = Some(t);
        }
        if (p - end).norm() <= radius {
            return Ok(left.map(|t0| t - t0));
        }
    }
    Ok(None)
}
