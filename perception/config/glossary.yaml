# Object glossary of the default cell (docs/design.md): one entry per object, read by perception.glossary.
#
# Fields (SI units):
#   kind            what the object is (cube, basket, tray, bottle, glass, ...): trees choose objects by it
#                   (DetectObjects `kind`) rather than by name; optional
#   colour          its colour as a person names it (red, green, ...); optional, chosen by like `kind`
#   tag_id          ArUco id in `dictionary` (unique across objects)
#   marker_size     side of the black marker square, m (the printed border excluded); the scene renders
#                   tags at exactly this size, so pose scale is right
#   height, width   object bounding size, m (width = diameter for round objects)
#   gripper_closing xArm gripper position 0 (closed) .. 850 (open, ~85 mm) that holds the object:
#                   about 10 mm (100 units) below its width so the fingers squeeze; null = not graspable
#   grasp_offset    TCP target relative to the object's reference point, m, in the object frame
#   tag_offset      the object's reference point (centre of its bounding box) in the tag frame, m.
#                   OpenCV marker frame: origin at the marker centre, x right, y up (as printed), z out
#                   of the face. A tag on a face at distance d from the centre has tag_offset [0, 0, -d].
#   yaw_symmetry    degrees after which the object looks the same about its vertical axis (90 for a
#                   cube, 360 for none); the reported yaw is wrapped into [-sym/2, sym/2)
#   placement       where the scene puts the tags (documentation for the scene builder)
#   place_area      place targets only: [x min, x max, y min, y max] of the object frame, m, where objects
#                   may be put down (inside the walls, off the tag); FreeSpot packs objects into it
#   tag_up          the object's up axis in the tag frame (a unit vector), for objects that must stand one
#                   way up (their tilt is measured from it); without it any tag axis may be up (a cube)
#   top             round objects narrower at the top (a bottle's neck and cap): [width across, height], m,
#                   of its top part, the rest `width` across; the scene check models the object so (optional)
#   liquid          open containers only: {radius: inside radius m, floor: inside bottom above the base m,
#                   step: mL the liquid comes in, 0 for any, colour: the liquid's [r, g, b] 0-255 as the
#                   camera sees it (optional; none: a clear liquid)}; the level is read with the depth camera
#                   looking in from above (perception/liquid.py) and is a quantity in mL (the trees pour
#                   in mL): the level times the inside cross-section, rounded to `step`; a spill is the
#                   liquid's colour on the table round the container (none: a spill cannot be seen)
#
# Object frame: origin at the reference point, z up (objects stand upright on the table), x along the
# horizontal projection of the seen tag's x axis (its y axis when x is near vertical).
dictionary: DICT_4X4_50
objects:
  red_cube:
    kind: cube
    colour: red
    tag_id: 1
    marker_size: 0.030
    height: 0.040
    width: 0.040
    gripper_closing: 300
    grasp_offset: [0.0, 0.0, 0.0]
    tag_offset: [0.0, 0.0, -0.020]
    yaw_symmetry: 90
    placement: same id centred on the top and the four side faces, tag x horizontal
  green_cube:
    kind: cube
    colour: green
    tag_id: 2
    marker_size: 0.030
    height: 0.040
    width: 0.040
    gripper_closing: 300
    grasp_offset: [0.0, 0.0, 0.0]
    tag_offset: [0.0, 0.0, -0.020]
    yaw_symmetry: 90
    placement: same id centred on the top and the four side faces, tag x horizontal
  blue_cube:
    kind: cube
    colour: blue
    tag_id: 3
    marker_size: 0.030
    height: 0.040
    width: 0.040
    gripper_closing: 300
    grasp_offset: [0.0, 0.0, 0.0]
    tag_offset: [0.0, 0.0, -0.020]
    yaw_symmetry: 90
    placement: same id centred on the top and the four side faces, tag x horizontal
  basket:
    kind: basket
    tag_id: 10
    marker_size: 0.030
    height: 0.080
    width: 0.200           # 200 x 150 mm open box; the tag sits on the 200 mm front wall
    gripper_closing: null
    grasp_offset: [0.0, 0.0, 0.0]
    tag_offset: [0.120, 0.0, -0.040]
    yaw_symmetry: 180
    placement: horizontal tab on the front (robot-facing) wall, 120 mm from the centre, 80 mm up
    place_area: [-0.095, 0.095, -0.07, 0.07]   # inside the 5 mm walls of the 200 x 150 mm box
  tray:
    kind: tray
    tag_id: 11
    marker_size: 0.030
    height: 0.010
    width: 0.250
    gripper_closing: null
    grasp_offset: [0.0, 0.0, 0.005]
    tag_offset: [0.078, 0.0, -0.005]
    yaw_symmetry: 180
    placement: top face, 78 mm from the centre towards the robot
    place_area: [-0.056, 0.10, -0.075, 0.075]  # the 200 x 150 mm top, but the 40 mm tag (at x -0.078)
  bottle_a:
    kind: bottle
    tag_id: 20
    marker_size: 0.030
    height: 0.200
    width: 0.060
    gripper_closing: 500
    grasp_offset: [0.0, 0.0, -0.010]
    tag_offset: [0.0, 0.0, -0.030]
    yaw_symmetry: 360
    tag_up: [0.0, 1.0, 0.0]
    top: [0.032, 0.030]     # the 24 mm neck over 170 mm of body, its 32 mm cap
    placement: side, a flat quad tangent to the cylinder at mid-height (z = 0.1 m), tag x horizontal
  bottle_b:
    kind: bottle
    tag_id: 21
    marker_size: 0.030
    height: 0.200
    width: 0.060
    gripper_closing: 500
    grasp_offset: [0.0, 0.0, -0.010]
    tag_offset: [0.0, 0.0, -0.030]
    yaw_symmetry: 360
    tag_up: [0.0, 1.0, 0.0]
    top: [0.032, 0.030]     # the 24 mm neck over 170 mm of body, its 32 mm cap
    placement: side, a flat quad tangent to the cylinder at mid-height (z = 0.1 m), tag x horizontal
  glass:
    kind: glass
    tag_id: 30
    marker_size: 0.030
    height: 0.100
    width: 0.070
    gripper_closing: 600
    grasp_offset: [0.0, 0.0, 0.010]
    tag_offset: [0.0, 0.0, -0.035]
    yaw_symmetry: 360
    tag_up: [0.0, 1.0, 0.0]
    liquid: {radius: 0.032, floor: 0.006, step: 6.434, colour: [77, 128, 255]}   # the simulated liquid: a drop is 2 mm of level, 6.43 mL
    placement: side, a flat quad tangent to the glass at mid-height (z = 0.05 m), tag x horizontal
  # the insertion cell's (drivers/sim/assets/scene_insert.xml; absent from the default cell, so never seen there)
  peg:
    kind: peg
    tag_id: 40
    marker_size: 0.030
    height: 0.090          # a 40 mm head on a 20 x 20 mm shaft 50 mm long, standing on the shaft
    width: 0.040
    gripper_closing: 300
    grasp_offset: [0.0, 0.0, 0.025]   # the head's middle, 25 mm over the bounding box's
    tag_offset: [0.0, 0.0, -0.045]
    yaw_symmetry: 90
    tag_up: [0.0, 0.0, 1.0]   # it stands on its shaft: the tag on top faces up
    placement: top face of the head, tag x along the body's x
  hole_block:
    kind: hole_block
    tag_id: 41
    marker_size: 0.030
    height: 0.030
    width: 0.070           # 70 x 70 mm, the 21 mm square hole through its middle (the reference point)
    gripper_closing: null
    grasp_offset: [0.0, 0.0, 0.015]   # the hole's mouth, on the top face
    tag_offset: [0.056, 0.0, -0.015]
    yaw_symmetry: 90
    placement: horizontal tab flush with the top on the robot-facing side, 56 mm from the hole's axis
