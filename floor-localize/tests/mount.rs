//! The base_link pose and covariance from the camera's, through the mount.

use floor_graph::Pose2;
use floor_localize::base_pose;

#[test]
fn identity_mount_changes_nothing() {
    let camera = Pose2::new(1.0, -2.0, 0.7);
    let cov = [[1e-8, 2e-9, 0.0], [2e-9, 3e-8, 1e-9], [0.0, 1e-9, 1e-6]];
    let (pose, out) = base_pose(&camera, &cov, &Pose2::IDENTITY);
    assert_eq!(pose, camera);
    assert_eq!(out, cov);
}

#[test]
fn the_covariance_follows_the_composition_to_first_order() {
    let camera = Pose2::new(0.3, 0.4, 2.2);
    let mount = Pose2::new(0.25, -0.1, 0.4);
    // A yaw uncertainty alone: the base swings on the lever arm from the camera.
    let sigma = 1e-3;
    let cov = [[0.0; 3], [0.0; 3], [0.0, 0.0, sigma * sigma]];
    let (base, out) = base_pose(&camera, &cov, &mount);
    // Finite differences of the composition in yaw.
    let h = 1e-7;
    let plus = Pose2::new(camera.x, camera.y, camera.yaw + h).compose(&mount.inverse());
    let d = [(plus.x - base.x) / h, (plus.y - base.y) / h];
    for (r, dr) in d.iter().enumerate() {
        for (k, dk) in d.iter().enumerate() {
            let expect = dr * dk * sigma * sigma;
            assert!((out[r][k] - expect).abs() < 1e-6 * sigma * sigma, "{out:?}");
        }
    }
    let arm = mount.x.hypot(mount.y);
    assert!(((out[0][0] + out[1][1]).sqrt() - arm * sigma).abs() < 1e-9);
    assert!((out[2][2] - sigma * sigma).abs() < 1e-18);
}
