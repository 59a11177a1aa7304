//! The map_server YAML: parsing as Nav2's `loadMapYaml` does, and writing it back.
use std::path::{Path, PathBuf};

use yaml_rust2::{Yaml, YamlLoader};

use super::MapIoError;
use super::map::{MapMode, MapParams};
use crate::{Pose2, Thresholds};

/// A parsed YAML: the image path (resolved against the YAML's folder) and the parameters.
#[derive(Debug)]
pub(crate) struct MapYaml {
    pub image: PathBuf,
    pub params: MapParams,
}

struct Doc<'a> {
    path: &'a Path,
    text: &'a str,
    root: Yaml,
}

impl Doc<'_> {
    fn err(&self, key: &str, problem: impl Into<String>) -> MapIoError {
        MapIoError::Key {
            path: self.path.to_path_buf(),
            key: key.to_string(),
            at: key_line(self.text, key)
                .map(|l| format!(" line {l}"))
                .unwrap_or_default(),
            problem: problem.into(),
        }
    }

    /// The value of a required key.
    fn get(&self, key: &str, expected: &str) -> Result<&Yaml, MapIoError> {
        match &self.root[key] {
            Yaml::BadValue => Err(self.err(key, format!("missing; expected {expected}"))),
            v => Ok(v),
        }
    }

    fn number(&self, key: &str) -> Result<f64, MapIoError> {
        let v = self.get(key, "a number")?;
        to_f64(v)
            .ok_or_else(|| self.err(key, format!("expected a finite number, found {}", show(v))))
    }
}

/// yaml-cpp's `as<double>` accepts any scalar that reads as a number, quoted or not.
fn to_f64(v: &Yaml) -> Option<f64> {
    let x = match v {
        Yaml::Integer(i) => *i as f64,
        Yaml::Real(_) => v.as_f64()?,
        Yaml::String(s) => s.trim().parse::<f64>().ok()?,
        _ => return None,
    };
    x.is_finite().then_some(x)
}

/// A short rendering of a value for error messages.
fn show(v: &Yaml) -> String {
    match v {
        Yaml::Real(s) => s.clone(),
        Yaml::Integer(i) => i.to_string(),
        Yaml::String(s) => format!("{s:?}"),
        Yaml::Boolean(b) => b.to_string(),
        Yaml::Array(a) => format!("a list of {} elements", a.len()),
        Yaml::Hash(_) => "a mapping".into(),
        Yaml::Null => "null".into(),
        Yaml::Alias(_) => "an alias".into(),
        Yaml::BadValue => "nothing".into(),
    }
}

/// 1-based line of `key:` in the text, for error messages (the YAML tree keeps no positions).
fn key_line(text: &str, key: &str) -> Option<usize> {
    text.lines()
        .position(|line| {
            let t = line.trim_start().trim_start_matches(['"', '\'']);
            t.strip_prefix(key)
                .map(|rest| {
                    rest.trim_start_matches(['"', '\''])
                        .trim_start()
                        .starts_with(':')
                })
                .unwrap_or(false)
        })
        .map(|i| i + 1)
}

/// Counts alias events (`*name`) without building the document.
struct AliasCount(usize);

impl yaml_rust2::parser::EventReceiver for AliasCount {
    fn on_event(&mut self, ev: yaml_rust2::Event) {
        if matches!(ev, yaml_rust2::Event::Alias(_)) {
            self.0 += 1;
        }
    }
}

/// A map_server YAML never needs aliases, and expanding them can take memory exponential in the
/// file's size (a "billion laughs"), so a file with any is refused before it is built.
fn refuse_aliases(path: &Path, text: &str) -> Result<(), MapIoError> {
    let mut count = AliasCount(0);
    // Syntax errors are reported by the full parse that follows.
    let _ = yaml_rust2::parser::Parser::new_from_str(text).load(&mut count, true);
    if count.0 > 0 {
        return Err(MapIoError::YamlSyntax {
            path: path.to_path_buf(),
            message: format!(
                "{} alias(es) (*name): aliases are not accepted in a map YAML",
                count.0
            ),
        });
    }
    Ok(())
}

pub(crate) fn parse(path: &Path, text: &str) -> Result<MapYaml, MapIoError> {
    refuse_aliases(path, text)?;
    let docs = YamlLoader::load_from_str(text).map_err(|e| MapIoError::YamlSyntax {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let root = match docs.into_iter().next() {
        Some(r @ Yaml::Hash(_)) => r,
        Some(other) => {
            return Err(MapIoError::YamlSyntax {
                path: path.to_path_buf(),
                message: format!(
                    "expected a mapping of map_server keys, found {}",
                    show(&other)
                ),
            });
        }
        None => {
            return Err(MapIoError::YamlSyntax {
                path: path.to_path_buf(),
                message: "the file is empty; expected the map_server keys image, resolution, origin, negate, occupied_thresh, free_thresh".into(),
            });
        }
    };
    let doc = Doc { path, text, root };

    let image = match doc.get("image", "the image file name")? {
        Yaml::String(s) => s.clone(),
        Yaml::Integer(i) => i.to_string(),
        Yaml::Real(s) => s.clone(),
        other => {
            return Err(doc.err(
                "image",
                format!("expected a file name, found {}", show(other)),
            ));
        }
    };
    if image.is_empty() {
        return Err(doc.err("image", "the image file name is empty"));
    }
    let image = {
        let p = PathBuf::from(&image);
        if p.is_absolute() {
            p
        } else {
            path.parent().unwrap_or(Path::new("")).join(p)
        }
    };

    let resolution = doc.number("resolution")?;
    if resolution <= 0.0 {
        return Err(doc.err(
            "resolution",
            format!("expected metres per cell > 0, found {resolution}"),
        ));
    }

    let origin = match doc.get("origin", "[x, y, yaw]")? {
        Yaml::Array(a) if a.len() == 3 => {
            let mut o = [0.0; 3];
            for (slot, v) in o.iter_mut().zip(a) {
                *slot = to_f64(v).ok_or_else(|| {
                    doc.err(
                        "origin",
                        format!(
                            "expected 3 finite numbers [x, y, yaw], found element {}",
                            show(v)
                        ),
                    )
                })?;
            }
            Pose2::new(o[0], o[1], o[2])
        }
        Yaml::Array(a) => {
            return Err(doc.err(
                "origin",
                format!("expected exactly 3 elements [x, y, yaw], found {}", a.len()),
            ));
        }
        other => {
            return Err(doc.err(
                "origin",
                format!("expected a list [x, y, yaw], found {}", show(other)),
            ));
        }
    };

    // Nav2 reads `negate` as an int first and falls back to a bool.
    let negate = match doc.get("negate", "0 or 1")? {
        Yaml::Integer(i) => *i != 0,
        Yaml::Boolean(b) => *b,
        Yaml::String(s) => match s.trim().to_ascii_lowercase().as_str() {
            "y" | "yes" | "true" | "on" => true,
            "n" | "no" | "false" | "off" => false,
            t => match t.parse::<i64>() {
                Ok(i) => i != 0,
                Err(_) => {
                    return Err(
                        doc.err("negate", format!("expected 0/1 or true/false, found {s:?}"))
                    );
                }
            },
        },
        other => {
            return Err(doc.err(
                "negate",
                format!("expected 0/1 or true/false, found {}", show(other)),
            ));
        }
    };

    let occupied = doc.number("occupied_thresh")?;
    let free = doc.number("free_thresh")?;
    if !(0.0..=1.0).contains(&occupied) {
        return Err(doc.err(
            "occupied_thresh",
            format!("expected a probability in [0, 1], found {occupied}"),
        ));
    }
    if !(0.0..=1.0).contains(&free) || free > occupied {
        return Err(doc.err(
            "free_thresh",
            format!("expected a probability in [0, occupied_thresh = {occupied}], found {free}"),
        ));
    }

    let mode = match &doc.root["mode"] {
        Yaml::BadValue => MapMode::Trinary,
        Yaml::String(s) => s.parse::<MapMode>().map_err(|_| {
            doc.err(
                "mode",
                format!("expected trinary, scale or raw, found {s:?}"),
            )
        })?,
        other => {
            return Err(doc.err(
                "mode",
                format!("expected trinary, scale or raw, found {}", show(other)),
            ));
        }
    };
    if mode == MapMode::Scale && free >= occupied {
        return Err(doc.err(
            "free_thresh",
            "scale mode needs free_thresh < occupied_thresh",
        ));
    }

    Ok(MapYaml {
        image,
        params: MapParams {
            resolution,
            origin,
            negate,
            thresholds: Thresholds { occupied, free },
            mode,
        },
    })
}

/// YAML text as map_saver writes it, but with shortest round-trip floats (Nav2 rounds to 3
/// digits, which would move a 0.0125 m origin).
pub(crate) fn render(image: &str, params: &MapParams) -> String {
    let o = params.origin;
    format!(
        "image: {}\nmode: {}\nresolution: {:?}\norigin: [{:?}, {:?}, {:?}]\nnegate: {}\noccupied_thresh: {:?}\nfree_thresh: {:?}\n",
        quote(image),
        params.mode,
        params.resolution,
        o.x,
        o.y,
        o.yaw,
        i32::from(params.negate),
        params.thresholds.occupied,
        params.thresholds.free,
    )
}

/// A double-quoted YAML string.
fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "image: \"testmap.png\"\nresolution: 0.1\norigin: [2.0, 3.0, 1.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: \"trinary\"\n";

    #[test]
    fn parses_nav2_testmap_yaml() {
        let y = parse(Path::new("/maps/testmap.yaml"), GOOD).unwrap();
        assert_eq!(y.image, PathBuf::from("/maps/testmap.png"));
        assert_eq!(y.params.resolution, 0.1);
        assert_eq!(y.params.origin, Pose2::new(2.0, 3.0, 1.0));
        assert!(!y.params.negate);
        assert_eq!(
            y.params.thresholds,
            Thresholds {
                occupied: 0.65,
                free: 0.196
            }
        );
        assert_eq!(y.params.mode, MapMode::Trinary);
    }

    #[test]
    fn mode_is_case_insensitive_and_negate_accepts_bool() {
        let t = GOOD
            .replace("\"trinary\"", "Scale")
            .replace("negate: 0", "negate: true");
        let y = parse(Path::new("m.yaml"), &t).unwrap();
        assert_eq!(y.params.mode, MapMode::Scale);
        assert!(y.params.negate);
        let t = GOOD.replace("mode: \"trinary\"\n", "");
        assert_eq!(
            parse(Path::new("m.yaml"), &t).unwrap().params.mode,
            MapMode::Trinary
        );
    }

    #[test]
    fn errors_name_key_and_line() {
        let t = GOOD.replace("[2.0, 3.0, 1.0]", "[2.0, 3.0]");
        let e = parse(Path::new("m.yaml"), &t).unwrap_err().to_string();
        assert!(
            e.contains("m.yaml line 3") && e.contains("`origin`") && e.contains("found 2"),
            "{e}"
        );
        let t = GOOD.replace("free_thresh: 0.196\n", "");
        let e = parse(Path::new("m.yaml"), &t).unwrap_err().to_string();
        assert!(e.contains("`free_thresh`") && e.contains("missing"), "{e}");
    }

    #[test]
    fn rendered_yaml_parses_back_exactly() {
        let params = MapParams {
            resolution: 0.05,
            origin: Pose2::new(-0.0125, 12.3456789, 0.25),
            negate: false,
            thresholds: Thresholds::default(),
            mode: MapMode::Trinary,
        };
        let text = render("a \"b\".pgm", &params);
        let y = parse(Path::new("d/m.yaml"), &text).unwrap();
        assert_eq!(y.image, PathBuf::from("d/a \"b\".pgm"));
        assert_eq!(y.params, params);
    }
}
