//! Triangle meshes in object space: positions, faces and optional per-vertex normals.
//!
//! A `Mesh` is validated once when it is made (finite positions, face indices in range) and is
//! immutable afterwards, so it can be shared (`Arc`) by every instance that places it in the world.
//! Supplied normals are kept as given; `scene.rs` normalises them when it flattens instances, and
//! shading falls back to the geometric normal where a supplied one is zero or not finite.

use glam::Vec3;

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
        })
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.faces.len()
    }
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
}
