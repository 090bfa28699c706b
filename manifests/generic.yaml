# Any other video (egocentric or not) with your own narrations and hand-object detections.
#   egomine check -m manifests/generic.yaml && egomine run shard -m manifests/generic.yaml
# Layout under root:
#   narrations.csv                    video_id,start_sec,stop_sec,verb,noun  (see docs/datasets.md)
#   videos/<video_id>.mp4             or rgb_frames/<video_id>/frame_0000000001.jpg ...
#   detections/<video_id>.jsonl       one JSON line per frame (egomine.io.detections)
name: generic
store: /data/egomine/store-generic
dataset:
  format: generic
  root: /data/my-videos
  narrations: [narrations.csv]
  frames: auto                 # rgb_frames | videos | auto (frames folder first, then videos/*.mp4)
  # video_dir: clips           # a folder of <video_id>.mp4 files other than videos/
  frame_rate: 30.0             # frames/s the frame numbers count at; required for frames folders,
                               # remove it to use each video file's own rate
  detections: detections
  detection_size: [1920, 1080] # width, height of the frames the detections were made on
  hand_threshold: 0.5
  object_threshold: 0.5
executor:
  kind: process
  workers: 2
