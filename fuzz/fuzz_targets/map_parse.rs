//! The map file on arbitrary bytes: parsing never panics, and every accessor and the search
//! of a map that parses stay in bounds.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(map) = floor_db::Map::parse(data) else {
        return;
    };
    let mut embedding = vec![0.0f32; map.dim()];
    for i in 0..map.len().min(64) {
        assert!(map.pose(i).is_some());
        assert!(map.embedding(i, &mut embedding).is_some());
        let keypoints = map.keypoints(i).unwrap();
        for j in 0..keypoints.len().min(64) {
            let [x, y] = keypoints.position(j).unwrap();
            let camera = map.camera();
            assert!(
                x >= 0.0
                    && x <= (camera.width - 1) as f32
                    && y >= 0.0
                    && y <= (camera.height - 1) as f32
            );
            // Full descriptors, or PCA codes in a map with compressed keypoints.
            assert!(keypoints.descriptor(j).is_some() || keypoints.code(j).is_some());
        }
    }
    assert!(map.pose(map.len()).is_none());
    if !map.is_empty() {
        let query = vec![0.5f32; map.dim()];
        let hits = map.search(&query, 3).unwrap();
        assert_eq!(hits.len(), map.len().min(3));
        if let Some(ivf) = map.inverted_file() {
            let hits = map
                .search_ivf(&query, 3, ivf.lists().min(floor_db::MAX_PROBES))
                .unwrap();
            assert!(hits.len() <= 3 && hits.iter().all(|h| (h.image as usize) < map.len()));
        }
        let near = map.search_near(&query, 3, [0.0, 0.0], 0.5).unwrap();
        assert!(near.iter().all(|h| (h.image as usize) < map.len()));
    }
    map.for_each_near([0.0, 0.0], 1.0, |i| assert!((i as usize) < map.len()));
    if let Some(index) = map.vote_index() {
        let code = [7u8; 32];
        let hits = index.nearest(&code[..index.dims()], 4, 4);
        assert!(hits.len() <= 4 && hits.iter().all(|h| (h.image as usize) < map.len()));
    }
});
