//! OBJ/MTL loading through tobj; file I/O stays here, out of `mesh.rs`.
//!
//! Polygons are fan-triangulated and each unique position/texture-coordinate/normal triple of a
//! face corner becomes one vertex (tobj's `single_index`), so each OBJ object becomes one `Mesh`
//! with per-vertex attributes: a position with several `vt` (a UV seam) is split into several
//! vertices. `vt u v` are kept as given (OBJ convention: v up, (0, 0) the image's bottom-left
//! corner). `v x y z r g b` colours are read as sRGB-encoded values in [0, 1] (what MeshLab,
//! Blender and trimesh write) and decoded to linear RGB with the IEC 61966-2-1 curve; values
//! outside [0, 1] are clamped with one warning per file. MTL fields map to the model as
//! `Ka -> ambient`, `Kd -> diffuse`, `Ks -> specular`, `Ke -> emissive`, `Ns -> shininess`, and
//! `map_Ka map_Kd map_Ks map_Ke map_Ns` to the texture maps of those slots (`obj/mtl.rs`); a field
//! the file leaves out takes the `Material::default()` value.
//!
//! What real exporters get wrong is taken, not refused: out-of-range MTL values are clamped
//! (`obj/mtl.rs`), faces that use a non-finite vertex position are skipped (one warning per
//! object counting them; an object left with no faces is dropped), attributes given on only some
//! faces of an object are left out of it, and valid spellings tobj refuses are repaired first
//! (`obj/lines.rs`). What remains an error names the file and the line (`obj/lines.rs` finds the
//! line tobj's bare error kind is about). tobj panics on some malformed lines; it runs under
//! `catch_unwind`, and no panic may reach Python.

mod lines;
mod mtl;

use std::cell::RefCell;
use std::collections::{HashMap, HashSet};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::error::{Error, Result};
use crate::scene::material::Material;
use crate::scene::mesh::Mesh;

pub use mtl::{Maps, TextureMap};

/// One object of an OBJ file.
#[derive(Debug)]
pub struct LoadedMesh {
    /// The object's name (`o` or `g` line), possibly empty.
    pub name: String,
    /// The validated mesh, with the `vt` and vertex colours the object gives.
    pub mesh: Mesh,
    /// Its material from the MTL file, if it names one that was found (values clamped).
    pub material: Option<Material>,
    /// That material's name in the MTL file.
    pub material_name: Option<String>,
    /// The texture maps of that material's slots (none without a material).
    pub maps: Maps,
}

/// What `load` read, plus warnings worth showing the user (e.g. a missing MTL file).
#[derive(Debug)]
pub struct Loaded {
    /// The meshes, in file order.
    pub meshes: Vec<LoadedMesh>,
    /// Problems that did not stop loading, each given once.
    pub warnings: Vec<String>,
}

/// Runs `f`, turning a panic into `Err(its message)` without printing it.
///
/// The default panic hook prints to stderr; it is swapped for a silent one while `f` runs
/// (under a lock, as the hook is process-wide), so a malformed file shows only the Python error.
fn quiet_catch_unwind<T>(f: impl FnOnce() -> T) -> std::result::Result<T, String> {
    static HOOK: Mutex<()> = Mutex::new(());
    let _guard = HOOK.lock().unwrap_or_else(|e| e.into_inner());
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let result = catch_unwind(AssertUnwindSafe(f));
    std::panic::set_hook(previous);
    result.map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown error".into())
    })
}

/// Why tobj stopped.
enum Failure {
    /// It returned an error kind.
    Tobj(tobj::LoadError),
    /// It panicked, with this message.
    Panic(String),
}

/// tobj's objects, and its materials with the MTL file each came from.
type Parsed = (Vec<tobj::Model>, Vec<(tobj::Material, PathBuf)>);

/// Runs tobj on the OBJ `text` of `obj`, reading its MTL files with `mtl::read`.
fn parse(obj: &Path, text: &[u8], notes: &mut mtl::Notes) -> std::result::Result<Parsed, Failure> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let folder = obj.parent().unwrap_or(Path::new(""));
    let shown = obj.display().to_string();
    // tobj asks for each `mtllib` in turn and appends the materials of each answer that is Ok,
    // so recording the files in the same order gives every material's origin.
    let origins = RefCell::new(Vec::<PathBuf>::new());
    let shared = RefCell::new(notes);
    let loader = |name: &Path| -> tobj::MTLLoadResult {
        let joined = folder.join(name);
        let text = name.to_string_lossy();
        // `mtllib a.mtl b.mtl` names two files, unless a file of that whole name exists.
        let files: Vec<PathBuf> = if joined.is_file() || !text.contains(char::is_whitespace) {
            vec![joined]
        } else {
            text.split_whitespace().map(|n| folder.join(n)).collect()
        };
        // An empty library, of tobj's own map type.
        let mut all = tobj::load_mtl_buf(&mut &b""[..]).unwrap_or_default();
        for file in files {
            let read = mtl::read(&file, &shown, &mut shared.borrow_mut());
            if let Some(Ok((mats, map))) = read {
                let offset = all.0.len();
                origins
                    .borrow_mut()
                    .extend(mats.iter().map(|_| file.clone()));
                all.0.extend(mats);
                all.1.extend(map.into_iter().map(|(k, i)| (k, i + offset)));
            } else if let Some(Err(e)) = read {
                shared.borrow_mut().warn(format!(
                    "{shown}: materials not loaded from {} ({e}); using defaults",
                    file.display()
                ));
            }
        }
        Ok(all)
    };
    let result = quiet_catch_unwind(|| tobj::load_obj_buf(&mut &text[..], &options, loader));
    let (models, materials) = match result {
        Err(why) => return Err(Failure::Panic(why)),
        Ok(Err(e)) => return Err(Failure::Tobj(e)),
        Ok(Ok(pair)) => pair,
    };
    // Errors were reported by `mtl::read`; tobj's Err here only says that none loaded.
    let materials = materials.unwrap_or_default();
    let origins = origins.into_inner();
    Ok((models, materials.into_iter().zip(origins).collect()))
}

/// sRGB-encoded `c` in [0, 1] to linear (IEC 61966-2-1).
fn srgb_to_linear(c: f32) -> f32 {
    let c = f64::from(c);
    let linear = if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    };
    linear as f32
}

/// One object's flat arrays on their way from tobj to `Mesh`.
struct Attributes {
    positions: Vec<f32>,
    faces: Vec<u32>,
    normals: Option<Vec<f32>>,
    uvs: Option<Vec<f32>>,
    colors: Option<Vec<f32>>,
}

impl Attributes {
    /// Drops the faces that use a non-finite position, then the vertices no face uses;
    /// returns how many faces were dropped.
    fn drop_non_finite_faces(&mut self) -> usize {
        let finite: Vec<bool> = self
            .positions
            .chunks_exact(3)
            .map(|p| p.iter().all(|x| x.is_finite()))
            .collect();
        if finite.iter().all(|&f| f) {
            return 0;
        }
        let before = self.faces.len() / 3;
        let mut remap = vec![u32::MAX; finite.len()];
        let mut order = Vec::new();
        let mut faces = Vec::with_capacity(self.faces.len());
        for face in self.faces.chunks_exact(3) {
            if face.iter().all(|&i| finite[i as usize]) {
                for &i in face {
                    if remap[i as usize] == u32::MAX {
                        remap[i as usize] = order.len() as u32;
                        order.push(i as usize);
                    }
                    faces.push(remap[i as usize]);
                }
            }
        }
        let pick = |values: &[f32], n: usize| -> Vec<f32> {
            order
                .iter()
                .flat_map(|&i| values[n * i..n * i + n].iter().copied())
                .collect()
        };
        self.positions = pick(&self.positions, 3);
        self.normals = self.normals.as_deref().map(|v| pick(v, 3));
        self.uvs = self.uvs.as_deref().map(|v| pick(v, 2));
        self.colors = self.colors.as_deref().map(|v| pick(v, 3));
        self.faces = faces;
        before - self.faces.len() / 3
    }
}

/// Loads every object of an OBJ file with its MTL materials and texture maps.
pub fn load(path: &Path) -> Result<Loaded> {
    let shown = path.display().to_string();
    let io_error = |message: String| Error::Io {
        path: shown.clone(),
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| io_error(e.to_string()))?;
    if !meta.is_file() {
        return Err(io_error("not a regular file".into()));
    }
    let bytes = std::fs::read(path).map_err(|e| io_error(e.to_string()))?;
    let mut text = lines::normalise(&bytes).into_owned();
    let mut notes = mtl::Notes::default();
    let mut parsed = parse(path, &text, &mut notes);
    if let Err(Failure::Tobj(tobj::LoadError::FaceColorOutOfBounds)) = parsed {
        // Colours on some `v` lines only: tobj pairs colours with vertices by order, so none
        // can be trusted. Load the geometry without them.
        let (total, coloured) = lines::vertex_colour_counts(&text);
        notes = mtl::Notes::default();
        notes.warn(format!(
            "{shown}: vertex colours on only {coloured} of {total} vertices; colours ignored"
        ));
        text = lines::strip_vertex_colours(&text);
        parsed = parse(path, &text, &mut notes);
    }
    let (models, materials) = match parsed {
        Ok(p) => p,
        Err(Failure::Panic(why)) => {
            return Err(Error::Parse {
                path: shown,
                message: format!(
                    "malformed OBJ or MTL data (the parser stopped on a bad line: {why})"
                ),
            })
        }
        Err(Failure::Tobj(e)) => {
            let message = match lines::find(&text, e) {
                Some(line) => format!("{e} at {line}"),
                None => format!("could not load OBJ: {e}"),
            };
            return Err(Error::Parse {
                path: shown,
                message,
            });
        }
    };
    // Same count check for the case tobj accepts: colours on some lines, but none of the
    // uncoloured vertices used by a face, leaves the colours paired with the wrong vertices.
    let mut colours_usable = true;
    if models.iter().any(|m| !m.mesh.vertex_color.is_empty()) {
        let (total, coloured) = lines::vertex_colour_counts(&text);
        if total != coloured {
            notes.warn(format!(
                "{shown}: vertex colours on only {coloured} of {total} vertices; colours ignored"
            ));
            colours_usable = false;
        }
    }
    let mut converted: HashMap<usize, (Material, Maps)> = HashMap::new();
    let mut clamped_colours = 0usize;
    let mut skipped_total = 0usize;
    let mut meshes = Vec::with_capacity(models.len());
    for model in models {
        let m = model.mesh;
        if m.indices.is_empty() {
            continue;
        }
        let n = m.positions.len() / 3;
        let name = model.name;
        // Faces with and without `vn` (or `vt`) in one object leave tobj's array shorter than
        // the positions, with no way to tell which vertex has one: leave it out of that object.
        let mut per_vertex = |values: Vec<f32>, columns: usize, what: &str, instead: &str| {
            match values.len() {
                0 => None,
                len if len == columns * n => Some(values),
                len => {
                    notes.warn(format!(
                        "{shown}: object {name:?} gives {what} for only some vertices ({} of {n}); {instead}",
                        len / columns
                    ));
                    None
                }
            }
        };
        let normals = per_vertex(m.normals, 3, "normals", "shading it flat");
        let uvs = per_vertex(m.texcoords, 2, "texture coordinates", "no uvs");
        let colors = if colours_usable {
            per_vertex(m.vertex_color, 3, "colours", "no vertex colours")
        } else {
            None
        };
        let mut a = Attributes {
            positions: m.positions,
            faces: m.indices,
            normals,
            uvs,
            colors,
        };
        let total = a.faces.len() / 3;
        let skipped = a.drop_non_finite_faces();
        skipped_total += skipped;
        if skipped > 0 {
            let left = total - skipped;
            let fate = if left == 0 {
                "no faces left; object dropped".to_string()
            } else {
                format!("rendering the other {left}")
            };
            notes.warn(format!(
                "{shown}: object {name:?}: skipped {skipped} of {total} faces that use non-finite vertex positions; {fate}"
            ));
            if left == 0 {
                continue;
            }
        }
        if let Some(uv) = a.uvs.as_mut() {
            let bad = uv
                .iter_mut()
                .filter(|x| !x.is_finite())
                .map(|x| *x = 0.0)
                .count();
            if bad > 0 {
                notes.warn(format!(
                    "{shown}: object {name:?}: {bad} texture coordinate values are not finite; using 0"
                ));
            }
        }
        if let Some(c) = a.colors.as_mut() {
            for x in c.iter_mut() {
                let clamped = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
                clamped_colours += usize::from(clamped != *x);
                *x = srgb_to_linear(clamped);
            }
        }
        let faces: Vec<i64> = a.faces.iter().map(|&i| i64::from(i)).collect();
        let mesh = Mesh::new(&a.positions, &faces, a.normals.as_deref())
            .and_then(|mesh| mesh.with_attributes(a.uvs.as_deref(), a.colors.as_deref()))
            .map_err(|e| Error::Parse {
                path: shown.clone(),
                message: format!("object {name:?}: {e}"),
            })?;
        let slot = m.material_id.filter(|&i| i < materials.len()).map(|i| {
            let (t, mtl_path) = &materials[i];
            let (material, maps) = converted
                .entry(i)
                .or_insert_with(|| mtl::convert(t, mtl_path, &mut notes));
            (*material, maps.clone(), t.name.clone())
        });
        let (material, maps, material_name) = match slot {
            Some((mat, maps, name)) => (Some(mat), maps, Some(name)),
            None => (None, Maps::default(), None),
        };
        meshes.push(LoadedMesh {
            name,
            mesh,
            material,
            material_name,
            maps,
        });
    }
    if clamped_colours > 0 {
        notes.warn(format!(
            "{shown}: {clamped_colours} vertex colour values outside [0, 1] (or NaN); clamped"
        ));
    }
    if meshes.is_empty() {
        let message = if skipped_total > 0 {
            format!("no triangles left: all {skipped_total} faces use non-finite vertex positions")
        } else {
            "no triangles found (expected 'v' and 'f' lines)".into()
        };
        return Err(Error::Parse {
            path: shown,
            message,
        });
    }
    let mut seen = HashSet::new();
    let warnings = notes
        .finish()
        .into_iter()
        .filter(|w| seen.insert(w.clone()))
        .collect();
    Ok(Loaded { meshes, warnings })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec2, Vec3};
    use std::io::Write;

    fn write(name: &str, text: &[u8]) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("phongtrace-obj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::File::create(&p).unwrap().write_all(text).unwrap();
        p
    }

    #[test]
    fn loads_a_quad_with_material() {
        write(
            "quad.mtl",
            b"newmtl red\nKa 0.1 0 0\nKd 0.8 0 0\nKs 0.2 0.2 0.2\nNs 16\nKe 0 0 1\n",
        );
        let p = write(
            "quad.obj",
            b"mtllib quad.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl red\nf 1 2 3 4\n",
        );
        let loaded = load(&p).unwrap();
        assert_eq!(loaded.meshes.len(), 1);
        let m = &loaded.meshes[0];
        assert_eq!(m.mesh.triangle_count(), 2);
        let mat = m.material.unwrap();
        assert_eq!(mat.diffuse, glam::Vec3A::new(0.8, 0.0, 0.0));
        assert_eq!(mat.emissive, glam::Vec3A::new(0.0, 0.0, 1.0));
        assert_eq!(mat.shininess, 16.0);
    }

    #[test]
    fn missing_file_is_io_and_garbage_is_parse() {
        assert!(matches!(
            load(Path::new("/nonexistent/x.obj")),
            Err(Error::Io { .. })
        ));
        let p = write("bad.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
        let r = load(&p);
        assert!(matches!(r, Err(Error::Parse { .. })), "{r:?}");
        let p = write(
            "garbage.obj",
            &[0xff, 0xfe, 0x00, 0x13, 0x37, b'\n', b'f', b' '],
        );
        let r = load(&p);
        assert!(matches!(r, Err(Error::Parse { .. })), "{r:?}");
        write("short.mtl", b"newmtl a\nKd 0.5 0.5\n");
        let p = write(
            "short.obj",
            b"mtllib short.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
        );
        // A malformed MTL either fails loading or is reported; it never panics out of `load`.
        if let Ok(l) = load(&p) {
            assert!(!l.warnings.is_empty());
        }
    }
    fn one(loaded: &Loaded) -> &LoadedMesh {
        assert_eq!(loaded.meshes.len(), 1, "{:?}", loaded.warnings);
        &loaded.meshes[0]
    }

    #[test]
    fn seams_split_positions_with_several_texture_coordinates() {
        // A quad of two triangles whose shared edge (v1, v3) has different vt on each side.
        let p = write(
            "seam.obj",
            b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 0.5 0\nvt 0.5 1\nvt 0.5 0\nvt 1 1\nvt 1 0\n\
              f 1/1 2/2 3/3\nf 1/4 3/5 4/6\n",
        );
        let loaded = load(&p).unwrap();
        let m = &one(&loaded).mesh;
        assert_eq!((m.positions.len(), m.triangle_count()), (6, 2));
        let uvs = m.uvs.as_ref().unwrap();
        // Every corner keeps its own (position, vt) pair.
        let corners: Vec<(Vec3, Vec2)> = m
            .faces
            .iter()
            .flatten()
            .map(|&i| (m.positions[i as usize], uvs[i as usize]))
            .collect();
        assert_eq!(corners[0], (Vec3::ZERO, Vec2::new(0.0, 0.0)));
        assert_eq!(corners[3], (Vec3::ZERO, Vec2::new(0.5, 0.0)));
        assert_eq!(corners[4], (Vec3::new(1.0, 1.0, 0.0), Vec2::new(1.0, 1.0)));
        assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    }

    #[test]
    fn partial_texture_coordinates_warn_and_leave_uvs_out() {
        let p = write(
            "partial_vt.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nf 1 2 3\nf 2/1 4/1 3/1\n",
        );
        let loaded = load(&p).unwrap();
        assert!(one(&loaded).mesh.uvs.is_none());
        assert!(
            loaded
                .warnings
                .iter()
                .any(|w| w.contains("texture coordinates for only some")),
            "{:?}",
            loaded.warnings
        );
    }

    #[test]
    fn vertex_colours_are_decoded_from_srgb_and_clamped() {
        let p = write(
            "colours.obj",
            b"v 0 0 0 1 0.5 0\nv 1 0 0 0.04045 0 1.5\nv 0 1 0 -1 0 0\nf 1 2 3\n",
        );
        let loaded = load(&p).unwrap();
        let c = one(&loaded).mesh.colors.as_ref().unwrap();
        assert_eq!(c[0].x, 1.0);
        assert!((c[0].y - 0.214_041_14).abs() < 1e-6, "{}", c[0].y);
        assert!((c[1].x - 0.04045 / 12.92).abs() < 1e-9);
        assert_eq!((c[1].z, c[2].x), (1.0, 0.0));
        let clamp: Vec<_> = loaded
            .warnings
            .iter()
            .filter(|w| w.contains("outside [0, 1]"))
            .collect();
        assert_eq!(clamp.len(), 1, "{:?}", loaded.warnings);
        assert!(clamp[0].contains("colours.obj") && clamp[0].contains("2 vertex colour values"));
    }

    #[test]
    fn colours_on_some_vertices_only_are_dropped_with_a_warning() {
        for (name, text) in [
            (
                "some_colours_a.obj",
                &b"v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"[..],
            ),
            (
                "some_colours_b.obj",
                &b"v 0 0 0\nv 1 0 0\nv 0 1 0 1 0 0\nv 1 1 0 1 0 0\nf 1 2 3\n"[..],
            ),
        ] {
            let loaded = load(&write(name, text)).unwrap();
            assert!(one(&loaded).mesh.colors.is_none(), "{name}");
            assert!(
                loaded
                    .warnings
                    .iter()
                    .any(|w| w.contains("vertex colours on only")),
                "{name}: {:?}",
                loaded.warnings
            );
        }
    }

    #[test]
    fn faces_with_non_finite_vertices_are_skipped_and_counted() {
        let p = write(
            "nan.obj",
            b"o good\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv nan nan nan\nv 1 1 inf\nf 1 2 3\nf 1 2 4\nf 2 3 5\n\
              o lost\nf 4 5 4\n",
        );
        let loaded = load(&p).unwrap();
        let m = one(&loaded);
        assert_eq!(
            (
                m.name.as_str(),
                m.mesh.triangle_count(),
                m.mesh.positions.len()
            ),
            ("good", 1, 3)
        );
        let w = &loaded.warnings;
        assert!(
            w.iter().any(|w| w.contains("nan.obj")
                && w.contains("\"good\"")
                && w.contains("skipped 2 of 3 faces")),
            "{w:?}"
        );
        assert!(
            w.iter()
                .any(|w| w.contains("\"lost\"") && w.contains("object dropped")),
            "{w:?}"
        );
        let p = write("all_nan.obj", b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
        let e = load(&p).unwrap_err().to_string();
        assert!(e.contains("all_nan.obj") && e.contains("non-finite"), "{e}");
    }

    #[test]
    fn errors_name_the_file_and_the_line() {
        for (name, text, line) in [
            (
                "bad_v.obj",
                &b"v 0 0 0\nv 1 0 0\n\nv 0 one 0\nf 1 2 3\n"[..],
                "line 4: v 0 one 0",
            ),
            (
                "bad_f.obj",
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 7\n",
                "line 5: f 1 2 7",
            ),
            (
                "bad_ref.obj",
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3/x\n",
                "line 4: f 1 2 3/x",
            ),
            ("bad_vn.obj", b"vn 0 0\nv 0 0 0\n", "line 1: vn 0 0"),
        ] {
            let e = load(&write(name, text)).unwrap_err();
            let s = e.to_string();
            assert!(
                matches!(e, Error::Parse { .. }) && s.contains(name) && s.contains(line),
                "{s}"
            );
        }
    }

    #[test]
    fn spellings_tobj_refuses_are_repaired() {
        // A byte order mark, classic-Mac line ends and `vt u` (v defaults to 0).
        let p = write(
            "repair.obj",
            b"\xef\xbb\xbfv 0 0 0\rv 1 0 0\rv 0 1 0\rvt 0.5\rf 1/1 2/1 3/1\r",
        );
        let loaded = load(&p).unwrap();
        assert_eq!(
            one(&loaded).mesh.uvs.as_ref().unwrap()[0],
            Vec2::new(0.5, 0.0)
        );
    }

    #[test]
    fn mtl_maps_options_and_clamps() {
        let dir = write("sub/x", b"").parent().unwrap().to_path_buf();
        std::fs::write(
            dir.join("maps.mtl"),
            "newmtl panda\nNs -1.960784\nKd 0.8 0.6 0.4\nKa 0.5\nmap_Kd -s 2 2 -o 0.5 0 tex/wood grain.png\n\
             map_Ka -bm 1 a.png\nmap_Ke e.png\nmap_Ns -clamp on rough.png\nmap_Ks s.png\nKd 0.5 0.5\n\
             newmtl other\nKd 1 1 1\nmap_Kd -bm 2 -blendu off wood.png\n",
        )
        .unwrap();
        let p = dir.join("maps.obj");
        std::fs::write(
            &p,
            "mtllib maps.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nusemtl panda\nf 1/1 2/1 3/1\nusemtl other\nf 3/1 2/1 1/1\n",
        )
        .unwrap();
        let loaded = load(&p).unwrap();
        assert_eq!(loaded.meshes.len(), 2);
        let m = &loaded.meshes[0];
        assert_eq!(m.material_name.as_deref(), Some("panda"));
        let mat = m.material.unwrap();
        // `Kd 0.5 0.5` (two values) is dropped; `Ka 0.5` means 0.5 0.5 0.5.
        assert_eq!(
            (mat.shininess, mat.diffuse.x, mat.ambient.z),
            (0.0, 0.8, 0.5)
        );
        let kd = m.maps.diffuse.as_ref().unwrap();
        assert_eq!(kd.path, dir.join("tex/wood grain.png"));
        assert_eq!(
            (kd.scale, kd.uv_scale, kd.uv_offset, kd.clamp),
            ([0.8, 0.6, 0.4], [2.0, 2.0], [0.5, 0.0], false)
        );
        assert_eq!(m.maps.ambient.as_ref().unwrap().scale, [0.5; 3]);
        assert_eq!(m.maps.emissive.as_ref().unwrap().scale, [1.0; 3]);
        let ns = m.maps.shininess.as_ref().unwrap();
        assert_eq!((ns.scale, ns.clamp), ([0.0; 3], true));
        assert_eq!(m.maps.specular.as_ref().unwrap().path, dir.join("s.png"));
        let w = &loaded.warnings;
        let ns_warnings: Vec<_> = w.iter().filter(|w| w.contains("Ns")).collect();
        assert_eq!(ns_warnings.len(), 1, "{w:?}");
        assert!(
            ns_warnings[0].contains("maps.mtl")
                && ns_warnings[0].contains("\"panda\"")
                && ns_warnings[0].contains("-1.960784")
        );
        assert!(
            w.iter()
                .any(|w| w.contains("line 10") && w.contains("Kd 0.5 0.5")),
            "{w:?}"
        );
        let bm: Vec<_> = w.iter().filter(|w| w.contains("-bm")).collect();
        assert_eq!(bm.len(), 1, "{w:?}");
        assert!(
            bm[0].contains("\"panda\" (and 1 other materials)"),
            "{bm:?}"
        );
        assert!(
            w.iter()
                .any(|w| w.contains("-blendu") && w.contains("\"other\"")),
            "{w:?}"
        );
    }

    #[test]
    fn several_mtl_files_on_one_line() {
        let dir = write("two/x", b"").parent().unwrap().to_path_buf();
        std::fs::write(dir.join("a.mtl"), "newmtl a\nKd 1 0 0\n").unwrap();
        std::fs::write(dir.join("b.mtl"), "newmtl b\nKd 0 1 0\nmap_Kd b.png\n").unwrap();
        let p = dir.join("two.obj");
        std::fs::write(
            &p,
            "mtllib a.mtl b.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl b\nf 1 2 3\n",
        )
        .unwrap();
        let loaded = load(&p).unwrap();
        let m = one(&loaded);
        assert_eq!(m.material.unwrap().diffuse.y, 1.0);
        assert_eq!(m.maps.diffuse.as_ref().unwrap().path, dir.join("b.png"));
    }

    #[test]
    fn the_shared_spot_splits_its_seams() {
        let p =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes/spot_triangulated.obj");
        if !p.exists() {
            return;
        }
        let loaded = load(&p).unwrap();
        let m = &one(&loaded).mesh;
        // 2,930 positions and 3,225 vt; every (v, vt) pair used by a face is one vertex.
        assert_eq!(
            (m.positions.len(), m.uvs.as_ref().map(Vec::len)),
            (3225, Some(3225))
        );
    }
}
