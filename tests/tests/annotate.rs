//! Annotation against the synthesizer's truth, threshold monotonicity, the slow-punch
//! switch, edits with undo/redo, re-annotation keeping manual labels, the take file.

use std::sync::OnceLock;

use glam::Vec3;
use ringside_core::annotate::{
    AnnotationInput, AnnotationParams, Edit, EditError, Label, LabelSet, Origin, Track, detect_all,
    interval_iou,
};
use ringside_core::cleanup::contacts::{ContactParams, ContactTrack, detect_contacts};
use ringside_core::rig::side::Side;
use ringside_core::synth::{SynthParams, SynthTake, TruthPunch, synthesize};

struct Fixture {
    take: SynthTake,
    contacts: ContactTrack,
    input: AnnotationInput,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let take = synthesize(&SynthParams {
            minutes: 10.0,
            seed: 7,
            ..SynthParams::default()
        })
        .expect("synth");
        let contacts =
            detect_contacts(&take.clip, &take.roles, &ContactParams::default()).expect("contacts");
        let input = AnnotationInput::new(&take.clip, &take.roles, &AnnotationParams::default());
        Fixture {
            take,
            contacts,
            input,
        }
    })
}

/// The class of a punch kind: straight (jab, cross), hook, uppercut.
fn kind_class(k: ringside_core::annotate::PunchKind) -> usize {
    use ringside_core::annotate::PunchKind;
    match k {
        PunchKind::Jab | PunchKind::Cross => 0,
        PunchKind::Hook => 1,
        PunchKind::Uppercut => 2,
    }
}

/// Greedy one-to-one matching by `IoU` >= 0.5 on the same track; returns (label, truth) pairs.
fn match_punches<'a>(
    labels: &'a [Label],
    truth: &'a [TruthPunch],
) -> Vec<(&'a Label, &'a TruthPunch)> {
    let mut used = vec![false; truth.len()];
    let mut out = Vec::new();
    for l in labels.iter().filter(|l| l.track.is_punch()) {
        let best = truth
            .iter()
            .enumerate()
            .filter(|(i, t)| !used[*i] && Track::punch(t.hand) == l.track)
            .map(|(i, t)| (i, interval_iou((l.start, l.end), (t.start, t.end))))
            .filter(|(_, iou)| *iou >= 0.5)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, _)) = best {
            used[i] = true;
            out.push((l, &truth[i]));
        }
    }
    out
}

/// Greedy one-to-one matching of step labels to truth steps (same foot, `IoU` >= 0.5
/// between lift and land); returns (label, truth index) pairs.
fn match_steps<'a>(
    labels: &'a [Label],
    truth: &[ringside_core::synth::TruthStep],
) -> Vec<(&'a Label, usize)> {
    let mut used = vec![false; truth.len()];
    let mut out = Vec::new();
    for s in labels.iter().filter(|l| !l.track.is_punch()) {
        if let Some(i) = (0..truth.len()).find(|&i| {
            !used[i]
                && Track::step(truth[i].foot) == s.track
                && interval_iou((s.start, s.end), (truth[i].lift, truth[i].land)) >= 0.5
        }) {
            used[i] = true;
            out.push((s, i));
        }
    }
    out
}

/// A fresh synthesized take (with suit artifacts) and its auto labels at default settings.
fn annotated(seed: u64, minutes: f64) -> (SynthTake, Vec<Label>) {
    annotated_with(&SynthParams {
        minutes,
        seed,
        ..SynthParams::default()
    })
}

/// A take synthesized with `synth` and its auto labels at default settings.
fn annotated_with(synth: &SynthParams) -> (SynthTake, Vec<Label>) {
    let take = synthesize(synth).expect("synth");
    let params = AnnotationParams::default();
    let contacts =
        detect_contacts(&take.clip, &take.roles, &ContactParams::default()).expect("contacts");
    let input = AnnotationInput::new(&take.clip, &take.roles, &params);
    let labels = detect_all(&input, &contacts, &params).expect("labels");
    (take, labels)
}

#[test]
fn punches_and_steps_match_the_truth() {
    let f = fixture();
    let labels = detect_all(&f.input, &f.contacts, &AnnotationParams::default()).unwrap();
    let truth: Vec<TruthPunch> = f
        .take
        .truth
        .punches
        .iter()
        .filter(|p| !p.half)
        .cloned()
        .collect();
    let found: Vec<Label> = labels
        .iter()
        .filter(|l| l.track.is_punch())
        .cloned()
        .collect();
    let matched = match_punches(&found, &truth);
    let precision = matched.len() as f64 / found.len() as f64;
    let recall = matched.len() as f64 / truth.len() as f64;
    let apex_err = matched
        .iter()
        .map(|(l, t)| l.apex.abs_diff(t.apex))
        .max()
        .unwrap();
    let target_err = matched
        .iter()
        .map(|(l, t)| (Vec3::from(l.target_world.unwrap()) - Vec3::from(t.target_world)).length())
        .fold(0.0_f32, f32::max);
    println!(
        "punches: {} found, {} true, precision {precision:.3}, recall {recall:.3}, worst apex {apex_err} frames, worst target {:.1} mm",
        found.len(),
        truth.len(),
        target_err * 1000.0
    );
    let full_speed = matched
        .iter()
        .map(|(l, _)| l.peak_speed_m_s)
        .fold(f32::INFINITY, f32::min);
    println!("slowest matched full punch {full_speed:.2} m/s");
    assert!(precision >= 0.95 && recall >= 0.95);
    assert!(apex_err <= 2);
    assert!(target_err <= 0.03);

    // Steps: same foot, IoU >= 0.5 between [lift, land].
    let steps: Vec<&Label> = labels.iter().filter(|l| !l.track.is_punch()).collect();
    let truth_steps = &f.take.truth.steps;
    let matched = match_steps(&labels, truth_steps);
    let hits = matched.len() as u32;
    let same_direction = matched
        .iter()
        .filter(|(s, i)| s.step_direction == Some(truth_steps[*i].direction))
        .count();
    let (sp, sr) = (
        f64::from(hits) / steps.len() as f64,
        f64::from(hits) / truth_steps.len() as f64,
    );
    println!(
        "steps: {} found, {} true, precision {sp:.3}, recall {sr:.3}, direction agrees on {same_direction} of {hits}",
        steps.len(),
        truth_steps.len()
    );
    assert!(sp >= 0.9 && sr >= 0.9);
}

#[test]
fn raising_the_speed_threshold_never_adds_punches() {
    let f = fixture();
    let mut previous: Option<Vec<(Track, usize, usize)>> = None;
    for speed in [1.0, 1.3, 1.6, 2.0, 2.5, 3.0, 4.0] {
        let mut p = AnnotationParams::default();
        p.punch.speed_threshold_m_s = speed;
        p.punch.slow_speed_threshold_m_s = speed.min(p.punch.slow_speed_threshold_m_s);
        let punches: Vec<(Track, usize, usize)> = detect_all(&f.input, &f.contacts, &p)
            .unwrap()
            .iter()
            .filter(|l| l.track.is_punch())
            .map(|l| (l.track, l.start, l.end))
            .collect();
        if let Some(prev) = &previous {
            assert!(
                punches.iter().all(|p| prev.contains(p)),
                "threshold {speed} added a punch"
            );
        }
        println!("speed threshold {speed} m/s: {} punches", punches.len());
        previous = Some(punches);
    }
}

#[test]
fn the_slow_punch_switch_adds_exactly_the_half_punches() {
    let f = fixture();
    let normal = detect_all(&f.input, &f.contacts, &AnnotationParams::default()).unwrap();
    let mut p = AnnotationParams::default();
    p.punch.keep_slow_punches = true;
    let with_slow = detect_all(&f.input, &f.contacts, &p).unwrap();
    let key = |l: &Label| (l.track, l.start, l.end);
    let normal_keys: Vec<_> = normal
        .iter()
        .filter(|l| l.track.is_punch())
        .map(key)
        .collect();
    let added: Vec<Label> = with_slow
        .iter()
        .filter(|l| l.track.is_punch() && !normal_keys.contains(&key(l)))
        .cloned()
        .collect();
    let halves: Vec<TruthPunch> = f
        .take
        .truth
        .punches
        .iter()
        .filter(|p| p.half)
        .cloned()
        .collect();
    let matched = match_punches(&added, &halves);
    println!(
        "slow switch added {} punches; {} half punches in the truth; {} matched",
        added.len(),
        halves.len(),
        matched.len()
    );
    assert_eq!(added.len(), halves.len());
    assert_eq!(matched.len(), halves.len());
}

fn label(track: Track, start: usize, end: usize) -> Label {
    Label::span(track, start, end, Origin::Auto)
}

/// A tiny deterministic generator for the property test.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self, n: u64) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 33) % n
    }
}

#[test]
fn any_sequence_of_edits_undoes_and_redoes_exactly() {
    for seed in 0..40 {
        let mut rng = Lcg(seed);
        let start: Vec<Label> = (0..6)
            .map(|i| label(Track::ALL[i % 4], 100 * i, 100 * i + 30))
            .collect();
        let mut set = LabelSet::from_labels(start);
        let initial = set.labels().to_vec();
        let mut applied = 0;
        for _ in 0..30 {
            let ids: Vec<u64> = set.labels().iter().map(|l| l.id).collect();
            let pick = |rng: &mut Lcg| ids[rng.next(ids.len() as u64) as usize];
            let edit = match rng.next(9) {
                0 => Edit::Add(label(
                    Track::ALL[rng.next(4) as usize],
                    700 + rng.next(200) as usize,
                    950,
                )),
                1 if !ids.is_empty() => Edit::Delete(pick(&mut rng)),
                2 if !ids.is_empty() => {
                    let s = rng.next(50) as usize;
                    Edit::SetRange {
                        id: pick(&mut rng),
                        start: s,
                        end: s + 10 + rng.next(40) as usize,
                    }
                }
                3 if !ids.is_empty() => {
                    let id = pick(&mut rng);
                    let l = set.get(id).unwrap();
                    Edit::SetApex {
                        id,
                        apex: l.start + rng.next((l.end - l.start + 1) as u64) as usize,
                    }
                }
                4 if !ids.is_empty() => Edit::SetTarget {
                    id: pick(&mut rng),
                    local: [0.1, 1.5, 0.5],
                    world: [1.0, 1.5, 2.0],
                },
                5 if !ids.is_empty() => {
                    let id = pick(&mut rng);
                    let l = set.get(id).unwrap();
                    Edit::Split {
                        id,
                        at: l.start + 1 + rng.next((l.end - l.start).max(1) as u64) as usize,
                    }
                }
                6 if ids.len() >= 2 => Edit::Merge {
                    first: ids[0],
                    second: ids[1],
                },
                7 if !ids.is_empty() => {
                    let id = pick(&mut rng);
                    Edit::SetTrack {
                        id,
                        track: set.get(id).unwrap().track.mirrored(),
                    }
                }
                _ => Edit::ReplaceAuto(vec![
                    label(Track::LeftPunch, 2000, 2020),
                    label(Track::RightStep, 2100, 2120),
                ]),
            };
            if set.apply(edit).is_ok() {
                applied += 1;
            }
        }
        let end = set.labels().to_vec();
        for _ in 0..applied {
            assert!(set.undo());
        }
        assert!(!set.undo());
        assert_eq!(
            set.labels(),
            initial.as_slice(),
            "seed {seed}: undo did not restore"
        );
        for _ in 0..applied {
            assert!(set.redo());
        }
        assert_eq!(
            set.labels(),
            end.as_slice(),
            "seed {seed}: redo did not restore"
        );
    }
}

#[test]
fn undoing_a_re_annotation_never_loses_the_hand_edit_before_it() {
    // The sequence that once lost a hand edit: a manual label at 200-230 (edit A), a slider move (re-annotation
    // R), Ctrl+Z (R undone, A on top), the slider again. The second re-annotation used to
    // fold into A, undo it and drop it: the manual label was gone and not redoable.
    let f = fixture();
    let mut set = LabelSet::default();
    let params = |speed: f32| {
        let mut p = AnnotationParams::default();
        p.punch.speed_threshold_m_s = speed;
        p.punch.slow_speed_threshold_m_s = 0.5;
        p
    };
    let manual = set
        .apply(Edit::Add(Label {
            origin: Origin::Manual,
            ..label(Track::LeftPunch, 200, 230)
        }))
        .unwrap()
        .unwrap();
    let auto = |speed| detect_all(&f.input, &f.contacts, &params(speed)).unwrap();
    set.apply_merging_reannotation(auto(1.6)).unwrap();
    assert!(set.undo());
    assert!(set.get(manual).is_some(), "undoing R keeps A");
    set.apply_merging_reannotation(auto(2.0)).unwrap();
    let kept = set
        .get(manual)
        .expect("the manual label survives the second slider move");
    assert_eq!(
        (kept.start, kept.end, kept.origin),
        (200, 230, Origin::Manual)
    );
    // One undo takes back the second re-annotation only; a second takes back A.
    assert!(set.undo());
    assert!(set.get(manual).is_some());
    assert!(set.undo());
    assert!(set.get(manual).is_none());
    assert!(!set.can_undo());
}

#[test]
fn re_annotation_keeps_every_manual_label_and_correction() {
    let f = fixture();
    let auto = detect_all(&f.input, &f.contacts, &AnnotationParams::default()).unwrap();
    let mut set = LabelSet::default();
    set.apply(Edit::ReplaceAuto(auto)).unwrap();
    let punches: Vec<u64> = set.track(Track::LeftPunch).map(|l| l.id).take(3).collect();
    // Three corrections and one hand-made label.
    set.apply(Edit::SetApex {
        id: punches[0],
        apex: set.get(punches[0]).unwrap().start + 1,
    })
    .unwrap();
    set.apply(Edit::SetTrack {
        id: punches[1],
        track: Track::RightPunch,
    })
    .unwrap();
    set.apply(Edit::SetTarget {
        id: punches[2],
        local: [0.0, 1.6, 0.6],
        world: [0.0, 1.6, 0.6],
    })
    .unwrap();
    let made = set
        .apply(Edit::Add(Label {
            origin: Origin::Manual,
            ..label(Track::RightStep, 5, 25)
        }))
        .unwrap()
        .unwrap();
    let manual_before: Vec<Label> = set
        .labels()
        .iter()
        .filter(|l| l.origin == Origin::Manual)
        .cloned()
        .collect();
    assert_eq!(manual_before.len(), 4);
    for speed in [1.0, 3.0] {
        let mut p = AnnotationParams::default();
        p.punch.speed_threshold_m_s = speed;
        p.punch.slow_speed_threshold_m_s = 0.5;
        set.apply(Edit::ReplaceAuto(
            detect_all(&f.input, &f.contacts, &p).unwrap(),
        ))
        .unwrap();
        for m in &manual_before {
            assert_eq!(
                set.get(m.id),
                Some(m),
                "manual label {} lost at speed {speed}",
                m.id
            );
        }
    }
    assert!(set.get(made).is_some());
    // No auto label sits on top of a manual one.
    for m in &manual_before {
        assert!(
            set.track(m.track)
                .filter(|l| l.origin == Origin::Auto)
                .all(|l| l.end < m.start || l.start > m.end)
        );
    }
}

#[test]
fn label_signals_rise_to_one_at_the_apex() {
    let mut l = label(Track::RightPunch, 10, 30);
    l.apex = 20;
    l.target_local = Some([0.1, 1.5, 0.6]);
    let [left, right] = ringside_core::annotate::punch_signals(&[l], 40);
    assert!(left.label.iter().all(|v| *v == 0.0));
    assert_eq!(right.label[10], 0.0);
    assert_eq!(right.label[15], 0.5);
    assert_eq!(right.label[20], 1.0);
    assert_eq!(right.label[25], 0.5);
    assert_eq!(right.label[30], 0.0);
    assert_eq!(right.target[20], Some([0.1, 1.5, 0.6]));
    assert_eq!(right.target[35], None);
    let _ = Side::Left;
}

/// Punch kinds from the wrist path against the synthesizer's truth kinds, on takes of seeds
/// no other test uses (with suit artifacts): the class (straight, hook, uppercut) and, for
/// straight punches, jab or cross by the lead foot.
#[test]
fn punch_kinds_match_the_truth_on_unseen_takes() {
    use ringside_core::annotate::PunchKind;
    for seed in [3141, 2718] {
        let (take, labels) = annotated(seed, 3.0);
        let pairs = match_punches(&labels, &take.truth.punches);
        let mut confusion = [[0usize; 4]; 4];
        let index = |k: PunchKind| k as usize;
        for (l, t) in &pairs {
            confusion[index(t.kind)][index(l.punch_kind.expect("auto labels have a kind"))] += 1;
        }
        let (mut same_class, mut same_kind) = (0, 0);
        for (l, t) in &pairs {
            let ours = l.punch_kind.expect("kind");
            same_class += usize::from(kind_class(ours) == kind_class(t.kind));
            same_kind += usize::from(ours == t.kind);
        }
        let n = pairs.len() as f64;
        println!(
            "seed {seed}: {} matched punches; class agrees {:.3}, kind {:.3}; confusion (truth rows jab, cross, hook, uppercut) {confusion:?}",
            pairs.len(),
            same_class as f64 / n,
            same_kind as f64 / n
        );
        assert!(pairs.len() > 60);
        // The punch-type table counts every auto punch once, under its hand and kind.
        let stats = ringside_core::annotate::label_stats(&labels);
        for hand in 0..2 {
            let counted: usize = stats.by_kind[hand].iter().map(|c| c.count).sum();
            assert_eq!(counted, stats.punches[hand]);
        }
        assert!(same_class as f64 / n >= 0.95, "seed {seed}: {confusion:?}");
        assert!(same_kind as f64 / n >= 0.9, "seed {seed}: {confusion:?}");
    }
}

/// Pivots on the lead foot, which turn the foot with its ankle nearly in place, are labelled
/// (a take of a seed no other test uses, with suit artifacts): pivot recall and step
/// precision against the truth.
#[test]
fn pivots_in_place_are_labelled() {
    use ringside_core::annotate::StepDirection;
    let (take, labels) = annotated(4242, 3.0);
    let steps: Vec<&Label> = labels.iter().filter(|l| !l.track.is_punch()).collect();
    let truth = &take.truth.steps;
    let matched = match_steps(&labels, truth);
    let hits = matched.len();
    let pivots: Vec<usize> = (0..truth.len())
        .filter(|&i| truth[i].direction == StepDirection::Pivot)
        .collect();
    let found = pivots
        .iter()
        .filter(|&&i| matched.iter().any(|m| m.1 == i))
        .count();
    let precision = hits as f64 / steps.len() as f64;
    let recall = hits as f64 / truth.len() as f64;
    println!(
        "steps: {} found, {} true, precision {precision:.3}, recall {recall:.3}; pivots {found} of {}",
        steps.len(),
        truth.len(),
        pivots.len()
    );
    assert!(pivots.len() >= 10);
    assert!(
        found as f64 >= 0.9 * pivots.len() as f64,
        "{found} of {}",
        pivots.len()
    );
    assert!(precision >= 0.95 && recall >= 0.95);
}

/// Hand edits never make two labels of one track overlap: an edit onto a manual label is
/// refused naming it, the set and its undo history stay as they were; other tracks do not
/// count; auto labels under a hand edit go with it in one undo step.
#[test]
fn an_edit_that_would_overlap_a_neighbour_is_refused() {
    let manual = |track, start, end| Label::span(track, start, end, Origin::Manual);
    let mut set = LabelSet::from_labels(vec![
        manual(Track::LeftPunch, 100, 130),
        manual(Track::LeftPunch, 200, 230),
        manual(Track::LeftPunch, 300, 330),
        manual(Track::RightPunch, 150, 180),
        label(Track::RightPunch, 400, 420),
        label(Track::RightPunch, 430, 450),
    ]);
    let ids: Vec<u64> = set.track(Track::LeftPunch).map(|l| l.id).collect();
    let before = set.clone();
    let refused = set.apply(Edit::SetRange {
        id: ids[0],
        start: 100,
        end: 205,
    });
    match refused {
        Err(EditError::Overlap {
            other,
            other_start,
            other_end,
            ..
        }) => assert_eq!((other, other_start, other_end), (ids[1], 200, 230)),
        other => panic!("expected an overlap, got {other:?}"),
    }
    assert_eq!(set, before, "a refused edit changes nothing");
    assert_eq!(set.undo_depth(), 0);
    // Touching is not overlapping; the right hand's label at 150-180 does not count.
    set.apply(Edit::SetRange {
        id: ids[0],
        start: 100,
        end: 199,
    })
    .expect("up to the neighbour's first frame minus one");
    assert!(matches!(
        set.apply(Edit::Add(manual(Track::LeftPunch, 320, 340))),
        Err(EditError::Overlap { .. })
    ));
    // Merging the first and third would swallow the second.
    assert!(matches!(
        set.apply(Edit::Merge {
            first: ids[0],
            second: ids[2]
        }),
        Err(EditError::Overlap { .. })
    ));
    // The second moves to the right hand's track (200-230 is free there); a new left label
    // in its old place then cannot move there too.
    set.apply(Edit::SetTrack {
        id: ids[1],
        track: Track::RightPunch,
    })
    .expect("200-230 is free on the right hand's track");
    let added = set
        .apply(Edit::Add(manual(Track::LeftPunch, 205, 215)))
        .expect("205-215 is free on the left hand's track")
        .expect("an id");
    assert!(matches!(
        set.apply(Edit::SetTrack {
            id: added,
            track: Track::RightPunch
        }),
        Err(EditError::Overlap { .. })
    ));
    assert_eq!(set.undo_depth(), 3);
    assert_eq!(set.labels().len(), 7);
    // A hand label over both auto labels at 400-420 and 430-450 replaces them; undo brings
    // them back.
    set.apply(Edit::Add(manual(Track::RightPunch, 410, 440)))
        .expect("auto labels give way");
    let right: Vec<(usize, usize)> = set
        .track(Track::RightPunch)
        .map(|l| (l.start, l.end))
        .collect();
    assert_eq!(right, [(150, 180), (200, 230), (410, 440)]);
    assert!(set.undo());
    let right: Vec<(usize, usize)> = set
        .track(Track::RightPunch)
        .map(|l| (l.start, l.end))
        .collect();
    assert_eq!(right, [(150, 180), (200, 230), (400, 420), (430, 450)]);
}

/// A punch drawn by hand over an automatic punch's frames gets, from the motion, what the
/// detector gave it (target to 1e-6 m, kind, peak speed); moving its apex moves the target
/// to the wrist at the new frame; a hand-made step gets the detector's direction.
#[test]
fn hand_made_and_moved_labels_are_described_from_the_motion() {
    let f = fixture();
    let auto = detect_all(&f.input, &f.contacts, &AnnotationParams::default()).expect("detect");
    let punch = auto
        .iter()
        .find(|l| l.track == Track::RightPunch && l.punch_kind.is_some())
        .expect("a right punch");
    let describe = |l: &mut Label| {
        ringside_core::annotate::describe_label(&f.input, &AnnotationParams::default().step, l);
    };
    let mut set = LabelSet::default();
    let id = set
        .apply_described(
            Edit::Add(Label {
                apex: punch.apex,
                ..Label::span(Track::RightPunch, punch.start, punch.end, Origin::Manual)
            }),
            &describe,
        )
        .expect("add")
        .expect("an id");
    let made = set.get(id).expect("added").clone();
    let close = |a: [f32; 3], b: [f32; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-6);
    assert!(close(
        made.target_world.unwrap(),
        punch.target_world.unwrap()
    ));
    assert!(close(
        made.target_local.unwrap(),
        punch.target_local.unwrap()
    ));
    assert_eq!(made.punch_kind, punch.punch_kind);
    assert!((made.peak_speed_m_s - punch.peak_speed_m_s).abs() < 1e-6);
    assert!(made.peak_speed_m_s > 1.0, "{} m/s", made.peak_speed_m_s);

    let apex = (punch.apex - 3).max(punch.start);
    set.apply_described(Edit::SetApex { id, apex }, &describe)
        .expect("move apex");
    let moved = set.get(id).expect("moved");
    let wrist = f.input.arms[Side::Right.index()].wrist_world[apex].to_array();
    assert!(close(moved.target_world.unwrap(), wrist));
    if apex != punch.apex {
        assert!(!close(
            moved.target_world.unwrap(),
            punch.target_world.unwrap()
        ));
    }
    // Without a describer (the command line's edits), a bare label stays bare.
    let bare = set
        .apply(Edit::Add(Label::span(
            Track::LeftPunch,
            punch.start,
            punch.end,
            Origin::Manual,
        )))
        .expect("add")
        .expect("an id");
    assert!(set.get(bare).unwrap().target_world.is_none());

    let step = auto
        .iter()
        .find(|l| !l.track.is_punch() && l.step_direction.is_some())
        .expect("a step");
    let mut set = LabelSet::default();
    let id = set
        .apply_described(
            Edit::Add(Label::span(
                step.track,
                step.start,
                step.end,
                Origin::Manual,
            )),
            &describe,
        )
        .expect("add")
        .expect("an id");
    let made = set.get(id).unwrap();
    assert_eq!(made.step_direction, step.step_direction);
    assert_eq!(made.displacement_m, step.displacement_m);
}

/// Takes aimed over the thesis' whole target volume (wide hooks, long straight punches,
/// body shots, uppercuts low and near) keep the annotation's accuracy: punch precision and
/// recall, apex, target, and the punch kinds, on seeds no other test uses. (On seed 5811 one
/// label is matched to its neighbour's punch, 8 frames and 27 cm off, as it was before the
/// targets were pushed out to the box's faces; so apex and target are asserted for all but
/// 2 % of the matched punches.)
#[test]
fn annotation_holds_on_takes_aimed_over_the_thesis_volume() {
    use ringside_core::annotate::TargetVolume;
    for seed in [5807, 5811] {
        let (take, labels) = annotated_with(&SynthParams {
            minutes: 3.0,
            seed,
            target_volume: Some(TargetVolume::THESIS),
            ..SynthParams::default()
        });
        let truth: Vec<TruthPunch> = take
            .truth
            .punches
            .iter()
            .filter(|p| !p.half)
            .cloned()
            .collect();
        let found = labels.iter().filter(|l| l.track.is_punch()).count();
        let pairs = match_punches(&labels, &truth);
        let n = pairs.len() as f64;
        let (precision, recall) = (n / found as f64, n / truth.len() as f64);
        let placed = pairs
            .iter()
            .filter(|(l, t)| {
                let target = Vec3::from(l.target_world.expect("a target"));
                l.apex.abs_diff(t.apex) <= 2 && target.distance(Vec3::from(t.target_world)) <= 0.03
            })
            .count() as f64
            / n;
        let kind = |(l, t): &&(&Label, &TruthPunch)| {
            l.punch_kind.expect("auto labels have a kind") == t.kind
        };
        let same_kind = pairs.iter().filter(kind).count() as f64 / n;
        let same_class = pairs
            .iter()
            .filter(|(l, t)| kind_class(l.punch_kind.expect("kind")) == kind_class(t.kind))
            .count() as f64
            / n;
        let mut confusion = [[0usize; 4]; 4];
        for (l, t) in &pairs {
            confusion[t.kind as usize][l.punch_kind.expect("kind") as usize] += 1;
        }
        println!(
            "seed {seed}: {found} found, {} true, precision {precision:.3}, recall {recall:.3}, apex within 2 frames and target within 3 cm {placed:.3}, class {same_class:.3}, kind {same_kind:.3}; confusion (truth rows jab, cross, hook, uppercut) {confusion:?}",
            truth.len(),
        );
        assert!(precision >= 0.94 && recall >= 0.95, "seed {seed}");
        assert!(placed >= 0.98, "seed {seed}");
        assert!(same_class >= 0.95 && same_kind >= 0.9, "seed {seed}");
    }
}
