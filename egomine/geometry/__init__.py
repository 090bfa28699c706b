"""Geometry: features, robust homographies, point sampling, mask ops and classical segmentation."""
