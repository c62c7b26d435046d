//! The map file on arbitrary bytes: parsing never panics, and every accessor and the search
//! of a map that parses stay in bounds.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(map) = floor_db::Map::parse(data) else { return };
    let mut embedding = vec![0.0f32; map.dim()];
    for i in 0..map.len().min(64) {
        assert!(map.pose(i).is_some());
        assert!(map.embedding(i, &mut embedding).is_some());
        let keypoints = map.keypoints(i).unwrap();
        for j in 0..keypoints.len().min(64) {
            let [x, y] = keypoints.position(j).unwrap();
            let camera = map.camera();
            assert!(x >= 0.0 && x <= (camera.width - 1) as f32 && y >= 0.0 && y <= (camera.height - 1) as f32);
            assert!(keypoints.descriptor(j).is_some());
        }
    }
    assert!(map.pose(map.len()).is_none());
    if !map.is_empty() {
        let query = vec![0.5f32; map.dim()];
        let hits = map.search(&query, 3).unwrap();
        assert_eq!(hits.len(), map.len().min(3));
    }
});
