//! Streaming reader for Xsens MVNX 4 XML: segments, joints, normal frames, foot contacts.
//!
//! The file is read event by event with quick-xml; only the elements Ringside uses are
//! kept (segment points, joint connectors, per-frame `orientation`, `position` and
//! `footContacts`), so memory grows with the motion kept, not with the file. Special frames
//! (`identity`, `tpose`, `tpose-isb`) are skipped. The result is converted from Xsens'
//! Z-up axes (X forward, Y left) to Ringside's Y-up axes with the character facing +Z:
//! `(x, y, z)_ringside = (y, z, x)_mvnx`.

use std::collections::HashMap;
use std::io::BufRead;

use glam::{Mat3, Quat, Vec3};
use quick_xml::Reader;
use quick_xml::events::{BytesStart, Event};

use crate::io::bvh_read::parse_number;
use crate::io::error::MvnxError;
use crate::rig::clip::Clip;
use crate::rig::skeleton::{Channel, Joint, Skeleton};

/// Deepest element nesting accepted (real MVNX files nest about 6 levels).
const MAX_DEPTH: usize = 64;

/// Xsens' own per-frame foot contact estimate, as stored in the file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct XsensContacts {
    /// Names of the contact points from `<footContactDefinition>`
    /// (usually `LeftFoot_Heel, LeftFoot_Toe, RightFoot_Heel, RightFoot_Toe`).
    pub labels: Vec<String>,
    /// One flag per label per frame, frame-major.
    pub flags: Vec<bool>,
}

impl XsensContacts {
    /// Number of frames stored.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        if self.labels.is_empty() {
            0
        } else {
            self.flags.len() / self.labels.len()
        }
    }
}

/// An MVNX file converted to a clip in metres, Y up.
#[derive(Clone, Debug)]
pub struct MvnxFile {
    /// Segments as joints (segment origins), Pelvis first.
    pub clip: Clip,
    /// The `frameRate` attribute.
    pub frame_rate: f64,
    /// Xsens' foot contacts, when the file has them.
    pub contacts: Option<XsensContacts>,
    /// Recoverable problems.
    pub warnings: Vec<String>,
}

#[derive(Default)]
struct Segment {
    label: String,
    points: Vec<(String, Vec3)>,
}

#[derive(Default)]
struct Parsed {
    frame_rate: Option<f64>,
    segments: Vec<Segment>,
    joints: Vec<(String, String)>,
    contact_labels: Vec<(usize, String)>,
    orientations: Vec<f32>,
    positions: Vec<f32>,
    contacts: Vec<bool>,
    frames: usize,
    frames_without_contacts: usize,
    /// The document ended with elements still open (the file was cut).
    cut: bool,
}

/// Which text we are collecting.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Collect {
    None,
    PosB,
    Connector1,
    Connector2,
    Orientation,
    Position,
    FootContacts,
}

fn attr(e: &BytesStart<'_>, key: &str) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.as_ref() == key)
        .map(|a| a.value.into_owned())
}

fn numbers(text: &[u8], out: &mut Vec<f32>) -> Result<(), String> {
    for token in text
        .split(u8::is_ascii_whitespace)
        .filter(|t| !t.is_empty())
    {
        match parse_number(token) {
            Some(v) if v.is_finite() => out.push(v as f32),
            _ => {
                return Err(format!(
                    "has a value that is not a finite number: `{}`",
                    String::from_utf8_lossy(&token[..token.len().min(40)])
                ));
            }
        }
    }
    Ok(())
}

/// The reader's state between events: the text being collected and what it belongs to
/// (the frame, the segment point, the joint).
struct Reading {
    p: Parsed,
    collect: Collect,
    text: Vec<u8>,
    in_normal_frame: bool,
    frame_index: usize,
    /// Whether the frame had its orientation, position and footContacts.
    frame_has: [bool; 3],
    current_point: Option<String>,
    current_joint: (String, String),
    scratch: Vec<f32>,
}

impl Reading {
    fn new() -> Self {
        Self {
            p: Parsed::default(),
            collect: Collect::None,
            text: Vec::new(),
            in_normal_frame: false,
            frame_index: 0,
            frame_has: [false; 3],
            current_point: None,
            current_joint: (String::new(), String::new()),
            scratch: Vec::new(),
        }
    }

    /// An opening tag: what to collect inside it.
    fn start(&mut self, e: &BytesStart<'_>) -> Result<(), MvnxError> {
        self.text.clear();
        self.collect = Collect::None;
        match e.name().as_ref() {
            "subject" => {
                if let Some(rate) = attr(e, "frameRate") {
                    let v: f64 = rate.trim().parse().map_err(|_| {
                        MvnxError::Invalid(format!(
                            "<subject frameRate=\"{rate}\"> is not a number"
                        ))
                    })?;
                    if !(v.is_finite() && v > 0.0) {
                        return Err(MvnxError::Invalid(format!(
                            "<subject frameRate=\"{rate}\"> must be positive"
                        )));
                    }
                    self.p.frame_rate = Some(v);
                }
            }
            "segment" => self.p.segments.push(Segment {
                label: attr(e, "label").unwrap_or_default(),
                points: Vec::new(),
            }),
            "point" => self.current_point = attr(e, "label"),
            "pos_b" => self.collect = Collect::PosB,
            "joint" => self.current_joint = (String::new(), String::new()),
            "connector1" => self.collect = Collect::Connector1,
            "connector2" => self.collect = Collect::Connector2,
            "frame" => {
                self.in_normal_frame = attr(e, "type").as_deref() == Some("normal");
                self.frame_index = attr(e, "index")
                    .and_then(|s| s.trim().parse().ok())
                    .unwrap_or(self.p.frames);
                self.frame_has = [false; 3];
            }
            "orientation" if self.in_normal_frame => self.collect = Collect::Orientation,
            "position" if self.in_normal_frame => self.collect = Collect::Position,
            "footContacts" if self.in_normal_frame => self.collect = Collect::FootContacts,
            _ => {}
        }
        Ok(())
    }

    /// A closing tag: the collected text goes where it belongs.
    fn end(&mut self, name: &str) -> Result<(), MvnxError> {
        let done = self.collect;
        self.collect = Collect::None;
        let frame = self.frame_index;
        let p = &mut self.p;
        match (name, done) {
            ("pos_b", Collect::PosB) => {
                self.scratch.clear();
                numbers(&self.text, &mut self.scratch)
                    .map_err(|m| MvnxError::Invalid(format!("<pos_b> of a segment point {m}")))?;
                if let ([x, y, z], Some(seg), Some(label)) = (
                    self.scratch.as_slice(),
                    p.segments.last_mut(),
                    self.current_point.take(),
                ) {
                    seg.points.push((label, Vec3::new(*x, *y, *z)));
                }
            }
            ("connector1", Collect::Connector1) => {
                String::from_utf8_lossy(&self.text)
                    .trim()
                    .clone_into(&mut self.current_joint.0);
            }
            ("connector2", Collect::Connector2) => {
                String::from_utf8_lossy(&self.text)
                    .trim()
                    .clone_into(&mut self.current_joint.1);
            }
            ("joint", _)
                if !self.current_joint.0.is_empty() && !self.current_joint.1.is_empty() =>
            {
                p.joints.push(std::mem::take(&mut self.current_joint));
            }
            ("orientation", Collect::Orientation) => {
                let expect = p.segments.len() * 4;
                frame_values(
                    &self.text,
                    &mut p.orientations,
                    expect,
                    frame,
                    "orientation",
                )?;
                self.frame_has[0] = true;
            }
            ("position", Collect::Position) => {
                let expect = p.segments.len() * 3;
                frame_values(&self.text, &mut p.positions, expect, frame, "position")?;
                self.frame_has[1] = true;
            }
            ("footContacts", Collect::FootContacts) => {
                self.scratch.clear();
                numbers(&self.text, &mut self.scratch).map_err(|message| MvnxError::BadFrame {
                    frame,
                    element: "footContacts",
                    message,
                })?;
                if let Some(v) = self.scratch.iter().find(|v| **v != 0.0 && **v != 1.0) {
                    return Err(MvnxError::BadFrame {
                        frame,
                        element: "footContacts",
                        message: format!("has {v}, expected 0 or 1 for each contact"),
                    });
                }
                p.contacts.extend(self.scratch.iter().map(|v| *v > 0.5));
                self.frame_has[2] = true;
            }
            ("frame", _) if self.in_normal_frame => {
                if !self.frame_has[0] || !self.frame_has[1] {
                    let element = if self.frame_has[0] {
                        "position"
                    } else {
                        "orientation"
                    };
                    return Err(MvnxError::BadFrame {
                        frame,
                        element,
                        message: "is missing".to_owned(),
                    });
                }
                if !self.frame_has[2] {
                    p.frames_without_contacts += 1;
                }
                p.frames += 1;
                self.in_normal_frame = false;
            }
            _ => {}
        }
        Ok(())
    }
}

/// Reads an MVNX document from any buffered reader.
pub fn read_mvnx<R: BufRead>(source: R) -> Result<MvnxFile, MvnxError> {
    let mut reader = Reader::from_reader(source);
    let mut buf = Vec::new();
    let mut depth = 0usize;
    let mut r = Reading::new();
    loop {
        let event = reader
            .read_event_into(&mut buf)
            .map_err(|e| MvnxError::Xml {
                position: reader.buffer_position(),
                message: e.to_string(),
            })?;
        match event {
            Event::Start(e) => {
                depth += 1;
                if depth > MAX_DEPTH {
                    return Err(MvnxError::TooDeep {
                        position: reader.buffer_position(),
                        limit: MAX_DEPTH,
                    });
                }
                r.start(&e)?;
            }
            Event::Empty(e) if e.name().as_ref() == "contactDefinition" => {
                let index = attr(&e, "index").and_then(|s| s.trim().parse().ok());
                if let (Some(i), Some(label)) = (index, attr(&e, "label")) {
                    r.p.contact_labels.push((i, label));
                }
            }
            Event::Text(t) if r.collect != Collect::None => {
                r.text.extend_from_slice(t.as_bytes());
            }
            Event::End(e) => {
                depth = depth.saturating_sub(1);
                r.end(e.name().as_ref())?;
            }
            Event::Eof => {
                r.p.cut = depth > 0;
                break;
            }
            _ => {}
        }
        buf.clear();
    }
    build(r.p)
}

/// One frame's values of `element` appended to `out`: finite numbers, `expected` of them.
fn frame_values(
    text: &[u8],
    out: &mut Vec<f32>,
    expected: usize,
    frame: usize,
    element: &'static str,
) -> Result<(), MvnxError> {
    let before = out.len();
    numbers(text, out).map_err(|message| MvnxError::BadFrame {
        frame,
        element,
        message,
    })?;
    check_len(out.len() - before, expected, frame, element)
}

fn check_len(
    found: usize,
    expected: usize,
    frame: usize,
    element: &'static str,
) -> Result<(), MvnxError> {
    if found == expected {
        Ok(())
    } else {
        Err(MvnxError::BadFrame {
            frame,
            element,
            message: format!("has {found} values, expected {expected} (one set per segment)"),
        })
    }
}

/// Maps an Xsens Z-up vector to Ringside's Y-up axes.
fn to_y_up(v: Vec3) -> Vec3 {
    Vec3::new(v.y, v.z, v.x)
}

/// The segment tree: each segment's parent and its offset (the child's connector in the
/// parent's rest-aligned frame), the one root, and the segments parents first (breadth
/// first from the root).
struct Tree {
    parent: Vec<Option<usize>>,
    offset: Vec<Vec3>,
    root: usize,
    order: Vec<usize>,
}

impl Tree {
    /// The tree the `<joint>` connectors make: one parent per segment, one root, no cycle.
    fn of(p: &Parsed) -> Result<Self, MvnxError> {
        let nseg = p.segments.len();
        let index: HashMap<&str, usize> = p
            .segments
            .iter()
            .enumerate()
            .map(|(i, s)| (s.label.as_str(), i))
            .collect();
        let point = |seg: usize, label: &str| {
            p.segments[seg]
                .points
                .iter()
                .find(|(l, _)| l == label)
                .map(|(_, v)| *v)
        };
        let split = |c: &str| -> Result<(usize, String), MvnxError> {
            let (seg, pt) = c.split_once('/').ok_or_else(|| {
                MvnxError::Invalid(format!("joint connector `{c}` is not `Segment/point`"))
            })?;
            let s = *index.get(seg).ok_or_else(|| {
                MvnxError::Invalid(format!("joint connector `{c}` names an unknown segment"))
            })?;
            Ok((s, pt.to_owned()))
        };
        let mut parent: Vec<Option<usize>> = vec![None; nseg];
        let mut offset = vec![Vec3::ZERO; nseg];
        for (c1, c2) in &p.joints {
            let (ps, pp) = split(c1)?;
            let (cs, cp) = split(c2)?;
            if parent[cs].is_some() || cs == ps {
                return Err(MvnxError::Invalid(format!(
                    "segment `{}` is connected to more than one parent",
                    p.segments[cs].label
                )));
            }
            let at_parent = point(ps, &pp).ok_or_else(|| {
                MvnxError::Invalid(format!(
                    "segment `{}` has no point `{pp}`",
                    p.segments[ps].label
                ))
            })?;
            let at_child = point(cs, &cp).unwrap_or(Vec3::ZERO);
            parent[cs] = Some(ps);
            offset[cs] = at_parent - at_child;
        }
        let roots: Vec<usize> = (0..nseg).filter(|&s| parent[s].is_none()).collect();
        if roots.len() != 1 {
            return Err(MvnxError::Invalid(format!(
                "expected one root segment, found {} ({})",
                roots.len(),
                roots
                    .iter()
                    .map(|&s| p.segments[s].label.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        let mut order = vec![roots[0]];
        let mut k = 0;
        while k < order.len() {
            let s = order[k];
            order.extend((0..nseg).filter(|&c| parent[c] == Some(s)));
            k += 1;
        }
        if order.len() != nseg {
            return Err(MvnxError::Invalid(
                "the segment hierarchy has a cycle".to_owned(),
            ));
        }
        Ok(Self {
            parent,
            offset,
            root: roots[0],
            order,
        })
    }

    /// The segments as joints, in `order`, in Ringside's axes.
    fn joints(&self, p: &Parsed) -> Vec<Joint> {
        let nseg = p.segments.len();
        let mut new_index = vec![0usize; nseg];
        for (i, &s) in self.order.iter().enumerate() {
            new_index[s] = i;
        }
        let has_child: Vec<bool> = (0..nseg).map(|s| self.parent.contains(&Some(s))).collect();
        self.order
            .iter()
            .map(|&s| {
                // Leaf segments get an end site at their farthest point (top of head, toe tip).
                let end_site = (!has_child[s])
                    .then(|| {
                        p.segments[s]
                            .points
                            .iter()
                            .map(|(_, v)| *v)
                            .max_by(|a, b| a.length().total_cmp(&b.length()))
                    })
                    .flatten()
                    .map(to_y_up);
                Joint {
                    name: p.segments[s].label.clone(),
                    parent: self.parent[s].map(|q| new_index[q]),
                    offset: to_y_up(self.offset[s]),
                    channels: Channel::xsens_layout(self.parent[s].is_none()),
                    end_site,
                }
            })
            .collect()
    }

    /// Each frame's local rotations (in `order`) from the segments' global orientations,
    /// and the root's position, in Ringside's axes.
    fn motion(&self, p: &Parsed) -> (Vec<Quat>, Vec<Vec3>) {
        let nseg = p.segments.len();
        let axes = Mat3::from_cols(Vec3::Z, Vec3::X, Vec3::Y);
        let axes_q = Quat::from_mat3(&axes);
        let axes_inv = axes_q.inverse();
        let mut rotations = Vec::with_capacity(p.frames * nseg);
        let mut root_positions = Vec::with_capacity(p.frames);
        let mut global = vec![Quat::IDENTITY; nseg];
        for f in 0..p.frames {
            let o = &p.orientations[f * nseg * 4..(f + 1) * nseg * 4];
            for s in 0..nseg {
                let q = Quat::from_xyzw(o[s * 4 + 1], o[s * 4 + 2], o[s * 4 + 3], o[s * 4]);
                global[s] = (axes_q * q.normalize() * axes_inv).normalize();
            }
            for &s in &self.order {
                let local = match self.parent[s] {
                    None => global[s],
                    Some(ps) => global[ps].inverse() * global[s],
                };
                rotations.push(local);
            }
            let r = self.root * 3 + f * nseg * 3;
            let pos = &p.positions[r..r + 3];
            root_positions.push(to_y_up(Vec3::new(pos[0], pos[1], pos[2])));
        }
        (rotations, root_positions)
    }
}

/// Xsens' foot contacts, where every frame has them and the labels match their count
/// (else a warning says why they were ignored).
fn contacts_of(p: Parsed, warnings: &mut Vec<String>) -> Option<XsensContacts> {
    if p.contacts.is_empty() {
        return None;
    }
    let mut labels: Vec<(usize, String)> = p.contact_labels;
    labels.sort();
    let width = p.contacts.len() / p.frames;
    let mut names: Vec<String> = labels.into_iter().map(|(_, l)| l).collect();
    if (!names.is_empty() && names.len() != width)
        || p.frames_without_contacts > 0
        || !p.contacts.len().is_multiple_of(p.frames)
    {
        warnings.push(format!(
            "footContacts are incomplete ({} frames without them, {} labels for {} values per frame); they were ignored",
            p.frames_without_contacts,
            names.len(),
            width
        ));
        return None;
    }
    if names.is_empty() {
        names = (0..width).map(|i| format!("contact{i}")).collect();
    }
    Some(XsensContacts {
        labels: names,
        flags: p.contacts,
    })
}

fn build(p: Parsed) -> Result<MvnxFile, MvnxError> {
    let frame_rate = p.frame_rate.ok_or_else(|| MvnxError::Missing {
        what: "<subject frameRate>".to_owned(),
    })?;
    if p.segments.is_empty() {
        return Err(MvnxError::Missing {
            what: "<segments>".to_owned(),
        });
    }
    if p.frames == 0 {
        return Err(MvnxError::Missing {
            what: "normal <frame> elements".to_owned(),
        });
    }
    let tree = Tree::of(&p)?;
    let joints = tree.joints(&p);
    let (rotations, root_positions) = tree.motion(&p);
    let mut warnings = Vec::new();
    if p.cut {
        // Elements still open at the end: the file was cut (a copy that stopped early).
        warnings.push(format!(
            "the file ends inside an open element (it looks cut short); the {} complete frames before the cut were kept",
            p.frames
        ));
    }
    let contacts = contacts_of(p, &mut warnings);
    let clip = Clip {
        skeleton: Skeleton { joints },
        frame_time_s: 1.0 / frame_rate,
        rotations,
        root_positions,
    };
    Ok(MvnxFile {
        clip,
        frame_rate,
        contacts,
        warnings,
    })
}
