<!-- The insertion cell: the default cell (scene.xml, unchanged) with a peg and a block with a square hole
     (trees/insert_peg.yaml). The peg is a 40 mm head, grasped like a cube, on a 20 x 20 mm shaft 50 mm
     long; the hole through the 30 mm block is 19.8 x 19.8 mm, a light press fit (0.1 mm of interference
     on each side): under its own weight a peg let go over it stops about a millimetre in, pushed down
     with some 20 N it goes in to the table (docs/insert.md has the measurements, and why not a
     clearance fit: a peg dropped into a hole 1 mm wider each side went in from 5 mm off centre). The
     block stands on the table (static, like the tray); a tab on its robot-facing side carries its tag,
     the peg's is on the top of its head. drivers/sim/scene.py places both by seed. -->
<mujoco model="xarm6_cell_insert">
  <include file="scene.xml"/>

  <asset>
    <texture name="tag40" type="2d" file="tag_40.png"/>
    <material name="tag40" texture="tag40"/>
    <texture name="tag41" type="2d" file="tag_41.png"/>
    <material name="tag41" texture="tag41"/>
  </asset>

  <worldbody>
    <body name="peg" pos="0.22 -0.25 0">
      <freejoint name="peg"/>
      <geom name="peg_shaft" class="object" type="box" size="0.01 0.01 0.025" pos="0 0 0.025" mass="0.015"
            rgba="0.85 0.6 0.1 1"/>
      <geom name="peg" class="object" type="box" size="0.02 0.02 0.02" pos="0 0 0.07" mass="0.035"
            rgba="0.85 0.6 0.1 1"/>
      <geom class="tag" material="tag40" pos="0 0 0.0904"/>
    </body>

    <body name="hole_block" pos="0.24 -0.13 0">
      <!-- four walls round the 19.8 mm hole: two 70 mm long across y, two between them across x -->
      <geom name="hole_block" class="object" type="box" size="0.035 0.01255 0.015" pos="0 0.02245 0.015" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.035 0.01255 0.015" pos="0 -0.02245 0.015" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.01255 0.0099 0.015" pos="0.02245 0 0.015" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.01255 0.0099 0.015" pos="-0.02245 0 0.015" rgba="0.35 0.4 0.5 1"/>
      <!-- the tab with tag 41, flush with the top, on the robot-facing (-x) side -->
      <geom class="object" type="box" size="0.021 0.021 0.0025" pos="-0.056 0 0.0275" rgba="0.35 0.4 0.5 1"/>
      <geom class="tag" material="tag41" pos="-0.056 0 0.0304"/>
      <site name="hole" pos="0 0 0.03" size="0.004" group="4"/>
    </body>
  </worldbody>
</mujoco>
