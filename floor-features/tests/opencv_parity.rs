//! Known answers from OpenCV: `scripts/make_known_answers.py` ran `cv2.SIFT_create()` on
//! `tests/data/texture128.png`. With `opencv_compat` (OpenCV's upsampling phase and
//! descriptor grid) our detector must reproduce them.

use floor_features::{ImageView, Sift, SiftConfig};

struct Cv2Keypoint {
    x: f32,
    y: f32,
    size: f32,
    angle_deg: f32,
    response: f32,
    octave: i32,
    descriptor: [u8; 128],
}

fn known_answers() -> Vec<Cv2Keypoint> {
    let text = include_str!("data/texture128_cv2.txt");
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let num = |i: usize| f[i].parse::<f32>().unwrap();
            let mut descriptor = [0u8; 128];
            for (i, d) in descriptor.iter_mut().enumerate() {
                *d = u8::from_str_radix(&f[6][2 * i..2 * i + 2], 16).unwrap();
            }
            Cv2Keypoint {
                x: num(0),
                y: num(1),
                size: num(2),
                angle_deg: num(3),
                response: num(4),
                octave: f[5].parse().unwrap(),
                descriptor,
            }
        })
        .collect()
}

fn image() -> (Vec<u8>, u32, u32) {
    let png = include_bytes!("data/texture128.png");
    let img = image::load_from_memory(png).unwrap().into_luma8();
    let (w, h) = img.dimensions();
    (img.into_raw(), w, h)
}

#[test]
fn opencv_compat_reproduces_opencv() {
    let expected = known_answers();
    assert!(expected.len() > 100);
    let (px, w, h) = image();
    let mut sift = Sift::new(SiftConfig::default().with_opencv_compat(true)).unwrap();
    let (mut k, mut d) = (Vec::new(), Vec::new());
    sift.detect_and_compute(ImageView::packed(&px, w, h).unwrap(), &mut k, &mut d)
        .unwrap();
    let mut matched = 0;
    let mut same_angle = 0;
    let mut exact_descriptors = 0;
    let mut worst_descriptor = 0u32;
    for e in &expected {
        let Some(i) = k.iter().position(|k| {
            let da = (k.angle.to_degrees() - e.angle_deg).abs();
            (k.x - e.x).abs() < 1e-3
                && (k.y - e.y).abs() < 1e-3
                && (da < 2.0 || (da - 360.0).abs() < 2.0)
        }) else {
            continue;
        };
        matched += 1;
        let da = (k[i].angle.to_degrees() - e.angle_deg).abs();
        if da < 0.01 || (da - 360.0).abs() < 0.01 {
            same_angle += 1;
        }
        assert!(
            (k[i].size - e.size).abs() < 1e-3 * e.size,
            "size {} vs {}",
            k[i].size,
            e.size
        );
        assert!((k[i].response - e.response).abs() < 1e-4 * e.response.max(1e-3));
        // Octave and layer exactly; the sub-scale byte `round((xi + 0.5) * 255)` within one.
        assert_eq!(k[i].octave & 0xffff, e.octave & 0xffff);
        assert!(((k[i].octave >> 16) - (e.octave >> 16)).abs() <= 1);
        let dist = d[i]
            .0
            .iter()
            .zip(&e.descriptor)
            .map(|(&a, &b)| u32::from(a.abs_diff(b)))
            .max()
            .unwrap();
        worst_descriptor = worst_descriptor.max(dist);
        if dist == 0 {
            exact_descriptors += 1;
        }
    }
    // Everything; a few angles differ by up to a degree or two where one gradient sample
    // falls on the other side of a histogram bin edge (our atan2 is not OpenCV's).
    assert!(
        matched * 100 >= expected.len() * 98,
        "{matched} of {} matched",
        expected.len()
    );
    assert!(
        same_angle * 100 >= matched * 95,
        "{same_angle} of {matched} to 0.01 degrees"
    );
    assert!(
        exact_descriptors * 100 >= matched * 90,
        "{exact_descriptors} of {matched} exact"
    );
    eprintln!(
        "{matched} of {} matched, {same_angle} angles to 0.01 deg, {exact_descriptors} descriptors exact, worst byte {worst_descriptor}",
        expected.len()
    );
}

/// Without `opencv_compat`, the same image gives keypoints a quarter pixel up-left of
/// OpenCV's (OpenCV reports upsampled positions `x_up / 2` for samples at `x_up / 2 - 0.25`).
#[test]
fn exact_mode_removes_the_quarter_pixel() {
    let expected = known_answers();
    let (px, w, h) = image();
    let mut sift = Sift::new(SiftConfig::default()).unwrap();
    let mut k = Vec::new();
    sift.detect(ImageView::packed(&px, w, h).unwrap(), &mut k)
        .unwrap();
    let mut offsets = Vec::new();
    for e in expected.iter().filter(|e| e.octave & 255 == 255) {
        if let Some(n) = k.iter().min_by(|a, b| {
            let da = (a.x - e.x).powi(2) + (a.y - e.y).powi(2);
            let db = (b.x - e.x).powi(2) + (b.y - e.y).powi(2);
            da.total_cmp(&db)
        }) && (n.x - e.x).abs() < 0.6
            && (n.y - e.y).abs() < 0.6
        {
            offsets.push((e.x - n.x, e.y - n.y));
        }
    }
    assert!(offsets.len() > 50, "{} pairs", offsets.len());
    let mut ox: Vec<f32> = offsets.iter().map(|o| o.0).collect();
    let mut oy: Vec<f32> = offsets.iter().map(|o| o.1).collect();
    ox.sort_by(f32::total_cmp);
    oy.sort_by(f32::total_cmp);
    let (mx, my) = (ox[ox.len() / 2], oy[oy.len() / 2]);
    assert!(
        (mx - 0.25).abs() < 0.03 && (my - 0.25).abs() < 0.03,
        "median offset ({mx}, {my})"
    );
}
