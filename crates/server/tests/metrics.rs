//! Trajectory accuracy, completion time, effort and van der Laan scores on hand-made inputs with known answers.

use nalgebra::Vector3;
use selfmotion_server::study::metrics::{
    MetricsError, completion_time, effort, effort_samples, trajectory_accuracy, van_der_laan,
};

fn line(n: usize, f: impl Fn(f64) -> Vector3<f64>) -> Vec<Vector3<f64>> {
    (0..=n).map(|i| f(i as f64 / n as f64)).collect()
}

#[test]
fn straight_path_has_zero_accuracy_error() {
    let path = line(1000, |s| Vector3::new(s, 0.0, 0.0));
    let ta = trajectory_accuracy(&path, &Vector3::zeros(), &Vector3::x(), 30, 0.005).unwrap();
    assert!(ta.value < 1e-12);
    assert!(ta.empty_planes.is_empty());
}

#[test]
fn bump_shows_up_as_its_height() {
    // A 2 cm sideways plateau over the middle third of the path.
    let path = line(3000, |s| {
        Vector3::new(s, if (0.4..0.6).contains(&s) { 0.02 } else { 0.0 }, 0.0)
    });
    let ta = trajectory_accuracy(&path, &Vector3::zeros(), &Vector3::x(), 30, 0.005).unwrap();
    assert!((ta.value - 0.02).abs() < 1e-12, "{}", ta.value);
}

#[test]
fn repeated_passes_through_a_plane_are_averaged() {
    // Forward along y = 0, back along y = 0.04, forward again along y = 0: barycentre at y = 0.04/3.
    let mut path = line(1000, |s| Vector3::new(s, 0.0, 0.0));
    path.extend(line(1000, |s| Vector3::new(1.0 - s, 0.04, 0.0)));
    path.extend(line(1000, |s| Vector3::new(s, 0.0, 0.0)));
    let ta = trajectory_accuracy(&path, &Vector3::zeros(), &Vector3::x(), 30, 0.005).unwrap();
    assert!((ta.value - 0.04 / 3.0).abs() < 1e-9, "{}", ta.value);
}

#[test]
fn planes_without_points_are_reported() {
    let path = line(100, |s| Vector3::new(0.5 * s, 0.0, 0.0)); // stops half way
    let ta = trajectory_accuracy(&path, &Vector3::zeros(), &Vector3::x(), 30, 0.005).unwrap();
    assert_eq!(ta.empty_planes, (15..30).collect::<Vec<_>>());
    assert!(ta.errors[20].is_none() && ta.errors[3].is_some());
}

#[test]
fn bad_parameters_are_errors() {
    let p = [Vector3::zeros()];
    assert_eq!(
        trajectory_accuracy(&p, &Vector3::x(), &Vector3::x(), 30, 0.005),
        Err(MetricsError::DegenerateTrajectory)
    );
    assert!(trajectory_accuracy(&p, &Vector3::zeros(), &Vector3::x(), 0, 0.005).is_err());
    assert!(
        trajectory_accuracy(
            &[Vector3::new(f64::NAN, 0.0, 0.0)],
            &Vector3::zeros(),
            &Vector3::x(),
            3,
            0.005
        )
        .is_err()
    );
    assert!(completion_time(&p, &[], &Vector3::zeros(), &Vector3::x(), 0.03).is_err());
}

#[test]
fn completion_time_runs_from_leaving_start_to_reaching_end() {
    let path = line(100, |s| Vector3::new(s, 0.0, 0.0));
    let times: Vec<f64> = (0..=100).map(|i| i as f64 * 0.1).collect();
    // Leaves the 5.5 cm start sphere at x = 0.06 (t = 0.6), enters the end sphere at x = 0.95 (t = 9.5).
    let t = completion_time(&path, &times, &Vector3::zeros(), &Vector3::x(), 0.055)
        .unwrap()
        .unwrap();
    assert!((t - 8.9).abs() < 1e-9, "{t}");
    let half = &path[..50];
    assert_eq!(
        completion_time(half, &times[..50], &Vector3::zeros(), &Vector3::x(), 0.055).unwrap(),
        None
    );
}

#[test]
fn effort_of_uniform_acceleration_is_m_a_ds() {
    let (a, m, dt) = (2.0, 0.3, 0.01);
    let times: Vec<f64> = (0..=100).map(|k| k as f64 * dt).collect();
    let path: Vec<_> = times
        .iter()
        .map(|t| Vector3::new(0.5 * a * t * t, 0.0, 0.0))
        .collect();
    let work = effort_samples(&path, &times, m).unwrap();
    assert_eq!(work.len(), 99);
    for (k, w) in work.iter().enumerate() {
        let ds = path[k + 2].x - path[k + 1].x;
        assert!((w - m * a * ds).abs() < 1e-9);
    }
    let total: f64 = work.iter().sum();
    assert!((effort(&path, &times, m).unwrap() - total).abs() < 1e-15);
}

#[test]
fn effort_refuses_bad_samples() {
    let p = vec![Vector3::zeros(); 4];
    assert!(effort(&p, &[0.0, 1.0, 1.0, 2.0], 0.2).is_err());
    assert!(effort(&p, &[0.0, 1.0, 2.0], 0.2).is_err());
    assert!(effort(&p, &[0.0, 1.0, 2.0, 3.0], 0.0).is_err());
    let mut q = p.clone();
    q[2].y = f64::NAN;
    assert!(effort(&q, &[0.0, 1.0, 2.0, 3.0], 0.2).is_err());
}

#[test]
fn van_der_laan_mirrors_items_3_6_8_and_refuses_out_of_scale() {
    let all_positive = van_der_laan(&[2.0, 2.0, -2.0, 2.0, 2.0, -2.0, 2.0, -2.0, 2.0]).unwrap();
    assert_eq!(
        (all_positive.usefulness, all_positive.satisfaction),
        (2.0, 2.0)
    );
    let mixed = van_der_laan(&[1.0, 0.0, -1.0, 2.0, 0.0, 1.0, 1.0, 0.0, 2.0]).unwrap();
    assert!((mixed.usefulness - 1.0).abs() < 1e-12);
    assert!((mixed.satisfaction - 0.25).abs() < 1e-12);
    assert!(van_der_laan(&[3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).is_err());
    assert!(van_der_laan(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).is_err());
}
