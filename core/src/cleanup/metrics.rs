//! The thesis' motion metrics: Foot Skating Error and a plain contact-sliding figure.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::cleanup::contacts::{ContactTrack, effector_tracks};
use crate::rig::clip::Clip;
use crate::rig::roles::RoleTable;

/// Height above which a foot no longer counts as skating, centimetres (`H` of the FSE).
pub const FSE_HEIGHT_CM: f32 = 2.5;

/// Foot skating of a clip.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FootSkating {
    /// `FSE = 1/2 sum_l d_l (2 - 2^(h_l/H))` per frame, averaged over frames, cm: `d_l` the
    /// horizontal displacement of foot `l`'s toe (ankle where there is no toe) since the
    /// previous frame, `h_l` its height above its resting height clamped to `[0, H]`.
    pub fse_cm: f64,
    /// Mean horizontal speed of planted effectors (by the given contact track), m/s.
    pub sliding_m_s: f64,
}

/// Measures foot skating; `contacts` gives the planted frames and resting heights (pass
/// the same track for a clip and its cleaned version so both are judged alike).
#[must_use]
pub fn foot_skating(clip: &Clip, roles: &RoleTable, contacts: &ContactTrack) -> FootSkating {
    let (_, tracks) = effector_tracks(clip, roles);
    foot_skating_on_tracks(&tracks, clip.frame_time_s, contacts)
}

/// [`foot_skating`] from the effector tracks (as [`effector_tracks`] gives them) sampled
/// every `frame_time_s`.
#[must_use]
pub fn foot_skating_on_tracks(
    tracks: &[Vec<Vec3>],
    frame_time_s: f64,
    contacts: &ContactTrack,
) -> FootSkating {
    let frames = tracks
        .first()
        .map_or(0, Vec::len)
        .min(contacts.frame_count());
    // Toe effectors are 1 (left) and 3 (right).
    let mut fse_sum = 0.0_f64;
    for f in 1..frames {
        let mut frame_sum = 0.0_f64;
        for e in [1, 3] {
            let p = tracks[e][f];
            let q = tracks[e][f - 1];
            let d_cm = f64::from(Vec3::new(p.x - q.x, 0.0, p.z - q.z).length()) * 100.0;
            let h_cm = ((p.y - contacts.rest_height_m[e]) * 100.0).clamp(0.0, FSE_HEIGHT_CM);
            frame_sum += d_cm * (2.0 - 2.0_f64.powf(f64::from(h_cm / FSE_HEIGHT_CM)));
        }
        fse_sum += 0.5 * frame_sum;
    }
    let fse_cm = if frames > 1 {
        fse_sum / (frames - 1) as f64
    } else {
        0.0
    };
    let mut speed_sum = 0.0_f64;
    let mut count = 0usize;
    for (e, track) in tracks.iter().enumerate() {
        for f in 1..frames {
            if contacts.planted[e][f] && contacts.planted[e][f - 1] {
                let d = track[f] - track[f - 1];
                speed_sum += f64::from(Vec3::new(d.x, 0.0, d.z).length()) / frame_time_s;
                count += 1;
            }
        }
    }
    FootSkating {
        fse_cm,
        sliding_m_s: if count > 0 {
            speed_sum / count as f64
        } else {
            0.0
        },
    }
}
