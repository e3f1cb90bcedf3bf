<!-- The insertion cell: the default cell (scene.xml, unchanged) with a peg and a block with a square hole
     (trees/insert_peg.yaml). The peg is a 40 mm head, grasped like a cube, on a 20 x 20 mm shaft 50 mm
     long; the hole through the 30 mm block is 21 x 21 mm, 0.5 mm of clearance on each side, under a
     3 mm lead-in chamfer: a peg let go over it goes in only if it comes down square to the hole (within
     about 10 deg of its yaw) and within a millimetre or two of its axis; turned further it sits on the
     chamfer, further off it tips and jams (docs/insert.md has the measurements). The block stands on
     the table (static, like the tray, but turned by the seed); a tab on one side carries its tag, the peg's is on
     the top of its head. drivers/sim/scene.py places both by seed. -->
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
      <!-- walls round the 21 mm square hole, its mouth chamfered 3 mm at 45 deg (a lead-in): below the
           chamfer two 70 mm long across y and two between them across x, the top band outside it, and the
           chamfers, boxes turned 45 deg about the hole's edges whose inner faces are the chamfer -->
      <geom name="hole_block" class="object" type="box" size="0.035 0.01225 0.0135" pos="0 0.02275 0.0135" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.035 0.01225 0.0135" pos="0 -0.02275 0.0135" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.01225 0.0105 0.0135" pos="0.02275 0 0.0135" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.01225 0.0105 0.0135" pos="-0.02275 0 0.0135" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.035 0.01075 0.0015" pos="0 0.02425 0.0285" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.01075 0.0135 0.0015" pos="0.02425 0 0.0285" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.035 0.01075 0.0015" pos="0 -0.02425 0.0285" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.01075 0.0135 0.0015" pos="-0.02425 0 0.0285" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.035 0.004 0.0021213" pos="0 0.014828 0.025672" euler="-45 0 0" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.004 0.035 0.0021213" pos="0.014828 0 0.025672" euler="0 45 0" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.035 0.004 0.0021213" pos="0 -0.014828 0.025672" euler="45 0 0" rgba="0.35 0.4 0.5 1"/>
      <geom class="object" type="box" size="0.004 0.035 0.0021213" pos="-0.014828 0 0.025672" euler="0 -45 0" rgba="0.35 0.4 0.5 1"/>
      <!-- the tab with tag 41, flush with the top, on the robot-facing (-x) side -->
      <geom class="object" type="box" size="0.021 0.021 0.0025" pos="-0.056 0 0.0275" rgba="0.35 0.4 0.5 1"/>
      <geom class="tag" material="tag41" pos="-0.056 0 0.0304"/>
      <site name="hole" pos="0 0 0.03" size="0.004" group="4"/>
    </body>
  </worldbody>
</mujoco>
