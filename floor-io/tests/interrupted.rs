//! An interruption while atomic writes are in flight (what a Ctrl-C handler does through
//! `abandon_unfinished`): the earlier outputs stay intact and no temporary is left.
//!
//! Alone in its binary: `abandon_unfinished` acts on every write of the process.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use floor_io::atomic::{StagedDir, abandon_unfinished, write_atomic, write_synced};
use floor_io::{Camera, DatasetMeta, DatasetWriter, GrayImage};

fn hidden(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

fn fresh_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("floor-io-interrupted-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn an_interrupted_write_leaves_the_earlier_outputs_intact() {
    let dir = fresh_dir();
    let file = dir.join("floor.fmap");
    fs::write(&file, b"the earlier map").unwrap();
    let set = dir.join("map");
    fs::create_dir_all(&set).unwrap();
    fs::write(set.join("images.csv"), b"the earlier index").unwrap();

    // A file write and a folder write, each stopped half-way.
    let (started_tx, started_rx) = mpsc::channel();
    let (go_tx, go_rx) = mpsc::channel::<()>();
    let (file_path, dir_path) = (file.clone(), set.clone());
    let writer = std::thread::spawn(move || {
        let staged = StagedDir::create(&dir_path).unwrap();
        write_synced(&staged.path().join("images.csv"), b"half of a new index").unwrap();
        let file_result = write_atomic(&file_path, |w| {
            w.write_all(b"half of a new map")?;
            started_tx.send(()).unwrap();
            go_rx.recv().unwrap();
            w.write_all(b", the rest")
        });
        (file_result, staged.commit())
    });
    started_rx.recv().unwrap();
    assert_eq!(
        hidden(&dir).len(),
        2,
        "a temporary file and a temporary folder"
    );

    // A dataset being written by other threads, as `floor synth` renders.
    let dataset = dir.join("query");
    let camera = Camera::ideal(4, 3, 0.001);
    let mut set_writer = DatasetWriter::create(&dataset, DatasetMeta::new(camera)).unwrap();
    set_writer
        .add_frame(0.0, &GrayImage::new(4, 3), None)
        .unwrap();
    assert_eq!(hidden(&dir).len(), 3);

    let abandoned = abandon_unfinished();
    assert_eq!(abandoned.removed().len(), 3);
    assert_eq!(hidden(&dir), Vec::<String>::new());
    // A worker that goes on must not make the removed temporary folder again.
    assert!(
        set_writer
            .add_frame(1.0, &GrayImage::new(4, 3), None)
            .is_err()
    );
    assert_eq!(hidden(&dir), Vec::<String>::new());
    // The writer goes on while the handler would be exiting; its commit must not land.
    go_tx.send(()).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(50));
    assert_eq!(fs::read(&file).unwrap(), b"the earlier map");
    drop(abandoned);
    // Dropped only now: a guard's drop waits for the registry, as in a process that exits.
    drop(set_writer);
    let (file_result, dir_result) = writer.join().unwrap();
    assert!(file_result.is_err(), "the file's temporary was removed");
    assert!(dir_result.is_err(), "the folder's temporary was removed");

    assert_eq!(fs::read(&file).unwrap(), b"the earlier map");
    assert_eq!(
        fs::read(set.join("images.csv")).unwrap(),
        b"the earlier index"
    );
    assert_eq!(hidden(&dir), Vec::<String>::new());
    fs::remove_dir_all(&dir).unwrap();
}
