//! A strict, fast BVH reader: hierarchy, channels and motion, with line-numbered errors.
//!
//! The header is read line by line; the motion section is scanned as bytes with a
//! fast decimal parser (exact for the fixed-point numbers BVH exporters write, with the
//! standard library's parser as the fallback for anything else, such as `1e-5`).
//! Nothing is allocated in proportion to what the header claims, only to what the file holds.

use glam::Vec3;

use crate::io::error::BvhError;
use crate::rig::clip::Clip;
use crate::rig::skeleton::{Channel, Joint, Skeleton, compose_rotation};

/// A BVH file as written: skeleton in file units and raw channel values (degrees for
/// rotations), before any conversion.
#[derive(Clone, Debug, PartialEq)]
pub struct BvhFile {
    /// The hierarchy with offsets in file units and channels in file order.
    pub skeleton: Skeleton,
    /// `Frame Time:` of the header, seconds.
    pub frame_time_s: f64,
    /// `Frames:` of the header (may disagree with the data; see `warnings`).
    pub declared_frames: usize,
    /// Raw motion values, `frames * skeleton.channel_count()`, frame-major.
    pub motion: Vec<f32>,
    /// Recoverable problems (frame count mismatch, truncated last row).
    pub warnings: Vec<String>,
}

impl BvhFile {
    /// Number of complete frames of motion data.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        let cc = self.skeleton.channel_count();
        self.motion.len().checked_div(cc).unwrap_or(0)
    }

    /// Converts the raw channels to a [`Clip`] (still in file units and axes).
    ///
    /// The root's position channels are added to its offset. A non-root joint with
    /// position channels keeps a fixed bone: values that equal the offset (Xsens writes
    /// 6 channels on every joint this way) are taken as absolute, other values as added to
    /// the offset, both from the first frame. Where such a joint's translation varies over
    /// the take and it is the root's only child (the body's motion on `Hips` under a static
    /// `Root`, as some exporters write it), its motion becomes the root's: every joint keeps
    /// its world position on every frame, and a note says so. Any other joint whose
    /// translation varies gets a warning, because a clip keeps bone lengths fixed.
    #[must_use]
    pub fn to_clip(&self) -> (Clip, Vec<String>) {
        let mut skeleton = self.skeleton.clone();
        let cc = skeleton.channel_count();
        let frames = self.frame_count();
        let n = skeleton.len();
        let mut warnings = Vec::new();
        let mut rotations = Vec::with_capacity(frames * n);
        let mut root_positions = Vec::with_capacity(frames);

        // Column of each joint's first channel.
        let mut first_col = Vec::with_capacity(n);
        let mut col = 0;
        for joint in &skeleton.joints {
            first_col.push(col);
            col += joint.channels.len();
        }

        // The root's only child, whose moving translation can become the root's.
        let root_children: Vec<usize> = (1..n)
            .filter(|&j| skeleton.joints[j].parent == Some(0))
            .collect();
        let only_child = (root_children.len() == 1).then(|| root_children[0]);
        // (joint, its fixed translation, whether its channels are absolute) when the root
        // carries its motion.
        let mut carried: Option<(usize, Vec3, bool)> = None;
        // Fixed translations of non-root joints with position channels.
        for (j, joint) in skeleton.joints.iter_mut().enumerate().skip(1) {
            if !joint.channels.iter().any(|c| !c.is_rotation()) || frames == 0 {
                continue;
            }
            let translation_at = |f: usize| {
                let mut t = Vec3::ZERO;
                for (k, c) in joint.channels.iter().enumerate() {
                    if !c.is_rotation() {
                        t[c.axis_index()] = self.motion[f * cc + first_col[j] + k];
                    }
                }
                t
            };
            let t0 = translation_at(0);
            let absolute = (t0 - joint.offset).length() <= 1e-3 * joint.offset.length().max(1.0);
            let fixed = if absolute { t0 } else { joint.offset + t0 };
            let max_dev = (0..frames)
                .map(|f| (translation_at(f) - t0).length())
                .fold(0.0_f32, f32::max);
            if max_dev > 1e-3 * fixed.length().max(1.0) {
                if only_child == Some(j) {
                    warnings.push(format!(
                        "joint `{}` carries the body's motion (its position channels move by up \
                         to {max_dev:.4} file units under the root `{}`); the clip moves the \
                         root with it",
                        joint.name, self.skeleton.joints[0].name
                    ));
                    carried = Some((j, fixed, absolute));
                } else {
                    warnings.push(format!(
                        "joint `{}` has position channels that move by up to {max_dev:.4} file \
                         units; the clip keeps its first-frame bone length",
                        joint.name
                    ));
                }
            }
            joint.offset = fixed;
        }

        for f in 0..frames {
            let row = &self.motion[f * cc..(f + 1) * cc];
            for (j, joint) in skeleton.joints.iter().enumerate() {
                let values = &row[first_col[j]..first_col[j] + joint.channels.len()];
                let angles = joint
                    .channels
                    .iter()
                    .zip(values)
                    .filter(|(c, _)| c.is_rotation())
                    .map(|(_, v)| v.to_radians());
                rotations.push(compose_rotation(&joint.channels, angles));
                if j == 0 {
                    let mut p = joint.offset;
                    for (c, v) in joint.channels.iter().zip(values) {
                        if !c.is_rotation() {
                            p[c.axis_index()] += *v;
                        }
                    }
                    root_positions.push(p);
                }
            }
            if let Some((c, fixed, absolute)) = carried {
                // The child's translation this frame, less the fixed bone the clip keeps, in
                // the root's frame: added to the root, it puts the child where the file does.
                let joint = &skeleton.joints[c];
                let mut t = if absolute {
                    Vec3::ZERO
                } else {
                    self.skeleton.joints[c].offset
                };
                let values = &row[first_col[c]..first_col[c] + joint.channels.len()];
                for (ch, v) in joint.channels.iter().zip(values) {
                    if !ch.is_rotation() {
                        t[ch.axis_index()] += *v;
                    }
                }
                let root_rotation = rotations[f * n];
                if let Some(p) = root_positions.last_mut() {
                    *p += root_rotation * (t - fixed);
                }
            }
        }
        let clip = Clip {
            skeleton,
            frame_time_s: self.frame_time_s,
            rotations,
            root_positions,
        };
        (clip, warnings)
    }
}

/// Which node an open `{` belongs to.
#[derive(Clone, Copy, Debug)]
enum Node {
    Joint(usize),
    EndSite(usize),
}

/// Splits a byte buffer into lines, remembering 1-based line numbers.
struct Lines<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Lines<'a> {
    fn next_line(&mut self) -> Option<(usize, &'a [u8])> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let rest = &self.bytes[self.pos..];
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        self.pos += (end + 1).min(rest.len());
        self.line += 1;
        let mut line = &rest[..end];
        if let [head @ .., b'\r'] = line {
            line = head;
        }
        Some((self.line, line))
    }

    /// Next line with something on it, as trimmed UTF-8 text.
    fn next_text(&mut self, expected: &'static str) -> Result<(usize, &'a str), BvhError> {
        loop {
            let Some((line, bytes)) = self.next_line() else {
                return Err(BvhError::UnexpectedEof {
                    line: self.line,
                    expected,
                });
            };
            let text = std::str::from_utf8(bytes).map_err(|_| BvhError::NotUtf8 { line })?;
            let text = text.trim();
            if !text.is_empty() {
                return Ok((line, text));
            }
        }
    }
}

fn short(text: &str) -> String {
    const MAX: usize = 60;
    if text.len() <= MAX {
        text.to_owned()
    } else {
        let mut end = MAX;
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        format!("{}...", &text[..end])
    }
}

fn parse_header_number(line: usize, token: &str, what: &'static str) -> Result<f64, BvhError> {
    let v: f64 = token.parse().map_err(|_| BvhError::BadNumber {
        line,
        what,
        token: short(token),
    })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(BvhError::BadNumber {
            line,
            what,
            token: short(token),
        })
    }
}

/// Parses a whole BVH file from bytes.
pub fn parse_bvh(bytes: &[u8]) -> Result<BvhFile, BvhError> {
    let mut lines = Lines {
        bytes,
        pos: 0,
        line: 0,
    };
    let (line, text) = lines.next_text("HIERARCHY")?;
    if !text.eq_ignore_ascii_case("HIERARCHY") {
        return Err(BvhError::Expected {
            line,
            expected: "HIERARCHY",
            found: short(text),
        });
    }
    let skeleton = Hierarchy::default().parse(&mut lines)?;
    let (line, declared_frames, frame_time_s) = motion_header(&mut lines)?;
    let cc = skeleton.channel_count();
    if cc == 0 {
        return Err(BvhError::NoChannels { line });
    }
    let (motion, warnings) = motion_rows(&mut lines, cc, declared_frames)?;
    Ok(BvhFile {
        skeleton,
        frame_time_s,
        declared_frames,
        motion,
        warnings,
    })
}

/// The hierarchy as it is read: the joints so far, the open blocks, a joint or End Site
/// named but not yet opened with `{`, and which OFFSETs were given.
#[derive(Default)]
struct Hierarchy {
    joints: Vec<Joint>,
    stack: Vec<Node>,
    pending: Option<Node>,
    has_offset: Vec<bool>,
    end_site_offset_seen: bool,
}

impl Hierarchy {
    /// Reads the lines after `HIERARCHY` up to the `}` that closes the root.
    fn parse(mut self, lines: &mut Lines<'_>) -> Result<Skeleton, BvhError> {
        loop {
            let (line, text) = lines.next_text("`}` closing the hierarchy")?;
            let mut words = text.split_ascii_whitespace();
            let keyword = words.next().unwrap_or_default();
            let upper = keyword.to_ascii_uppercase();
            match upper.as_str() {
                "ROOT" | "JOINT" => self.joint(line, text, upper == "ROOT", words)?,
                "END" => self.end_site(line, text)?,
                "{" => match self.pending.take() {
                    Some(node) => self.stack.push(node),
                    None => {
                        return Err(BvhError::Expected {
                            line,
                            expected: "ROOT, JOINT, End Site, OFFSET, CHANNELS or `}`",
                            found: short(text),
                        });
                    }
                },
                "}" => {
                    self.close(line, text)?;
                    if self.stack.is_empty() {
                        return Ok(Skeleton {
                            joints: self.joints,
                        });
                    }
                }
                "OFFSET" => self.offset(line, text, words)?,
                "CHANNELS" => self.channels(line, text, words)?,
                "MOTION" => {
                    return Err(BvhError::Expected {
                        line,
                        expected: "`}` closing the hierarchy before MOTION",
                        found: short(text),
                    });
                }
                _ => {
                    return Err(BvhError::Expected {
                        line,
                        expected: "ROOT, JOINT, End Site, OFFSET, CHANNELS, `{` or `}`",
                        found: short(text),
                    });
                }
            }
        }
    }

    /// `ROOT name` or `JOINT name`, with or without its `{` on the same line.
    fn joint<'t>(
        &mut self,
        line: usize,
        text: &str,
        root: bool,
        words: impl Iterator<Item = &'t str>,
    ) -> Result<(), BvhError> {
        if self.pending.is_some() {
            return Err(BvhError::Expected {
                line,
                expected: "`{`",
                found: short(text),
            });
        }
        let parent = match (root, self.stack.last()) {
            (true, None) if self.joints.is_empty() => None,
            (true, _) => {
                return Err(BvhError::Unsupported {
                    line,
                    what: "a second ROOT (one skeleton per file)".to_owned(),
                });
            }
            (false, Some(Node::Joint(p))) => Some(*p),
            (false, Some(Node::EndSite(_))) => {
                return Err(BvhError::Expected {
                    line,
                    expected: "`OFFSET` or `}` inside End Site",
                    found: short(text),
                });
            }
            (false, None) => {
                return Err(BvhError::Expected {
                    line,
                    expected: "ROOT before any JOINT",
                    found: short(text),
                });
            }
        };
        let rest: Vec<&str> = words.collect();
        let mut name = rest.join(" ");
        if name.ends_with('{') {
            // `JOINT Name {` on one line.
            name.pop();
            name.truncate(name.trim_end().len());
            self.pending = None;
            self.stack.push(Node::Joint(self.joints.len()));
        } else {
            self.pending = Some(Node::Joint(self.joints.len()));
        }
        if name.is_empty() {
            return Err(BvhError::Expected {
                line,
                expected: "a joint name",
                found: short(text),
            });
        }
        self.joints.push(Joint {
            name,
            parent,
            offset: Vec3::ZERO,
            channels: Vec::new(),
            end_site: None,
        });
        self.has_offset.push(false);
        Ok(())
    }

    /// `End Site`, with or without its `{` on the same line.
    fn end_site(&mut self, line: usize, text: &str) -> Result<(), BvhError> {
        let Some(Node::Joint(p)) = self.stack.last().copied() else {
            return Err(BvhError::Expected {
                line,
                expected: "End Site inside a joint",
                found: short(text),
            });
        };
        if self.pending.is_some() {
            return Err(BvhError::Expected {
                line,
                expected: "`{`",
                found: short(text),
            });
        }
        if text.ends_with('{') {
            self.stack.push(Node::EndSite(p));
        } else {
            self.pending = Some(Node::EndSite(p));
        }
        self.end_site_offset_seen = false;
        Ok(())
    }

    /// `}`: closes the innermost block, which must have had its OFFSET.
    fn close(&mut self, line: usize, text: &str) -> Result<(), BvhError> {
        if self.pending.is_some() {
            return Err(BvhError::Expected {
                line,
                expected: "`{`",
                found: short(text),
            });
        }
        match self.stack.pop() {
            Some(Node::Joint(j)) if !self.has_offset[j] => Err(BvhError::MissingOffset {
                line,
                joint: self.joints[j].name.clone(),
            }),
            Some(Node::EndSite(j)) if !self.end_site_offset_seen => Err(BvhError::MissingOffset {
                line,
                joint: format!("End Site of {}", self.joints[j].name),
            }),
            Some(_) => Ok(()),
            None => Err(BvhError::Expected {
                line,
                expected: "ROOT",
                found: short(text),
            }),
        }
    }

    /// `OFFSET x y z` of the innermost joint or End Site.
    fn offset<'t>(
        &mut self,
        line: usize,
        text: &str,
        words: impl Iterator<Item = &'t str>,
    ) -> Result<(), BvhError> {
        let values: Vec<&str> = words.collect();
        if values.len() != 3 {
            return Err(BvhError::Expected {
                line,
                expected: "OFFSET with 3 numbers",
                found: short(text),
            });
        }
        let mut v = Vec3::ZERO;
        for (k, tok) in values.iter().enumerate() {
            let x = parse_header_number(line, tok, "OFFSET value")? as f32;
            // Finite as f64 but beyond f32 (1e39) would become infinite.
            if !x.is_finite() {
                return Err(BvhError::BadNumber {
                    line,
                    what: "OFFSET value (beyond 3.4e38)",
                    token: short(tok),
                });
            }
            v[k] = x;
        }
        match self.stack.last() {
            Some(Node::Joint(j)) => {
                self.joints[*j].offset = v;
                self.has_offset[*j] = true;
            }
            Some(Node::EndSite(j)) => {
                self.joints[*j].end_site = Some(v);
                self.end_site_offset_seen = true;
            }
            None => {
                return Err(BvhError::Expected {
                    line,
                    expected: "OFFSET inside a joint",
                    found: short(text),
                });
            }
        }
        Ok(())
    }

    /// `CHANNELS n name...` of the innermost joint.
    fn channels<'t>(
        &mut self,
        line: usize,
        text: &str,
        mut words: impl Iterator<Item = &'t str>,
    ) -> Result<(), BvhError> {
        let Some(Node::Joint(j)) = self.stack.last().copied() else {
            return Err(BvhError::Expected {
                line,
                expected: "CHANNELS inside a joint (not an End Site)",
                found: short(text),
            });
        };
        let joint = &mut self.joints[j];
        let count_token = words.next().unwrap_or_default();
        let declared: usize = count_token.parse().map_err(|_| BvhError::BadNumber {
            line,
            what: "channel count",
            token: short(count_token),
        })?;
        let mut channels = Vec::new();
        for name in words {
            let c = Channel::parse(name).ok_or_else(|| BvhError::UnknownChannel {
                line,
                joint: joint.name.clone(),
                channel: short(name),
            })?;
            if channels.contains(&c) {
                return Err(BvhError::DuplicateChannel {
                    line,
                    joint: joint.name.clone(),
                    channel: c.name(),
                });
            }
            channels.push(c);
        }
        if channels.len() != declared {
            return Err(BvhError::ChannelCount {
                line,
                joint: joint.name.clone(),
                declared,
                listed: channels.len(),
            });
        }
        joint.channels = channels;
        Ok(())
    }
}

/// `MOTION`, `Frames: N` and `Frame Time: s`: the line of the last, the declared frame
/// count and the frame time.
fn motion_header(lines: &mut Lines<'_>) -> Result<(usize, usize, f64), BvhError> {
    let (line, text) = lines.next_text("MOTION")?;
    if !text.eq_ignore_ascii_case("MOTION") {
        return Err(BvhError::Expected {
            line,
            expected: "MOTION",
            found: short(text),
        });
    }
    let (line, text) = lines.next_text("`Frames: N`")?;
    let declared_frames = match text.split_once(':') {
        Some((key, value)) if key.trim().eq_ignore_ascii_case("Frames") => {
            let value = value.trim();
            value.parse::<usize>().map_err(|_| BvhError::BadNumber {
                line,
                what: "frame count (a whole number >= 0)",
                token: short(value),
            })?
        }
        _ => {
            return Err(BvhError::Expected {
                line,
                expected: "`Frames: N`",
                found: short(text),
            });
        }
    };
    let (line, text) = lines.next_text("`Frame Time: seconds`")?;
    let frame_time_s = match text.split_once(':') {
        Some((key, value)) if key.trim().eq_ignore_ascii_case("Frame Time") => {
            let v = parse_header_number(line, value.trim(), "frame time")?;
            if v <= 0.0 {
                return Err(BvhError::BadFrameTime { line, value: v });
            }
            v
        }
        _ => {
            return Err(BvhError::Expected {
                line,
                expected: "`Frame Time: seconds`",
                found: short(text),
            });
        }
    };
    Ok((line, declared_frames, frame_time_s))
}

/// The motion rows of `cc` channels each, and the warnings about them: a short last row
/// (a cut file) is dropped, and a frame count other than the header's is loaded as found.
fn motion_rows(
    lines: &mut Lines<'_>,
    cc: usize,
    declared_frames: usize,
) -> Result<(Vec<f32>, Vec<String>), BvhError> {
    let remaining = lines.bytes.len() - lines.pos.min(lines.bytes.len());
    // Never trust the header for the allocation: every value takes at least two bytes.
    let capacity = declared_frames.saturating_mul(cc).min(remaining / 2 + cc);
    let mut motion: Vec<f32> = Vec::with_capacity(capacity);
    let mut warnings = Vec::new();
    while let Some((line, bytes)) = lines.next_line() {
        let row_start = motion.len();
        parse_row(bytes, line, row_start / cc, &mut motion)?;
        let found = motion.len() - row_start;
        if found == 0 || found == cc {
            continue;
        }
        // A short or long row: salvageable only as the last line of a truncated file.
        let rest_is_empty = bytes_after(lines).iter().all(u8::is_ascii_whitespace);
        if rest_is_empty && found < cc {
            motion.truncate(row_start);
            warnings.push(format!(
                "line {line}: the last frame has {found} of {cc} values (file truncated?); it was dropped"
            ));
            break;
        }
        return Err(BvhError::RowLength {
            line,
            frame: row_start / cc,
            expected: cc,
            found,
        });
    }
    let frames = motion.len() / cc;
    if frames == 0 {
        return Err(BvhError::NoFrames {
            line: lines.line,
            declared: declared_frames,
        });
    }
    if frames != declared_frames {
        warnings.insert(
            0,
            format!(
                "the header says {declared_frames} frames but the file holds {frames}; loaded {frames}"
            ),
        );
    }
    motion.shrink_to_fit();
    Ok((motion, warnings))
}

fn bytes_after<'a>(lines: &Lines<'a>) -> &'a [u8] {
    &lines.bytes[lines.pos.min(lines.bytes.len())..]
}

/// Parses the numbers of one motion row and appends them.
fn parse_row(bytes: &[u8], line: usize, frame: usize, out: &mut Vec<f32>) -> Result<(), BvhError> {
    let mut i = 0;
    let n = bytes.len();
    let first = out.len();
    while i < n {
        while i < n && matches!(bytes[i], b' ' | b'\t' | b'\r' | b'\x0c' | b'\x0b') {
            i += 1;
        }
        if i >= n {
            break;
        }
        let start = i;
        while i < n && !matches!(bytes[i], b' ' | b'\t' | b'\r' | b'\x0c' | b'\x0b') {
            i += 1;
        }
        let token = &bytes[start..i];
        let index = out.len() - first;
        let Some(value) = parse_number(token) else {
            return Err(BvhError::BadValue {
                line,
                frame,
                index,
                token: short(&String::from_utf8_lossy(token)),
            });
        };
        let value = value as f32;
        if !value.is_finite() {
            return Err(BvhError::NonFinite {
                line,
                frame,
                index,
                token: short(&String::from_utf8_lossy(token)),
            });
        }
        out.push(value);
    }
    Ok(())
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Parses a decimal number. Plain fixed-point tokens with at most 15 significant digits take
/// an exact fast path (mantissa and power of ten are both exact in f64, so one division
/// rounds correctly); anything else goes to the standard library.
#[must_use]
pub fn parse_number(token: &[u8]) -> Option<f64> {
    let mut i = 0;
    let negative = match token.first() {
        Some(b'-') => {
            i = 1;
            true
        }
        Some(b'+') => {
            i = 1;
            false
        }
        _ => false,
    };
    let mut mantissa: u64 = 0;
    let mut digits = 0usize;
    let mut frac_digits = 0usize;
    let mut seen_dot = false;
    let mut any_digit = false;
    while i < token.len() {
        let b = token[i];
        match b {
            b'0'..=b'9' => {
                any_digit = true;
                if mantissa != 0 || b != b'0' {
                    digits += 1;
                }
                mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(b - b'0'));
                if seen_dot {
                    frac_digits += 1;
                }
            }
            b'.' if !seen_dot => seen_dot = true,
            _ => return slow_parse(token),
        }
        i += 1;
    }
    if !any_digit || digits > 15 || frac_digits >= POW10.len() {
        return slow_parse(token);
    }
    let v = mantissa as f64 / POW10[frac_digits];
    Some(if negative { -v } else { v })
}

fn slow_parse(token: &[u8]) -> Option<f64> {
    std::str::from_utf8(token).ok()?.parse::<f64>().ok()
}
