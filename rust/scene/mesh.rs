//! Triangle meshes in object space: positions, faces and optional per-vertex normals, texture
//! coordinates and colours.
//!
//! A `Mesh` is validated once when it is made (finite positions, face indices in range) and is
//! immutable afterwards, so it can be shared (`Arc`) by every instance that places it in the world.
//! Supplied normals are kept as given; `scene.rs` normalises them when it flattens instances, and
//! shading falls back to the geometric normal where a supplied one is zero or not finite.

use glam::{Vec2, Vec3};

use crate::error::{Error, Result};

/// An immutable, validated triangle mesh in its own (object) coordinates.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Triangles as indices into `positions`, counter-clockwise not required (lighting is two-sided).
    pub faces: Vec<[u32; 3]>,
    /// Optional per-vertex shading normals, one per position.
    pub normals: Option<Vec<Vec3>>,
    /// Optional per-vertex texture coordinates `(u, v)` (OBJ convention: `v` up), one per
    /// position; a position with several (a UV seam) is split into several vertices.
    pub uvs: Option<Vec<Vec2>>,
    /// Optional per-vertex linear RGB colours, one per position; they multiply `kd`.
    pub colors: Option<Vec<Vec3>>,
}

impl Mesh {
    /// Builds a mesh from flat arrays: `positions` is `3N` floats, `faces` is `3M` indices.
    pub fn new(positions: &[f32], faces: &[i64], normals: Option<&[f32]>) -> Result<Self> {
        if positions.len() % 3 != 0 {
            return Err(Error::value(
                "vertices",
                format!(
                    "must hold 3 floats per vertex, got {} floats",
                    positions.len()
                ),
            ));
        }
        if faces.len() % 3 != 0 {
            return Err(Error::value(
                "faces",
                format!("must hold 3 indices per face, got {} indices", faces.len()),
            ));
        }
        let positions: Vec<Vec3> = positions.chunks_exact(3).map(Vec3::from_slice).collect();
        if let Some(bad) = positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::value(
                "vertices",
                format!(
                    "must be finite, vertex {bad} is {:?}",
                    positions[bad].to_array()
                ),
            ));
        }
        let count = positions.len() as i64;
        let mut tris = Vec::with_capacity(faces.len() / 3);
        for (f, face) in faces.chunks_exact(3).enumerate() {
            if let Some(&i) = face.iter().find(|&&i| i < 0 || i >= count) {
                return Err(Error::value(
                    "faces",
                    format!("face {f} uses vertex {i}, but the mesh has {count} vertices (valid: 0..{count})"),
                ));
            }
            tris.push([face[0] as u32, face[1] as u32, face[2] as u32]);
        }
        let normals = match normals {
            None => None,
            Some(n) if n.len() != 3 * positions.len() => {
                return Err(Error::value(
                    "normals",
                    format!(
                        "must have one normal per vertex ({} x 3), got {} floats",
                        positions.len(),
                        n.len()
                    ),
                ))
            }
            Some(n) => Some(n.chunks_exact(3).map(Vec3::from_slice).collect()),
        };
        Ok(Mesh {
            positions,
            faces: tris,
            normals,
            uvs: None,
            colors: None,
        })
    }

    /// The mesh with per-vertex texture coordinates (`2N` floats) and linear RGB colours (`3N`
    /// floats, each >= 0), both finite; `None` leaves that attribute out.
    pub fn with_attributes(mut self, uvs: Option<&[f32]>, colors: Option<&[f32]>) -> Result<Self> {
        let n = self.positions.len();
        if let Some(uv) = uvs {
            check_rows("uvs", uv, n, 2)?;
            self.uvs = Some(uv.chunks_exact(2).map(Vec2::from_slice).collect());
        }
        if let Some(c) = colors {
            check_rows("colors", c, n, 3)?;
            if let Some(bad) = c.iter().position(|&x| x < 0.0) {
                return Err(Error::value(
                    "colors",
                    format!(
                        "must be >= 0 (linear RGB), vertex {} has {}",
                        bad / 3,
                        c[bad]
                    ),
                ));
            }
            self.colors = Some(c.chunks_exact(3).map(Vec3::from_slice).collect());
        }
        Ok(self)
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.faces.len()
    }
}

/// `values` holds `columns` finite floats for each of the `n` vertices.
fn check_rows(name: &str, values: &[f32], n: usize, columns: usize) -> Result<()> {
    if values.len() != n * columns {
        return Err(Error::value(
            name,
            format!(
                "must have one row per vertex ({n} x {columns}), got {} floats",
                values.len()
            ),
        ));
    }
    if let Some(bad) = values.iter().position(|x| !x.is_finite()) {
        return Err(Error::value(
            name,
            format!(
                "must be finite, vertex {} has {}",
                bad / columns,
                values[bad]
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_a_quad() {
        let v = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0];
        let m = Mesh::new(&v, &[0, 1, 2, 0, 2, 3], None).unwrap();
        assert_eq!(m.triangle_count(), 2);
    }

    #[test]
    fn names_the_bad_index() {
        let v = [0.0; 9];
        let err = Mesh::new(&v, &[0, 1, 40], None).unwrap_err().to_string();
        assert!(err.contains("face 0 uses vertex 40"), "{err}");
        let err = Mesh::new(&v, &[0, -1, 2], None).unwrap_err().to_string();
        assert!(err.contains("vertex -1"), "{err}");
    }

    #[test]
    fn rejects_nan_vertices_and_wrong_normal_count() {
        let mut v = [0.0; 9];
        v[4] = f32::NAN;
        assert!(Mesh::new(&v, &[0, 1, 2], None).is_err());
        let v = [0.0; 9];
        assert!(Mesh::new(&v, &[0, 1, 2], Some(&[0.0; 6])).is_err());
    }

    #[test]
    fn attributes_need_one_finite_row_per_vertex() {
        let v = [0.0; 9];
        let m = || Mesh::new(&v, &[0, 1, 2], None).unwrap();
        let ok = m()
            .with_attributes(Some(&[0.0; 6]), Some(&[0.5; 9]))
            .unwrap();
        assert_eq!(ok.uvs.unwrap().len(), 3);
        let err = m().with_attributes(Some(&[0.0; 4]), None).unwrap_err();
        assert!(err.to_string().contains("uvs"), "{err}");
        let mut uv = [0.0; 6];
        uv[3] = f32::NAN;
        let err = m().with_attributes(Some(&uv), None).unwrap_err();
        assert!(err.to_string().contains("vertex 1"), "{err}");
        let err = m().with_attributes(None, Some(&[-1.0; 9])).unwrap_err();
        assert!(err.to_string().contains("colors"), "{err}");
    }
}
