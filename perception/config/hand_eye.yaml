# Hand-eye extrinsics: T_<parent>_cam, the OpenCV optical frame (x right, y down, z forward) of each
# camera in its parent frame. `tcp` = the gripper's TCP frame (moves with the arm); `base` = fixed.
# wrist_cam is fixed by the project: optical axes = TCP axes (z_cam along the approach direction),
# 70 mm along TCP x and 110 mm back from the TCP along its approach axis. The MJCF camera matches it.
cameras:
  wrist_cam:
    parent: tcp
    translation: [0.07, 0.0, -0.11]
    quaternion: [0.0, 0.0, 0.0, 1.0]   # x, y, z, w
