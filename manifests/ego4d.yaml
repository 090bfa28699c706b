# Ego4D v2 (FHO benchmark). Fill in `root`, then:
#   egomine check -m manifests/ego4d.yaml && egomine run shard -m manifests/ego4d.yaml
# Layout under root (as the Ego4D CLI downloads it; nothing to rename):
#   v2/annotations/narration.json, v2/annotations/fho_main.json
#   v2/full_scale/<video_uid>.mp4                 canonical 30 fps videos, read by seeking
#   detections/<video_uid>.jsonl                  optional: your own hand-object detections (JSON lines)
# fho_main.json's critical frames are contact and pre-contact evidence: the contact stage takes the
# annotated contact_frame, the precontact stage tries pre_frame, pre_15, pre_30, pre_45 first. Their
# boxes (hands, object_of_change, tool) are detections at those frames, completed by the JSON lines
# where a file exists. See docs/datasets.md.
name: ego4d
store: /data/egomine/store-ego4d
dataset:
  format: ego4d
  root: /data/ego4d
  narrations: [v2/annotations/narration.json]
  fho: v2/annotations/fho_main.json
  # video_dir: v2/full_scale   # default; set it if your videos lie elsewhere under root
  detections: detections       # or null: the FHO boxes alone
  detection_size: [1920, 1080] # width, height of the frames your JSON-lines detections are in
select:
  max_items: 1000
  # videos: [<video_uid>, ...]
  # nouns: [knife, spoon, spatula, cup, fork, pan, ladle, scissors]
executor:
  kind: process
  workers: 2
