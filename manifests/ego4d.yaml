# Ego4D v2 (FHO benchmark). Fill in `root`, then:
#   egomine check -m manifests/ego4d.yaml && egomine run shard -m manifests/ego4d.yaml
# Layout under root:
#   v2/annotations/narration.json, v2/annotations/fho_main.json
#   v2/full_scale/<video_uid>.mp4   (canonical 30 fps videos)
# fho_main.json's critical frames (pre_45 ... contact_frame) and boxes are used as contact and
# pre-contact evidence and as detections where present.
name: ego4d
store: /data/egomine/store-ego4d
dataset:
  format: ego4d
  root: /data/ego4d
  narrations: [v2/annotations/narration.json]
  fho: v2/annotations/fho_main.json
  frames: videos
  detections: null
select:
  max_items: 1000
executor:
  kind: process
  workers: 2
