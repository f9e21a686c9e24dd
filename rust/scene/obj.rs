//! OBJ/MTL loading through tobj; file I/O stays here, out of `mesh.rs`.
//!
//! Polygons are fan-triangulated and positions/normals unified to one index per vertex
//! (`single_index`), so each OBJ object becomes one `Mesh`. MTL fields map to the model as
//! `Ka -> ambient`, `Kd -> diffuse`, `Ks -> specular`, `Ke -> emissive`, `Ns -> shininess`; a field
//! the file leaves out takes the `Material::default()` value. Every mesh is validated by
//! `Mesh::new`, and tobj runs under `catch_unwind`: it panics on some malformed lines, and no
//! panic may reach Python.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::Mutex;

use glam::Vec3A;

use crate::error::{Error, Result};
use crate::scene::material::Material;
use crate::scene::mesh::Mesh;

/// One object of an OBJ file.
#[derive(Debug)]
pub struct LoadedMesh {
    /// The object's name (`o` or `g` line), possibly empty.
    pub name: String,
    /// The validated mesh.
    pub mesh: Mesh,
    /// Its material from the MTL file, if it names one that was found.
    pub material: Option<Material>,
}

/// What `load` read, plus warnings worth showing the user (e.g. a missing MTL file).
#[derive(Debug)]
pub struct Loaded {
    /// The meshes, in file order.
    pub meshes: Vec<LoadedMesh>,
    /// Problems that did not stop loading.
    pub warnings: Vec<String>,
}

fn rgb(v: Option<[f32; 3]>, default: Vec3A) -> Vec3A {
    v.map_or(default, Vec3A::from_array)
}

fn material(m: &tobj::Material) -> Material {
    let d = Material::default();
    Material {
        emissive: rgb(m.emissive, d.emissive),
        ambient: rgb(m.ambient, d.ambient),
        diffuse: rgb(m.diffuse, d.diffuse),
        specular: rgb(m.specular, d.specular),
        shininess: m.shininess.unwrap_or(d.shininess),
        model: d.model,
        reflectivity: d.reflectivity,
    }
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

/// Loads every object of an OBJ file with its MTL materials.
pub fn load(path: &Path) -> Result<Loaded> {
    let shown = path.display().to_string();
    // Open the file first so a missing or unreadable one is an I/O error, not a parse error.
    let io_error = |message: String| Error::Io {
        path: shown.clone(),
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| io_error(e.to_string()))?;
    if !meta.is_file() {
        return Err(io_error("not a regular file".into()));
    }
    std::fs::File::open(path).map_err(|e| io_error(e.to_string()))?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, materials) = match quiet_catch_unwind(|| tobj::load_obj(path, &options)) {
        Err(why) => {
            return Err(Error::Parse {
                path: shown,
                message: format!(
                    "malformed OBJ or MTL data (the parser stopped on a bad line: {why})"
                ),
            })
        }
        Ok(Err(e)) => {
            // The file exists (checked above), so a read error is undecodable bytes: a parse error.
            let io = matches!(e, tobj::LoadError::OpenFileFailed);
            let message = format!("could not load OBJ: {e}");
            return Err(if io {
                Error::Io {
                    path: shown,
                    message,
                }
            } else {
                Error::Parse {
                    path: shown,
                    message,
                }
            });
        }
        Ok(Ok(pair)) => pair,
    };
    let mut warnings = Vec::new();
    let materials = materials.unwrap_or_else(|e| {
        warnings.push(format!(
            "{shown}: materials not loaded ({e}); using defaults"
        ));
        Vec::new()
    });
    let mut meshes = Vec::with_capacity(models.len());
    for model in models {
        let m = model.mesh;
        if m.indices.is_empty() {
            continue;
        }
        let faces: Vec<i64> = m.indices.iter().map(|&i| i64::from(i)).collect();
        // Faces with and without `vn` in one object leave tobj's normals shorter than the
        // positions, with no way to tell which vertex has one: shade that object flat.
        let normals = match m.normals.len() {
            0 => None,
            n if n == m.positions.len() => Some(m.normals.as_slice()),
            n => {
                warnings.push(format!(
                    "{shown}: object {:?} gives normals for only some vertices ({} of {}); shading it flat",
                    model.name,
                    n / 3,
                    m.positions.len() / 3
                ));
                None
            }
        };
        let mesh = Mesh::new(&m.positions, &faces, normals).map_err(|e| Error::Parse {
            path: shown.clone(),
            message: format!("object {:?}: {e}", model.name),
        })?;
        let material = m.material_id.and_then(|i| materials.get(i)).map(material);
        meshes.push(LoadedMesh {
            name: model.name,
            mesh,
            material,
        });
    }
    if meshes.is_empty() {
        return Err(Error::Parse {
            path: shown,
            message: "no triangles found (expected 'v' and 'f' lines)".into(),
        });
    }
    Ok(Loaded { meshes, warnings })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn write(name: &str, text: &[u8]) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("phongtrace-obj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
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
        assert_eq!(mat.diffuse, Vec3A::new(0.8, 0.0, 0.0));
        assert_eq!(mat.emissive, Vec3A::new(0.0, 0.0, 1.0));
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
}
