//! Camera calibration from chessboard frames (feature `opencv`, OpenCV's calib3d).
//!
//! - [`find_corners`]: `findChessboardCorners` and `cornerSubPix` on a grey frame.
//! - [`calibrate`]: `calibrateCamera` with OpenCV's 5-term distortion model (`k1, k2, p1, p2,
//!   k3`), giving floor-graph's [`Lens`], the RMS reprojection error and each frame's.
//! - [`floor_mount`]: the mount (height, roll, pitch, floor-graph's convention) from one
//!   frame of the board lying flat on the floor, by `solvePnP` with the calibrated lens.
//!
//! Chessboards only: Debian's OpenCV 4.6 has ChArUco in the contrib `aruco` module, which
//! the `opencv` crate builds only with its `aruco` feature (another binding module to
//! generate and compile); it is not enabled.

use std::path::{Path, PathBuf};

use ::opencv::calib3d;
use ::opencv::core::{self as cvcore, Mat, Point2f, Point3f, Size, TermCriteria, Vector};
use ::opencv::imgproc;
use ::opencv::prelude::*;
use floor_graph::{Camera, Lens, Mount};
use image::GrayImage;

use crate::DataError;
use crate::cv::{cv_err, grey_mat};

/// Calibration needs at least this many frames with the board found.
pub const MIN_VIEWS: usize = 5;

/// A chessboard: `corners` inner corners per row and per column (OpenCV's pattern size, so a
/// board of 10 x 7 squares is `[9, 6]`), squares of `square` metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Board {
    /// Inner corners per row and per column.
    pub corners: [u32; 2],
    /// Side of a square, metres.
    pub square: f64,
}

impl Board {
    /// A board, checked.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] for fewer than 3 inner corners either way (OpenCV's
    /// detector needs more than 2), more than 200, or a square that is not finite and > 0.
    pub fn new(corners: [u32; 2], square: f64) -> Result<Self, DataError> {
        let ok =
            corners.iter().all(|c| (3..=200).contains(c)) && square.is_finite() && square > 0.0;
        if !ok {
            return Err(DataError::invalid(
                "chessboard: 3 to 200 inner corners per row and per column, a square > 0",
            ));
        }
        Ok(Self { corners, square })
    }

    /// Number of inner corners.
    pub fn len(&self) -> usize {
        self.corners[0] as usize * self.corners[1] as usize
    }

    /// Whether the board has no corners (never, for a checked board).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The inner corners in the board's plane, metres, in OpenCV's order (row by row, `i`
    /// along a row): corner `(i, j)` at `(i s, j s)`.
    pub fn object_points(&self) -> Vec<[f64; 2]> {
        let s = self.square;
        (0..self.corners[1])
            .flat_map(|j| (0..self.corners[0]).map(move |i| [f64::from(i) * s, f64::from(j) * s]))
            .collect()
    }

    fn object_vector(&self) -> Vector<Point3f> {
        self.object_points()
            .iter()
            .map(|p| Point3f::new(p[0] as f32, p[1] as f32, 0.0))
            .collect()
    }
}

/// The board's inner corners in `image` (pixels, pixel centres at integers, OpenCV's order),
/// refined to sub-pixel accuracy; `None` if the whole board is not found.
///
/// # Errors
/// [`DataError::InvalidArgument`] for an empty image; [`DataError::OpenCv`] if OpenCV throws.
pub fn find_corners(image: &GrayImage, board: &Board) -> Result<Option<Vec<[f64; 2]>>, DataError> {
    let mat = grey_mat(image)?;
    let size = Size::new(board.corners[0] as i32, board.corners[1] as i32);
    let mut corners: Vector<Point2f> = Vector::new();
    let flags = calib3d::CALIB_CB_ADAPTIVE_THRESH | calib3d::CALIB_CB_NORMALIZE_IMAGE;
    let found = calib3d::find_chessboard_corners(&mat, size, &mut corners, flags)
        .map_err(cv_err("findChessboardCorners"))?;
    if !found || corners.len() != board.len() {
        return Ok(None);
    }
    // The refinement window: a quarter of the closest corner spacing, so it never reaches
    // the next corner.
    let pts: Vec<[f64; 2]> = corners
        .iter()
        .map(|p| [f64::from(p.x), f64::from(p.y)])
        .collect();
    let cols = board.corners[0] as usize;
    let mut spacing = f64::MAX;
    for (k, p) in pts.iter().enumerate() {
        let mut near = |q: &[f64; 2]| spacing = spacing.min((q[0] - p[0]).hypot(q[1] - p[1]));
        if (k + 1) % cols != 0 {
            near(&pts[k + 1]);
        }
        if let Some(q) = pts.get(k + cols) {
            near(q);
        }
    }
    let half = (spacing / 4.0).round().clamp(2.0, 10.0) as i32;
    let criteria = TermCriteria::new(
        cvcore::TermCriteria_Type::COUNT as i32 | cvcore::TermCriteria_Type::EPS as i32,
        40,
        1e-3,
    )
    .map_err(cv_err("TermCriteria"))?;
    imgproc::corner_sub_pix(
        &mat,
        &mut corners,
        Size::new(half, half),
        Size::new(-1, -1),
        criteria,
    )
    .map_err(cv_err("cornerSubPix"))?;
    let refined: Vec<[f64; 2]> = corners
        .iter()
        .map(|p| [f64::from(p.x), f64::from(p.y)])
        .collect();
    Ok(refined
        .iter()
        .all(|p| p[0].is_finite() && p[1].is_finite())
        .then_some(refined))
}

/// One frame's detected corners.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// The frame's file (for messages).
    pub path: PathBuf,
    /// The board's inner corners, pixels, OpenCV's order.
    pub corners: Vec<[f64; 2]>,
}

/// What [`detect_views`] found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Detected {
    /// The frames with the whole board, in the order given.
    pub views: Vec<View>,
    /// The frames' size, from the first readable one.
    pub size: Option<(u32, u32)>,
    /// The frames not used, with the reason.
    pub refused: Vec<(PathBuf, String)>,
}

/// Reads each frame and finds the board in it. A frame that cannot be read, has another
/// size than the first readable one, or does not show the whole board is refused with the
/// reason; the rest come back with the image size.
///
/// # Errors
/// [`DataError::OpenCv`] if OpenCV throws (a bad frame is refused, not an error).
pub fn detect_views(paths: &[PathBuf], board: &Board) -> Result<Detected, DataError> {
    let mut views = Vec::new();
    let mut refused = Vec::new();
    let mut size: Option<(u32, u32)> = None;
    for path in paths {
        let image = match crate::image::load_grey(path) {
            Ok(i) => i,
            Err(e) => {
                refused.push((path.clone(), e.to_string()));
                continue;
            }
        };
        let dims = image.dimensions();
        match size {
            Some(s) if s != dims => {
                refused.push((
                    path.clone(),
                    format!(
                        "{}x{} px, the first frame is {}x{}",
                        dims.0, dims.1, s.0, s.1
                    ),
                ));
                continue;
            }
            _ => size = Some(dims),
        }
        match find_corners(&image, board)? {
            Some(corners) => views.push(View {
                path: path.clone(),
                corners,
            }),
            None => refused.push((
                path.clone(),
                format!(
                    "no {}x{} chessboard (inner corners) found",
                    board.corners[0], board.corners[1]
                ),
            )),
        }
    }
    Ok(Detected {
        views,
        size,
        refused,
    })
}

/// A calibrated lens and how well it fits.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// The lens.
    pub lens: Lens,
    /// OpenCV's standard deviation of each lens parameter (from the fit's Jacobian and its
    /// residuals), in the same fields.
    pub sigma: Lens,
    /// RMS reprojection error over every corner of every frame, pixels.
    pub rms_px: f64,
    /// Each frame's RMS reprojection error, pixels, in the order given.
    pub per_view_px: Vec<(PathBuf, f64)>,
}

/// Options of [`calibrate`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CalibrateOptions {
    /// Hold `k3` at 0 (OpenCV's `CALIB_FIX_K3`): the 4-term model, for narrow lenses whose
    /// frames do not constrain the `r^6` term.
    pub fix_k3: bool,
}

fn mat_f64(m: &Mat, i: i32) -> Result<f64, DataError> {
    let v = if m.rows() == 1 {
        m.at_2d::<f64>(0, i)
    } else {
        m.at_2d::<f64>(i, 0)
    };
    v.copied().map_err(cv_err("reading a result matrix"))
}

fn lens_from(k: &Mat, d: &Mat) -> Result<Lens, DataError> {
    let at = |r: i32, c: i32| {
        k.at_2d::<f64>(r, c)
            .copied()
            .map_err(cv_err("reading the camera matrix"))
    };
    let dist = |i: i32| mat_f64(d, i);
    Ok(Lens {
        fx: at(0, 0)?,
        fy: at(1, 1)?,
        cx: at(0, 2)?,
        cy: at(1, 2)?,
        k1: dist(0)?,
        k2: dist(1)?,
        p1: dist(2)?,
        p2: dist(3)?,
        k3: dist(4)?,
    })
}

fn image_vector(corners: &[[f64; 2]]) -> Vector<Point2f> {
    corners
        .iter()
        .map(|p| Point2f::new(p[0] as f32, p[1] as f32))
        .collect()
}

/// Calibrates the lens from the views of `board` in frames of `width x height` pixels.
///
/// # Errors
/// [`DataError::Calibration`] for fewer than [`MIN_VIEWS`] views, a view without the board's
/// corner count, or a result that is not a camera floor-graph accepts (not finite, a focal
/// length <= 0, a distortion that does not invert at the image's corners);
/// [`DataError::OpenCv`] if OpenCV throws.
pub fn calibrate(
    views: &[View],
    (width, height): (u32, u32),
    board: &Board,
    options: &CalibrateOptions,
) -> Result<Calibration, DataError> {
    if views.len() < MIN_VIEWS {
        return Err(DataError::Calibration {
            path: None,
            reason: format!(
                "{} frames with the board found, at least {MIN_VIEWS} are needed",
                views.len()
            ),
        });
    }
    if let Some(v) = views.iter().find(|v| v.corners.len() != board.len()) {
        return Err(DataError::Calibration {
            path: Some(v.path.clone()),
            reason: format!("{} corners, the board has {}", v.corners.len(), board.len()),
        });
    }
    let object: Vector<Vector<Point3f>> = views.iter().map(|_| board.object_vector()).collect();
    let image: Vector<Vector<Point2f>> = views.iter().map(|v| image_vector(&v.corners)).collect();
    let mut k = Mat::default();
    let mut d = Mat::default();
    let mut rvecs: Vector<Mat> = Vector::new();
    let mut tvecs: Vector<Mat> = Vector::new();
    let mut sigma_intrinsics = Mat::default();
    let mut sigma_extrinsics = Mat::default();
    let mut per_view = Mat::default();
    let flags = if options.fix_k3 {
        calib3d::CALIB_FIX_K3
    } else {
        0
    };
    let criteria = TermCriteria::new(
        cvcore::TermCriteria_Type::COUNT as i32 | cvcore::TermCriteria_Type::EPS as i32,
        100,
        f64::EPSILON,
    )
    .map_err(cv_err("TermCriteria"))?;
    let rms = calib3d::calibrate_camera_extended(
        &object,
        &image,
        Size::new(width as i32, height as i32),
        &mut k,
        &mut d,
        &mut rvecs,
        &mut tvecs,
        &mut sigma_intrinsics,
        &mut sigma_extrinsics,
        &mut per_view,
        flags,
        criteria,
    )
    .map_err(cv_err("calibrateCamera"))?;
    let lens = lens_from(&k, &d)?;
    let s = |i: i32| mat_f64(&sigma_intrinsics, i);
    let sigma = Lens {
        fx: s(0)?,
        fy: s(1)?,
        cx: s(2)?,
        cy: s(3)?,
        k1: s(4)?,
        k2: s(5)?,
        p1: s(6)?,
        p2: s(7)?,
        k3: s(8)?,
    };
    let per_view_px = views
        .iter()
        .enumerate()
        .map(|(i, v)| Ok((v.path.clone(), mat_f64(&per_view, i as i32)?)))
        .collect::<Result<Vec<_>, DataError>>()?;
    check_lens(&lens, width, height)?;
    if !rms.is_finite() || per_view_px.iter().any(|(_, e)| !e.is_finite()) {
        return Err(DataError::Calibration {
            path: None,
            reason: "calibrateCamera returned a non-finite reprojection error".into(),
        });
    }
    Ok(Calibration {
        width,
        height,
        lens,
        sigma,
        rms_px: rms,
        per_view_px,
    })
}

/// Refuses a lens floor-graph cannot use over the whole image.
fn check_lens(lens: &Lens, width: u32, height: u32) -> Result<(), DataError> {
    let mount = Mount {
        height: 1.0,
        roll: 0.0,
        pitch: 0.0,
    };
    Camera::real(width, height, *lens, mount).map_err(|e| DataError::Calibration {
        path: None,
        reason: format!("the fitted lens {lens:?} is not usable: {e}"),
    })?;
    let (w, h) = (f64::from(width) - 1.0, f64::from(height) - 1.0);
    for [u, v] in [[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]] {
        let d = [(u - lens.cx) / lens.fx, (v - lens.cy) / lens.fy];
        if lens.undistort(d).is_none() {
            return Err(DataError::Calibration {
                path: None,
                reason: format!(
                    "the fitted distortion (k1 {:.4}, k2 {:.4}, k3 {:.4}) does not invert at image corner ({u}, {v}): \
                     the frames do not constrain it there; add frames with the board near the image corners, \
                     or hold k3 at 0",
                    lens.k1, lens.k2, lens.k3
                ),
            });
        }
    }
    Ok(())
}

/// The camera's mount found from one frame of the board lying flat on the floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorFrame {
    /// Height of the centre of projection above the floor (the board's plane plus its
    /// thickness), and roll and pitch in floor-graph's convention.
    pub mount: Mount,
    /// RMS reprojection error of the board's corners with this pose, pixels.
    pub rms_px: f64,
}

/// Rodrigues' formula: the rotation matrix of a rotation vector.
fn rodrigues(r: [f64; 3]) -> [[f64; 3]; 3] {
    let theta = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    if theta < 1e-15 {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let k = [r[0] / theta, r[1] / theta, r[2] / theta];
    let (s, c) = theta.sin_cos();
    let v = 1.0 - c;
    [
        [
            c + k[0] * k[0] * v,
            k[0] * k[1] * v - k[2] * s,
            k[0] * k[2] * v + k[1] * s,
        ],
        [
            k[1] * k[0] * v + k[2] * s,
            c + k[1] * k[1] * v,
            k[1] * k[2] * v - k[0] * s,
        ],
        [
            k[2] * k[0] * v - k[1] * s,
            k[2] * k[1] * v + k[0] * s,
            c + k[2] * k[2] * v,
        ],
    ]
}

/// The mount from the board's pose in the camera frame (`x_cam = R x_board + t`, the board
/// at `z = 0`) and the board's thickness: the distance of the centre of projection from the
/// board's plane, plus the thickness, and the tilt of the plane's normal.
///
/// floor-graph turns a camera ray `r` into the level frame (z straight down) by
/// `R_pitch R_roll r`, so the floor's downward normal in camera coordinates is
/// `R_roll^T R_pitch^T e_z = (-sin p, sin r cos p, cos r cos p)`.
pub fn mount_from_pose(r: &[[f64; 3]; 3], t: [f64; 3], thickness: f64) -> Mount {
    let n = [r[0][2], r[1][2], r[2][2]];
    let along = n[0] * t[0] + n[1] * t[1] + n[2] * t[2];
    // The normal pointing from the camera towards the board.
    let down = if along >= 0.0 {
        n
    } else {
        [-n[0], -n[1], -n[2]]
    };
    Mount {
        height: along.abs() + thickness,
        roll: down[1].atan2(down[2]),
        pitch: (-down[0]).atan2(down[1].hypot(down[2])),
    }
}

/// The mount of the camera that took `image` (`path` only names it in errors) with the
/// board lying flat on the floor, by `solvePnP` with `lens`; `thickness` is the board's
/// height above the floor, metres.
///
/// # Errors
/// [`DataError::Calibration`] naming the frame if the board is not found, the pose is not
/// finite or the mount is not one floor-graph accepts (a tilt of 45 degrees or more);
/// [`DataError::OpenCv`] if OpenCV throws.
pub fn floor_mount(
    path: &Path,
    image: &GrayImage,
    lens: &Lens,
    board: &Board,
    thickness: f64,
) -> Result<FloorFrame, DataError> {
    let refuse = |reason: String| DataError::Calibration {
        path: Some(path.to_owned()),
        reason,
    };
    if !(thickness.is_finite() && thickness >= 0.0) {
        return Err(DataError::invalid(
            "board thickness must be finite and >= 0 metres",
        ));
    }
    let corners = find_corners(image, board)?.ok_or_else(|| {
        refuse(format!(
            "no {}x{} chessboard (inner corners) found in the floor frame",
            board.corners[0], board.corners[1]
        ))
    })?;
    let mut k = Mat::new_rows_cols_with_default(3, 3, cvcore::CV_64F, 0.0.into())
        .map_err(cv_err("camera matrix"))?;
    for (r, c, v) in [
        (0, 0, lens.fx),
        (1, 1, lens.fy),
        (0, 2, lens.cx),
        (1, 2, lens.cy),
        (2, 2, 1.0),
    ] {
        *k.at_2d_mut::<f64>(r, c).map_err(cv_err("camera matrix"))? = v;
    }
    let dist: Vector<f64> = [lens.k1, lens.k2, lens.p1, lens.p2, lens.k3]
        .into_iter()
        .collect();
    let mut rvec = Mat::default();
    let mut tvec = Mat::default();
    let ok = calib3d::solve_pnp(
        &board.object_vector(),
        &image_vector(&corners),
        &k,
        &dist,
        &mut rvec,
        &mut tvec,
        false,
        calib3d::SOLVEPNP_ITERATIVE,
    )
    .map_err(cv_err(format!("solvePnP on {}", path.display())))?;
    if !ok {
        return Err(refuse("solvePnP found no pose of the board".into()));
    }
    let rv = [mat_f64(&rvec, 0)?, mat_f64(&rvec, 1)?, mat_f64(&rvec, 2)?];
    let t = [mat_f64(&tvec, 0)?, mat_f64(&tvec, 1)?, mat_f64(&tvec, 2)?];
    if !rv.iter().chain(&t).all(|v| v.is_finite()) {
        return Err(refuse("solvePnP returned a non-finite pose".into()));
    }
    let r = rodrigues(rv);
    // Reprojection with floor-graph's lens model, independently of OpenCV's.
    let mut sum = 0.0;
    for (p, c) in board.object_points().iter().zip(&corners) {
        let x = [
            r[0][0] * p[0] + r[0][1] * p[1] + t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + t[2],
        ];
        if x[2] <= 0.0 {
            return Err(refuse("the board's pose puts it behind the camera".into()));
        }
        let [du, dv] = lens.distort([x[0] / x[2], x[1] / x[2]]);
        let (u, v) = (lens.cx + lens.fx * du, lens.cy + lens.fy * dv);
        sum += (u - c[0]).powi(2) + (v - c[1]).powi(2);
    }
    let rms_px = (sum / corners.len() as f64).sqrt();
    let mount = mount_from_pose(&r, t, thickness);
    Camera::real(image.width(), image.height(), *lens, mount)
        .map_err(|e| refuse(format!("the floor frame gives {mount:?}: {e}")))?;
    Ok(FloorFrame { mount, rms_px })
}
