# EPIC-KITCHENS-100 as downloaded. Fill in `root` and the selection, then:
#   egomine check -m manifests/epic100.yaml && egomine run shard -m manifests/epic100.yaml
# Layout under root (names as the dataset ships them; nothing to rename or convert):
#   EPIC_100_train.csv, EPIC_100_validation.csv, EPIC_100_verb_classes.csv,
#   EPIC_100_noun_classes.csv, EPIC_100_video_info.csv          (epic-kitchens-100-annotations)
#   PXX/rgb_frames/PXX_YY/frame_0000000001.jpg  or  PXX/rgb_frames/PXX_YY.tar  or  PXX/videos/PXX_YY.MP4
#   hand-objects/PXX/PXX_YY.pkl                                   (epic-kitchens-100-hand-object-bboxes)
name: epic100
store: /data/egomine/store-epic100
dataset:
  format: epic100
  root: /data/EPIC-KITCHENS
  narrations: [EPIC_100_train.csv, EPIC_100_validation.csv]
  verb_classes: EPIC_100_verb_classes.csv
  noun_classes: EPIC_100_noun_classes.csv
  video_info: EPIC_100_video_info.csv
  frames: auto              # rgb_frames | videos | auto (folder, then tar, then MP4)
  detections: hand-objects
  hand_threshold: 0.5       # the release was extracted at 0.1 / 0.01; 0.5 / 0.5 is the working threshold
  object_threshold: 0.5
select:
  participants: [P01, P02]
  # videos: [P01_01]
  # nouns: [knife, spoon, spatula, cup, fork, pan, ladle, scissors]
  # max_items: 100
executor:
  kind: process
  workers: 2
# backends:                 # learned models from local folders (pip install '.[models]')
#   segment: {name: sam, weights: /models/sam-vit-base}
#   correspond: {name: dinov2, weights: /models/dinov2-base}
