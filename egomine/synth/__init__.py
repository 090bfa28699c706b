"""Synthetic egocentric clips with exact ground truth, written in the EPIC-KITCHENS-100 formats.

Every accuracy number of egomine comes from here, so this text says exactly what is rendered.

Scene (per interaction segment, numpy + OpenCV only, 456x256 frames at the EPIC rate F)
    A pinhole camera (f = 300 px) about 0.43 m above a table and 0.3 m in front of the tools, looking
    down ~50 degrees, moves under a smooth head trajectory (sum of slow sinusoids on position and
    rotation). The static scene is several textured planes: the table (z = 0; wood grain, printed
    speckle for features, two plain textureless placemats), a raised chopping board (height 0.03 m x
    parallax), a raised tray with a busy printed top (0.05 m x parallax) and a vertical back wall
    (mostly plain paint, a tiled splashback strip, a poster). Every plane gets its own per-frame
    homography from the one camera pose, so there is real parallax between them. Objects
    are flat textured sprites lying on their plane: the tool (knife, spoon, spatula, fork or cup; each
    with a graspable part and a functional part of different shape and colour: handle vs blade,
    bowl, slotted head, tines, cup body), the target (bread on the board, food / onion / meat / water
    in a container on the table) and distractors (plate, sponge, container).
    A skin-coloured right hand (palm, four fingers, thumb; drawn in image space, not in 3D) with a
    forearm from the bottom border approaches the tool's graspable part, covers it, then lifts the tool (the tool leaves the table
    plane and moves rigidly with the hand). If the interaction has a tool use, the held tool is carried
    to the target and its functional part touches it, followed by a short back-and-forth use
    motion; otherwise it is carried out of view. Every third interaction has no tool use (the
    functional-point fallback path); so has one whose functional part never visibly reaches the
    target (e.g. hidden under the second hand), rather than a narration the frames do not show. Segments follow each other in a video with a 0.25 s lead-in.

Files written under the output root (see FORMATS.md): ``PXX/rgb_frames/PXX_YY/frame_%010d.jpg``
    (every frame 1..last, frame k shows time (k-1)/F), optionally ``PXX/videos/PXX_YY.MP4`` (native
    59.94 or 50 fps, upscaled to ``video_size``), ``EPIC_100_train.csv`` (frames by the real frame
    rule), ``EPIC_100_verb_classes.csv``, ``EPIC_100_noun_classes.csv`` (a subset),
    ``EPIC_100_video_info.csv``, ``EPIC_100_frame_counts.csv``, ``hand-objects/PXX/PXX_YY.pkl``
    and ``ground_truth/``. Even video numbers get EPIC-55 ids (``P02_02``, F = 60), odd ones extension ids (``P01_101``, F = 50).

Narrations: ``take|pick up|grab <tool>`` starting 3-8 frames before the contact frame, and
    ``cut bread with knife``, ``scoop food with spoon``, ``mix onion with spatula``,
    ``mix meat with fork``, ``pour water from cup`` starting 2-6 frames before the tool-use contact.

Detections (HOA semantics): the right hand's box is the box of its palm+fingers mask (not the arm),
    state NO_CONTACT before the contact frame and PORTABLE_OBJECT from it on, object_offset from the
    hand box centre to the tool's detected box centre; object boxes for the tool (the whole tool,
    occluded parts included), the target and each distractor; in ``hard`` an idle left hand.

Presets (``egomine.synth.presets``; knobs of ``Preset``):
    ``planar``  one plane only (no wall; board and tray at table height): the homography case
                that SIFT + RANSAC nearly solves; for comparison only.
    ``easy``    table + raised board + wall, gentle camera motion (2 cm, 1.5 deg), jitter 1 px,
                no dropouts, flicker or blur, JPEG 95, 2 distractors.
    ``hard``    doubled depth spread, a plainer table (20 % of the speckle, so more of the features lie
                off the table plane), camera 6 cm / 6 deg, detection jitter 4 px, hand/object dropouts
                5 % / 8 %, contact-state flicker 25 % within 6 frames of contact, motion blur
                (3 x image motion, at least 1.5 px), 12 % lighting drift, JPEG 75, 5 distractors, a
                distractor sliding at 0.12 m/s and the target sliding at 0.04 m/s before contact, a
                1.6x thicker arm and a second hand hovering over the scene.
    ``wild``    as harsh as real footage (``hard``'s knobs at about its level, plus): hand detections
                missed more often near contact (+30 % within 8 frames, +8 % per px of blur above 2 px,
                a forced run of 2-4 missed frames just before contact in half the takes); runs of 2-4
                frames with the wrong contact state before/after the take and the release; box jitter
                5 px (the tool's and the target's correlated 0.6 from frame to frame) and 6 % size
                error; hand boxes of palm+fingers only while in 70 % of takes the hand
                first reaches beyond the tool (its forearm over the tool, the hand box clear of it) and
                that reach bumps the tool (1-2.5 cm, 4-12 degrees) in 70 % of those; the hand then waits
                beside the tool (the clean views) and grasps; cups (half of them mugs) taken by the
                handle, fingers across the loop; handles and loops 3.5-4.5 px wide in the image; head
                jerks (1.5-3 degrees in ~0.1 s, mostly turned back) with their motion blur; per-scene
                worktop style (wood, tiles, stone, plain), wall (cupboards, window), static light field,
                vignette, colour cast, skin tone, hand shadow and tool sizes (0.8-1.25x); clutter (bowls,
                tea towels the tool may lie on, peel scraps besides plates, sponges, boxes); the used tool
                is put down again; EPIC-style narrations: ``take mug``, ``cut onion`` (the use names only
                its target), ``put down knife``, sometimes ``open fridge`` between, class ids from the
                class files (which gain tap, cupboard, drawer, hand, fridge, wash, close). Take windows
                are at least 1.5 s long.

Ground truth (``InteractionTruth``, read with ``load_ground_truth(root)``, keyed by take narration
    id): contact frame = first frame where the hand mask overlaps the tool mask; valid pre-contact
    frames = frames within 0.5 s before contact where the whole tool is inside the image and
    uncovered and the hand (dilated 2 px) does not touch it; the table-plane homography between any
    two frames of the segment (``homography(a, b)``, other planes by name); tool, hand and target
    boxes per frame; graspable / functional part masks at the valid pre-contact frames (PNG label
    maps 0/1/2); the tool-use contact frame (first frame after the lift where the visible functional
    part overlaps the target mask), its valid pre-contact frames (tool held, GT tool/target box IoU
    < 0.3, functional part wholly visible) and the functional mask there. Functional affordance
    names: knife cut, spoon scoop, spatula support, fork stick, cup contain. For every frame of the
    take window (segment start to lift) the whole tool's label map (``tool_labels(frame)``, hidden
    parts included) and whether it is a clean view (``is_clean(frame)``: no hand or arm pixel over the
    tool, the hand dilated 2 px not touching it, the tool wholly inside the image and at rest where it
    will be grasped, i.e. after any bump); in ``wild`` the contact frame is the first overlap of the
    final approach (a hand passing over the tool earlier does not count).
"""

from egomine.synth.generator import SynthSummary, generate
from egomine.synth.presets import PRESETS, Preset, get_preset
from egomine.synth.truth import InteractionTruth, load_ground_truth

__all__ = ["PRESETS", "InteractionTruth", "Preset", "SynthSummary", "generate", "get_preset", "load_ground_truth"]
