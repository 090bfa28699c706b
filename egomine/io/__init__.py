"""Dataset readers and writers: EPIC-KITCHENS-100 and Ego4D annotations, HOA detections, frame sources.

Import the submodules (``egomine.io.epic``, ``.hoa``, ``.frames``, ``.dataset``...) directly; this
package does not import them so that reading a CSV does not load the video stack.
"""
