//! `floor demo`: the whole job on a fresh machine, as a user does it. Renders a survey drive
//! over a small synthetic floor (its truth kept aside) and a query set, maps the survey
//! without the truth, localizes every query frame with ours and with the paper's baseline,
//! and prints the accuracy and speed table, scored against the truth after one rigid
//! alignment of the map frame. `--ground-truth-map` adds the map built from exact poses.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Parser};
use floor_io::Dataset;
use floor_io::synth::{Capture, TextureKind};

use crate::eval::{Report, align_results, map_alignment, report};
use crate::frontend::FeatureArgs;
use crate::localizing::{FrameResult, LocateArgs, localize_dataset};
use crate::map::{SurveyArgs, build_survey_map, map_frames};
use crate::mapping::{MapOptions, build_map, ground_truth_frames};
use crate::synth::parse_capture;
use crate::weights::Model;
use crate::{Cli, CliError, Command};

/// Arguments of `floor demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Working folder (default: a new folder under the system's temporary directory).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Side of the mapped square, metres.
    #[arg(long, default_value_t = 0.25, value_parser = floor_io::flags::positive::<f64>)]
    pub area: f64,
    /// Query frames (random poses, any yaw).
    #[arg(long, default_value_t = 100)]
    pub queries: usize,
    /// Floor kind.
    #[arg(long, default_value = "asphalt", value_parser = crate::choice::choice::<TextureKind>())]
    pub texture: TextureKind,
    /// The paper's camera (808x608 at 0.135 mm/px) instead of the half preset.
    #[arg(long)]
    pub full: bool,
    /// Neighbours.
    #[arg(long, default_value_t = 3)]
    pub k: usize,
    /// Seed of the floor and the query poses.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Also render a zig-zag map set with exact poses, map it from its ground truth, and add
    /// its rows (the survey map stays the default).
    #[arg(long)]
    pub ground_truth_map: bool,
    /// Also run the paper's pipeline (`floor locate --paper`: its model, embedding kNN,
    /// homographies, neighbour positions clustered by DBSCAN) against a map built with the
    /// paper's model from the same frames, and add its row.
    #[arg(long)]
    pub paper: bool,
    /// Capture effects of every frame rendered (the survey, the queries and the map set), as
    /// `floor synth --capture` takes them; `none` renders ideal frames.
    #[arg(long, default_value = "moderate", value_parser = parse_capture)]
    pub capture: Capture,
    /// Feature options.
    #[command(flatten)]
    pub features: FeatureArgs,
}

/// Renders the demo's floor into `root`: the survey (or, with `map_set`, the zig-zag map set
/// with exact poses) and, when `queries > 0`, the query set.
fn synthesise(
    args: &DemoArgs,
    root: &std::path::Path,
    survey: bool,
    queries: usize,
) -> Result<(), CliError> {
    let area = args.area.to_string();
    let queries = queries.to_string();
    let seed = args.seed.to_string();
    let texture = args.texture.to_string();
    let capture = args.capture.to_string();
    let mut argv = vec![
        "floor",
        "synth",
        "--out",
        root.to_str().ok_or("--out must be valid UTF-8")?,
        "--area",
        &area,
        "--queries",
        &queries,
        "--seed",
        &seed,
        "--texture",
        &texture,
        "--capture",
        &capture,
        "--quiet",
    ];
    if survey {
        // A drive at 0.3 m/s with a 0.5 ms exposure (motion blur), sensor noise and a
        // slightly soft focus: what a robot's survey looks like.
        argv.extend([
            "--survey",
            "--speed",
            "0.3",
            "--exposure",
            "0.0005",
            "--read-noise",
            "0.004",
            "--defocus-px",
            "0.3",
        ]);
    }
    if !args.full {
        argv.push("--half");
    }
    let Command::Synth(synth) = Cli::try_parse_from(&argv)?.command else {
        return Err("internal: synth arguments".into());
    };
    crate::synth::run(&synth)
}

/// The three localizers of the table against one map: ours, the learned model alone, the
/// paper's baseline; with `alignment`, the truth is brought into the map's frame first.
fn three_rows(
    map: &[u8],
    model: &Model,
    query_set: &Dataset,
    args: &DemoArgs,
    alignment: Option<floor_io::Pose2>,
    run_dir: Option<&std::path::Path>,
) -> Result<[(String, Report); 3], CliError> {
    let mut locate = LocateArgs {
        nodes: Some(256),
        k: args.k,
        ..LocateArgs::defaults(args.features)
    };
    let score = |mut results: Vec<FrameResult>| -> Result<(Vec<FrameResult>, Report), CliError> {
        if let Some(t) = alignment {
            align_results(&mut results, &t);
        }
        let r = report(map, query_set, args.k, &results)?;
        Ok((results, r))
    };
    let (ours, r_ours) = score(localize_dataset(map, model, query_set, &locate, true)?)?;
    let name_ours = format!("ours ({})", locate.describe());
    if let Some(dir) = run_dir {
        crate::locate::write_run(dir, &ours)?;
    }
    locate.retrieval = Some(floor_localize::RetrievalKind::Embedding);
    locate.rerank = Some(0);
    let (_, r_knn) = score(localize_dataset(map, model, query_set, &locate, true)?)?;
    let name_knn = format!("ours ({}, learned model alone)", locate.describe());
    locate.baseline = true;
    let (_, r_base) = score(localize_dataset(map, model, query_set, &locate, true)?)?;
    Ok([
        (name_ours, r_ours),
        (name_knn, r_knn),
        ("baseline (paper)".to_owned(), r_base),
    ])
}

/// The paper's pipeline against `paper_map` (built with the paper's model from the same
/// frames as the other rows' map).
fn paper_row(
    paper_map: &[u8],
    query_set: &Dataset,
    args: &DemoArgs,
    alignment: Option<floor_io::Pose2>,
) -> Result<(String, Report), CliError> {
    let locate = LocateArgs {
        nodes: Some(256),
        k: args.k,
        paper: true,
        ..LocateArgs::defaults(args.features)
    };
    let model = locate.load_model()?;
    let mut results = localize_dataset(paper_map, &model, query_set, &locate, true)?;
    if let Some(t) = alignment {
        align_results(&mut results, &t);
    }
    let r = report(paper_map, query_set, args.k, &results)?;
    Ok((locate.describe(), r))
}

/// Runs `floor demo`.
///
/// # Errors
/// Synthesis, mapping or localization fails (the message says which file).
pub fn run(args: &DemoArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let root = match &args.out {
        Some(p) => p.clone(),
        None => std::env::temp_dir().join(format!("floor-demo-{}", std::process::id())),
    };
    crate::outputs::check(&[], &[crate::outputs::Output::Folder("--out", &root)])?;
    let texture = args.texture.to_string();
    eprintln!(
        "1/4 rendering a survey drive and {} query frames over a {texture} floor of {} m x {} m (capture {}) in {}",
        args.queries,
        args.area,
        args.area,
        args.capture,
        root.display()
    );
    synthesise(args, &root, true, args.queries)?;
    if args.ground_truth_map {
        synthesise(args, &root, false, 0)?;
    }
    let survey_set = Dataset::open(root.join("survey"))?;
    let query_set = Dataset::open(root.join("query"))?;
    let model = Model::load(None)?;

    eprintln!(
        "2/4 mapping the survey's {} frames without their truth (poses from the images)",
        survey_set.len()
    );
    let t = Instant::now();
    let poses = root.join("survey-poses.tum");
    let survey_args = SurveyArgs {
        poses_out: Some(poses.clone()),
        report: Some(root.join("survey-report.json")),
        mosaic: Some(root.join("survey-mosaic.png")),
        keyframe_overlap: None,
        survey: false,
        survey_keypoints: 1000,
        ahead: 3,
        survey_camera: floor_survey::CameraFreedom::Tilt,
        tilt_sigma_deg: 2.0,
        height_sigma: 0.03,
    };
    let frames = map_frames(&survey_set, &survey_args, true)?;
    let map = build_survey_map(
        256,
        None,
        &survey_set,
        &frames,
        &model,
        &args.features,
        &MapOptions::default(),
        true,
    )?;
    let map_s = t.elapsed().as_secs_f64();
    floor_io::write_bytes_atomic(&root.join("floor.fmap"), &map)?;
    let paper_model = if args.paper {
        Some(Model::load_or_builtin(None, true)?)
    } else {
        None
    };
    let paper_map = match &paper_model {
        Some(paper_model) => {
            eprintln!("    and a map of the same frames with the paper's model");
            let bytes = build_survey_map(
                256,
                None,
                &survey_set,
                &frames,
                paper_model,
                &args.features,
                &MapOptions::default(),
                true,
            )?;
            floor_io::write_bytes_atomic(&root.join("floor-paper.fmap"), &bytes)?;
            Some(bytes)
        }
        None => None,
    };

    eprintln!("3/4 scoring the map against the survey's truth, kept aside until now");
    let truth = root.join(crate::synth::SURVEY_TRUTH);
    let (alignment, map_errors) = map_alignment(&poses, &truth)?;

    eprintln!(
        "4/4 localizing {} query frames: ours, the learned embedding alone, the paper's baseline",
        query_set.len()
    );
    let mut rows = three_rows(
        &map,
        &model,
        &query_set,
        args,
        Some(alignment),
        Some(&root.join("run")),
    )?
    .to_vec();
    if let Some(paper_map) = &paper_map {
        rows.push(paper_row(paper_map, &query_set, args, Some(alignment))?);
    }
    let gt_rows = if args.ground_truth_map {
        let map_set = Dataset::open_map(root.join("map"))?;
        eprintln!(
            "   and against a map of {} images with exact poses",
            map_set.len()
        );
        let gt_map = build_map(
            256,
            &map_set,
            &ground_truth_frames(&map_set)?,
            &model,
            &args.features,
            &MapOptions::default(),
            true,
        )?;
        floor_io::write_bytes_atomic(&root.join("floor-groundtruth.fmap"), &gt_map)?;
        let mut gt_rows = three_rows(&gt_map, &model, &query_set, args, None, None)?.to_vec();
        if let Some(paper_model) = &paper_model {
            let gt_paper = build_map(
                256,
                &map_set,
                &ground_truth_frames(&map_set)?,
                paper_model,
                &args.features,
                &MapOptions::default(),
                true,
            )?;
            floor_io::write_bytes_atomic(&root.join("floor-groundtruth-paper.fmap"), &gt_paper)?;
            gt_rows.push(paper_row(&gt_paper, &query_set, args, None)?);
        }
        Some((map_set.len(), gt_rows))
    } else {
        None
    };

    let cam = query_set.meta().camera;
    outln!(
        "\nfloor demo: {} floor, a survey of {} frames mapped without ground truth ({} keyframes as map images, {} bytes, {map_s:.1} s), {} query frames, {}x{} px at {} mm/px, capture {}, SIFT {}, k = {}\n",
        texture,
        survey_set.len(),
        frames.frames.len(),
        map.len(),
        query_set.len(),
        cam.width,
        cam.height,
        cam.metres_per_pixel * 1e3,
        args.capture,
        if args.features.fast {
            "fast"
        } else {
            "upsampled"
        },
        args.k
    );
    outln!(
        "survey map against its truth after one rigid alignment: position RMS {:.4} mm, max {:.4} mm, rotation median {:.4} deg\n",
        map_errors.rms_m * 1e3,
        map_errors.max_m * 1e3,
        map_errors.median_yaw_rad.to_degrees()
    );
    outln!("{}", Report::header());
    for (name, r) in &rows {
        outln!("{}", r.row(name));
    }
    if let Some((images, gt)) = &gt_rows {
        for (name, r) in gt {
            outln!(
                "{}",
                r.row(&format!("{name}, ground-truth map of {images} images"))
            );
        }
    }
    let (ours, base) = (&rows[0].1, &rows[2].1);
    outln!(
        "\ngraph -> pose: ours {:.3} ms, baseline {:.3} ms median: {:.0}x faster on this {}-image map\n",
        ours.graph_to_pose.median_ms,
        base.graph_to_pose.median_ms,
        base.graph_to_pose.median_ms / ours.graph_to_pose.median_ms,
        frames.frames.len()
    );
    outln!("{}", ours.stages());
    outln!(
        "the map frame is the survey's first frame; estimate.tum and frames.csv in {} are in it, \
         the survey's poses in {}, its report in {} and its picture in {}",
        root.join("run").display(),
        poses.display(),
        root.join("survey-report.json").display(),
        root.join("survey-mosaic.png").display()
    );
    eprintln!("done in {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}
