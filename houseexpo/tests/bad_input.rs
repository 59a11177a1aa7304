//! Every bad-input case gets one clear error naming the file and the key or line; loading
//! goes on past a bad plan; a corrupt or truncated archive names the archive and member.

use std::io::Write;
use std::path::{Path, PathBuf};

use houseexpo::{Plan, PlanError, PlanSource, RasterOptions, Split, SplitLists, rasterize};

const SAMPLES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/samples");
const GOOD: &str = r#"{"verts": [[0.1, 0.1], [0.1, 2.0], [3.0, 2.0], [3.0, 0.1]], "id": "square", "room_category": {"Room": [[0.1, 0.1, 3.0, 2.0]]}, "room_num": 1, "bbox": {"min": [0.1, 0.1], "max": [3.0, 2.0]}}"#;

fn parse(json: &str) -> Result<Plan, PlanError> {
    Plan::from_json_slice(json.as_bytes(), "plan.json")
}

fn err(json: &str) -> String {
    match parse(json) {
        Ok(_) => panic!("accepted: {json}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn good_plan_parses_and_has_closed_segments() {
    let p = parse(GOOD).unwrap();
    let s = p.segments();
    assert_eq!(s.len(), 4);
    assert_eq!(s[3], ([3.0, 0.1], [0.1, 0.1])); // implicit closing edge
    assert!((p.signed_area() + 2.9 * 1.9).abs() < 1e-9); // clockwise in y-up
}

#[test]
fn malformed_json_names_file_line_and_column() {
    let text = GOOD.replacen("\"id\":", "\n\"id\" ", 1);
    match parse(&text) {
        Err(PlanError::Json {
            file,
            line,
            column,
            msg,
        }) => {
            assert_eq!(file, "plan.json");
            assert_eq!(line, 2);
            assert_eq!(column, 7); // serde_json points just past the unexpected `"`
            assert!(msg.contains("expected `:`"), "{msg}");
        }
        other => panic!("{other:?}"),
    }
    assert!(err("").contains("line 1, column 0"), "{}", err(""));
}

#[test]
fn missing_key_is_named() {
    let no_id = GOOD.replace(r#""id": "square", "#, "");
    let e = err(&no_id);
    assert!(
        e.starts_with("plan.json: ") && e.contains("missing field `id`"),
        "{e}"
    );
    let no_bbox = GOOD.replace(r#", "bbox": {"min": [0.1, 0.1], "max": [3.0, 2.0]}"#, "");
    assert!(err(&no_bbox).contains("missing field `bbox`"));
}

#[test]
fn overflowing_number_is_rejected_at_its_position() {
    // JSON has no NaN literal; a non-finite value arrives as an overflowing literal, which
    // serde_json refuses rather than turning into infinity.
    let e = err(&GOOD.replacen("[3.0, 2.0], [3.0, 0.1]]", "[1e999, 2.0], [3.0, 0.1]]", 1));
    assert!(
        e.contains("number out of range") && e.contains("line 1"),
        "{e}"
    );
    // NaN built in code (or read by another parser) is caught by validation, naming the key.
    let mut p = parse(GOOD).unwrap();
    p.verts[2][0] = f64::NAN;
    let e = p.validate("made.json").unwrap_err().to_string();
    assert!(
        e.starts_with("made.json: key `verts`: vertex 2 is [NaN, 2]"),
        "{e}"
    );
    let mut p = parse(GOOD).unwrap();
    p.room_category.get_mut("Room").unwrap()[0][3] = f64::INFINITY;
    assert!(
        p.validate("made.json")
            .unwrap_err()
            .to_string()
            .contains("key `room_category`")
    );
    let mut p = parse(GOOD).unwrap();
    p.verts[1][1] = 1e300;
    p.bbox.max[1] = 1e300;
    assert!(
        p.validate("made.json")
            .unwrap_err()
            .to_string()
            .contains("within ±100000 m")
    );
}

#[test]
fn self_intersecting_polygon_is_rejected() {
    let bow = r#"{"verts": [[0.1, 0.1], [3.0, 2.0], [3.0, 0.1], [0.1, 1.5]], "id": "bow", "room_category": {}, "room_num": 1, "bbox": {"min": [0.1, 0.1], "max": [3.0, 2.0]}}"#;
    let e = err(bow);
    assert!(
        e.contains("key `verts`") && e.contains("edge 0") && e.contains("crosses edge 2"),
        "{e}"
    );
}

#[test]
fn touching_edges_pass_the_default_level_but_not_the_strict_one() {
    // A zero-width wall end (fold-back), as 3.8 % of real plans have.
    let spike = r#"{"verts": [[0.1, 0.1], [0.1, 2.0], [3.0, 2.0], [3.0, 0.1], [1.5, 0.1], [1.5, 1.0], [1.5, 0.5], [1.4, 0.1]], "id": "spike", "room_category": {}, "room_num": 1, "bbox": {"min": [0.1, 0.1], "max": [3.0, 2.0]}}"#;
    let p = parse(spike).unwrap();
    let e = p.validate_strict("spike.json").unwrap_err().to_string();
    assert!(e.contains("fold back"), "{e}");
    assert!(parse(GOOD).unwrap().validate_strict("g.json").is_ok());
}

#[test]
fn degenerate_polygons_are_rejected() {
    let two = r#"{"verts": [[0.1, 0.1], [3.0, 2.0]], "id": "two", "room_category": {}, "room_num": 1, "bbox": {"min": [0.1, 0.1], "max": [3.0, 2.0]}}"#;
    assert!(err(two).contains("key `verts`: 2 vertices; a polygon needs at least 3"));
    let flat = r#"{"verts": [[0.1, 0.1], [1.0, 0.1], [3.0, 0.1]], "id": "flat", "room_category": {}, "room_num": 1, "bbox": {"min": [0.1, 0.1], "max": [3.0, 0.1]}}"#;
    assert!(err(flat).contains("zero area"), "{}", err(flat));
}

#[test]
fn inconsistent_bbox_and_bad_id_are_rejected() {
    let e = err(&GOOD.replace(r#""max": [3.0, 2.0]"#, r#""max": [3.0, 2.5]"#));
    assert!(
        e.contains("key `bbox`: max y is 2.5 but the vertices' maximum y is 2"),
        "{e}"
    );
    // Within the 1e-6 m tolerance is fine.
    assert!(parse(&GOOD.replace(r#""max": [3.0, 2.0]"#, r#""max": [3.0, 2.0000001]"#)).is_ok());
    let e = err(&GOOD.replace(r#""id": "square""#, r#""id": "../../etc/x""#));
    assert!(e.contains("key `id`"), "{e}");
    assert!(err(&GOOD.replace(r#""id": "square""#, r#""id": """#)).contains("key `id`"));
}

#[test]
fn rasterize_refuses_bad_options() {
    let p = parse(GOOD).unwrap();
    for resolution in [0.0, -1.0, f64::NAN] {
        let o = RasterOptions {
            resolution,
            ..Default::default()
        };
        assert!(matches!(rasterize(&p, &o), Err(PlanError::Raster { .. })));
    }
    let o = RasterOptions {
        max_cells: 100,
        ..Default::default()
    };
    assert!(
        rasterize(&p, &o)
            .unwrap_err()
            .to_string()
            .contains("at most 100 cells")
    );
}

fn write_targz(path: &Path, members: &[(&str, &[u8])]) {
    let file = std::fs::File::create(path).unwrap();
    let gz = flate2::write::GzEncoder::new(file, flate2::Compression::default());
    let mut b = tar::Builder::new(gz);
    for (name, data) in members {
        let mut h = tar::Header::new_ustar();
        h.set_size(data.len() as u64);
        h.set_mode(0o644);
        h.set_cksum();
        b.append_data(&mut h, name, *data).unwrap();
    }
    b.into_inner().unwrap().finish().unwrap().flush().unwrap();
}

fn sample_members() -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(SAMPLES)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .map(|p| {
            let name = format!("json/{}", p.file_name().unwrap().to_string_lossy());
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    v.sort();
    v
}

#[test]
fn archive_streams_every_plan_and_skips_a_bad_one() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("json.tar.gz");
    let mut members = sample_members();
    members.insert(3, ("json/broken.json".into(), b"{\"verts\": [".to_vec()));
    let refs: Vec<(&str, &[u8])> = members
        .iter()
        .map(|(n, d)| (n.as_str(), d.as_slice()))
        .collect();
    write_targz(&path, &refs);
    let results: Vec<_> = PlanSource::open(&path).unwrap().iter().collect();
    assert_eq!(results.len(), 11);
    let bad: Vec<String> = results
        .iter()
        .filter_map(|r| r.as_ref().err())
        .map(|e| e.to_string())
        .collect();
    assert_eq!(bad.len(), 1);
    assert!(
        bad[0].contains("json.tar.gz:json/broken.json: malformed JSON at line 1"),
        "{}",
        bad[0]
    );
    // Same plans, same order as the folder.
    let from_dir: Vec<String> = PlanSource::open(SAMPLES)
        .unwrap()
        .iter()
        .map(|r| r.unwrap().0)
        .collect();
    let from_tar: Vec<String> = results
        .into_iter()
        .filter_map(|r| r.ok())
        .map(|r| r.0)
        .collect();
    assert_eq!(from_dir, from_tar);
}

#[test]
fn corrupt_and_truncated_archives_name_archive_and_member() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.tar.gz");
    let members = sample_members();
    let refs: Vec<(&str, &[u8])> = members
        .iter()
        .map(|(n, d)| (n.as_str(), d.as_slice()))
        .collect();
    write_targz(&good, &refs);
    let bytes = std::fs::read(&good).unwrap();

    let truncated = dir.path().join("truncated.tar.gz");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let r: Vec<_> = PlanSource::open(&truncated).unwrap().iter_raw().collect();
    let last = r.last().unwrap().as_ref().unwrap_err().to_string();
    assert!(
        last.contains("truncated.tar.gz") && last.contains("corrupt or truncated"),
        "{last}"
    );
    assert!(last.contains("json/"), "names the member: {last}");
    assert!(
        r[..r.len() - 1].iter().all(|x| x.is_ok()) && r.len() >= 2,
        "plans before the cut still load"
    );

    let corrupt = dir.path().join("corrupt.tar.gz");
    let mut c = bytes.clone();
    for b in &mut c[bytes.len() / 3..bytes.len() / 3 + 64] {
        *b ^= 0x5a;
    }
    std::fs::write(&corrupt, &c).unwrap();
    let r: Vec<_> = PlanSource::open(&corrupt).unwrap().iter_raw().collect();
    let e = r
        .iter()
        .find_map(|x| x.as_ref().err())
        .expect("an error")
        .to_string();
    assert!(e.contains("corrupt.tar.gz"), "{e}");

    let not_gz = dir.path().join("plain.tar.gz");
    std::fs::write(&not_gz, b"this is not gzip").unwrap();
    let r: Vec<_> = PlanSource::open(&not_gz).unwrap().iter_raw().collect();
    assert_eq!(r.len(), 1);
    assert!(
        matches!(&r[0], Err(PlanError::Archive { archive, .. }) if archive.ends_with("plain.tar.gz"))
    );
}

#[test]
fn split_lists_filter_folders_and_archives() {
    let lists = SplitLists::find(Path::new(SAMPLES)).unwrap();
    assert_eq!((lists.train.len(), lists.test.len()), (8, 2));
    let test: Vec<String> = PlanSource::open(SAMPLES)
        .unwrap()
        .with_split(Split::Test)
        .unwrap()
        .iter()
        .map(|r| r.unwrap().0)
        .collect();
    assert_eq!(
        test,
        [
            "1f99717550c31ae321ca2313edceedcc",
            "3a977bda0c177c31c8c64e8076562d5a"
        ]
    );

    // An archive with splits/ beside it, official file names.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("json.tar.gz");
    let members = sample_members();
    let refs: Vec<(&str, &[u8])> = members
        .iter()
        .map(|(n, d)| (n.as_str(), d.as_slice()))
        .collect();
    write_targz(&path, &refs);
    let err = PlanSource::open(&path)
        .unwrap()
        .with_split(Split::Train)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("no split lists found") && err.contains("map_id_train.txt"),
        "{err}"
    );
    std::fs::create_dir(dir.path().join("splits")).unwrap();
    std::fs::write(
        dir.path().join("splits/map_id_train.txt"),
        "a24e5d6b82e244357f688ca1a57b5806\n\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("splits/map_id_test.txt"), "").unwrap();
    let src = PlanSource::open(&path)
        .unwrap()
        .with_split(Split::Train)
        .unwrap();
    let got: Vec<String> = src.iter().map(|r| r.unwrap().0).collect();
    assert_eq!(got, ["a24e5d6b82e244357f688ca1a57b5806"]);
    assert_eq!(
        PlanSource::open(&path)
            .unwrap()
            .with_split(Split::All)
            .unwrap()
            .iter()
            .count(),
        10
    );
}

#[test]
fn folder_loading_is_sorted_and_reports_unreadable_files() {
    let dir = tempfile::tempdir().unwrap();
    let d: PathBuf = dir.path().join("json");
    std::fs::create_dir(&d).unwrap();
    std::fs::write(d.join("b.json"), GOOD.replace("square", "b")).unwrap();
    std::fs::write(d.join("a.json"), GOOD.replace("square", "a")).unwrap();
    std::fs::write(d.join("notes.txt"), "ignored").unwrap();
    // The parent folder falls back to its json/ subfolder (an extracted archive's layout).
    let names: Vec<String> = PlanSource::open(dir.path())
        .unwrap()
        .iter()
        .map(|r| r.unwrap().0)
        .collect();
    assert_eq!(names, ["a", "b"]);
    let e = PlanSource::open(dir.path().join("missing.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.json: cannot read"), "{e}");
    let empty = tempfile::tempdir().unwrap();
    assert!(
        PlanSource::open(empty.path())
            .unwrap_err()
            .to_string()
            .contains("no *.json plans")
    );
}
