"""Logic the mining stages share: detections in windows, contact evidence, frames and masks."""
