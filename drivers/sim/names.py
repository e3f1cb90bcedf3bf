"""The names of the default cell's objects (bodies of drivers/sim/assets/scene.xml), importable without
MuJoCo: what `validate` checks a tree's success predicates against."""

OBJECTS = ("red_cube", "green_cube", "blue_cube", "basket", "tray", "bottle_a", "bottle_b", "glass",
           "bottle_a_cap", "bottle_b_cap", "glass_lid")
CAPS = {"bottle_a": "bottle_a_cap", "bottle_b": "bottle_b_cap", "glass": "glass_lid"}
BOTTLES = ("bottle_a", "bottle_b")
LIQUID_CONTAINERS = ("glass",)
