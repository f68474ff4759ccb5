"""Vision of the Nao Devils 2011 stack (team report sections 3.1, 3.2, 3.5.3).

The chain, each a module of its own so the stages can be measured and swapped:
camera_matrix (camera pose from joint angles and IMU), scan_grid (where pixels are
looked at: radial lines on the field plus a few horizontal lines for goal posts),
color_classifier (a colour table or the colour-table-less field-relative classifier),
segments (runs along scan lines, field boundary), line_finder (line points, chains,
line and circle fragments, centre circle, crossings, penalty mark), the object detectors
and the pipeline producing percepts in the robot frame.
"""
