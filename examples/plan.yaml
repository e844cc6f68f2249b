# A block plan for `vinerow sim --scenario block --plan examples/plan.yaml` (docs/plan-format.md).
# The plan frame is the robot's start pose: x forward along the first row side, y to its left (metres).
format: vinerow-plan
version: 1
name: the 4-row example block
rows: 4                     # number of rows
spacing_m: 2.5              # nominal distance between neighbouring trellis lines
headland_m: 6.0             # open ground beyond the row ends
block_side: left            # the other rows lie to the robot's left
first_face: right           # the first face is on the robot's right (the camera's side)
turn_order: alleys          # every face, alley by alley, the start row's outer face last
canopy_width_m: 0.45        # approximate canopy thickness
spacing_tolerance_m: 0.4    # a face this far from where the plan puts it is still the one sought
# optional priors of the row ends (omit when unknown):
row_length_m: 30.0
row_length_uncertainty_m: 1.0
