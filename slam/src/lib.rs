//! LiDAR SLAM runtime: readers, filters, registration, grid fusion, pose graph, cleaning stage.
