//! An instance: a shared mesh placed in the world by an affine transform, validated once.

use std::sync::Arc;

use glam::{DMat3, DMat4};

use crate::error::{Error, Result};
use crate::scene::mesh::Mesh;

/// One placement of a mesh in the world.
#[derive(Clone, Debug)]
pub struct Instance {
    /// The mesh, shared between instances.
    pub mesh: Arc<Mesh>,
    /// Affine object-to-world transform (column vectors: `p_world = M p_object`).
    pub world_from_object: DMat4,
}

/// Validates a row-major 4x4 matrix: finite, affine (last row `0 0 0 1`) and invertible.
pub fn check_transform(rows: [[f64; 4]; 4]) -> Result<DMat4> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    if !flat.iter().all(|x| x.is_finite()) {
        return Err(Error::value(
            "transform",
            format!("must be finite, got {rows:?}"),
        ));
    }
    if rows[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(Error::value(
            "transform",
            format!(
                "must be affine with last row [0, 0, 0, 1], got {:?}",
                rows[3]
            ),
        ));
    }
    let m = DMat4::from_cols_array_2d(&rows).transpose();
    let linear = DMat3::from_mat4(m);
    // Singular when the determinant is tiny relative to the scale of the matrix.
    let scale = linear.x_axis.length() * linear.y_axis.length() * linear.z_axis.length();
    let det = linear.determinant();
    if scale == 0.0 || det.abs() <= 1e-12 * scale {
        return Err(Error::value(
            "transform",
            format!("must be invertible, its 3x3 part has determinant {det:e}"),
        ));
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transforms_are_validated() {
        let id = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        assert!(check_transform(id).is_ok());
        let mut singular = id;
        singular[2][2] = 0.0;
        assert!(check_transform(singular).is_err());
        let mut projective = id;
        projective[3][0] = 1.0;
        assert!(check_transform(projective).is_err());
        let mut nan = id;
        nan[0][3] = f64::NAN;
        assert!(check_transform(nan).is_err());
    }
}
