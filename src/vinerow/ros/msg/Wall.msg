# The wall plane seen by the side camera: the thesis's motion_controller/wall (Appendix B.3 lines 97-103)
# with vinerow's one plane convention (docs/architecture.md, Conventions):
#   normal_vector . p + distance = 0 in header.frame_id (the camera optical frame, z forward),
#   normal_vector a unit vector pointing TOWARDS the camera, distance the (positive) camera-to-plane distance,
# exactly vinerow.records.Plane (normal, offset_m) and `vinerow plane --json` (normal, offset).
# The plane point closest to the camera is -distance * normal_vector.
# The thesis node published PCL's orientation (normal away from the camera, distance = -d); a reader gets
# that older orientation from bags recorded before and recognises it by normal_vector[2] > 0 (a camera
# seeing the wall has it in front, so a normal towards the camera has a negative optical z).
# normal_vector is variable-length because the thesis fills it with push_back (B.3 lines 100-102);
# vinerow always publishes exactly 3 values and rejects messages with another count.
Header header
float64 distance
float64[] normal_vector
