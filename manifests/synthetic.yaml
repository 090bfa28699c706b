# The demo: synthetic egocentric clips written in the EPIC-KITCHENS-100 formats, mined with the
# embedded classical backends. `egomine synth -m manifests/synthetic.yaml` generates the data.
name: synthetic-demo
store: ../.egomine/store            # relative to this file
dataset:
  format: epic100
  root: ../.egomine/data/synthetic
  narrations: [EPIC_100_train.csv]
  verb_classes: EPIC_100_verb_classes.csv
  noun_classes: EPIC_100_noun_classes.csv
  video_info: EPIC_100_video_info.csv
  frames: rgb_frames
  detections: hand-objects
synth:
  preset: easy
  seed: 0
  videos: 2
  interactions_per_video: 3
executor:
  kind: local
  workers: 1
