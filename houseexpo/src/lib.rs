//! HouseExpo floor plans: JSON model, validation, loading (file, folder, json.tar.gz) and rasterizing.
