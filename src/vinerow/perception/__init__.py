"""vinerow.perception: the vine wall from a camera frame (crop box, RANSAC plane fit) and from a laser scan.

The plane fit's public API: :class:`~vinerow.perception.crop.CropBox`,
:func:`~vinerow.perception.crop.crop_mask`, :func:`~vinerow.perception.crop.crop_points`,
:class:`~vinerow.perception.plane.PlaneConfig`, :func:`~vinerow.perception.plane.fit_plane`.
"""
