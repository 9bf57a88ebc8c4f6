//! Where punches land: a box of punch targets per hand in the character-local frame (+x the
//! character's left, y up from the floor, +z forward), the thesis' real-data box by default.
//! The synthesizer aims its punches over it and the evaluation's fixed-volume protocols
//! punch at it, so a narrow dataset cannot make its own evaluation easy.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// An axis-aligned box of targets, character-local metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetBox {
    /// Lowest corner (x, y, z).
    pub lo: [f32; 3],
    /// Highest corner.
    pub hi: [f32; 3],
}

impl TargetBox {
    /// The point at fractions `u` (each in 0..=1) of the box along x, y, z.
    #[must_use]
    pub fn at(&self, u: [f32; 3]) -> Vec3 {
        let (lo, hi) = (Vec3::from(self.lo), Vec3::from(self.hi));
        lo + (hi - lo) * Vec3::from(u)
    }

    /// The box grown by `margin_m` on every side.
    #[must_use]
    pub fn grown(&self, margin_m: f32) -> Self {
        Self {
            lo: self.lo.map(|v| v - margin_m),
            hi: self.hi.map(|v| v + margin_m),
        }
    }

    /// Its size along x, y, z, metres.
    #[must_use]
    pub fn size(&self) -> Vec3 {
        Vec3::from(self.hi) - Vec3::from(self.lo)
    }

    /// The box of a set of points (`None` when empty).
    #[must_use]
    pub fn of_points(points: impl IntoIterator<Item = Vec3>) -> Option<Self> {
        points
            .into_iter()
            .fold(None, |b: Option<(Vec3, Vec3)>, p| {
                Some(b.map_or((p, p), |(lo, hi)| (lo.min(p), hi.max(p))))
            })
            .map(|(lo, hi)| Self {
                lo: lo.to_array(),
                hi: hi.to_array(),
            })
    }
}

/// One target box per hand.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetVolume {
    /// The left hand's box.
    pub left: TargetBox,
    /// The right hand's box.
    pub right: TargetBox,
}

/// The standing height the thesis' box is taken for, metres (its boxer's height is not
/// published; Ringside's default boxer).
pub const THESIS_HEIGHT_M: f32 = 1.78;

impl TargetVolume {
    /// The box of the thesis' real Xsens targets per hand (its
    /// `uniform_punch_targets_{left,right}.json`): left x -0.006..0.562,
    /// y 1.154..1.673, z 0.331..0.685; right x -0.370..0.080, y 1.152..1.613, z 0.496..0.736.
    pub const THESIS: Self = Self {
        left: TargetBox {
            lo: [-0.006, 1.154, 0.331],
            hi: [0.562, 1.673, 0.685],
        },
        right: TargetBox {
            lo: [-0.370, 1.152, 0.496],
            hi: [0.080, 1.613, 0.736],
        },
    };

    /// The thesis' box for a boxer of `height_m` (every coordinate scaled by
    /// `height_m / THESIS_HEIGHT_M`).
    #[must_use]
    pub fn thesis_for_height(height_m: f32) -> Self {
        let s = height_m / THESIS_HEIGHT_M;
        let scale = |b: TargetBox| TargetBox {
            lo: b.lo.map(|v| v * s),
            hi: b.hi.map(|v| v * s),
        };
        Self {
            left: scale(Self::THESIS.left),
            right: scale(Self::THESIS.right),
        }
    }

    /// The box of hand `hand` (0 left, 1 right).
    #[must_use]
    pub fn hand(&self, hand: usize) -> &TargetBox {
        if hand == 0 { &self.left } else { &self.right }
    }

    /// `n x n x n` targets per hand (hand, point), ends included (`n = 1`: the centre).
    #[must_use]
    pub fn grid(&self, n: usize) -> Vec<(usize, Vec3)> {
        let n = n.max(1);
        let u = |i: usize| {
            if n == 1 {
                0.5
            } else {
                i as f32 / (n - 1) as f32
            }
        };
        let mut out = Vec::with_capacity(2 * n * n * n);
        for hand in 0..2 {
            for i in 0..n {
                for j in 0..n {
                    for k in 0..n {
                        out.push((hand, self.hand(hand).at([u(i), u(j), u(k)])));
                    }
                }
            }
        }
        out
    }

    /// `per_hand` targets per hand drawn uniformly in each box from `seed` (the thesis'
    /// `random_pts.py`).
    #[must_use]
    pub fn random(&self, per_hand: usize, seed: u64) -> Vec<(usize, Vec3)> {
        let mut rng = crate::rng::Rng::new(seed);
        let mut out = Vec::with_capacity(2 * per_hand);
        for hand in 0..2 {
            for _ in 0..per_hand {
                let u = [rng.unit(), rng.unit(), rng.unit()];
                out.push((hand, self.hand(hand).at(u)));
            }
        }
        out
    }
}

/// Why a target set could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TargetSetError {
    /// Not JSON of the expected shape.
    #[error("{what}: {message}")]
    Shape {
        /// Which part (`the file`, `left[3]`, ...).
        what: String,
        /// What is wrong.
        message: String,
    },
    /// A list without a hand: the file's name says neither left nor right.
    #[error(
        "a plain list of targets needs its hand: name the file ..._left.json or ..._right.json, or pass left:FILE or right:FILE, or write {{\"left\": [...], \"right\": [...]}}"
    )]
    NoHand,
}

/// Targets farther than this from the character, metres, are refused (a typo in units).
pub const MAX_TARGET_DISTANCE_M: f32 = 3.0;

/// Reads a target set (the thesis' format): a JSON list of `[x, y, z]` character-local
/// targets in metres for hand `hand` (0 left, 1 right; `None`: a list is refused), or an
/// object `{"left": [...], "right": [...]}` (either may be missing). Returns (hand, target)
/// pairs, left first.
pub fn parse_target_set(
    text: &str,
    hand: Option<usize>,
) -> Result<Vec<(usize, Vec3)>, TargetSetError> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| TargetSetError::Shape {
            what: "the file".to_owned(),
            message: format!("not JSON: {e}"),
        })?;
    let list = |name: &str, v: &serde_json::Value, hand: usize| {
        let items = v.as_array().ok_or_else(|| TargetSetError::Shape {
            what: name.to_owned(),
            message: "expected a list of [x, y, z]".to_owned(),
        })?;
        items
            .iter()
            .enumerate()
            .map(|(i, item)| {
                let bad = |message: String| TargetSetError::Shape {
                    what: format!("{name}[{i}]"),
                    message,
                };
                let xyz: Vec<f64> = item
                    .as_array()
                    .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect())
                    .unwrap_or_default();
                if xyz.len() != 3 || item.as_array().is_some_and(|a| a.len() != 3) {
                    return Err(bad(format!("expected [x, y, z] in metres, got {item}")));
                }
                let p = Vec3::new(xyz[0] as f32, xyz[1] as f32, xyz[2] as f32);
                if !p.is_finite() || p.length() > MAX_TARGET_DISTANCE_M {
                    return Err(bad(format!(
                        "{item} is not within {MAX_TARGET_DISTANCE_M} m of the character (metres, character-local)"
                    )));
                }
                Ok((hand, p))
            })
            .collect::<Result<Vec<_>, _>>()
    };
    match &value {
        serde_json::Value::Array(_) => {
            list("the list", &value, hand.ok_or(TargetSetError::NoHand)?)
        }
        serde_json::Value::Object(map) => {
            if let Some(k) = map.keys().find(|k| *k != "left" && *k != "right") {
                return Err(TargetSetError::Shape {
                    what: format!("key `{k}`"),
                    message: "expected only `left` and `right`".to_owned(),
                });
            }
            let mut out = Vec::new();
            for (h, name) in ["left", "right"].iter().enumerate() {
                if let Some(v) = map.get(*name) {
                    out.extend(list(name, v, h)?);
                }
            }
            Ok(out)
        }
        _ => Err(TargetSetError::Shape {
            what: "the file".to_owned(),
            message: "expected a list of [x, y, z] or an object with `left` and `right`".to_owned(),
        }),
    }
}

/// The hand a target file's name gives (`..._left.json` -> 0, `..._right.json` -> 1).
#[must_use]
pub fn hand_from_name(name: &str) -> Option<usize> {
    let n = name.to_ascii_lowercase();
    match (n.contains("left"), n.contains("right")) {
        (true, false) => Some(0),
        (false, true) => Some(1),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::{TargetSetError, TargetVolume, hand_from_name, parse_target_set};

    #[test]
    fn target_sets_read_the_thesis_format_and_name_what_is_wrong() {
        let left = parse_target_set("[[0.1, 1.4, 0.5], [-0.006, 1.154, 0.331]]", Some(0)).unwrap();
        assert_eq!(
            left,
            vec![
                (0, Vec3::new(0.1, 1.4, 0.5)),
                (0, Vec3::new(-0.006, 1.154, 0.331))
            ]
        );
        let both = parse_target_set(
            r#"{"right": [[0, 1.5, 0.6]], "left": [[0.2, 1.3, 0.4]]}"#,
            None,
        )
        .unwrap();
        assert_eq!(
            both,
            vec![(0, Vec3::new(0.2, 1.3, 0.4)), (1, Vec3::new(0.0, 1.5, 0.6))]
        );
        assert!(matches!(
            parse_target_set("[[0, 1, 0]]", None),
            Err(TargetSetError::NoHand)
        ));
        let e = parse_target_set(r#"{"left": [[0, 1, 0], [0, 1]]}"#, None).unwrap_err();
        assert!(
            e.to_string().starts_with("left[1]: expected [x, y, z]"),
            "{e}"
        );
        let e = parse_target_set("[[0, 140, 50]]", Some(1)).unwrap_err();
        assert!(e.to_string().starts_with("the list[0]:"), "{e}");
        let e = parse_target_set(r#"{"lft": []}"#, None).unwrap_err();
        assert!(e.to_string().contains("`lft`"), "{e}");
        assert!(parse_target_set("[[0, 1", Some(0)).is_err());
        assert_eq!(hand_from_name("uniform_punch_targets_left.json"), Some(0));
        assert_eq!(hand_from_name("Right.json"), Some(1));
        assert_eq!(hand_from_name("targets.json"), None);
    }

    #[test]
    fn the_thesis_grid_has_its_128_targets_on_the_published_bounds() {
        let grid = TargetVolume::THESIS.grid(4);
        assert_eq!(grid.len(), 128);
        // Corners and the first step along z (a third of 0.685 - 0.331 = 0.118).
        assert!((grid[0].1 - Vec3::new(-0.006, 1.154, 0.331)).length() < 1e-6);
        assert!((grid[63].1 - Vec3::new(0.562, 1.673, 0.685)).length() < 1e-6);
        assert!((grid[1].1 - Vec3::new(-0.006, 1.154, 0.449)).length() < 1e-6);
        assert!((grid[64].1 - Vec3::new(-0.370, 1.152, 0.496)).length() < 1e-6);
        assert!((grid[127].1 - Vec3::new(0.080, 1.613, 0.736)).length() < 1e-6);
        assert_eq!(grid.iter().filter(|t| t.0 == 0).count(), 64);
    }

    #[test]
    fn random_targets_stay_in_their_box_and_repeat_with_the_seed() {
        let v = TargetVolume::THESIS;
        let a = v.random(200, 7);
        assert_eq!(a, v.random(200, 7));
        assert_ne!(a, v.random(200, 8));
        for (hand, p) in &a {
            let b = v.hand(*hand);
            for i in 0..3 {
                assert!(
                    p[i] >= b.lo[i] && p[i] <= b.hi[i],
                    "{p} outside hand {hand}'s box"
                );
            }
        }
        // 200 uniform draws span most of each side (the chance of missing the outer 10 % of
        // a side on one end is 0.9^200).
        let xs: Vec<f32> = a.iter().filter(|t| t.0 == 0).map(|t| t.1.x).collect();
        let (lo, hi) = xs
            .iter()
            .fold((f32::MAX, f32::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(lo < -0.006 + 0.057 && hi > 0.562 - 0.057);
    }

    #[test]
    fn the_box_scales_with_the_boxers_height() {
        let v = TargetVolume::thesis_for_height(1.78 * 1.1);
        assert!((v.left.hi[1] - 1.673 * 1.1).abs() < 1e-5);
        assert!((v.right.lo[0] + 0.370 * 1.1).abs() < 1e-5);
    }
}
