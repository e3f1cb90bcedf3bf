version: 1
name: plugin_demo
description: Uses IsNear from the cell_extras package (examples/05_plugin_package).
plugins: [cell_extras.nodes]   # not needed once the package is installed (its entry point registers it)
blackboard:
  cube: [0.30, -0.15, 0.02]
  tray: [0.45, 0.20, 0.02]
root:
  Sequence:
    children:
      - IsNear: {a: "{cube}", b: [0.301, -0.149, 0.02], tolerance: 0.005}
      - Inverter:
          child:
            IsNear: {a: "{cube}", b: "{tray}"}
      - Log: {message: "the cube is where it should be, not on the tray"}
