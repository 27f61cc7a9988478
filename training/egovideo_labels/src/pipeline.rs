//! The steps of the paper (Sec. 3.1) over one folder of videos. Each take/hold clip goes through
//! the steps in [`crate::report::STEPS`]; a clip that fails a step is dropped with its reason
//! counted, and nothing else stops.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use opencv::core::Mat;
use serde::{Deserialize, Serialize};
use tracing::{debug, info, warn};

use crate::detections::{read_video_detections, FrameDetections, VideoDetections};
use crate::features::{box_correspondence, frame_homography, HomographyParams};
use crate::frames::{FrameError, VideoFrames};
use crate::geometry::{
    farthest_point, map_along_axis, mean_point, nearest_point_to, principal_axis, sample_points,
    snap_to_mask, BoxPx, Mask, Pt,
};
use crate::hands::{contact_state, HandDetector, PalmOnnxDetector};
use crate::narrations::Narration;
use crate::output::{CropWriter, SampleMeta};
use crate::report::Report;
use crate::segment::{FrameRef, Prompt, PromptSegmenter};
use crate::vocab;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum FunctionalMode {
    /// the next tool-use clip when there is one, else the farthest point
    Auto,
    /// the farthest point from the grasp point, always (the fallback alone)
    Farthest,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Config {
    /// frames after a take clip's start frame searched for the hand-object contact
    pub contact_search: u32,
    /// frames before the contact frame searched for the pre-contact frame
    pub precontact_back: u32,
    /// contact points sampled in hand mask ∩ object box
    pub contact_points: usize,
    /// a mask with fewer pixels counts as empty
    pub min_mask_px: usize,
    /// the object box of the pre-contact frame must overlap the contact frame's this much
    pub object_match_iou: f32,
    /// the pre-contact frame is the nearest frame without contact whose object box is covered by
    /// hand boxes at most this much (the object "fully visible"); the nearest one when none is
    pub precontact_max_hand_overlap: f32,
    pub homography: HomographyParams,
    /// a tool-use clip must start within this many frames after the take clip
    pub use_clip_max_gap: u32,
    /// frames before the tool-use contact frame searched for a tool/target box IoU under threshold
    pub use_step_back: u32,
    pub use_iou_threshold: f32,
    /// erosion of the tool mask before the nearest point to the target is taken (pixels)
    pub tool_erode_px: i32,
    /// matches a feature correspondence needs
    pub correspondence_min_inliers: usize,
    /// a tool-use functional point must lie at least this share of the object's axis length away
    /// from the grasp end (else the farthest point is used)
    pub min_functional_axis_share: f32,
    /// object pixels claimed by neither part mask join the part of the nearer prompt
    pub fill_object: bool,
    pub functional: FunctionalMode,
    pub crop_margin: f32,
    pub crop_size: i32,
    /// hand detection (no detections file, or `--hands detect`): the contact heuristic's overlap,
    /// of the smaller of hand and object box (see [`crate::hands::contact_object`])
    pub hand_contact_min_overlap: f32,
    /// hand detection: palm score threshold
    pub hand_min_score: f32,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            contact_search: 10,
            precontact_back: 30,
            contact_points: 20,
            min_mask_px: 20,
            object_match_iou: 0.3,
            precontact_max_hand_overlap: 0.05,
            homography: HomographyParams::default(),
            use_clip_max_gap: 3000,
            use_step_back: 40,
            use_iou_threshold: 0.1,
            tool_erode_px: 2,
            correspondence_min_inliers: 8,
            min_functional_axis_share: 0.4,
            fill_object: true,
            functional: FunctionalMode::Auto,
            crop_margin: 0.1,
            crop_size: 224,
            hand_contact_min_overlap: 0.1,
            hand_min_score: 0.5,
        }
    }
}

pub struct Inputs<'a> {
    pub frames: &'a Path,
    pub detections: Option<&'a Path>,
    pub narrations: &'a [Narration],
}

/// Where the hand boxes and contact states come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum HandSource {
    /// the detections file's hands; the hand detector for a video whose file is missing or holds
    /// no hand at all
    Auto,
    /// the detections file's hands only
    File,
    /// the hand detector for every frame (the file's hands are ignored, its objects kept)
    Detect,
}

/// The hand detector, loaded on first use.
pub struct HandDetection {
    pub source: HandSource,
    pub model_dir: PathBuf,
    loaded: Option<Result<Box<dyn HandDetector>, String>>,
}

impl HandDetection {
    pub fn new(source: HandSource, model_dir: PathBuf) -> Self {
        Self {
            source,
            model_dir,
            loaded: None,
        }
    }
    /// With a detector already made (tests, other models).
    pub fn with_detector(source: HandSource, detector: Box<dyn HandDetector>) -> Self {
        Self {
            source,
            model_dir: PathBuf::new(),
            loaded: Some(Ok(detector)),
        }
    }
    fn detector(&mut self, min_score: f32) -> Result<&mut Box<dyn HandDetector>, String> {
        if self.loaded.is_none() {
            let r = PalmOnnxDetector::from_dir(&self.model_dir)
                .map(|mut d| {
                    d.params.min_score = min_score;
                    Box::new(d) as Box<dyn HandDetector>
                })
                .map_err(|e| e.to_string());
            if let Err(e) = &r {
                warn!("{e}");
            }
            self.loaded = Some(r);
        }
        match self.loaded.as_mut().expect("set above") {
            Ok(d) => Ok(d),
            Err(e) => Err(e.clone()),
        }
    }
}

/// A dropped clip: the step and the reason (a short, countable phrase).
#[derive(Debug, Clone, PartialEq)]
pub struct Drop {
    pub step: &'static str,
    pub reason: String,
}

fn drop<T>(step: &'static str, reason: impl Into<String>) -> Result<T, Drop> {
    Err(Drop {
        step,
        reason: reason.into(),
    })
}

/// Everything one video needs, loaded once.
struct Video {
    frames: VideoFrames,
    dets: VideoDetections,
    cache: HashMap<u32, Mat>,
}

impl Video {
    fn image(&mut self, f: u32, step: &'static str) -> Result<Mat, Drop> {
        if let Some(m) = self.cache.get(&f) {
            return Ok(m.clone());
        }
        match self.frames.read(f) {
            Ok(m) => {
                if self.cache.len() > 16 {
                    self.cache.clear();
                }
                self.cache.insert(f, m.clone());
                Ok(m)
            }
            Err(FrameError::Decode { .. }) => drop(step, "frame does not decode"),
            Err(FrameError::Missing { .. }) => drop(step, "frame missing"),
            Err(e) => drop(step, format!("frame unreadable ({e})")),
        }
    }
}

/// The graspable evidence of a take clip, in its pre-contact frame.
struct Grasp {
    contact_frame: u32,
    pre_frame: u32,
    pre_box: BoxPx,
    grasp_point: Pt,
    object_mask: Mask,
}

pub struct Pipeline<'s> {
    pub config: Config,
    pub segmenter: &'s mut dyn PromptSegmenter,
    /// `None`: hands come from the detections files only
    pub hands: Option<HandDetection>,
}

fn size(img: &Mat) -> (usize, usize) {
    crate::cvutil::size_of(img)
}

fn key(video: &str, f: u32) -> String {
    format!("{video}/{f}")
}

impl<'s> Pipeline<'s> {
    pub fn new(config: Config, segmenter: &'s mut dyn PromptSegmenter) -> Self {
        Self {
            config,
            segmenter,
            hands: None,
        }
    }

    pub fn with_hands(mut self, hands: HandDetection) -> Self {
        self.hands = Some(hands);
        self
    }

    /// Runs every take clip; writes crops through `writer`; returns the report.
    pub fn run(&mut self, inputs: &Inputs<'_>, writer: &mut CropWriter, progress: bool) -> Report {
        let t0 = Instant::now();
        let mut report = Report {
            narrations: inputs.narrations.len(),
            segmenter: self.segmenter.name().to_string(),
            ..Default::default()
        };
        // group narrations per video, in start order
        let mut by_video: Vec<(String, Vec<&Narration>)> = Vec::new();
        for n in inputs.narrations {
            match by_video.iter_mut().find(|(v, _)| *v == n.video_id) {
                Some((_, list)) => list.push(n),
                None => by_video.push((n.video_id.clone(), vec![n])),
            }
        }
        for (_, list) in by_video.iter_mut() {
            list.sort_by_key(|n| (n.start_frame, n.line));
        }
        let takes: usize = by_video
            .iter()
            .flat_map(|(_, l)| l.iter())
            .filter(|n| vocab::is_take_verb(&n.verb))
            .count();
        let bar = if progress {
            let b = indicatif::ProgressBar::new(takes as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} take clips {elapsed_precise} eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        } else {
            indicatif::ProgressBar::hidden()
        };
        for (video_id, list) in &by_video {
            let mut video = None;
            for (i, n) in list.iter().enumerate() {
                if !vocab::is_take_verb(&n.verb) {
                    Report::count(&mut report.not_take_clips, "verb is not take/hold");
                    continue;
                }
                bar.inc(1);
                let Some(aff) = vocab::object_affordance(&n.noun) else {
                    Report::count(
                        &mut report.not_take_clips,
                        "take/hold of an object outside the vocabulary",
                    );
                    continue;
                };
                report.take_clips += 1;
                report.enter("select clip");
                let t = Instant::now();
                if video.is_none() {
                    video = Some(self.open_video(inputs, video_id));
                }
                let v = match video.as_mut().expect("set above") {
                    Ok(v) => v,
                    Err(reason) => {
                        report.drop("select clip", reason);
                        continue;
                    }
                };
                let last = v.frames.last_frame().unwrap_or(0);
                if n.start_frame > last || n.start_frame == 0 {
                    report.drop("select clip", "narration starts past the last frame");
                    report.time("select clip", t.elapsed());
                    continue;
                }
                report.keep("select clip");
                report.time("select clip", t.elapsed());
                let later: Vec<&Narration> = list[i + 1..].to_vec();
                match self.clip(v, n, aff, &later, writer, &mut report) {
                    Ok(()) => {}
                    Err(d) => {
                        debug!(narration = %n.narration_id, step = d.step, reason = %d.reason, "dropped");
                        report.drop(d.step, &d.reason);
                    }
                }
            }
        }
        bar.finish_and_clear();
        report.seconds = t0.elapsed().as_secs_f64();
        report
    }

    fn open_video(&mut self, inputs: &Inputs<'_>, video_id: &str) -> Result<Video, String> {
        let frames = VideoFrames::open(inputs.frames, video_id)
            .map_err(|_| "no frames folder for the video".to_string())?;
        if frames.last_frame().is_none() {
            return Err("video has no frames".into());
        }
        let source = self
            .hands
            .as_ref()
            .map(|h| h.source)
            .unwrap_or(HandSource::File);
        let file = match inputs.detections {
            None => None,
            Some(dir) => {
                let path: PathBuf = dir.join(format!("{video_id}.jsonl"));
                match read_video_detections(&path, video_id) {
                    Ok(d) => Some(d),
                    Err(crate::detections::DetectionsError::Io { .. }) => None,
                    Err(e) => {
                        warn!("{e}");
                        return Err("malformed detections file".into());
                    }
                }
            }
        };
        let has_hands = file
            .as_ref()
            .is_some_and(|d| d.frames.values().any(|f| !f.hands.is_empty()));
        let detect = match source {
            HandSource::File => false,
            HandSource::Detect => true,
            HandSource::Auto => !has_hands,
        };
        if source == HandSource::Auto && file.as_ref().is_some_and(|d| d.is_empty()) {
            return Err("empty detections".into());
        }
        if !detect {
            return match file {
                None if inputs.detections.is_none() => {
                    Err("no detections (and hand detection is off: --hands file)".into())
                }
                None => Err("no detections file for the video".into()),
                Some(d) if d.is_empty() => Err("empty detections".into()),
                Some(dets) => Ok(Video {
                    frames,
                    dets,
                    cache: HashMap::new(),
                }),
            };
        }
        // hands from the detector; objects only from the file (no object detector here)
        let mut dets = file.unwrap_or_default();
        if !dets.frames.values().any(|f| !f.objects.is_empty()) {
            return Err(
                "no object boxes (no object detector here: object boxes must come from the detections file)"
                    .into(),
            );
        }
        let min_score = self.config.hand_min_score;
        let min_overlap = self.config.hand_contact_min_overlap;
        let hd = self.hands.as_mut().expect("detect implies a hand detector");
        let det = hd.detector(min_score).map_err(|_| {
            "no hand detector (models not found: scripts/hand_models.sh)".to_string()
        })?;
        let numbers: Vec<u32> = (1..=frames.last_frame().unwrap_or(0))
            .filter(|f| frames.contains(*f))
            .collect();
        let mut found = 0usize;
        for f in numbers {
            let Ok(img) = frames.read(f) else { continue };
            let (w, h) = size(&img);
            let boxes = match det.detect(&img) {
                Ok(b) => b,
                Err(e) => {
                    warn!(video = video_id, frame = f, "hand detector: {e}");
                    return Err("hand detector failed".into());
                }
            };
            let entry = dets.frames.entry(f).or_insert_with(|| FrameDetections {
                video_id: video_id.to_string(),
                frame_number: f,
                hands: Vec::new(),
                objects: Vec::new(),
            });
            entry.hands = boxes
                .iter()
                .map(|b| contact_state(b, &entry.objects, w, h, min_overlap))
                .collect();
            found += entry.hands.len();
        }
        info!(
            video = video_id,
            hands = found,
            detector = det.name(),
            "hands detected"
        );
        Ok(Video {
            frames,
            dets,
            cache: HashMap::new(),
        })
    }

    /// One take clip through every step; `later` are the video's narrations after it.
    fn clip(
        &mut self,
        v: &mut Video,
        n: &Narration,
        aff: &'static str,
        later: &[&Narration],
        writer: &mut CropWriter,
        report: &mut Report,
    ) -> Result<(), Drop> {
        let grasp = self.grasp_point(v, n, report)?;
        let c = &self.config;
        // --- functional point -----------------------------------------------------------------
        report.enter("functional point");
        let t = Instant::now();
        let pre_img = v.image(grasp.pre_frame, "functional point")?;
        let use_clip = (c.functional == FunctionalMode::Auto)
            .then(|| {
                later.iter().find(|u| {
                    vocab::is_use_verb(aff, &u.verb)
                        && u.start_frame >= n.start_frame
                        && u.start_frame <= n.start_frame + c.use_clip_max_gap
                })
            })
            .flatten();
        let mut source = "farthest point";
        let mut fpt = None;
        let mut use_id = None;
        let mut tool_use_kept = false;
        if let Some(u) = use_clip {
            match self.tool_use_point(v, u) {
                Ok(found) => {
                    report.time("functional point", t.elapsed());
                    report.keep("functional point");
                    tool_use_kept = true;
                    report.enter("correspondence");
                    let t2 = Instant::now();
                    let r = self.correspond(v, &found, &pre_img, &grasp);
                    report.time("correspondence", t2.elapsed());
                    match r {
                        Ok((p, how)) => {
                            report.keep("correspondence");
                            fpt = Some(p);
                            source = how;
                            use_id = Some(u.narration_id.clone());
                        }
                        Err(reason) => {
                            report.drop(
                                "correspondence",
                                &format!("{reason} (fell back to the farthest point)"),
                            );
                            Report::count(&mut report.tool_use_fallbacks, &reason);
                        }
                    }
                }
                Err(reason) => {
                    report.time("functional point", t.elapsed());
                    Report::count(&mut report.tool_use_fallbacks, &reason);
                }
            }
        }
        let fpt = match fpt {
            Some(p) => p,
            None => {
                let t = Instant::now();
                let p = farthest_point(&grasp.object_mask, &[grasp.grasp_point]);
                report.time("functional point", t.elapsed());
                match p {
                    Some(p) => {
                        if !tool_use_kept {
                            report.keep("functional point");
                        }
                        p
                    }
                    None => return drop("functional point", "empty object mask"),
                }
            }
        };
        Report::count(&mut report.functional_source, source);

        // --- part masks -----------------------------------------------------------------------
        report.enter("part masks");
        let t = Instant::now();
        let k = key(&n.video_id, grasp.pre_frame);
        let fr = FrameRef {
            key: &k,
            image: &pre_img,
        };
        let seg = |s: &mut dyn PromptSegmenter, pos: Pt, neg: Pt| -> Result<Mask, Drop> {
            s.segment(&fr, &Prompt::points(grasp.pre_box, vec![pos], vec![neg]))
                .map_err(|e| Drop {
                    step: "part masks",
                    reason: format!("segmentation failed ({e})"),
                })
        };
        let gmask = seg(self.segmenter, grasp.grasp_point, fpt)?.and(&grasp.object_mask);
        let fmask = seg(self.segmenter, fpt, grasp.grasp_point)?.and(&grasp.object_mask);
        let labels = part_labels(
            &grasp.object_mask,
            &gmask,
            &fmask,
            &grasp.grasp_point,
            &fpt,
            self.config.fill_object,
        );
        let (ng, nf) = (
            labels.iter().filter(|&&l| l == 1).count(),
            labels.iter().filter(|&&l| l == 2).count(),
        );
        report.time("part masks", t.elapsed());
        if ng < self.config.min_mask_px {
            return drop("part masks", "empty graspable mask");
        }
        if nf < self.config.min_mask_px {
            return drop("part masks", "empty functional mask");
        }
        report.keep("part masks");

        // --- crop -----------------------------------------------------------------------------
        report.enter("write crop");
        let t = Instant::now();
        let flabel = vocab::label_of(aff).unwrap_or(0);
        let (w, h) = size(&pre_img);
        let label_img: Vec<u8> = labels
            .iter()
            .map(|&l| match l {
                1 => 1,
                2 => flabel,
                _ => 0,
            })
            .collect();
        let crop = grasp.pre_box.square(self.config.crop_margin);
        let meta = SampleMeta {
            id: String::new(),
            tool: n.noun.split(':').next().unwrap_or(&n.noun).to_string(),
            affordance: aff.to_string(),
            video_id: n.video_id.clone(),
            narration_id: n.narration_id.clone(),
            use_narration_id: use_id,
            frame: grasp.pre_frame,
            contact_frame: grasp.contact_frame,
            frame_size: [w, h],
            object_box: grasp.pre_box,
            crop_box: crop,
            grasp_point: grasp.grasp_point,
            functional_point: fpt,
            functional_source: source.to_string(),
            segmenter: self.segmenter.name().to_string(),
        };
        writer.write(&pre_img, &label_img, meta).map_err(|e| Drop {
            step: "write crop",
            reason: format!("write failed ({e})"),
        })?;
        report.time("write crop", t.elapsed());
        report.keep("write crop");
        report.written += 1;
        Ok(())
    }

    /// Contact frame, hand mask, contact points, pre-contact frame, homography, object mask.
    fn grasp_point(
        &mut self,
        v: &mut Video,
        n: &Narration,
        report: &mut Report,
    ) -> Result<Grasp, Drop> {
        let c = self.config.clone();
        let last = v.frames.last_frame().unwrap_or(0);
        // contact frame: the clip's start, or the first frame after it with a hand on an object
        report.enter("contact frame");
        let t = Instant::now();
        let stop = n.stop_frame.min(n.start_frame + c.contact_search).min(last);
        let mut found = None;
        let mut unreadable = None;
        for f in n.start_frame..=stop {
            if !v.frames.contains(f) {
                continue;
            }
            let img_size = match v.image(f, "contact frame") {
                Ok(m) => size(&m),
                Err(d) => {
                    unreadable = Some(d.reason);
                    continue;
                }
            };
            if let Some(d) = v.dets.get(f) {
                if let Some(&(hi, oi)) = d.contacts(img_size.0, img_size.1).first() {
                    found = Some((
                        f,
                        d.hands[hi].bbox.to_px(img_size.0, img_size.1),
                        d.objects[oi].bbox.to_px(img_size.0, img_size.1),
                        img_size,
                    ));
                    break;
                }
            }
        }
        report.time("contact frame", t.elapsed());
        let Some((cf, hand_box, obj_box, (w, h))) = found else {
            return drop(
                "contact frame",
                unreadable
                    .unwrap_or_else(|| "no hand-object contact in the clip's first frames".into()),
            );
        };
        report.keep("contact frame");

        // hand mask by box prompt
        report.enter("hand mask");
        let t = Instant::now();
        let cimg = v.image(cf, "hand mask")?;
        let k = key(&n.video_id, cf);
        let hand = self
            .segmenter
            .segment(
                &FrameRef {
                    key: &k,
                    image: &cimg,
                },
                &Prompt::from_box(hand_box),
            )
            .map_err(|e| Drop {
                step: "hand mask",
                reason: format!("segmentation failed ({e})"),
            })?;
        report.time("hand mask", t.elapsed());
        if hand.area() < c.min_mask_px {
            return drop("hand mask", "empty hand mask");
        }
        report.keep("hand mask");

        // contact points in hand mask ∩ object box
        report.enter("contact points");
        let t = Instant::now();
        let inter = hand.and_box(&obj_box);
        let pts = sample_points(&inter, c.contact_points);
        report.time("contact points", t.elapsed());
        let Some(mean) = mean_point(&pts) else {
            return drop("contact points", "hand mask does not meet the object box");
        };
        report.keep("contact points");

        // pre-contact frame: the nearest earlier frame with detections, no hand in contact (nor in
        // the frame before it: one wrong state or missed frame is not enough), and the object
        report.enter("pre-contact frame");
        let t = Instant::now();
        let no_contact = |d: Option<&FrameDetections>| d.is_some_and(|d| !d.any_object_contact());
        let lo = cf.saturating_sub(c.precontact_back).max(1);
        let mut saw_free = false;
        // candidates nearest first: (frame, object box, share of the object box under hand boxes)
        let mut cands: Vec<(u32, BoxPx, f32)> = Vec::new();
        for f in (lo..cf).rev() {
            let d = v.dets.get(f);
            if !no_contact(d) || !no_contact(v.dets.get(f.saturating_sub(1))) {
                continue;
            }
            saw_free = true;
            let d = d.expect("checked by no_contact");
            let best = d
                .objects
                .iter()
                .map(|o| o.bbox.to_px(w, h))
                .map(|b| (b.iou(&obj_box), b))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((iou, b)) = best {
                if iou >= c.object_match_iou {
                    let covered: f32 = d
                        .hands
                        .iter()
                        .filter_map(|hd| hd.bbox.to_px(w, h).intersection(&b))
                        .map(|i| i.area())
                        .sum::<f32>()
                        / b.area().max(1.0);
                    cands.push((f, b, covered));
                }
            }
        }
        // the nearest frame where the object is (nearly) free of the hand, else the nearest one
        let pre = cands
            .iter()
            .find(|c3| c3.2 <= c.precontact_max_hand_overlap)
            .or(cands.first())
            .map(|c3| (c3.0, c3.1));
        report.time("pre-contact frame", t.elapsed());
        let Some((pf, pre_box)) = pre else {
            return drop(
                "pre-contact frame",
                if saw_free {
                    "object not found in the frames without contact"
                } else {
                    "no frame without contact before the contact frame"
                },
            );
        };
        let pre_hands: Vec<BoxPx> = v
            .dets
            .get(pf)
            .map(|d| d.hands.iter().map(|hd| hd.bbox.to_px(w, h)).collect())
            .unwrap_or_default();
        report.keep("pre-contact frame");

        // homography contact frame -> pre-contact frame, hands masked out
        report.enter("homography");
        let t = Instant::now();
        let pimg = v.image(pf, "homography")?;
        let hands_cf: Vec<BoxPx> = v
            .dets
            .get(cf)
            .map(|d| {
                d.hands
                    .iter()
                    .map(|hd| hd.bbox.to_px(w, h).expand(0.1))
                    .collect()
            })
            .unwrap_or_default();
        let hands_pf: Vec<BoxPx> = pre_hands.iter().map(|b| b.expand(0.1)).collect();
        let hm = frame_homography(&cimg, &pimg, &hands_cf, &hands_pf, &c.homography);
        report.time("homography", t.elapsed());
        let hm = match hm {
            Ok(hm) => hm,
            Err(e) => return drop("homography", format!("rejected: {}", e.key())),
        };
        let projected = hm.apply(&mean);
        if !pre_box.expand(0.1).contains(&projected) {
            return drop("homography", "projected grasp point outside the object box");
        }
        report.keep("homography");

        // the object's mask in the pre-contact frame
        report.enter("object mask");
        let t = Instant::now();
        let k = key(&n.video_id, pf);
        let om = self
            .segmenter
            .segment(
                &FrameRef {
                    key: &k,
                    image: &pimg,
                },
                &Prompt::from_box(pre_box),
            )
            .map_err(|e| Drop {
                step: "object mask",
                reason: format!("segmentation failed ({e})"),
            })?;
        // the hand is not the object: its mask, where its box meets the object's, is taken out
        let mut om = om;
        for hb in pre_hands
            .iter()
            .filter(|hb| hb.intersection(&pre_box).is_some())
        {
            let hm = self
                .segmenter
                .segment(
                    &FrameRef {
                        key: &k,
                        image: &pimg,
                    },
                    &Prompt::from_box(*hb),
                )
                .map_err(|e| Drop {
                    step: "object mask",
                    reason: format!("segmentation failed ({e})"),
                })?;
            for (o, hv) in om.data.iter_mut().zip(&hm.data) {
                if *hv != 0 {
                    *o = 0;
                }
            }
        }
        report.time("object mask", t.elapsed());
        if om.area() < c.min_mask_px {
            return drop("object mask", "empty object mask");
        }
        let Some(gp) = snap_to_mask(&om, &projected) else {
            return drop("object mask", "empty object mask");
        };
        if gp.dist2(&projected) > (0.25 * pre_box.width().max(pre_box.height())).powi(2) {
            return drop(
                "object mask",
                "projected grasp point far from the object mask",
            );
        }
        report.keep("object mask");
        debug!(narration = %n.narration_id, cf, pf, ?gp, "grasp point");
        Ok(Grasp {
            contact_frame: cf,
            pre_frame: pf,
            pre_box,
            grasp_point: gp,
            object_mask: om,
        })
    }

    /// The tool point nearest to the target in the tool-use clip (before contact, once the boxes
    /// overlap less than the threshold).
    fn tool_use_point(&mut self, v: &mut Video, u: &Narration) -> Result<ToolUse, String> {
        let c = self.config.clone();
        let last = v.frames.last_frame().unwrap_or(0);
        let cf = u.start_frame.min(last);
        if u.start_frame > last {
            return Err("tool-use clip starts past the last frame".into());
        }
        let lo = cf.saturating_sub(c.use_step_back).max(1);
        let mut pick = None;
        let mut saw_pair = false;
        for f in (lo..=cf).rev() {
            let Some(d) = v.dets.get(f).cloned() else {
                continue;
            };
            let img = match v.image(f, "functional point") {
                Ok(m) => m,
                Err(_) => continue,
            };
            let (w, h) = size(&img);
            let Some(&(hi, oi)) = d.contacts(w, h).first() else {
                continue;
            };
            let tool = d.objects[oi].bbox.to_px(w, h);
            let target = d
                .objects
                .iter()
                .enumerate()
                .filter(|(j, o)| *j != oi && o.bbox.to_px(w, h).iou(&tool) < 0.5)
                .max_by(|a, b| a.1.score.total_cmp(&b.1.score))
                .map(|(_, o)| o.bbox.to_px(w, h));
            let Some(target) = target else { continue };
            saw_pair = true;
            if tool.iou(&target) < c.use_iou_threshold {
                pick = Some((f, img, tool, target, d.hands[hi].bbox.to_px(w, h)));
                break;
            }
        }
        let Some((f, img, tool_box, target_box, hand_box)) = pick else {
            return Err(if saw_pair {
                "tool and target boxes never overlap less than the threshold".into()
            } else {
                "no frame with the held tool and a target".into()
            });
        };
        let k = key(&u.video_id, f);
        let fr = FrameRef {
            key: &k,
            image: &img,
        };
        let tool = self
            .segmenter
            .segment(&fr, &Prompt::from_box(tool_box))
            .map_err(|e| format!("segmentation failed ({e})"))?;
        let target = self
            .segmenter
            .segment(&fr, &Prompt::from_box(target_box))
            .map_err(|e| format!("segmentation failed ({e})"))?;
        if tool.area() < c.min_mask_px {
            return Err("empty tool mask".into());
        }
        if target.area() < c.min_mask_px {
            return Err("empty target mask".into());
        }
        let eroded = crate::cvutil::erode(&tool, c.tool_erode_px).map_err(|e| e.to_string())?;
        let eroded = if eroded.area() >= c.min_mask_px {
            eroded
        } else {
            tool.clone()
        };
        let p = nearest_point_to(&eroded, &target).ok_or("empty tool mask")?;
        Ok(ToolUse {
            frame: f,
            image: img,
            tool_box,
            tool_mask: tool,
            hand_box,
            point: p,
        })
    }

    /// The functional point mapped into the take clip's pre-contact frame: feature matches inside
    /// the two object boxes when enough agree, else the position along the objects' axes.
    fn correspond(
        &mut self,
        _v: &mut Video,
        u: &ToolUse,
        pre_img: &Mat,
        g: &Grasp,
    ) -> Result<(Pt, &'static str), String> {
        let c = &self.config;
        let mapped = box_correspondence(
            &u.image,
            &u.tool_box,
            pre_img,
            &g.pre_box,
            &u.point,
            c.correspondence_min_inliers,
        )
        .map_err(|e| e.to_string())?;
        let (p, how) = match mapped {
            Some(p) => (p, "tool-use clip, feature match"),
            None => {
                // the tool's axis in the tool-use frame, measured from the hand's end
                let from = principal_axis(&u.tool_mask).ok_or("tool mask too small for an axis")?;
                let to =
                    principal_axis(&g.object_mask).ok_or("object mask too small for an axis")?;
                let p = map_along_axis(&u.point, &from, &u.hand_box.centre(), &to, &g.grasp_point)
                    .ok_or("degenerate axis")?;
                (p, "tool-use clip, axis")
            }
        };
        let _ = u.frame;
        let q = snap_to_mask(&g.object_mask, &p).ok_or("empty object mask")?;
        if q.dist2(&g.grasp_point) < 4.0 {
            return Err("functional point falls on the grasp point".into());
        }
        // tools have their parts at opposite ends: a functional point on the grasp side of the
        // object's axis is a failed match (thin functional parts vanish in the eroded tool mask)
        if let Some(ax) = principal_axis(&g.object_mask) {
            let span = (ax.hi - ax.lo).max(1.0);
            let sg = ax.project(&g.grasp_point);
            let grasp_at_lo = sg - ax.lo < ax.hi - sg;
            let t = if grasp_at_lo {
                (ax.project(&q) - ax.lo) / span
            } else {
                (ax.hi - ax.project(&q)) / span
            };
            if t < c.min_functional_axis_share {
                return Err("functional point on the grasp side of the object".into());
            }
        }
        Ok((q, how))
    }
}

struct ToolUse {
    frame: u32,
    image: Mat,
    tool_box: BoxPx,
    tool_mask: Mask,
    hand_box: BoxPx,
    point: Pt,
}

/// Per-pixel part labels over the frame: 0 = background, 1 = graspable, 2 = functional. A pixel
/// in both masks goes to the part whose prompt is nearer; with `fill`, object pixels in neither
/// mask do too.
pub fn part_labels(
    object: &Mask,
    grasp: &Mask,
    func: &Mask,
    gp: &Pt,
    fp: &Pt,
    fill: bool,
) -> Vec<u8> {
    let mut out = vec![0u8; object.width * object.height];
    for y in 0..object.height {
        for x in 0..object.width {
            let i = y * object.width + x;
            let (g, f) = (grasp.data[i] != 0, func.data[i] != 0);
            let nearer = || {
                let p = Pt::new(x as f32 + 0.5, y as f32 + 0.5);
                if p.dist2(gp) <= p.dist2(fp) {
                    1
                } else {
                    2
                }
            };
            out[i] = match (g, f) {
                (true, false) => 1,
                (false, true) => 2,
                (true, true) => nearer(),
                (false, false) if fill && object.data[i] != 0 => nearer(),
                _ => 0,
            };
        }
    }
    out
}

pub fn log_summary(report: &Report) {
    info!(
        written = report.written,
        take_clips = report.take_clips,
        seconds = report.seconds,
        "done"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn part_labels_resolve_overlaps_by_the_nearer_prompt() {
        let mut obj = Mask::new(10, 1);
        for x in 0..10 {
            obj.set(x, 0, true);
        }
        let mut g = Mask::new(10, 1);
        let mut f = Mask::new(10, 1);
        for x in 0..6 {
            g.set(x, 0, true);
        }
        for x in 4..8 {
            f.set(x, 0, true);
        }
        let l = part_labels(&obj, &g, &f, &Pt::new(0.5, 0.5), &Pt::new(9.5, 0.5), false);
        assert_eq!(l, vec![1, 1, 1, 1, 1, 2, 2, 2, 0, 0]);
        let l = part_labels(&obj, &g, &f, &Pt::new(0.5, 0.5), &Pt::new(9.5, 0.5), true);
        assert_eq!(l, vec![1, 1, 1, 1, 1, 2, 2, 2, 2, 2]);
    }
}
