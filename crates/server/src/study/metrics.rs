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
/// use selfmotion_server::study::metrics::trajectory_accuracy;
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

/// Work done on the hand controller per sampling interval (thesis eq. 16, appendix A.3):
/// `W_k = |m · (Δv_k/Δt_k) · Δs_k|` with `Δs_k = s_k − s_{k−1}`, `v_k = Δs_k/Δt_k` and
/// `Δv_k = v_k − v_{k−1}` (the force `m·Δv/Δt` taken as constant along the straight step Δs, so
/// `F·Δs` is a dot product). One value per sample from the third on; the effort of a trial is
/// their sum ([`effort`]) and the thesis' "mean absolute work" their mean.
///
/// ```
/// use nalgebra::Vector3;
/// use selfmotion_server::study::metrics::effort_samples;
/// // Constant velocity: no force, no work.
/// let p: Vec<_> = (0..10).map(|i| Vector3::new(0.01 * i as f64, 0.0, 0.0)).collect();
/// let t: Vec<_> = (0..10).map(|i| 0.01 * i as f64).collect();
/// assert!(effort_samples(&p, &t, 0.2).unwrap().iter().all(|w| w.abs() < 1e-12));
/// ```
pub fn effort_samples(
    positions: &[Vector3<f64>],
    times: &[f64],
    mass: f64,
) -> Result<Vec<f64>, MetricsError> {
    if positions.len() != times.len() {
        return Err(MetricsError::InvalidPath(
            "positions and times differ in length",
        ));
    }
    if !(mass.is_finite() && mass > 0.0) {
        return Err(MetricsError::InvalidParameter("mass"));
    }
    if positions.iter().any(|p| !p.iter().all(|v| v.is_finite()))
        || times.iter().any(|t| !t.is_finite())
    {
        return Err(MetricsError::InvalidPath("non-finite sample"));
    }
    if times.windows(2).any(|w| w[1] <= w[0]) {
        return Err(MetricsError::InvalidPath("times must increase strictly"));
    }
    let mut work = Vec::with_capacity(positions.len().saturating_sub(2));
    for k in 2..positions.len() {
        let dt = times[k] - times[k - 1];
        let ds = positions[k] - positions[k - 1];
        let v = ds / dt;
        let v_prev = (positions[k - 1] - positions[k - 2]) / (times[k - 1] - times[k - 2]);
        work.push((mass * (v - v_prev) / dt).dot(&ds).abs());
    }
    Ok(work)
}

/// Effort of a trial: the total absolute work on the hand controller, Σ |m·(Δv/Δt)·Δs|, joules
/// (see [`effort_samples`]).
pub fn effort(positions: &[Vector3<f64>], times: &[f64], mass: f64) -> Result<f64, MetricsError> {
    Ok(effort_samples(positions, times, mass)?.iter().sum())
}

/// Van der Laan acceptance scores of one questionnaire (van der Laan, Heino & de Waard 1997).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Acceptance {
    /// Mean of items 1, 3, 5, 7, 9, −2..+2.
    pub usefulness: f64,
    /// Mean of items 2, 4, 6, 8, −2..+2.
    pub satisfaction: f64,
}

/// Items (1-based) of the van der Laan scale whose positive word stands on the right.
pub const VAN_DER_LAAN_MIRRORED: [usize; 3] = [3, 6, 8];

/// Scores nine van der Laan answers. Each answer is the ticked box coded +2 (next to the left
/// word, e.g. "Useful") … −2 (next to the right word, "Useless"), as on the form; items 3, 6 and 8
/// have the positive word on the right ("Bad … Good") and are mirrored, so +2 is always the
/// positive end. Usefulness is the mean of items 1, 3, 5, 7, 9, satisfaction of 2, 4, 6, 8.
///
/// ```
/// use selfmotion_server::study::metrics::van_der_laan;
/// // Every box next to the positive word: +2 on both scales.
/// let a = van_der_laan(&[2.0, 2.0, -2.0, 2.0, 2.0, -2.0, 2.0, -2.0, 2.0]).unwrap();
/// assert_eq!((a.usefulness, a.satisfaction), (2.0, 2.0));
/// ```
pub fn van_der_laan(answers: &[f64; 9]) -> Result<Acceptance, MetricsError> {
    if answers
        .iter()
        .any(|a| !a.is_finite() || !(-2.0..=2.0).contains(a))
    {
        return Err(MetricsError::InvalidParameter("answers (each in −2..+2)"));
    }
    let score = |item: usize| {
        let a = answers[item - 1];
        if VAN_DER_LAAN_MIRRORED.contains(&item) {
            -a
        } else {
            a
        }
    };
    Ok(Acceptance {
        usefulness: [1, 3, 5, 7, 9].iter().map(|&i| score(i)).sum::<f64>() / 5.0,
        satisfaction: [2, 4, 6, 8].iter().map(|&i| score(i)).sum::<f64>() / 4.0,
    })
}
