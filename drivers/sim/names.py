"""The names of the cell's objects (bodies of drivers/sim/assets/scene.xml, and of its variants), importable
without MuJoCo: what `validate` checks a tree's success predicates against."""

OBJECTS = ("red_cube", "green_cube", "blue_cube", "basket", "tray", "bottle_a", "bottle_b", "glass",
           "bottle_a_cap", "bottle_b_cap", "glass_lid")
VARIANT_OBJECTS = ("peg", "hole_block")   # scene_insert.xml's, besides OBJECTS
PEGS = ("peg",)
HOLES = ("hole_block",)   # a body with a site "hole" at the mouth of its hole, its axis the body's z
CAPS = {"bottle_a": "bottle_a_cap", "bottle_b": "bottle_b_cap", "glass": "glass_lid"}
BOTTLES = ("bottle_a", "bottle_b")
LIQUID_CONTAINERS = ("glass",)
