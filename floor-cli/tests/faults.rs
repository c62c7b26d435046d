//! Fault injection: bad frames in a query set, output paths that are mistakes, nonsense
//! flags, missing or damaged inputs (datasets, maps, models, index files), a map in the other
//! SIFT mode, Ctrl-C during `floor locate`. Each must end as floor-cli's README says: the run
//! goes on and names the bad frame, the mistake is refused before any work with a message
//! naming the flag or file and what to do, an earlier run stays intact.

#![cfg(target_os = "linux")]

mod common;

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

use common::{TempDir, copy_dir, fails, fast_map, floor, map_floor, ok, synth_floor, wait_until};

/// Exit code of a run that went through but could not read some frames.
const SOME_FRAMES_UNREADABLE: i32 = 3;

/// A small floor (`root/map`, `root/query` with 12 frames) and its fast map.
fn setup(dir: &TempDir) -> (String, String) {
    let root = synth_floor(dir, "0.05", &["--queries", "12", "--seed", "3"]);
    let map = fast_map(dir, &root);
    (root, map)
}

/// `images.csv` of a dataset: its header and rows.
fn read_index(dir: &Path) -> (csv::StringRecord, Vec<csv::StringRecord>) {
    let mut r = csv::Reader::from_path(dir.join("images.csv")).unwrap();
    let header = r.headers().unwrap().clone();
    let rows = r.records().map(Result::unwrap).collect();
    (header, rows)
}

fn write_index(dir: &Path, header: &csv::StringRecord, rows: &[csv::StringRecord]) {
    let mut w = csv::Writer::from_path(dir.join("images.csv")).unwrap();
    w.write_record(header).unwrap();
    for r in rows {
        w.write_record(r).unwrap();
    }
    w.flush().unwrap();
}

fn image_column(header: &csv::StringRecord) -> usize {
    header.iter().position(|h| h == "image").unwrap()
}

/// The rows of a run's `frames.csv`, by the csv crate: every one has 15 fields.
fn frames(run: &Path) -> Vec<csv::StringRecord> {
    let mut r = csv::Reader::from_path(run.join("frames.csv")).unwrap();
    assert_eq!(r.headers().unwrap().len(), 15);
    let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    for row in &rows {
        assert_eq!(row.len(), 15, "{row:?}");
    }
    rows
}

fn code(out: &Output) -> i32 {
    out.status.code().expect("exited, not killed")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The bad frames injected, by frame index: what is written in place of the image.
const BAD: [&str; 8] = [
    "1x1",
    "wrong-size",
    "truncated",
    "bit-flipped",
    "text",
    "bmp",
    "gif",
    "unreadable",
];

/// A file that cannot be read: no read permission, or (for root, whom permissions do not
/// stop) a link to a file whose reads fail with an I/O error.
fn unreadable(path: &Path, bytes: &[u8]) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::write(path, bytes).unwrap();
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o000)).unwrap();
    if std::fs::read(path).is_ok() {
        std::fs::remove_file(path).unwrap();
        std::os::unix::fs::symlink("/proc/self/mem", path).unwrap();
        assert!(
            std::fs::read(path).is_err(),
            "reading /proc/self/mem at 0 fails"
        );
    }
}

/// A copy of `query` with frames 0..8 damaged as [`BAD`] says and frame 8 renamed to a name
/// holding a comma, a quote and a line break.
fn damaged_copy(query: &Path, to: &Path) -> String {
    copy_dir(query, to);
    let (header, mut rows) = read_index(to);
    let col = image_column(&header);
    for (i, kind) in BAD.iter().enumerate() {
        let path = to.join(&rows[i][col]);
        let png = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        match *kind {
            "1x1" => floor_io::GrayImage::new(1, 1).save(&path).unwrap(),
            "wrong-size" => floor_io::GrayImage::new(100, 80).save(&path).unwrap(),
            "truncated" => std::fs::write(&path, &png[..png.len() / 2]).unwrap(),
            "bit-flipped" => {
                // The width in the IHDR chunk: either the CRC or the size check refuses it.
                let mut b = png.clone();
                b[18] ^= 0x10;
                std::fs::write(&path, b).unwrap();
            }
            "text" => std::fs::write(&path, "not an image\n").unwrap(),
            "bmp" => std::fs::write(&path, b"BM\x3a\0\0\0\0\0\0\0\x36\0\0\0").unwrap(),
            "gif" => std::fs::write(&path, b"GIF89a\x01\0\x01\0\0\0\0;").unwrap(),
            "unreadable" => unreadable(&path, &png),
            _ => unreachable!(),
        }
    }
    let odd = "odd, \"name\"\nframe.png";
    std::fs::rename(to.join(&rows[8][col]), to.join(odd)).unwrap();
    let mut fields: Vec<String> = rows[8].iter().map(str::to_owned).collect();
    fields[col] = odd.to_owned();
    rows[8] = csv::StringRecord::from(fields);
    write_index(to, &header, &rows);
    odd.to_owned()
}

#[test]
fn bad_frames_are_failed_rows_and_the_run_goes_on() {
    let dir = TempDir::new("faults-frames");
    let (root, map) = setup(&dir);
    let clean = dir.path("clean");
    ok(&[
        "locate",
        "--map",
        &map,
        "--dataset",
        &format!("{root}/query"),
        "--out",
        &clean.to_string_lossy(),
        "--fast",
        "--quiet",
    ]);
    let clean_rows = frames(&clean);
    assert_eq!(clean_rows.len(), 12);
    let placed_clean = clean_rows[9..].iter().filter(|r| &r[2] == "ok").count();
    assert!(
        placed_clean >= 2,
        "the untouched frames localize: {clean_rows:?}"
    );

    let bad = dir.path("bad");
    let odd = damaged_copy(&dir.path("floor/query"), &bad);
    let (header, index) = read_index(&bad);
    let col = image_column(&header);
    let run = dir.path("run");
    let out = floor(&[
        "locate",
        "--map",
        &map,
        "--dataset",
        &bad.to_string_lossy(),
        "--out",
        &run.to_string_lossy(),
        "--fast",
        "--quiet",
    ]);
    assert_eq!(code(&out), SOME_FRAMES_UNREADABLE, "{}", stderr(&out));
    let rows = frames(&run);
    assert_eq!(rows.len(), 12, "every frame has its row");
    for (i, kind) in BAD.iter().enumerate() {
        let name = &index[i][col];
        assert_eq!(&rows[i][1], name);
        assert_eq!(&rows[i][2], "failed", "{kind}: {:?}", rows[i]);
        let reason = &rows[i][9];
        assert!(reason.starts_with("bad input: "), "{kind}: {reason}");
        assert!(
            reason.contains(name),
            "{kind}: the reason names the file: {reason}"
        );
        assert!(
            !reason.contains("floor.fmap"),
            "{kind}: not the map: {reason}"
        );
    }
    // The renamed frame keeps its name whole in one row, and is placed as before.
    assert_eq!(&rows[8][1], odd.as_str());
    assert_eq!(&rows[8][2], &clean_rows[8][2]);
    // The untouched frames are placed as in the clean run (RANSAC draws differ: the bad
    // frames drew nothing, so the positions agree to well under a pixel, not exactly).
    for i in 8..12 {
        assert_eq!(&rows[i][2], &clean_rows[i][2], "frame {i}");
        if &rows[i][2] == "ok" {
            for c in [3, 4] {
                let (a, b): (f64, f64) = (
                    rows[i][c].parse().unwrap(),
                    clean_rows[i][c].parse().unwrap(),
                );
                assert!((a - b).abs() < 5e-5, "frame {i}: {a} against {b}");
            }
        }
    }
    let tum = std::fs::read_to_string(run.join("estimate.tum")).unwrap();
    assert_eq!(
        tum.lines().count(),
        rows.iter().filter(|r| &r[2] == "ok").count()
    );

    // eval and bench go on too, and count the unreadable frames as failed.
    let out = floor(&[
        "eval",
        "--map",
        &map,
        "--dataset",
        &bad.to_string_lossy(),
        "--fast",
        "--json",
        "--quiet",
    ]);
    assert_eq!(code(&out), SOME_FRAMES_UNREADABLE, "{}", stderr(&out));
    let rep: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(rep["frames"], 12);
    assert_eq!(rep["unreadable"], 8);
    assert!(rep["failure_rate"].as_f64().unwrap() >= 8.0 / 12.0);
    let out = floor(&[
        "bench",
        "--map",
        &map,
        "--dataset",
        &bad.to_string_lossy(),
        "--no-baseline",
    ]);
    assert_eq!(code(&out), SOME_FRAMES_UNREADABLE, "{}", stderr(&out));
    assert!(
        stderr(&out).contains("8 frames could not be read"),
        "{}",
        stderr(&out)
    );

    // floor run records them as failed rows as well.
    let streamed = dir.path("streamed");
    let out = floor(&[
        "run",
        "--map",
        &map,
        "--dataset",
        &bad.to_string_lossy(),
        "--out",
        &streamed.to_string_lossy(),
        "--fast",
        "--no-tracking",
    ]);
    assert_eq!(code(&out), SOME_FRAMES_UNREADABLE, "{}", stderr(&out));
    let rows = frames(&streamed);
    assert_eq!(rows.len(), 12);
    for (i, kind) in BAD.iter().enumerate() {
        assert_eq!(&rows[i][2], "failed", "{kind}");
        assert!(
            rows[i][9].starts_with("bad input: "),
            "{kind}: {:?}",
            rows[i]
        );
        assert!(rows[i][9].contains(&index[i][col]), "{kind}: {:?}", rows[i]);
    }
}

#[test]
fn outputs_are_checked_before_any_work() {
    let dir = TempDir::new("faults-outputs");
    let (root, map) = setup(&dir);
    let query = format!("{root}/query");
    let file = dir.join("a-file");
    std::fs::write(&file, "keep me").unwrap();
    let model = dir.join("m.fgcn");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/default.fgcn"),
        &model,
    )
    .unwrap();
    let model_bytes = std::fs::read(&model).unwrap();
    let index_bytes = std::fs::read(format!("{root}/map/images.csv")).unwrap();

    let quick = |args: &[&str], want: &[&str]| {
        let e = fails(args);
        for w in want {
            assert!(e.contains(w), "floor {args:?}: {e:?} should say {w:?}");
        }
        assert!(
            !e.contains("frames localized") && !e.contains("images,"),
            "{e}"
        );
    };
    quick(
        &[
            "locate",
            "--map",
            &map,
            "--dataset",
            &query,
            "--out",
            &file,
            "--fast",
        ],
        &["--out", "a-file", "is a file"],
    );
    quick(
        &[
            "map",
            "--dataset",
            &format!("{root}/map"),
            "--out",
            &dir.join("missing/dir/x.fmap"),
        ],
        &["--out", "missing/dir", "does not exist"],
    );
    quick(
        &[
            "map",
            "--dataset",
            &format!("{root}/map"),
            "--model",
            &model,
            "--out",
            &format!("{}/./m.fgcn", dir.0.display()),
        ],
        &["--out", "is the input --model"],
    );
    quick(
        &[
            "map",
            "--dataset",
            &format!("{root}/map"),
            "--out",
            &format!("{root}/map/images.csv"),
        ],
        &["--out", "lies in the input --dataset"],
    );
    quick(
        &[
            "map",
            "--dataset",
            &format!("{root}/map"),
            "--extend",
            &map,
            "--out",
            &map,
        ],
        &["--out", "is the input --extend"],
    );
    quick(
        &[
            "locate",
            "--map",
            &map,
            "--dataset",
            &query,
            "--out",
            &query,
        ],
        &["--out", "lies in the input --dataset"],
    );
    quick(
        &[
            "locate",
            "--map",
            &map,
            "--dataset",
            &query,
            "--out",
            &dir.0.to_string_lossy(),
        ],
        &["--out"],
    );
    quick(
        &["eval", "--map", &map, "--dataset", &query, "--run", &file],
        &["--run", "is a file"],
    );
    quick(
        &["eval", "--map", &map, "--dataset", &query, "--plots", &file],
        &["--plots", "is a file"],
    );
    quick(
        &["run", "--map", &map, "--dataset", &query, "--out", &file],
        &["--out", "is a file"],
    );
    quick(
        &[
            "train",
            "--data",
            &root,
            "--out",
            &format!("{root}/map/images.csv"),
        ],
        &["--out", "lies in the input --data"],
    );
    quick(
        &[
            "train",
            "--data",
            &root,
            "--out",
            &model,
            "--log",
            &dir.join("no/such/log.json"),
        ],
        &["--log", "does not exist"],
    );
    quick(&["demo", "--out", &file], &["--out", "is a file"]);
    quick(
        &[
            "calibrate",
            "--check-scale",
            &query,
            "--length",
            "0.1",
            "--write",
            &dir.join("none.toml"),
        ],
        &["--write", "no such file"],
    );
    // A run folder that holds someone else's file is not replaced.
    let foreign = dir.path("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    quick(
        &[
            "locate",
            "--map",
            &map,
            "--dataset",
            &query,
            "--out",
            &foreign.to_string_lossy(),
        ],
        &["--out", "notes.txt", "did not write"],
    );
    // Nothing was touched.
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
    assert_eq!(std::fs::read(&model).unwrap(), model_bytes);
    assert_eq!(
        std::fs::read(format!("{root}/map/images.csv")).unwrap(),
        index_bytes
    );
    assert_eq!(
        std::fs::read_to_string(foreign.join("notes.txt")).unwrap(),
        "mine"
    );
    assert!(!dir.path("missing").exists());
}

#[test]
fn nonsense_flags_are_refused_naming_the_flag() {
    let cases: [(&[&str], &str); 17] = [
        (&["synth", "--out", "s", "--speed", "1e300"], "--speed"),
        (&["synth", "--out", "s", "--rate", "nan"], "--rate"),
        (
            &["synth", "--out", "s", "--read-noise=-0.1"],
            "--read-noise",
        ),
        (
            &["train", "--data", "d", "--out", "m.fgcn", "--lr", "nan"],
            "--lr",
        ),
        (
            &["train", "--data", "d", "--out", "m.fgcn", "--lr", "1e300"],
            "--lr",
        ),
        (
            &[
                "train",
                "--data",
                "d",
                "--out",
                "m.fgcn",
                "--dropout",
                "1.5",
            ],
            "--dropout",
        ),
        (
            &["train", "--data", "d", "--out", "m.fgcn", "--epochs=-3"],
            "--epochs",
        ),
        (
            &[
                "run", "--map", "m", "--out", "r", "--images", "i", "--rate", "nan",
            ],
            "--rate",
        ),
        (
            &[
                "run",
                "--map",
                "m",
                "--out",
                "r",
                "--images",
                "i",
                "--gate-mm",
                "inf",
            ],
            "--gate-mm",
        ),
        (
            &[
                "run",
                "--map",
                "m",
                "--out",
                "r",
                "--images",
                "i",
                "--track-radius-mm=-1",
            ],
            "--track-radius-mm",
        ),
        (
            &[
                "locate",
                "--map",
                "m",
                "--dataset",
                "d",
                "--out",
                "r",
                "--k",
                "0",
            ],
            "--k",
        ),
        (
            &["bench", "--map", "m", "--dataset", "d", "--k", "0"],
            "--k",
        ),
        (
            &[
                "map",
                "--dataset",
                "d",
                "--out",
                "m",
                "--keyframe-overlap",
                "2",
            ],
            "--keyframe-overlap",
        ),
        (&["demo", "--area=-1"], "--area"),
        (
            &[
                "import",
                "--microgps",
                "d/database.txt",
                "--out",
                "o",
                "--mm-per-px",
                "0",
            ],
            "--mm-per-px",
        ),
        (
            &[
                "import",
                "--microgps",
                "d/database.txt",
                "--out",
                "o",
                "--mm-per-px",
                "0.1",
                "--rate",
                "nan",
            ],
            "--rate",
        ),
        (
            &[
                "import",
                "--microgps",
                "d/database.txt",
                "--out",
                "o",
                "--mm-per-px",
                "0.1",
                "--pixel-origin",
                "middle",
            ],
            "--pixel-origin",
        ),
    ];
    for (args, flag) in cases {
        let out = floor(args);
        assert_eq!(
            code(&out),
            2,
            "floor {args:?}: a usage error: {}",
            stderr(&out)
        );
        let e = stderr(&out);
        assert!(e.contains(flag), "floor {args:?}: {e}");
        assert!(!e.contains("map/model") && !e.contains("built with"), "{e}");
        // No number printed with dozens of digits.
        let longest = e
            .split(|c: char| !c.is_ascii_digit())
            .map(str::len)
            .max()
            .unwrap_or(0);
        assert!(longest < 20, "floor {args:?}: {e}");
    }
}

/// A weights file that is valid but not the built-in model: its first tensor value moved.
fn another_model(path: &Path) {
    let bytes = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/default.fgcn"))
        .unwrap();
    let weights = floor_gcn::Weights::parse(&bytes).unwrap();
    let mut tensors: Vec<f32> = weights.tensors().iter().collect();
    tensors[0] += 1e-3;
    let other = floor_gcn::WeightsRepr::new(*weights.config(), &tensors)
        .to_vec()
        .unwrap();
    std::fs::write(path, other).unwrap();
}

/// Runs `floor`, asserts the exit code and that stderr holds every `want`; returns stderr.
fn refused(args: &[&str], exit: i32, want: &[&str]) -> String {
    let out = floor(args);
    let e = stderr(&out);
    assert_eq!(code(&out), exit, "floor {args:?}: {e}");
    if exit == 1 {
        assert!(e.starts_with("floor: "), "floor {args:?}: {e}");
    }
    for w in want {
        assert!(e.contains(w), "floor {args:?}: {e:?} should say {w:?}");
    }
    // Plain words: no Debug lists, no NaN, no bare library prefix.
    for bad in [
        "[16, ",
        "NaN",
        "invalid argument",
        "map builder: image 0",
        "panicked",
    ] {
        assert!(!e.contains(bad), "floor {args:?}: {e}");
    }
    e
}

#[test]
fn refusals_name_the_input_and_what_to_do() {
    let dir = TempDir::new("faults-messages");
    let (root, map) = setup(&dir);
    let query = format!("{root}/query");
    let run = dir.join("run");

    // A dataset folder that is not there: the folder, and how to make one.
    refused(
        &[
            "map",
            "--dataset",
            &dir.join("none/map"),
            "--out",
            &dir.join("x.fmap"),
        ],
        1,
        &[
            "none/map/dataset.toml",
            "none/map is not a dataset folder",
            "floor synth",
        ],
    );
    // Map files: missing, cut short, not a map; named by their flag.
    let missing = dir.join("missing.fmap");
    let locate = |map: &str, extra: &[&str]| {
        let mut a = vec!["locate", "--map", map, "--dataset", &query, "--out", &run];
        a.extend_from_slice(extra);
        a.into_iter().map(str::to_owned).collect::<Vec<String>>()
    };
    let call = |v: Vec<String>, exit: i32, want: &[&str]| {
        let args: Vec<&str> = v.iter().map(String::as_str).collect();
        refused(&args, exit, want)
    };
    call(
        locate(&missing, &[]),
        1,
        &["--map ", "missing.fmap", "`floor map`"],
    );
    let truncated = dir.join("truncated.fmap");
    let bytes = std::fs::read(&map).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    for command in ["locate", "run"] {
        let mut v = locate(&truncated, &[]);
        v[0] = command.to_owned();
        call(
            v,
            1,
            &[
                "--map ",
                "truncated.fmap",
                "not a usable map file",
                "`floor map`",
            ],
        );
    }
    call(
        vec![
            "bench".into(),
            "--map".into(),
            map.clone(),
            "--fast-map".into(),
            missing.clone(),
            "--dataset".into(),
            query.clone(),
            "--no-baseline".into(),
        ],
        1,
        &["--fast-map ", "missing.fmap"],
    );
    // A model that is not the map's: which map, which model, and what to pass.
    let other = dir.join("other.fgcn");
    another_model(Path::new(&other));
    for command in ["locate", "run"] {
        let mut v = locate(&map, &["--model", &other, "--fast"]);
        v[0] = command.to_owned();
        call(
            v,
            1,
            &[
                "--map ",
                "floor.fmap",
                "another model than",
                "other.fgcn",
                "built-in default model: leave out --model",
            ],
        );
    }
    let other_map = dir.join("other.fmap");
    map_floor(&root, &other_map, &["--model", &other, "--fast"]);
    call(
        locate(&other_map, &["--fast"]),
        1,
        &[
            "--map ",
            "other.fmap",
            "another model than models/default.fgcn",
            "pass the model it was built with as --model",
        ],
    );
    let text = dir.join("text.fgcn");
    std::fs::write(&text, "not weights\n").unwrap();
    call(
        locate(&map, &["--model", &text]),
        1,
        &["text.fgcn", "not a usable weights file", "`floor train`"],
    );
    // --nodes is the flag at fault, not the map.
    let counts: Vec<String> = floor_loc::NODE_COUNTS
        .iter()
        .map(usize::to_string)
        .collect();
    let e = call(
        locate(&map, &["--nodes", "7"]),
        1,
        &["--nodes 7", &counts.join(", ")],
    );
    assert!(!e.contains("--map"), "{e}");
    // eval without ground truth says where and what to use instead.
    let no_truth = dir.path("no-truth");
    copy_dir(&dir.path("floor/query"), &no_truth);
    std::fs::remove_file(no_truth.join("groundtruth.tum")).unwrap();
    refused(
        &[
            "eval",
            "--map",
            &map,
            "--dataset",
            &no_truth.to_string_lossy(),
        ],
        1,
        &[
            "--dataset ",
            "no-truth",
            "groundtruth.tum",
            "`floor locate`",
        ],
    );
    // A malformed images.csv and database.txt: the file and the line.
    let bad_csv = dir.path("bad-csv");
    copy_dir(&dir.path("floor/query"), &bad_csv);
    std::fs::write(
        bad_csv.join("images.csv"),
        "timestamp,image\n0,images/000000.png\nsoon,images/000001.png\n",
    )
    .unwrap();
    let mut v = locate(&map, &[]);
    v[4] = bad_csv.to_string_lossy().into_owned();
    call(v, 1, &["bad-csv/images.csv:3", "a timestamp", "\"soon\""]);
    let mgps = dir.path("mgps");
    std::fs::create_dir_all(&mgps).unwrap();
    let database = mgps.join("database.txt");
    std::fs::write(&database, "a.png\n1 0 0 0 1 0 0 0 1\nb.png\n").unwrap();
    let import = |out: &str| {
        [
            "import".to_owned(),
            "--microgps".to_owned(),
            database.to_string_lossy().into_owned(),
            "--out".to_owned(),
            out.to_owned(),
            "--mm-per-px".to_owned(),
            "0.1".to_owned(),
        ]
        .to_vec()
    };
    call(
        import(&dir.join("imported")),
        1,
        &["database.txt:4", "found nothing"],
    );
    std::fs::write(&database, "a.png\n1 0 0 x 1 0 0 0 1\n").unwrap();
    call(
        import(&dir.join("imported")),
        1,
        &["database.txt:2", "\"1 0 0 x 1 0 0 0 1\""],
    );
    // Map options name their flags; a bad map image is named with its folder and a remedy.
    refused(
        &[
            "map",
            "--dataset",
            &format!("{root}/map"),
            "--out",
            &dir.join("x.fmap"),
            "--compress",
            "0",
        ],
        1,
        &["--compress 0"],
    );
    refused(
        &[
            "map",
            "--dataset",
            &format!("{root}/map"),
            "--out",
            &dir.join("x.fmap"),
            "--extend",
            &map,
            "--nodes",
            "32",
        ],
        1,
        &["--nodes 32", "pass --nodes 256"],
    );
    let blank = dir.path("blank-map");
    copy_dir(&dir.path("floor/map"), &blank);
    let (header, rows) = read_index(&blank);
    let name = rows[1][image_column(&header)].to_owned();
    let (w, h) = floor_io::image::load_grey(&blank.join(&name))
        .unwrap()
        .dimensions();
    floor_io::GrayImage::new(w, h)
        .save(blank.join(&name))
        .unwrap();
    refused(
        &[
            "map",
            "--dataset",
            &blank.to_string_lossy(),
            "--out",
            &dir.join("b.fmap"),
            "--fast",
            "--quiet",
        ],
        1,
        &[&format!("blank-map/{name}"), "floor texture", "images.csv"],
    );
    // floor run: an existing --mcap before any work, an empty --images folder plainly.
    let bag = dir.join("bag");
    std::fs::create_dir_all(&bag).unwrap();
    refused(
        &[
            "run",
            "--map",
            &map,
            "--dataset",
            &query,
            "--out",
            &run,
            "--mcap",
            &bag,
        ],
        1,
        &["--mcap ", "already exists", "choose a new folder"],
    );
    let empty = dir.path("empty");
    std::fs::create_dir_all(&empty).unwrap();
    refused(
        &[
            "run",
            "--map",
            &map,
            "--images",
            &empty.to_string_lossy(),
            "--out",
            &run,
        ],
        1,
        &["empty", "no image files"],
    );
    #[cfg(not(feature = "opencv"))]
    refused(
        &[
            "run",
            "--map",
            &map,
            "--video",
            &dir.join("drive.mp4"),
            "--out",
            &run,
        ],
        1,
        &["--video", "--features opencv", "cargo build"],
    );
    // Nothing was written by any of them.
    for name in ["x.fmap", "b.fmap", "run", "imported"] {
        assert!(!dir.path(name).exists(), "{name}");
    }
}

#[test]
fn a_map_in_the_other_sift_mode_is_refused() {
    // The paper's camera: at 808x608 fast frames find next to nothing in an upsampled map
    // (at the half camera both modes still match).
    let dir = TempDir::new("faults-mode");
    let root = dir.join("floor");
    ok(&[
        "synth",
        "--out",
        &root,
        "--area",
        "0.1",
        "--queries",
        "4",
        "--texture",
        "asphalt",
        "--seed",
        "3",
        "--quiet",
    ]);
    let map = dir.join("floor.fmap");
    map_floor(&root, &map, &[]);
    let run = dir.join("run");
    let query = format!("{root}/query");
    let out = floor(&[
        "locate",
        "--map",
        &map,
        "--dataset",
        &query,
        "--out",
        &run,
        "--fast",
        "--quiet",
    ]);
    assert_eq!(code(&out), 1, "{}", stderr(&out));
    let e = stderr(&out);
    assert!(e.contains("no frame localized with --fast"), "{e}");
    assert!(e.contains("built without --fast"), "{e}");
    // The rows are kept: each says why its frame failed.
    assert_eq!(frames(Path::new(&run)).len(), 4);
    let e = fails(&[
        "eval",
        "--map",
        &map,
        "--dataset",
        &query,
        "--fast",
        "--quiet",
    ]);
    assert!(e.contains("no frame localized with --fast"), "{e}");
    // In the map's own mode the frames localize and nothing is refused.
    ok(&[
        "locate",
        "--map",
        &map,
        "--dataset",
        &query,
        "--out",
        &run,
        "--quiet",
    ]);
    assert!(frames(Path::new(&run)).iter().any(|r| &r[2] == "ok"));
}

/// Rows in the hidden folder a run is being written to, if there is one.
fn staged_rows(parent: &Path, name: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(parent) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with(&format!(".{name}.")) && n.ends_with(".tmp")
        })
        .filter_map(|e| std::fs::read_to_string(e.path().join("frames.csv")).ok())
        .map(|s| s.lines().count().saturating_sub(1))
        .max()
        .unwrap_or(0)
}

#[test]
fn ctrl_c_during_locate_keeps_the_earlier_run_and_the_frames_done() {
    let dir = TempDir::new("faults-ctrl-c");
    let (root, map) = setup(&dir);
    // A long query set: the 12 frames listed 25 times over.
    let long = dir.path("long");
    copy_dir(&dir.path("floor/query"), &long);
    let (header, rows) = read_index(&long);
    let t = header.iter().position(|h| h == "timestamp").unwrap();
    let mut many = Vec::new();
    for round in 0..25 {
        for (i, r) in rows.iter().enumerate() {
            let mut fields: Vec<String> = r.iter().map(str::to_owned).collect();
            fields[t] = format!("{}", (round * rows.len() + i) as f64 * 0.1);
            many.push(csv::StringRecord::from(fields));
        }
    }
    write_index(&long, &header, &many);
    let _ = std::fs::remove_file(long.join("groundtruth.tum"));
    let run = dir.path("run");
    ok(&[
        "locate",
        "--map",
        &map,
        "--dataset",
        &format!("{root}/query"),
        "--out",
        &run.to_string_lossy(),
        "--fast",
        "--quiet",
    ]);
    let before = std::fs::read(run.join("frames.csv")).unwrap();
    let tum_before = std::fs::read(run.join("estimate.tum")).unwrap();

    let mut child = Command::new(env!("CARGO_BIN_EXE_floor"))
        .args([
            "locate",
            "--map",
            &map,
            "--dataset",
            &long.to_string_lossy(),
            "--out",
            &run.to_string_lossy(),
            "--fast",
            "--quiet",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    assert!(
        wait_until(&mut child, Duration::from_secs(300), || {
            staged_rows(&dir.0, "run") >= 3
        }),
        "the run is written as it goes, into a hidden folder beside RUN"
    );
    // The earlier run is still in place while the new one is written.
    assert_eq!(std::fs::read(run.join("frames.csv")).unwrap(), before);
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let out = child.wait_with_output().unwrap();
    assert_eq!(code(&out), 130, "{}", stderr(&out));
    assert_eq!(std::fs::read(run.join("frames.csv")).unwrap(), before);
    assert_eq!(std::fs::read(run.join("estimate.tum")).unwrap(), tum_before);
    let partial = dir.path("run.partial");
    let done = frames(&partial);
    assert!(
        done.len() >= 3 && done.len() < 300,
        "{} rows in RUN.partial",
        done.len()
    );
    let tum = std::fs::read_to_string(partial.join("estimate.tum")).unwrap();
    assert_eq!(
        tum.lines().count(),
        done.iter().filter(|r| &r[2] == "ok").count()
    );
    assert!(stderr(&out).contains("run.partial"), "{}", stderr(&out));
    assert_eq!(staged_rows(&dir.0, "run"), 0, "no hidden folder left");
}

#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    // `floor align ... | head -0`: the reader is gone before the report is written.
    let dir = TempDir::new("faults-pipe");
    let tum = "0 0 0 0 0 0 0 1\n1 0.01 0 0 0 0 0 1\n2 0.01 0.01 0 0 0 0.0998 0.995\n";
    std::fs::write(dir.path("a.tum"), tum).unwrap();
    std::fs::write(dir.path("b.tum"), tum).unwrap();
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_floor"))
        .args(["align", "--estimate"])
        .arg(dir.path("a.tum"))
        .arg("--truth")
        .arg(dir.path("b.tum"))
        .stdout(writer)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(!stderr(&out).contains("panicked"), "{}", stderr(&out));
}
