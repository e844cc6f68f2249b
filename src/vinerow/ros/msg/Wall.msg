# The wall plane seen by the side camera, as the thesis's motion_controller/wall (Appendix B.3 lines 97-103).
# Plane: normal_vector . p - distance = 0 in header.frame_id (the camera optical frame), i.e. PCL's
# coefficients (a, b, c, d) with distance = -d: normal_vector points away from the camera and
# distance is the (positive) camera-to-plane distance.
# normal_vector is variable-length because the thesis fills it with push_back (B.3 lines 100-102);
# vinerow always publishes exactly 3 values and rejects messages with another count.
Header header
float64 distance
float64[] normal_vector
