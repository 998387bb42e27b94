//! Observation layout: a fixed-size vector per limb, all quantities local to that limb.
//!
//! | offset | len | quantity | unit, frame |
//! |---|---|---|---|
//! | [`POSITION`] | 3 | centre of mass | m, world |
//! | [`LINEAR_VELOCITY`] | 3 | velocity of the centre of mass | m/s, world |
//! | [`ORIENTATION`] | 4 | quaternion `[x, y, z, w]`, limb to world | — |
//! | [`ANGULAR_VELOCITY`] | 3 | angular velocity | rad/s, world |
//! | [`LINK_TARGET`] | 3 | vector from this limb's parent end to the nearest child end it could link to (free, other assembly, within `limb.link_sensor_range`); zeros if none | m, world |
//! | [`LINK_TARGET_FOUND`] | 1 | 1 if such a child end was found, else 0 | — |
//! | [`PARENT_TOUCH`] | 3 | parent-end touch, one-hot (floor, another limb, nothing) | — |
//! | [`CHILD_TOUCH`] | 3 | child-end touch, one-hot (floor, another limb, nothing) | — |
//! | [`HEIGHT_GRID`] | 81 | ground heights on a 9×9 world-aligned grid centred on the limb's centre projection, rows along +Y, columns along +X, spacing `limb.height_grid_spacing` | m, world Z |
//!
//! With `limb.sensor_frame = "limb"` ([`crate::SensorFrame::Limb`]) the velocity, angular
//! velocity and link-target vectors are in the limb's frame instead, and the orientation slot
//! holds the world's +Z in the limb's frame followed by 0 (same offsets, same size).
//!
//! [`OBS_DIM`] = 104. Non-finite values never appear (the guard rails end the episode first).

/// Offset of the centre of mass.
pub const POSITION: usize = 0;
/// Offset of the linear velocity.
pub const LINEAR_VELOCITY: usize = 3;
/// Offset of the orientation quaternion.
pub const ORIENTATION: usize = 6;
/// Offset of the angular velocity.
pub const ANGULAR_VELOCITY: usize = 10;
/// Offset of the vector to the nearest linkable child end.
pub const LINK_TARGET: usize = 13;
/// Offset of the flag telling whether a linkable child end was found.
pub const LINK_TARGET_FOUND: usize = 16;
/// Offset of the parent-end touch one-hot.
pub const PARENT_TOUCH: usize = 17;
/// Offset of the child-end touch one-hot.
pub const CHILD_TOUCH: usize = 20;
/// Offset of the height grid.
pub const HEIGHT_GRID: usize = 23;
/// Points per side of the height grid.
pub const HEIGHT_GRID_SIDE: usize = 9;
/// Length of one limb's observation.
pub const OBS_DIM: usize = HEIGHT_GRID + HEIGHT_GRID_SIDE * HEIGHT_GRID_SIDE;

/// What an end of a limb touches. Priority when several apply: floor, then limb.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Touch {
    /// The ground (a tile or the pit floor).
    Floor,
    /// Another limb.
    Limb,
    /// Nothing.
    #[default]
    Nothing,
}

impl Touch {
    /// One-hot encoding (floor, limb, nothing).
    pub fn one_hot(self) -> [f32; 3] {
        match self {
            Touch::Floor => [1.0, 0.0, 0.0],
            Touch::Limb => [0.0, 1.0, 0.0],
            Touch::Nothing => [0.0, 0.0, 1.0],
        }
    }
}

/// Names of the 104 observation components, for logs and bindings.
pub fn component_names() -> Vec<String> {
    let mut v: Vec<String> = Vec::with_capacity(OBS_DIM);
    for (name, n) in [
        ("pos", 3),
        ("vel", 3),
        ("quat", 4),
        ("angvel", 3),
        ("link_target", 3),
    ] {
        let axes = ["x", "y", "z", "w"];
        for a in axes.iter().take(n) {
            v.push(format!("{name}.{a}"));
        }
    }
    v.push("link_target_found".into());
    for end in ["parent_touch", "child_touch"] {
        for k in ["floor", "limb", "nothing"] {
            v.push(format!("{end}.{k}"));
        }
    }
    for r in 0..HEIGHT_GRID_SIDE {
        for c in 0..HEIGHT_GRID_SIDE {
            v.push(format!("height[{r}][{c}]"));
        }
    }
    v
}

#[cfg(test)]
mod tests {
    #[test]
    fn names_cover_layout() {
        assert_eq!(super::component_names().len(), super::OBS_DIM);
        assert_eq!(super::OBS_DIM, 104);
    }
}
