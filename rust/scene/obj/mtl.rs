//! MTL files: read through tobj, repaired where an exporter wrote what tobj refuses, and turned
//! into the model's `Material` plus the texture maps its slots name.
//!
//! A file tobj refuses (or panics on: `Kd 0.5 0.5`) is read again line by line: each line is
//! checked on its own, `Ka/Kd/Ks/Ke r` (one value, valid MTL: `g = b = r`) is widened to three,
//! and a line that still fails is dropped with a warning naming the file, line and material, so
//! one bad line costs that line, not the file. Values the model cannot take are clamped:
//! negative `Ka Kd Ks Ke` components and a negative `Ns` become 0, non-finite ones the
//! `Material::default()` value, with one warning per (file, material, field).
//!
//! Maps: tobj keeps the whole text after `map_Kd` / `map_Ka` / `map_Ks` / `map_Ns` (in
//! `diffuse_texture`, `ambient_texture`, `specular_texture`, `shininess_texture`), and `map_Ke`
//! in `unknown_param`, options included. `-s u [v [w]]` and `-o u [v [w]]` become the map's uv
//! scale and offset, `-clamp on` its clamp wrap; the other MTL options (`-blendu -blendv -bm
//! -boost -cc -imfchan -mm -t -texres -type`) are skipped with their arguments and reported once
//! per file and option. The file name is everything after the options (it may hold spaces),
//! resolved relative to the MTL file's folder.

use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use glam::Vec3A;

use crate::scene::material::Material;

/// One texture map of a material slot, as its MTL line describes it.
#[derive(Clone, Debug, PartialEq)]
pub struct TextureMap {
    /// The image file, resolved relative to the MTL file's folder (it may not exist).
    pub path: PathBuf,
    /// The MTL constant the map multiplies (`Kd` for `map_Kd`; `Ns` for `map_Ns` in all three),
    /// 1 where the file gives none.
    pub scale: [f32; 3],
    /// `-s u v`: texture coordinates are multiplied by this before the lookup.
    pub uv_scale: [f32; 2],
    /// `-o u v`: and then shifted by this.
    pub uv_offset: [f32; 2],
    /// `-clamp on`: coordinates outside [0, 1] take the edge texels instead of repeating.
    pub clamp: bool,
}

/// The texture maps of one material, per slot of the model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Maps {
    /// `map_Ke`.
    pub emissive: Option<TextureMap>,
    /// `map_Ka`.
    pub ambient: Option<TextureMap>,
    /// `map_Kd`.
    pub diffuse: Option<TextureMap>,
    /// `map_Ks`.
    pub specular: Option<TextureMap>,
    /// `map_Ns` (a one-channel image).
    pub shininess: Option<TextureMap>,
}

impl Maps {
    /// The slots that have a map, with their model names.
    pub fn slots(&self) -> impl Iterator<Item = (&'static str, &TextureMap)> {
        [
            ("emissive", &self.emissive),
            ("ambient", &self.ambient),
            ("diffuse", &self.diffuse),
            ("specular", &self.specular),
            ("shininess", &self.shininess),
        ]
        .into_iter()
        .filter_map(|(name, m)| m.as_ref().map(|m| (name, m)))
    }
}

/// The options of the MTL map statements and how many arguments each takes (`-o -s -t` take
/// one to three numbers).
const OPTIONS: [(&str, usize); 13] = [
    ("-blendu", 1),
    ("-blendv", 1),
    ("-bm", 1),
    ("-boost", 1),
    ("-cc", 1),
    ("-clamp", 1),
    ("-imfchan", 1),
    ("-mm", 2),
    ("-o", 3),
    ("-s", 3),
    ("-t", 3),
    ("-texres", 1),
    ("-type", 1),
];

/// Warnings that are given once per key however often their cause repeats.
#[derive(Default)]
pub struct Notes {
    /// Warnings in the order they arose.
    pub lines: Vec<String>,
    /// Unsupported map options: (MTL file, option) -> the materials that use it.
    ignored: BTreeMap<(String, String), Vec<String>>,
}

impl Notes {
    /// Adds a warning.
    pub fn warn(&mut self, message: String) {
        self.lines.push(message);
    }

    /// The warnings, with one for each unsupported option per MTL file.
    pub fn finish(mut self) -> Vec<String> {
        for ((mtl, option), materials) in std::mem::take(&mut self.ignored) {
            let others = match materials.len() {
                1 => String::new(),
                n => format!(" (and {} other materials)", n - 1),
            };
            self.lines.push(format!(
                "{mtl}: material {:?}{others}: map option {option} is not supported; ignored",
                materials[0]
            ));
        }
        self.lines
    }
}

/// Reads one MTL file for tobj, repairing what it refuses; `None` (with a warning) when the file
/// cannot be read at all.
pub fn read(path: &Path, obj: &str, notes: &mut Notes) -> Option<tobj::MTLLoadResult> {
    let shown = path.display();
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) => {
            notes.warn(format!(
                "{obj}: materials not loaded from {shown} ({e}); using defaults"
            ));
            return None;
        }
    };
    let text = String::from_utf8_lossy(&bytes);
    if matches!(text, std::borrow::Cow::Owned(_)) {
        notes.warn(format!(
            "{shown}: not UTF-8 text; undecodable bytes replaced"
        ));
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    // Already inside `quiet_catch_unwind` (tobj calls this from `load_obj_buf`): a plain
    // catch_unwind, as the silent hook is in place and its lock is held.
    let parse = |t: &str| catch_unwind(AssertUnwindSafe(|| tobj::load_mtl_buf(&mut t.as_bytes())));
    if let Ok(Ok(result)) = parse(text) {
        return Some(Ok(result));
    }
    let mut repaired = String::with_capacity(text.len());
    let mut material = String::new();
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let key = words.next().unwrap_or("");
        let ok = |l: &str| matches!(parse(&format!("newmtl probe\n{l}\n")), Ok(Ok(_)));
        let fixed = if ok(line) {
            Some(line.to_string())
        } else if matches!(key, "Ka" | "Kd" | "Ks" | "Ke") && words.clone().count() == 1 {
            let r = words.next().unwrap_or("");
            Some(format!("{key} {r} {r} {r}")).filter(|l| ok(l))
        } else {
            None
        };
        if key == "newmtl" {
            material = line.trim()[6..].trim().to_string();
        }
        match fixed {
            Some(l) => repaired.push_str(&l),
            None => {
                let name = if material.is_empty() {
                    String::new()
                } else {
                    format!(" (material {material:?})")
                };
                let cut: String = line.trim().chars().take(80).collect();
                notes.warn(format!(
                    "{shown}: line {}{name}: {cut:?} not understood; ignored",
                    i + 1
                ));
                if key == "newmtl" {
                    // An unnamed material cannot be used; keep its fields out of the previous one.
                    repaired.push_str(&format!("newmtl <unnamed at line {}>", i + 1));
                }
            }
        }
        repaired.push('\n');
    }
    match parse(&repaired) {
        Ok(result) => Some(result),
        Err(_) => {
            notes.warn(format!(
                "{obj}: materials not loaded from {shown} (the MTL parser stopped on it); using defaults"
            ));
            None
        }
    }
}

/// One field clamped into what the model takes, warned about when changed.
struct Clamp<'a> {
    mtl: &'a str,
    material: &'a str,
    notes: &'a mut Notes,
}

impl Clamp<'_> {
    /// `value` with negative components 0 and non-finite ones `default`'s.
    fn rgb(&mut self, field: &str, value: Option<[f32; 3]>, default: Vec3A) -> Option<Vec3A> {
        let v = value?;
        let fixed: [f32; 3] = std::array::from_fn(|k| match v[k] {
            x if !x.is_finite() => default[k],
            x => x.max(0.0),
        });
        if fixed != v {
            self.notes.warn(format!(
                "{}: material {:?}: {field} {} {} {} has negative or non-finite components; using {} {} {}",
                self.mtl, self.material, v[0], v[1], v[2], fixed[0], fixed[1], fixed[2]
            ));
        }
        Some(Vec3A::from_array(fixed))
    }

    /// `value` if >= 0; 0 if negative, `default` if not finite.
    fn scalar(&mut self, field: &str, value: Option<f32>, default: f32) -> Option<f32> {
        let v = value?;
        let (fixed, now) = match v {
            x if !x.is_finite() => (
                default,
                format!("is not finite; using the default {default}"),
            ),
            x if x < 0.0 => (0.0, "is negative; using 0".to_string()),
            x => return Some(x),
        };
        self.notes.warn(format!(
            "{}: material {:?}: {field} {v} {now}",
            self.mtl, self.material
        ));
        Some(fixed)
    }
}

/// The model's material and maps for a tobj material read from `mtl`.
pub fn convert(m: &tobj::Material, mtl: &Path, notes: &mut Notes) -> (Material, Maps) {
    let d = Material::default();
    let shown = mtl.display().to_string();
    let mut c = Clamp {
        mtl: &shown,
        material: &m.name,
        notes,
    };
    let ke = c.rgb("Ke", m.emissive, d.emissive);
    let ka = c.rgb("Ka", m.ambient, d.ambient);
    let kd = c.rgb("Kd", m.diffuse, d.diffuse);
    let ks = c.rgb("Ks", m.specular, d.specular);
    let ns = c.scalar("Ns", m.shininess, d.shininess);
    let material = Material {
        emissive: ke.unwrap_or(d.emissive),
        ambient: ka.unwrap_or(d.ambient),
        diffuse: kd.unwrap_or(d.diffuse),
        specular: ks.unwrap_or(d.specular),
        shininess: ns.unwrap_or(d.shininess),
        ..d
    };
    let folder = mtl.parent().unwrap_or(Path::new(""));
    let ke_text = m
        .unknown_param
        .iter()
        .find(|(k, _)| k.eq_ignore_ascii_case("map_Ke"))
        .map(|(_, v)| v);
    let mut map = |key: &str, text: Option<&String>, scale: Option<Vec3A>| {
        let text = text?;
        let mut reader = MapReader {
            mtl: &shown,
            material: &m.name,
            key,
            notes: c.notes,
        };
        reader.read(text, folder, scale.map_or([1.0; 3], |s| s.to_array()))
    };
    let maps = Maps {
        emissive: map("map_Ke", ke_text, ke),
        ambient: map("map_Ka", m.ambient_texture.as_ref(), ka),
        diffuse: map("map_Kd", m.diffuse_texture.as_ref(), kd),
        specular: map("map_Ks", m.specular_texture.as_ref(), ks),
        shininess: map("map_Ns", m.shininess_texture.as_ref(), ns.map(Vec3A::splat)),
    };
    (material, maps)
}

/// Reads the text of one `map_*` statement.
struct MapReader<'a> {
    mtl: &'a str,
    material: &'a str,
    key: &'a str,
    notes: &'a mut Notes,
}

impl MapReader<'_> {
    fn warn(&mut self, what: String) {
        self.notes.warn(format!(
            "{}: material {:?}: {} {what}",
            self.mtl, self.material, self.key
        ));
    }

    /// The map `text` describes (options, then the file name), or `None` with a warning.
    fn read(&mut self, text: &str, folder: &Path, scale: [f32; 3]) -> Option<TextureMap> {
        let mut map = TextureMap {
            path: PathBuf::new(),
            scale,
            uv_scale: [1.0; 2],
            uv_offset: [0.0; 2],
            clamp: false,
        };
        let mut rest = text.trim_start();
        while rest.starts_with('-') {
            let (option, after) = split_word(rest);
            let Some(&(_, count)) = OPTIONS.iter().find(|(o, _)| *o == option) else {
                self.note_ignored(option);
                rest = after.trim_start();
                continue;
            };
            let mut args = Vec::new();
            let mut after = after;
            while args.len() < count {
                let (word, next) = split_word(after);
                // -o, -s, -t take one to three numbers; the others exactly their count.
                let numeric = word.parse::<f64>().is_ok();
                if word.is_empty() || (count == 3 && !numeric && !args.is_empty()) {
                    break;
                }
                args.push(word);
                after = next;
            }
            // The last word is the file name, even if it looks like an option's argument.
            if after.trim().is_empty() {
                if let Some(last) = args.pop() {
                    after = &rest[rest.rfind(last).unwrap_or(0)..];
                }
            }
            rest = after.trim_start();
            match option {
                "-s" | "-o" => self.uv_option(option, &args, &mut map),
                "-clamp" => map.clamp = args.first().is_some_and(|a| a.eq_ignore_ascii_case("on")),
                _ => self.note_ignored(option),
            }
        }
        let name = rest.trim();
        if name.is_empty() {
            self.warn(format!("{text:?} names no file; ignored"));
            return None;
        }
        map.path = resolve(folder, name, &mut |w| self.warn(w));
        Some(map)
    }

    /// `-s u [v [w]]` (defaults 1) or `-o u [v [w]]` (defaults 0); `w` is unused (2-D textures).
    fn uv_option(&mut self, option: &str, args: &[&str], map: &mut TextureMap) {
        let default = if option == "-s" { 1.0 } else { 0.0 };
        let mut uv = [default; 2];
        for (k, a) in args.iter().take(2).enumerate() {
            match a.parse::<f32>() {
                Ok(x) if x.is_finite() => uv[k] = x,
                _ => self.warn(format!(
                    "{option} value {a:?} is not a finite number; using {default}"
                )),
            }
        }
        if option == "-s" {
            map.uv_scale = uv;
        } else {
            map.uv_offset = uv;
        }
    }

    fn note_ignored(&mut self, option: &str) {
        let users = self
            .notes
            .ignored
            .entry((self.mtl.to_string(), option.to_string()))
            .or_default();
        if !users.iter().any(|m| m == self.material) {
            users.push(self.material.to_string());
        }
    }
}

/// The first whitespace-separated word of `text` and what follows it.
fn split_word(text: &str) -> (&str, &str) {
    let text = text.trim_start();
    let end = text.find(char::is_whitespace).unwrap_or(text.len());
    (&text[..end], &text[end..])
}

/// `name` relative to `folder`. A name that does not exist as written is looked for with `\`
/// read as a folder separator (Windows exporters), then, for exporters that write the absolute
/// path on the author's machine (`D:\dev\robot\meshes\visual\colors.png`), by its
/// trailing components, longest first, under `folder` and its three nearest ancestors; a warning
/// says which file was taken.
fn resolve(folder: &Path, name: &str, warn: &mut dyn FnMut(String)) -> PathBuf {
    let given = folder.join(name);
    if given.exists() {
        return given;
    }
    let slashed = name.replace('\\', "/");
    let parts: Vec<&str> = slashed
        .split('/')
        .filter(|p| !p.is_empty() && *p != ".")
        .collect();
    let ancestors: Vec<&Path> = folder.ancestors().take(4).collect();
    let candidates =
        std::iter::once(folder.join(&slashed)).chain((0..parts.len()).flat_map(|skip| {
            let tail: PathBuf = parts[skip..].iter().collect();
            ancestors.iter().map(move |a| a.join(&tail))
        }));
    for candidate in candidates {
        if candidate != given && candidate.is_file() {
            warn(format!(
                "file {:?} not found as written; using {}",
                name,
                candidate.display()
            ));
            return candidate;
        }
    }
    given
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(text: &str) -> (Option<TextureMap>, Vec<String>) {
        let mut notes = Notes::default();
        let mut r = MapReader {
            mtl: "m.mtl",
            material: "mat",
            key: "map_Kd",
            notes: &mut notes,
        };
        let m = r.read(text, Path::new("/x"), [0.5, 0.25, 1.0]);
        (m, notes.finish())
    }

    #[test]
    fn map_options_and_file_names() {
        let (m, w) = map("-s 2 3 1 -o 0.5 0.25 -clamp on my tex.png");
        let m = m.unwrap();
        assert_eq!(m.path, Path::new("/x/my tex.png"));
        assert_eq!(
            (m.uv_scale, m.uv_offset, m.clamp),
            ([2.0, 3.0], [0.5, 0.25], true)
        );
        assert_eq!(m.scale, [0.5, 0.25, 1.0]);
        assert!(w.is_empty(), "{w:?}");
        // -s with one value: v defaults to 1; -o one value: v defaults to 0.
        let m = map("-s 4 -o 0.5 a.png").0.unwrap();
        assert_eq!((m.uv_scale, m.uv_offset), ([4.0, 1.0], [0.5, 0.0]));
        // Other options are skipped with their arguments and warned about once.
        let (m, w) = map("-bm 0.3 -mm 0 1 -imfchan r -blendu off b.png");
        assert_eq!(m.unwrap().path, Path::new("/x/b.png"));
        assert_eq!(w.len(), 4, "{w:?}");
        assert!(w
            .iter()
            .any(|s| s.contains("m.mtl") && s.contains("\"mat\"") && s.contains("-mm")));
        // A file name that looks like a number after -s.
        let m = map("-s 2 2 7").0.unwrap();
        assert_eq!(
            (m.path.as_path(), m.uv_scale),
            (Path::new("/x/7"), [2.0, 2.0])
        );
        // Huge and NaN values are warned about and take the default.
        let (m, w) = map("-s 1e39 nan c.png");
        assert_eq!(m.unwrap().uv_scale, [1.0, 1.0]);
        assert_eq!(w.len(), 2, "{w:?}");
        // Options and no name: the last word is taken as the name.
        let m = map("-s 2 2").0.unwrap();
        assert_eq!(
            (m.path.as_path(), m.uv_scale),
            (Path::new("/x/2"), [2.0, 1.0])
        );
        let m = map("-clamp on").0.unwrap();
        assert_eq!((m.path.as_path(), m.clamp), (Path::new("/x/on"), false));
        // An option that is not MTL's is skipped alone and warned about.
        let (m, w) = map("-weird x.png");
        assert_eq!(m.unwrap().path, Path::new("/x/x.png"));
        assert!(w.len() == 1 && w[0].contains("-weird"), "{w:?}");
        assert!(map("   ").0.is_none());
    }

    #[test]
    fn windows_paths_are_found_by_their_trailing_components() {
        let root = std::env::temp_dir().join(format!("phongtrace-mtl-{}", std::process::id()));
        let visual = root.join("robot/meshes/visual");
        std::fs::create_dir_all(&visual).unwrap();
        std::fs::create_dir_all(root.join("robot/meshes/collision")).unwrap();
        std::fs::write(visual.join("colors.png"), b"").unwrap();
        let mut warned = Vec::new();
        let folder = root.join("robot/meshes/collision");
        let got = resolve(
            &folder,
            "D:\\dev\\robot\\meshes\\visual\\colors.png",
            &mut |w| warned.push(w),
        );
        assert_eq!(got, root.join("robot/meshes/visual/colors.png"));
        assert!(
            warned.len() == 1 && warned[0].contains("not found as written"),
            "{warned:?}"
        );
        // Not found anywhere: the path as written, no warning (the caller reports the missing file).
        warned.clear();
        assert_eq!(
            resolve(&folder, "gone.png", &mut |w| warned.push(w)),
            folder.join("gone.png")
        );
        assert!(warned.is_empty());
    }

    #[test]
    fn clamps_negative_and_non_finite_values_once_each() {
        let mut notes = Notes::default();
        let t = tobj::Material {
            name: "rough".into(),
            shininess: Some(-1.960784),
            diffuse: Some([0.5, -0.1, f32::NAN]),
            specular: Some([0.5, 0.5, 0.5]),
            diffuse_texture: Some("d.png".into()),
            shininess_texture: Some("-s 2 2 n.png".into()),
            unknown_param: [("map_Ke".to_string(), "e.png".to_string())].into(),
            ..Default::default()
        };
        let (m, maps) = convert(&t, Path::new("/dir/a.mtl"), &mut notes);
        assert_eq!(m.shininess, 0.0);
        assert_eq!(m.diffuse, Vec3A::new(0.5, 0.0, 0.7));
        let w = notes.finish();
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(
            w[1].contains("/dir/a.mtl") && w[1].contains("\"rough\"") && w[1].contains("-1.960784")
        );
        let d = maps.diffuse.unwrap();
        assert_eq!(
            (d.path.as_path(), d.scale),
            (Path::new("/dir/d.png"), [0.5, 0.0, 0.7])
        );
        let s = maps.shininess.unwrap();
        assert_eq!((s.scale, s.uv_scale), ([0.0; 3], [2.0, 2.0]));
        let e = maps.emissive.unwrap();
        assert_eq!(
            (e.path.as_path(), e.scale),
            (Path::new("/dir/e.png"), [1.0; 3])
        );
        assert!(maps.ambient.is_none() && maps.specular.is_none());
    }
}
